"""``service.storage.series``: a stored series read in parts gives exactly the rows of the whole, in every form it is
stored (mapped local file, read through a file object, Fortran-order member, compressed archive), and a
damaged archive is refused before anything is served."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from app.table import columns_csv
from raildyn_core.post.timeseries import TRANSIENT, TimeSeries
from service.storage import series
from service.storage.blobs import BlobCorrupt
from service.storage.series import NpzSeries, page

N = 2_347  # not a multiple of any chunk size below


def _series(rng: np.random.Generator, n: int = N) -> TimeSeries:
    return TimeSeries(t_s=np.arange(n) / 200.0, acc=rng.normal(size=(3, n)), creepage=rng.random((8, n)) * 1e-3,
                      zeta_mm=rng.normal(size=(4, n)), y_rel_mm=rng.normal(size=(4, n)),
                      flange_force_n=rng.random((4, n)), wheel_y_n=rng.normal(size=(8, n)) * 1e4,
                      wheel_q_n=5e4 + rng.normal(size=(8, n)) * 1e3)


def _sliced(ts: TimeSeries, a: int, b: int, step: int) -> dict[str, np.ndarray]:
    return {k: v[a:b:step] for k, v in ts.columns().items()}


@pytest.fixture(autouse=True)
def small_chunks(monkeypatch: pytest.MonkeyPatch) -> None:
    # many chunks per response, so chunk edges are exercised
    monkeypatch.setattr(series, "CHUNK_ROWS", 97)
    monkeypatch.setattr(series, "CHUNK_SPAN", 1000)


def _stores(tmp_path, data: bytes):
    path = tmp_path / "linear.npz"
    path.write_bytes(data)
    yield NpzSeries(open(path, "rb"), "k", str(path))  # mapped
    yield NpzSeries(open(path, "rb"), "k")  # read through the file object (an fsspec store)


@pytest.mark.parametrize("form", ["stored", "fortran", "compressed"])
@pytest.mark.parametrize("a,b,step", [(0, N, 1), (0, N, 7), (500, 1234, 1), (1, N, 250), (N - 3, N, 2), (10, 10, 1)])
def test_parts_csv_and_json_equal_the_slice_of_the_whole(tmp_path, form: str, a: int, b: int, step: int) -> None:
    ts = _series(np.random.default_rng(7))
    if form == "fortran":
        ts.acc = np.asfortranarray(ts.acc)
        ts.wheel_q_n = np.asfortranarray(ts.wheel_q_n)
    buf = io.BytesIO()
    if form == "compressed":
        np.savez_compressed(buf, **{k: getattr(ts, k) for k in ts.__dataclass_fields__ if k not in TRANSIENT})
        data = buf.getvalue()
    else:
        data = ts.to_npz_bytes()
    want = _sliced(ts, a, b, step)
    for reader in _stores(tmp_path, data):
        try:
            assert reader.samples == N
            got = reader.part(a, b, step).columns()
            assert list(got) == list(want)
            for k in want:
                np.testing.assert_array_equal(got[k], want[k])
            text = b"".join(reader.csv(a, b, step)).decode()
            assert text == columns_csv(want)
            doc = json.loads(b"".join(reader.json_columns(a, b, step)))
            assert doc == {k: v.tolist() for k, v in want.items()}
        finally:
            reader.close()


def test_csv_rows_parse_back_to_the_stored_numbers_at_nine_digits(tmp_path) -> None:
    ts = _series(np.random.default_rng(3))
    (reader, _) = list(_stores(tmp_path, ts.to_npz_bytes()))
    rows = list(csv.DictReader(io.StringIO(b"".join(reader.csv(0, N, 1)).decode())))
    assert len(rows) == N
    np.testing.assert_allclose([float(r["acc_front_ms2"]) for r in rows], ts.acc[1], rtol=1e-8)
    reader.close()


@pytest.mark.parametrize("cut", [0.5, 0.99, 0.0])
def test_a_truncated_archive_is_corrupt_when_opened(tmp_path, cut: float) -> None:
    data = _series(np.random.default_rng(1)).to_npz_bytes()
    path = tmp_path / "x.npz"
    path.write_bytes(data[:int(len(data) * cut)])
    with pytest.raises(BlobCorrupt, match="truncated or damaged"):
        NpzSeries(open(path, "rb"), "scenario/x/linear.npz", str(path))


def test_a_member_whose_size_disagrees_with_its_header_is_corrupt(tmp_path) -> None:
    ts = _series(np.random.default_rng(2))
    buf = io.BytesIO()
    np.savez(buf, **{k: getattr(ts, k) for k in ts.__dataclass_fields__}, )
    data = bytearray(buf.getvalue())
    # shrink the shape in acc's .npy header: the member's stored size no longer matches it
    i = data.index(b"'shape': (3, 2347)")
    data[i:i + 18] = b"'shape': (3, 2346)"
    path = tmp_path / "x.npz"
    path.write_bytes(bytes(data))
    with pytest.raises(BlobCorrupt):
        NpzSeries(open(path, "rb"), "k", str(path))


def test_page() -> None:
    assert page(1000, 0, None, 1, None) == (0, 1000, 1)
    assert page(1000, 100, 50, 1, None) == (100, 150, 1)
    assert page(1000, 990, 50, 1, None) == (990, 1000, 1)
    assert page(1000, 5000, None, 1, None) == (1000, 1000, 1)  # past the end: no rows
    start, stop, stride = page(1001, 0, None, 1, 100)
    assert len(range(start, stop, stride)) <= 100 and stride == 11
    assert page(1000, 0, None, 50, 100) == (0, 1000, 50)  # a coarser stride is kept
