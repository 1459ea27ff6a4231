"""The blob store: time series, PSDs, figures and reports, out of Redis memory.

One small interface (``BlobStore``) with two implementations, chosen by ``RAILDYN_BLOB_URL``
(``open_blob_store``):

- a plain path or ``file://`` URL: ``LocalBlobStore``, a directory (the default; in compose a named
  volume shared by the API and the workers);
- any other URL (``s3://bucket/prefix``, ``gs://...``, ``memory://...``): ``FsspecBlobStore`` through
  fsspec and its protocol package (``pip install 'raildyn[s3]'`` brings fsspec and s3fs).

Keys are ``/``-separated relative paths. Every ``put`` is atomic: a reader sees the whole blob or none.
The local store writes a temporary file under ``.tmp/`` of the same file system, fsyncs it and renames it
into place; object stores make a PUT visible whole by themselves; other fsspec file systems get the same
write-then-move as the local one.

Faults. An ``OSError`` of the store (permission, a full disk, a network store's time-out) is a
``BlobUnavailable`` to its callers once ``retry`` has given up on it: a worker retries its writes for
``RAILDYN_BLOB_RETRY_S`` and then fails the run with the retryable kind ``storage``; the API answers 503.
A blob that exists but cannot be read as what it should be (a truncated ``.npz``) is ``BlobCorrupt``, one
that a finished record names but that is not there ``BlobMissing``: both 410 problems.

``RAILDYN_BLOB_FAULT_FILE`` (a path; for fault tests) makes every write of a local store fail while that
file exists, with the errno named in it (``ENOSPC``, ``EACCES``, ``EROFS``, ``ETIMEDOUT``; ``EACCES`` when
empty): a store made unwritable for a while, as a read-only remount or a full disk does it, but controlled
by a test that runs as root (for whom ``chmod`` does not make a directory read-only).
"""

from __future__ import annotations

import errno
import logging
import os
import shutil
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import IO, Protocol, TypeVar
from urllib.parse import urlparse

log = logging.getLogger(__name__)

TMP_DIR = ".tmp"

#: Environment variable naming the fault flag file of ``LocalBlobStore`` (see the module docstring).
FAULT_FILE_ENV = "RAILDYN_BLOB_FAULT_FILE"

T = TypeVar("T")


class BlobError(Exception):
    """A blob could not be read or written; ``key`` names it, ``reason`` says why."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}")
        self.key, self.reason = key, reason


class BlobUnavailable(BlobError):
    """The store failed (``OSError``: permission, full disk, time-out): worth trying again later."""


class BlobCorrupt(BlobError):
    """The blob is there but unreadable (truncated or damaged): its data is gone."""


class BlobMissing(BlobError):
    """A blob a finished record names is not in the store: its data is gone."""


def retry(op: Callable[[], T], what: str, deadline_s: float, first_wait_s: float = 0.2,
          max_wait_s: float = 5.0, sleep: Callable[[float], None] = time.sleep) -> T:
    """Run ``op``, again after each ``OSError`` (waits doubling from ``first_wait_s`` to ``max_wait_s``) for
    at most ``deadline_s`` seconds; then ``BlobUnavailable`` naming ``what``, the time spent and the last
    error. Other exceptions pass at once: only the store's own faults are worth waiting out."""
    start = time.monotonic()
    wait, waited, tries = first_wait_s, 0.0, 0
    while True:
        tries += 1
        try:
            return op()
        except OSError as e:
            spent = max(time.monotonic() - start, waited)  # the waits count even where sleep returns early
            if spent + wait > deadline_s:
                raise BlobUnavailable(what, f"the blob store failed {tries} time(s) over {spent:.1f} s "
                                            f"(retried for up to {deadline_s:g} s): {type(e).__name__}: {e}") from e
            log.warning("blob store: %s failed (%s: %s); trying again in %.1f s", what, type(e).__name__, e, wait)
            sleep(wait)
            waited += wait
            wait = min(wait * 2, max_wait_s)


