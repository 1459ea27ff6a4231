"""A stored time series read in parts: the ``.npz`` of a run (``TimeSeries.to_npz_bytes``) opened without
loading it, so that a series of any length is served in chunks of rows, as CSV or JSON, and a page of it
(``offset``, ``limit``, ``stride``) reads only that page.

``numpy.savez`` stores each array as a ``.npy`` member of a zip archive without compression, so a member's
numbers lie contiguous at a known offset of the file: ``NpzSeries`` finds that offset from the zip's local
header and the ``.npy`` header, checks the sizes, and then maps the member (a local file: ``numpy.memmap``,
nothing read until used) or reads the rows asked for (a file of an fsspec store: seek and read). Members
written compressed by earlier versions are loaded whole, as before.

A truncated or damaged archive is ``BlobCorrupt`` when opened (the zip directory sits at the end of the
file, so a truncated file has none), before any byte of a response is sent.
"""

from __future__ import annotations

import csv
import io
import json
import math
import struct
import zipfile
from collections.abc import Iterator, Sequence
from typing import IO

import numpy as np

from raildyn_core.post.timeseries import TimeSeries
from service.storage.blobs import BlobCorrupt


def csv_header(names: Sequence[str]) -> str:
    """The header line of a CSV table (what a streamed table or series sends first)."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(names)
    return buf.getvalue()

#: Rows of one chunk of a streamed response: about 0.7 MB of CSV for the 37 columns of a run with its wheel
#: forces, a few MB of transient memory per chunk in all (measured: tests/service/test_timeseries_stream.py).
CHUNK_ROWS = 2_000
#: Most stored samples one chunk spans (a large stride reads this many per member row at most).
CHUNK_SPAN = 100_000

_LOCAL_HEADER = struct.Struct("<4s2B4HL2L2H")  # the zip local file header, 30 bytes (APPNOTE 4.3.7)
_LOCAL_MAGIC = b"PK\x03\x04"


class _Member:
    """One array of the archive: its shape, dtype and order, and how to get rows of it."""

    def __init__(self, shape: tuple[int, ...], dtype: np.dtype, fortran: bool, offset: int | None,
                 loaded: np.ndarray | None) -> None:
        self.shape, self.dtype, self.fortran, self.offset, self.loaded = shape, dtype, fortran, offset, loaded


class NpzSeries:
    """The arrays of one stored series, by ``TimeSeries`` field; ``samples`` is their length.

    ``f`` is a seekable binary file of the blob (closed by ``close``); ``path`` its local path, when it
    has one, to map members instead of reading them.
    """

    def __init__(self, f: IO[bytes], key: str, path: str | None = None) -> None:
        self.f, self.key = f, key
        self.members: dict[str, _Member] = {}
        self._maps: dict[str, np.ndarray] = {}
        try:
            with zipfile.ZipFile(f) as zf:
                for info in zf.infolist():
                    name = info.filename.removesuffix(".npy")
                    if name in TimeSeries.__dataclass_fields__:
                        self.members[name] = self._member(zf, info)
        except (zipfile.BadZipFile, ValueError, EOFError, struct.error, KeyError) as e:
            f.close()
            raise BlobCorrupt(key, f"not a readable .npz archive (truncated or damaged): {e}") from None
        missing = {"t_s", "acc", "creepage", "zeta_mm"} - set(self.members)
        lengths = {m.shape[-1] for m in self.members.values() if m.shape}
        if missing or len(lengths) != 1:
            f.close()
            raise BlobCorrupt(key, f"the archive lacks {sorted(missing)}" if missing else
                              f"its arrays disagree in length: {sorted(lengths)}")
        self.samples = lengths.pop()
        if path is not None:
            for name, m in self.members.items():
                if m.offset is not None:
                    self._maps[name] = np.memmap(path, dtype=m.dtype, mode="r", offset=m.offset, shape=m.shape,
                                                 order="F" if m.fortran else "C")

    def _member(self, zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> _Member:
        if info.compress_type != zipfile.ZIP_STORED:  # written compressed by an earlier version: load it
            with zf.open(info) as m:
                arr = np.lib.format.read_array(m, allow_pickle=False)
            return _Member(arr.shape, arr.dtype, False, None, arr)
        self.f.seek(info.header_offset)
        fields = _LOCAL_HEADER.unpack(self.f.read(_LOCAL_HEADER.size))
        if fields[0] != _LOCAL_MAGIC:
            raise ValueError(f"member {info.filename}: no local header")
        start = info.header_offset + _LOCAL_HEADER.size + fields[-2] + fields[-1]  # name and extra field
        self.f.seek(start)
        version = np.lib.format.read_magic(self.f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(self.f)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(self.f)
        else:
            raise ValueError(f"member {info.filename}: .npy format {version} is not read here")
        if dtype.hasobject:
            raise ValueError(f"member {info.filename}: object arrays are never read")
        offset = self.f.tell()
        if offset - start + math.prod(shape) * dtype.itemsize != info.file_size:
            raise ValueError(f"member {info.filename}: {info.file_size} bytes stored, its header says "
                             f"{offset - start + math.prod(shape) * dtype.itemsize}")
        return _Member(tuple(shape), dtype, bool(fortran), offset, None)

    def close(self) -> None:
        self._maps.clear()
        self.f.close()

    def _rows(self, name: str, a: int, b: int, step: int) -> np.ndarray:
        """Samples ``a:b:step`` of one member, every leading row."""
        m = self.members[name]
        if m.loaded is not None:
            return m.loaded[..., a:b:step]
        if name in self._maps:
            return self._maps[name][..., a:b:step]
        assert m.offset is not None
        n, size = m.shape[-1], m.dtype.itemsize
        lead = math.prod(m.shape[:-1])
        if m.fortran:  # sample j of every row together: one contiguous block for the range
            self.f.seek(m.offset + a * lead * size)
            block = np.frombuffer(self.f.read((b - a) * lead * size), dtype=m.dtype).reshape(b - a, lead).T
            return block.reshape(*m.shape[:-1], b - a)[..., ::step]
        rows = []
        for i in range(lead):
            self.f.seek(m.offset + (i * n + a) * size)
            rows.append(np.frombuffer(self.f.read((b - a) * size), dtype=m.dtype)[::step])
        return np.stack(rows).reshape(*m.shape[:-1], -1) if m.shape[:-1] else rows[0]

    def part(self, a: int, b: int, step: int = 1) -> TimeSeries:
        """Samples ``a:b:step`` as a ``TimeSeries`` (its ``columns()`` are those rows of the whole)."""
        return TimeSeries(**{name: self._rows(name, a, b, step) for name in self.members})

    def chunks(self, start: int, stop: int, step: int, scale: int = 1) -> Iterator[tuple[int, int]]:
        """(a, b) sample ranges covering ``start:stop`` in pieces of at most ``scale`` x ``CHUNK_ROWS`` rows
        and ``scale`` x ``CHUNK_SPAN`` samples, each starting on the stride."""
        rows = max(1, min(CHUNK_ROWS, CHUNK_SPAN // step) * scale)
        for a in range(start, stop, rows * step):
            yield a, min(stop, a + rows * step)

    def column_names(self) -> list[str]:
        return list(self.part(0, 0).columns())

    def csv(self, start: int, stop: int, step: int) -> Iterator[bytes]:
        """The rows ``start:stop:step`` as CSV with a header row, chunk by chunk: the text of
        ``table.columns_csv`` of the whole (each row ``"%.9g,...,%.9g" % row``, as ``numpy.savetxt`` writes
        it; savetxt itself leaves each chunk's buffer to the cyclic garbage collector, which let tens of MB
        pile up between collections)."""
        header = True
        for a, b in self.chunks(start, stop, step):
            cols = self.part(a, b, step).columns()
            row = ",".join(["%.9g"] * len(cols)) + "\n"
            text = "".join(row % r for r in map(tuple, np.column_stack(list(cols.values())).tolist()))
            yield ((csv_header(list(cols)) if header else "") + text).encode()
            header = False
        if header:
            yield csv_header(self.column_names()).encode()

    def json_columns(self, start: int, stop: int, step: int) -> Iterator[bytes]:
        """``{"name": [values...], ...}`` of the rows ``start:stop:step``, column by column and chunk by
        chunk: the same text as ``json.dumps({k: v.tolist()})`` of the whole, never all of it at once."""
        names = self.column_names()
        yield b"{"
        for i, name in enumerate(names):
            yield ("," if i else "").encode() + json.dumps(name).encode() + b":["
            first = True
            # one column at a time: chunks ten times longer than the CSV's rows cost no more memory
            for a, b in self.chunks(start, stop, step, scale=10):
                values = self.part(a, b, step).columns()[name].tolist()
                if values:
                    yield (b"" if first else b",") + json.dumps(values, separators=(",", ":"))[1:-1].encode()
                    first = False
            yield b"]"
        yield b"}"


def page(samples: int, offset: int, limit: int | None, stride: int, max_points: int | None) -> tuple[int, int, int]:
    """(start, stop, stride) of a request's page of a series of ``samples`` samples: ``offset`` and
    ``limit`` in stored samples (clipped to the series), then every ``stride``-th sample, the stride
    raised where needed so that at most ``max_points`` rows remain."""
    start = min(offset, samples)
    stop = samples if limit is None else min(samples, start + limit)
    if max_points is not None and stop > start:
        stride = max(stride, math.ceil((stop - start) / max_points))
    return start, stop, stride
