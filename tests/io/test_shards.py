"""Parquet shards: round trips across shards, schemas, manifest validation."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reach.io.errors import ShardError
from reach.io.shards import (
    ColumnSpec,
    ShardWriter,
    iter_shard_arrays,
    read_array,
    read_arrays,
    read_manifest,
    read_shards,
)

DTYPES = ["float32", "float64", "int64", "int32", "uint8", "bool"]


def _random(rng: np.random.Generator, dtype: str, shape) -> np.ndarray:
    if dtype == "bool":
        return rng.random(shape) < 0.5
    if dtype.startswith("float"):
        return rng.standard_normal(shape).astype(dtype)
    info = np.iinfo(dtype)
    return rng.integers(max(info.min, -1000), min(info.max, 1000), shape, dtype=dtype, endpoint=True)


@settings(max_examples=25, deadline=None)
@given(
    batches=st.lists(st.integers(0, 17), min_size=1, max_size=4),
    max_rows=st.integers(1, 9),
    shape=st.lists(st.integers(1, 4), min_size=1, max_size=3).map(tuple),
    dtype=st.sampled_from(DTYPES),
    seed=st.integers(0, 2**32 - 1),
)
def test_round_trip_hypothesis(batches, max_rows, shape, dtype, seed):
    rng = np.random.default_rng(seed)
    parts = [
        {
            "i": np.arange(sum(batches[:k]), sum(batches[:k]) + n, dtype=np.int64),
            "arr": _random(rng, dtype, (n, *shape)),
            "x": _random(rng, dtype, (n,)),
            "name": np.array([f"r{sum(batches[:k]) + j}" for j in range(n)], dtype=object),
        }
        for k, n in enumerate(batches)
    ]
    total = sum(batches)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "sh"
        schema = [
            ColumnSpec("i", "int64"),
            ColumnSpec("arr", dtype, shape),
            ColumnSpec("x", dtype),
            ColumnSpec("name", "str"),
        ]
        with ShardWriter(out, max_rows_per_shard=max_rows, schema=schema, metadata={"seed": seed}) as w:
            for p in parts:
                w.write(p)
        m = read_manifest(out)
        assert m.total_rows == total
        assert [r for _, r in m.shards] == [max_rows] * (total // max_rows) + (
            [total % max_rows] if total % max_rows else []
        )
        assert m.metadata == {"seed": seed}
        arrays = read_arrays(out)
        np.testing.assert_array_equal(arrays["i"], np.arange(total))
        want_arr = np.concatenate([p["arr"] for p in parts])
        assert arrays["arr"].shape == (total, *shape) and arrays["arr"].dtype == np.dtype(dtype)
        np.testing.assert_array_equal(arrays["arr"], want_arr)
        np.testing.assert_array_equal(arrays["x"], np.concatenate([p["x"] for p in parts]))
        assert arrays["name"].tolist() == [f"r{j}" for j in range(total)]
        df = read_shards(out, columns=["arr", "i"])
        assert list(df.columns) == ["arr", "i"] and len(df) == total
        for j in range(0, total, 7):
            assert df["arr"].iloc[j].shape == shape
            np.testing.assert_array_equal(df["arr"].iloc[j], want_arr[j])


def test_dataframe_input_and_filters(tmp_path: Path):
    rng = np.random.default_rng(0)
    n = 50
    joints = rng.standard_normal((n, 21, 3))
    df = pd.DataFrame(
        {
            "frame": np.arange(n),
            "take": ["a" if k < 20 else "b" for k in range(n)],
            "joints": list(joints),
            "conf": rng.random(n).astype(np.float32),
        }
    )
    with ShardWriter(tmp_path / "s", max_rows_per_shard=16) as w:
        w.write(df.iloc[:30])
        w.write(df.iloc[30:])
    m = read_manifest(tmp_path / "s")
    assert [c.to_dict() for c in m.columns] == [
        {"name": "frame", "dtype": "int64", "shape": []},
        {"name": "take", "dtype": "str", "shape": []},
        {"name": "joints", "dtype": "float64", "shape": [21, 3]},
        {"name": "conf", "dtype": "float32", "shape": []},
    ]
    assert [f for f, _ in m.shards] == [f"shard-{k:05d}.parquet" for k in range(4)]
    np.testing.assert_array_equal(read_array(tmp_path / "s", "joints"), joints)
    sel = read_arrays(tmp_path / "s", ["frame", "joints"], filters=[("take", "==", "b")])
    np.testing.assert_array_equal(sel["frame"], np.arange(20, n))
    np.testing.assert_array_equal(sel["joints"], joints[20:])
    chunks = list(iter_shard_arrays(tmp_path / "s", ["frame"]))
    assert [len(c["frame"]) for c in chunks] == [16, 16, 16, 2] and list(chunks[0]) == ["frame"]
    np.testing.assert_array_equal(np.concatenate([c["frame"] for c in chunks]), np.arange(n))
    back = read_shards(tmp_path / "s")
    pd.testing.assert_frame_equal(back.drop(columns="joints"), df.drop(columns="joints"))
    # arrow files hold each row's little-endian bytes (FIXED_LEN_BYTE_ARRAY: no per-element levels)
    typ = pq.read_schema(tmp_path / "s" / "shard-00000.parquet").field("joints").type
    assert pa.types.is_fixed_size_binary(typ) and typ.byte_width == 63 * 8
    raw = pq.read_table(tmp_path / "s" / "shard-00000.parquet").column("joints").to_pylist()[3]
    np.testing.assert_array_equal(np.frombuffer(raw, "<f8").reshape(21, 3), joints[3])


def test_byte_cap_and_casts(tmp_path: Path):
    with ShardWriter(tmp_path / "s", max_bytes_per_shard=8 * 100 * 10, schema={"f": ("float32", (100,))}) as w:
        w.write({"f": np.ones((35, 100))})  # float64 input, stored as float32
    m = read_manifest(tmp_path / "s")
    assert all(r <= 20 for _, r in m.shards) and m.total_rows == 35  # 400 bytes/row, 8000 bytes cap
    assert read_array(tmp_path / "s", "f").dtype == np.float32
    with pytest.raises(ValueError, match="cannot store dtype int64 as int32"):
        with ShardWriter(tmp_path / "t", schema={"k": ("int32", ())}) as w:
            w.write({"k": np.arange(3, dtype=np.int64)})
    assert not (tmp_path / "t").exists()


def test_empty_output_keeps_columns(tmp_path: Path):
    with ShardWriter(tmp_path / "e", schema={"j": ("float32", (21, 3)), "id": ("str", ())}) as w:
        w.write({"j": np.zeros((0, 21, 3), np.float32), "id": np.array([], dtype=object)})
    assert read_manifest(tmp_path / "e").shards == ()
    assert read_array(tmp_path / "e", "j").shape == (0, 21, 3)
    assert list(read_shards(tmp_path / "e").columns) == ["j", "id"]


def test_write_errors(tmp_path: Path):
    with pytest.raises(ValueError, match="column 'b' has 2 rows, expected 3"):
        with ShardWriter(tmp_path / "s") as w:
            w.write({"a": np.arange(3), "b": np.arange(2)})
    with ShardWriter(tmp_path / "s") as w:
        w.write({"a": np.zeros((2, 3))})
        with pytest.raises(ValueError, match=r"per-row shape \(3,\), got \(4,\)"):
            w.write({"a": np.zeros((2, 4))})
        with pytest.raises(ValueError, match="missing \\['a'\\], unexpected \\['c'\\]"):
            w.write({"c": np.zeros(2)})
    assert read_manifest(tmp_path / "s").total_rows == 2


def test_atomic_rewrite(tmp_path: Path):
    out = tmp_path / "s"
    with ShardWriter(out) as w:
        w.write({"a": np.arange(5)})
    with pytest.raises(RuntimeError):
        with ShardWriter(out, max_rows_per_shard=1) as w:
            w.write({"a": np.arange(10, 20)})
            raise RuntimeError("stage crashed")
    np.testing.assert_array_equal(read_array(out, "a"), np.arange(5))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]


@pytest.fixture
def shard_dir(tmp_path: Path) -> Path:
    with ShardWriter(tmp_path / "s", max_rows_per_shard=4) as w:
        w.write({"a": np.arange(10), "v": np.zeros((10, 2), np.float32)})
    return tmp_path / "s"


def test_manifest_missing_shard(shard_dir: Path):
    (shard_dir / "shard-00001.parquet").unlink()
    with pytest.raises(ShardError, match=r"shard-00001\.parquet: listed in manifest\.json but missing"):
        read_shards(shard_dir)


def test_manifest_row_count_mismatch(shard_dir: Path):
    p = shard_dir / "manifest.json"
    m = json.loads(p.read_text())
    m["shards"][2]["rows"] = 3
    m["total_rows"] = 11
    p.write_text(json.dumps(m))
    with pytest.raises(
        ShardError, match=r"shard-00002\.parquet: field 'rows': manifest\.json says 3 rows, the file holds 2"
    ):
        read_array(shard_dir, "a")
    m["total_rows"] = 12
    p.write_text(json.dumps(m))
    with pytest.raises(ShardError, match=r"manifest\.json: field 'total_rows': says 12 but the shards hold 11"):
        read_array(shard_dir, "a")


def test_manifest_schema_and_strays(shard_dir: Path):
    p = shard_dir / "manifest.json"
    original = p.read_text()
    m = json.loads(original)
    m["columns"][1]["shape"] = [3]
    p.write_text(json.dumps(m))
    with pytest.raises(ShardError, match=r"shard-00000\.parquet: field 'columns\.v'"):
        read_manifest(shard_dir)
    p.write_text(original)
    (shard_dir / "extra.parquet").write_bytes((shard_dir / "shard-00000.parquet").read_bytes())
    with pytest.raises(ShardError, match=r"extra\.parquet: Parquet file not listed"):
        read_manifest(shard_dir)
    (shard_dir / "extra.parquet").unlink()
    (shard_dir / "shard-00000.parquet").write_bytes(b"garbage")
    with pytest.raises(ShardError, match=r"shard-00000\.parquet: not a readable Parquet file"):
        read_manifest(shard_dir)
    p.unlink()
    with pytest.raises(ShardError, match=r"manifest\.json: file missing"):
        read_manifest(shard_dir)
    with ShardWriter(shard_dir.parent / "ok") as w:
        w.write({"a": np.arange(2)})
    with pytest.raises(ShardError, match="no column 'zz'"):
        read_array(shard_dir.parent / "ok", "zz")


def test_read_array_is_vectorised(tmp_path: Path):
    """Sanity, not a benchmark: 100k (21, 3) rows read back through a handful of buffers."""
    n = 100_000
    big = np.arange(n * 63, dtype=np.float32).reshape(n, 21, 3)
    with ShardWriter(tmp_path / "big", max_rows_per_shard=40_000, compression="none") as w:
        w.write({"j": big})
    got = read_array(tmp_path / "big", "j")
    assert got.shape == (n, 21, 3) and got.flags.c_contiguous
    np.testing.assert_array_equal(got, big)