def _injected_fault(path: Path | str) -> None:
    """Raise the ``OSError`` the fault flag file asks for, if it exists (``RAILDYN_BLOB_FAULT_FILE``)."""
    flag = os.environ.get(FAULT_FILE_ENV)
    if not flag:
        return
    try:
        name = Path(flag).read_text().strip() or "EACCES"
    except FileNotFoundError:
        return
    code = getattr(errno, name, errno.EACCES)
    raise OSError(code, f"{os.strerror(code)} (injected by {FAULT_FILE_ENV})", str(path))

#: fsspec protocols whose single PUT is atomic (the object appears whole or not at all).
ATOMIC_PUT_PROTOCOLS = frozenset({"s3", "s3a", "gs", "gcs", "az", "abfs", "abfss", "memory"})


class BlobStore(Protocol):
    @property
    def url(self) -> str:
        """Where the store is: its directory or URL."""

    def put(self, key: str, data: bytes) -> None:
        """Write ``data`` under ``key`` atomically, replacing any blob there."""

    def get(self, key: str) -> bytes | None:
        """The blob under ``key``, or None."""

    def open(self, key: str) -> IO[bytes] | None:
        """The blob under ``key`` as a seekable binary file to read a part of (close it), or None."""

    def local_path(self, key: str) -> str | None:
        """The blob's path on this machine's file system when it is a plain file there (None: not local)."""

    def delete(self, prefix: str) -> None:
        """Remove the blob ``prefix`` or everything under the folder ``prefix``; nothing there is fine."""

    def children(self, prefix: str) -> list[str]:
        """Names of the entries directly under the folder ``prefix`` ("" the top; empty when none)."""

    def prune(self, prefix: str) -> None:
        """Remove the folder ``prefix`` if it is empty (object stores have no empty folders)."""

    def size(self, prefix: str = "") -> int:
        """Bytes stored under ``prefix`` (the whole store by default)."""

    def sweep_tmp(self, older_than_s: float) -> int:
        """Remove temporary files of writes that never completed (a writer killed mid-write)."""


def _check_key(key: str) -> str:
    parts = key.split("/")
    if not key or key.startswith("/") or any(p in ("", ".", "..") for p in parts):
        raise ValueError(f"blob key {key!r}: relative path of plain names expected")
    return key


