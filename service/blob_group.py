"""Group commit of blob writes: many runs' files made durable with two file-system flushes, not one
``fsync`` per file (``worker.chunks``).

``stage`` writes a file to the store's ``.tmp/`` without flushing it; ``commit`` then makes everything
staged durable and visible, in this order:

1. ``syncfs(2)`` of the store's file system: every staged byte is on disk (one call for the group; where
   ``syncfs`` is missing, an ``fsync`` of each staged file instead);
2. each file renamed into place (a reader sees it whole or not at all, as with ``LocalBlobStore.put``);
3. ``syncfs`` again: the renames are on disk too.

Only after ``commit`` returns may a run's record be marked finished, so a finished record never names a
file that a machine crash could lose or leave empty. A writer killed before its commit leaves files in
``.tmp/`` (removed by the orphan sweep, ``sweep_tmp``) and records that never said finished (run again).
A store that is not a local directory (object storage: each PUT is whole and durable by itself) is
written at once by ``stage``.
"""

from __future__ import annotations

import ctypes
import os
import uuid
from pathlib import Path

from service.storage.blobs import TMP_DIR, BlobStore, LocalBlobStore, _check_key, _injected_fault

_libc = ctypes.CDLL(None, use_errno=True)
_syncfs = getattr(_libc, "syncfs", None)


def _flush_fs(root: Path, files: list[Path]) -> None:
    if _syncfs is not None:
        fd = os.open(root, os.O_RDONLY)
        try:
            if _syncfs(fd) != 0:
                err = ctypes.get_errno()
                raise OSError(err, os.strerror(err), str(root))
        finally:
            os.close(fd)
        return
    for path in files:  # no syncfs: each file, as LocalBlobStore.put does
        with open(path, "rb") as f:
            os.fsync(f.fileno())


class GroupWriter:
    """Stage blobs of several runs, then ``commit`` them together (see the module docstring)."""

    def __init__(self, store: BlobStore) -> None:
        resolve = getattr(store, "resolve", None)  # service.deployment.DeploymentBlobs: the namespaced store
        self.store = resolve() if resolve is not None else store
        self.local = self.store if isinstance(self.store, LocalBlobStore) else None
        self.staged: list[tuple[Path, Path]] = []

    def stage(self, key: str, data: bytes) -> None:
        if self.local is None:
            self.store.put(key, data)
            return
        path = self.local.root / _check_key(key)
        _injected_fault(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.local.root / TMP_DIR / f"{uuid.uuid4().hex}.part"
        try:
            with open(tmp, "wb") as f:
                f.write(data)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        self.staged.append((tmp, path))

    def sibling(self) -> GroupWriter:
        """An empty writer on the same store (to stage on while this one is committed elsewhere: a thread)."""
        other = GroupWriter.__new__(GroupWriter)
        other.store, other.local, other.staged = self.store, self.local, []
        return other

    def commit(self) -> None:
        """Make every staged file durable and visible; the staged list is empty afterwards."""
        if self.local is None or not self.staged:
            self.staged.clear()
            return
        _injected_fault(self.local.root)
        _flush_fs(self.local.root, [tmp for tmp, _ in self.staged])
        for tmp, path in self.staged:
            if tmp.exists():  # a commit cut short and resumed has renamed some already
                os.replace(tmp, path)
        _flush_fs(self.local.root, [])  # the renames (fsync'd files need no second pass)
        self.staged.clear()

    def abort(self) -> None:
        """Remove what was staged and not committed."""
        for tmp, _ in self.staged:
            tmp.unlink(missing_ok=True)
        self.staged.clear()