class LocalBlobStore:
    """Blobs as files under one directory."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root).expanduser().resolve()
        self.url = str(self.root)
        self.root.mkdir(parents=True, exist_ok=True)
        (self.root / TMP_DIR).mkdir(exist_ok=True)

    def _path(self, key: str) -> Path:
        return self.root / _check_key(key)

    def put(self, key: str, data: bytes) -> None:
        path = self._path(key)
        _injected_fault(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.root / TMP_DIR / f"{uuid.uuid4().hex}.part"
        try:
            with open(tmp, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())  # the rename must not reach the disk before the bytes do
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise

    def get(self, key: str) -> bytes | None:
        try:
            return self._path(key).read_bytes()
        except (FileNotFoundError, NotADirectoryError, IsADirectoryError):
            return None

    def open(self, key: str) -> IO[bytes] | None:
        try:
            return open(self._path(key), "rb")
        except (FileNotFoundError, NotADirectoryError, IsADirectoryError):
            return None

    def local_path(self, key: str) -> str | None:
        return str(self._path(key))

    def delete(self, prefix: str) -> None:
        path = self._path(prefix)
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)

    def children(self, prefix: str) -> list[str]:
        try:
            base = self._path(prefix) if prefix else self.root
            return sorted(p.name for p in base.iterdir() if p.name != TMP_DIR)
        except (FileNotFoundError, NotADirectoryError):
            return []

    def prune(self, prefix: str) -> None:
        try:
            self._path(prefix).rmdir()  # only if empty: a run may be writing a new folder inside
        except OSError:
            pass

    def size(self, prefix: str = "") -> int:
        base = self._path(prefix) if prefix else self.root
        if base.is_file():
            return base.stat().st_size
        total = 0
        for dirpath, _, files in os.walk(base):
            for name in files:
                try:
                    total += os.stat(os.path.join(dirpath, name)).st_size
                except FileNotFoundError:  # removed while walking
                    pass
        return total

    def sweep_tmp(self, older_than_s: float) -> int:
        now, removed = time.time(), 0
        for p in (self.root / TMP_DIR).iterdir():
            try:
                if now - p.stat().st_mtime > older_than_s:
                    p.unlink()
                    removed += 1
            except FileNotFoundError:  # renamed into place or removed meanwhile
                pass
        return removed


class FsspecBlobStore:
    """Blobs on any file system fsspec knows (object storage for services on several machines)."""

    def __init__(self, url: str) -> None:
        try:
            import fsspec
        except ImportError:
            raise RuntimeError(f"RAILDYN_BLOB_URL={url!r} needs fsspec and the package of its protocol: "
                               "pip install 'raildyn[s3]' for s3://") from None
        self.url = url
        self.fs, root = fsspec.core.url_to_fs(url)
        self.root = root.rstrip("/")
        protocol = self.fs.protocol if isinstance(self.fs.protocol, str) else self.fs.protocol[0]
        self.atomic_put = protocol in ATOMIC_PUT_PROTOCOLS

    def _path(self, key: str) -> str:
        return f"{self.root}/{_check_key(key)}"

    def put(self, key: str, data: bytes) -> None:
        path = self._path(key)
        if self.atomic_put:
            self.fs.pipe_file(path, data)
            return
        tmp = f"{self.root}/{TMP_DIR}/{uuid.uuid4().hex}.part"
        self.fs.pipe_file(tmp, data)
        self.fs.makedirs(path.rsplit("/", 1)[0], exist_ok=True)
        self.fs.mv(tmp, path)

    def get(self, key: str) -> bytes | None:
        try:
            return self.fs.cat_file(self._path(key))
        except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
            return None

    def open(self, key: str) -> IO[bytes] | None:
        try:
            return self.fs.open(self._path(key), "rb")
        except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
            return None

    def local_path(self, key: str) -> str | None:
        return None

    def delete(self, prefix: str) -> None:
        path = self._path(prefix)
        try:
            self.fs.rm(path, recursive=True)
        except FileNotFoundError:
            pass
        self.fs.invalidate_cache(path)

    def children(self, prefix: str) -> list[str]:
        try:
            entries = self.fs.ls(self._path(prefix) if prefix else self.root, detail=False, refresh=True)
        except (FileNotFoundError, NotADirectoryError):
            return []
        return sorted(n for n in (e.rstrip("/").rsplit("/", 1)[-1] for e in entries) if n != TMP_DIR)

    def prune(self, prefix: str) -> None:
        pass

    def size(self, prefix: str = "") -> int:
        base = self._path(prefix) if prefix else self.root
        try:
            return int(self.fs.du(base, total=True))
        except FileNotFoundError:
            return 0

    def sweep_tmp(self, older_than_s: float) -> int:
        if self.atomic_put:
            return 0
        now, removed = time.time(), 0
        try:
            infos = self.fs.ls(f"{self.root}/{TMP_DIR}", detail=True, refresh=True)
        except FileNotFoundError:
            return 0
        for info in infos:
            mtime = info.get("mtime") or info.get("created") or 0.0
            mtime = mtime.timestamp() if hasattr(mtime, "timestamp") else float(mtime)
            if now - mtime > older_than_s:
                self.fs.rm(info["name"])
                removed += 1
        return removed


def open_blob_store(url: str) -> BlobStore:
    """The store for ``RAILDYN_BLOB_URL``: a directory for a path or ``file://`` URL, else fsspec."""
    if not url:
        raise ValueError("RAILDYN_BLOB_URL is empty: give a directory or a URL such as s3://bucket/prefix")
    parsed = urlparse(url)
    if parsed.scheme == "file":
        return LocalBlobStore(parsed.path)
    if not parsed.scheme:
        return LocalBlobStore(url)
    return FsspecBlobStore(url)


def default_blob_url() -> str:
    """``$XDG_DATA_HOME/raildyn/blobs`` (``~/.local/share/raildyn/blobs``): absolute, so an API and a
    worker started from different directories of one machine share it."""
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return os.path.join(base, "raildyn", "blobs")
