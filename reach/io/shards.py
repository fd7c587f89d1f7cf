"""Per-row tables as a few size-capped Parquet shards plus a JSON manifest.

A shard directory::

    <out_dir>/
      manifest.json
      shard-00000.parquet
      shard-00001.parquet ...

manifest.json::

    {"format": "reach-shards", "version": 1,
     "columns": [{"name": "frame", "dtype": "int64", "shape": []},
                 {"name": "joints", "dtype": "float32", "shape": [21, 3]},
                 {"name": "take_id", "dtype": "str", "shape": []}],
     "shards": [{"file": "shard-00000.parquet", "rows": 4096}, ...],
     "total_rows": 10000,
     "metadata": {...}}          # free JSON object given by the writer

Column dtypes: ``bool``, ``int8``..``int64``, ``uint8``..``uint64``, ``float32``, ``float64`` (any
shape; each dimension >= 1) and ``str`` (scalar only). Nulls are not supported. A column of
per-row arrays of shape ``S`` is stored as Arrow ``fixed_size_binary<prod(S) · itemsize>``: the
row's little-endian, row-major bytes (Parquet's FIXED_LEN_BYTE_ARRAY, with no per-element
repetition levels: a 640×480 label map per row reads 25× faster than as a list), and read back
as one numpy array of shape (rows, *S) straight from the Arrow buffer. Rows come back in the order they were written. The directory is written atomically
(:func:`reach.io.atomic.atomic_dir`): readers see the previous complete version or the new one.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from types import TracebackType
from typing import Any, NoReturn

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from reach.io.atomic import atomic_dir, to_jsonable, write_json_atomic
from reach.io.capture import read_json
from reach.io.errors import ShardError

__all__ = [
    "MANIFEST_FILE",
    "ColumnSpec",
    "ShardManifest",
    "ShardWriter",
    "read_manifest",
    "iter_shard_arrays",
    "read_arrays",
    "read_array",
    "read_shards",
]

MANIFEST_FILE = "manifest.json"
_FORMAT = "reach-shards"
_VERSION = 2  # 2: array columns as fixed_size_binary (1 stored them as fixed_size_list)
_NUMERIC = ("bool", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64", "float32", "float64")
_DTYPES = _NUMERIC + ("str",)
DEFAULT_MAX_BYTES_PER_SHARD = 128 * 2**20


@dataclass(frozen=True)
class ColumnSpec:
    """One column: ``dtype`` is a name from the module docstring, ``shape`` the per-row shape
    (``()`` for scalars)."""

    name: str
    dtype: str
    shape: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name: expected a non-empty column name, got {self.name!r}")
        if self.dtype not in _DTYPES:
            raise ValueError(
                f"column '{self.name}': dtype {self.dtype!r} not supported (use one of {', '.join(_DTYPES)})"
            )
        shape = tuple(int(s) for s in self.shape)
        if any(s < 1 for s in shape):
            raise ValueError(f"column '{self.name}': every dimension of shape must be >= 1, got {shape}")
        if self.dtype == "str" and shape:
            raise ValueError(f"column '{self.name}': str columns must be scalar, got shape {shape}")
        object.__setattr__(self, "shape", shape)

    @property
    def arrow_type(self) -> pa.DataType:
        if self.shape:
            return pa.binary(math.prod(self.shape) * self.numpy_dtype.itemsize)
        return pa.string() if self.dtype == "str" else pa.from_numpy_dtype(np.dtype(self.dtype))

    @property
    def arrow_type_v1(self) -> pa.DataType:
        """Version 1 stored array columns as ``fixed_size_list`` (still read)."""
        if self.shape:
            return pa.list_(pa.from_numpy_dtype(np.dtype(self.dtype)), math.prod(self.shape))
        return self.arrow_type

    @property
    def numpy_dtype(self) -> np.dtype:
        """The stored element type (little-endian); ``object`` for str."""
        return np.dtype(object) if self.dtype == "str" else np.dtype(self.dtype).newbyteorder("<")

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "dtype": self.dtype, "shape": list(self.shape)}


@dataclass(frozen=True)
class ShardManifest:
    """Parsed, validated manifest.json of a shard directory."""

    directory: Path
    columns: tuple[ColumnSpec, ...]
    shards: tuple[tuple[str, int], ...]  # (file name, rows)
    total_rows: int
    metadata: Mapping[str, Any]

    def column(self, name: str) -> ColumnSpec:
        for spec in self.columns:
            if spec.name == name:
                return spec
        raise ShardError(
            self.directory / MANIFEST_FILE,
            f"no column '{name}' (have {', '.join(c.name for c in self.columns)})",
            "columns",
        )


# --------------------------------------------------------------------------------------------
# writing


def _column_to_numpy(name: str, values: Any) -> np.ndarray:
    if isinstance(values, pd.Series):
        values = values.to_numpy()
    if isinstance(values, np.ndarray) and values.dtype != object:
        return values
    seq = list(values) if not isinstance(values, np.ndarray) else values
    if len(seq) == 0:
        return np.asarray(seq)
    first = seq[0]
    if isinstance(first, str):
        if not all(isinstance(v, str) for v in seq):
            raise ValueError(f"column '{name}': mixes strings with other values (nulls are not supported)")
        return np.asarray(seq, dtype=object)
    try:
        return (
            np.stack([np.asarray(v) for v in seq]) if isinstance(first, (np.ndarray, list, tuple)) else np.asarray(seq)
        )
    except ValueError as err:
        raise ValueError(f"column '{name}': rows have different shapes ({err})") from None


def _infer_spec(name: str, arr: np.ndarray) -> ColumnSpec:
    if arr.dtype.kind in "UO":
        if arr.ndim != 1:
            raise ValueError(f"column '{name}': string columns must be 1-D, got shape {arr.shape}")
        return ColumnSpec(name, "str")
    if arr.dtype.name not in _NUMERIC:
        raise ValueError(f"column '{name}': dtype {arr.dtype} not supported (use one of {', '.join(_DTYPES)})")
    return ColumnSpec(name, arr.dtype.name, arr.shape[1:])


def _to_arrow(spec: ColumnSpec, arr: np.ndarray) -> pa.Array:
    n = arr.shape[0]
    if spec.dtype == "str":
        if arr.dtype.kind not in "UO":
            raise ValueError(f"column '{spec.name}': expected strings, got dtype {arr.dtype}")
        try:
            out = pa.array(arr.tolist(), type=pa.string())
        except (pa.ArrowInvalid, pa.ArrowTypeError) as err:
            raise ValueError(f"column '{spec.name}': expected strings ({err})") from None
        if out.null_count:
            raise ValueError(f"column '{spec.name}': nulls are not supported")
        return out
    if arr.shape[1:] != spec.shape:
        raise ValueError(f"column '{spec.name}': expected per-row shape {spec.shape}, got {arr.shape[1:]}")
    dst = np.dtype(spec.dtype)
    if arr.dtype != dst:
        if not (np.can_cast(arr.dtype, dst, "safe") or (arr.dtype.kind == "f" and dst.kind == "f")):
            raise ValueError(f"column '{spec.name}': cannot store dtype {arr.dtype} as {spec.dtype} without loss")
        arr = arr.astype(dst)
    if not spec.shape:
        return pa.array(np.ascontiguousarray(arr))
    if n == 0:
        return pa.array([], type=spec.arrow_type)
    data = np.ascontiguousarray(arr, dtype=spec.numpy_dtype)
    return pa.FixedSizeBinaryArray.from_buffers(spec.arrow_type, n, [None, pa.py_buffer(data)])


class ShardWriter:
    """Write rows into size-capped Parquet shards in ``out_dir`` (replaced atomically on close).

    Args:
        out_dir: the shard directory; replaced as a whole by :meth:`close`.
        max_rows_per_shard: cap on rows per shard (None: no row cap).
        max_bytes_per_shard: cap on the uncompressed Arrow size of a shard (the Parquet file is
            usually smaller); default 128 MiB when neither cap is given.
        schema: optional column specs (``ColumnSpec`` list, or name -> ``(dtype, shape)``) fixing
            column order and types up front, so that an output with zero rows still has its
            columns. Without it the first :meth:`write` fixes them. Later batches must have the same
            columns and per-row shapes; values are cast to the column dtype when that is lossless
            (or float to float).
        metadata: JSON-able dict stored in the manifest (editable via ``.metadata`` until close).
        compression: Parquet codec (default ``"zstd"``).

    Use as a context manager (closes on success, discards everything on an exception), or call
    :meth:`close` / :meth:`abort` explicitly.
    """

    def __init__(
        self,
        out_dir: str | PathLike[str],
        max_rows_per_shard: int | None = None,
        max_bytes_per_shard: int | None = None,
        schema: Sequence[ColumnSpec] | Mapping[str, tuple[str, Sequence[int]]] | None = None,
        metadata: Mapping[str, Any] | None = None,
        compression: str = "zstd",
    ):
        if max_rows_per_shard is not None and max_rows_per_shard < 1:
            raise ValueError(f"max_rows_per_shard: expected >= 1, got {max_rows_per_shard}")
        if max_bytes_per_shard is not None and max_bytes_per_shard < 1:
            raise ValueError(f"max_bytes_per_shard: expected >= 1, got {max_bytes_per_shard}")
        if max_rows_per_shard is None and max_bytes_per_shard is None:
            max_bytes_per_shard = DEFAULT_MAX_BYTES_PER_SHARD
        self.out_dir = Path(out_dir)
        self.max_rows = max_rows_per_shard
        self.max_bytes = max_bytes_per_shard
        self.metadata: dict[str, Any] = dict(metadata or {})
        self.compression = compression
        self.specs: list[ColumnSpec] | None = None
        if schema is not None:
            if isinstance(schema, Mapping):
                specs = [ColumnSpec(n, d, tuple(s)) for n, (d, s) in schema.items()]
            else:
                specs = list(schema)
            if len({s.name for s in specs}) != len(specs) or not specs:
                raise ValueError("schema: expected at least one column and unique column names")
            self.specs = specs
        self._buffer: list[pa.Table] = []
        self._buffered = 0
        self._shards: list[tuple[str, int]] = []
        self._cm = atomic_dir(self.out_dir)
        self._tmp = self._cm.__enter__()
        self._done = False

    # -- public

    def write(self, data: pd.DataFrame | Mapping[str, Any]) -> None:
        """Append rows: a DataFrame (index ignored; array cells stacked) or a dict of columns
        (numpy arrays of shape (rows, *shape), or lists)."""
        if self._done:
            raise RuntimeError(f"{self.out_dir}: write() after close()/abort()")
        if isinstance(data, pd.DataFrame):
            cols = {str(c): _column_to_numpy(str(c), data[c]) for c in data.columns}
        elif isinstance(data, Mapping):
            cols = {str(c): _column_to_numpy(str(c), v) for c, v in data.items()}
        else:
            raise TypeError(f"data: expected a pandas DataFrame or a dict of columns, got {type(data).__name__}")
        if not cols:
            raise ValueError("data: expected at least one column")
        lengths = {name: a.shape[0] if a.ndim else -1 for name, a in cols.items()}
        n = next(iter(lengths.values()))
        for name, length in lengths.items():
            if length != n or length < 0:
                raise ValueError(f"data: column '{name}' has {length} rows, expected {n} like the first column")
        if self.specs is None:
            self.specs = [_infer_spec(name, a) for name, a in cols.items()]
        names = [s.name for s in self.specs]
        if set(cols) != set(names):
            missing, extra = sorted(set(names) - set(cols)), sorted(set(cols) - set(names))
            raise ValueError(f"data: columns differ from the schema (missing {missing}, unexpected {extra})")
        if n == 0:
            return
        arrays = [_to_arrow(spec, cols[spec.name]) for spec in self.specs]
        table = pa.Table.from_arrays(arrays, schema=self._arrow_schema())
        self._buffer.append(table)
        self._buffered += n
        self._flush(final=False)

    def close(self) -> Path:
        """Write the remaining rows and manifest.json, then move the directory into place."""
        if self._done:
            raise RuntimeError(f"{self.out_dir}: close() called twice or after abort()")
        try:
            self._flush(final=True)
            specs = self.specs or []
            manifest = {
                "format": _FORMAT,
                "version": _VERSION,
                "columns": [s.to_dict() for s in specs],
                "shards": [{"file": f, "rows": r} for f, r in self._shards],
                "total_rows": sum(r for _, r in self._shards),
                "metadata": to_jsonable(self.metadata),
            }
            write_json_atomic(self._tmp / MANIFEST_FILE, manifest)
        except BaseException as err:
            self.abort(err)
            raise
        self._done = True
        self._cm.__exit__(None, None, None)
        return self.out_dir

    def abort(self, _err: BaseException | None = None) -> None:
        """Discard everything; a previous ``out_dir`` is left untouched."""
        if self._done:
            return
        self._done = True
        self._buffer.clear()
        err = _err or RuntimeError("aborted")
        self._cm.__exit__(type(err), err, None)

    def __enter__(self) -> ShardWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort(exc)

    # -- internals

    def _arrow_schema(self) -> pa.Schema:
        assert self.specs is not None  # write() sets them before building a table
        return pa.schema([pa.field(s.name, s.arrow_type, nullable=False) for s in self.specs])

    def _rows_limit(self, table: pa.Table) -> int:
        limit = self.max_rows if self.max_rows is not None else table.num_rows
        if self.max_bytes is not None and table.num_rows:
            per_row = max(table.nbytes / table.num_rows, 1e-9)
            limit = min(limit, max(1, int(self.max_bytes // per_row)))
        return max(1, limit)

    def _flush(self, final: bool) -> None:
        if not self._buffer:
            return
        assert self.specs is not None  # a buffered table implies write() set them
        table = pa.concat_tables(self._buffer) if len(self._buffer) > 1 else self._buffer[0]
        limit = self._rows_limit(table)
        start = 0
        while table.num_rows - start >= limit or (final and start < table.num_rows):
            chunk = table.slice(start, min(limit, table.num_rows - start))
            name = f"shard-{len(self._shards):05d}.parquet"
            scalars = [s.name for s in self.specs if not s.shape]  # no min/max statistics of whole arrays
            pq.write_table(chunk, self._tmp / name, compression=self.compression, write_statistics=scalars)
            self._shards.append((name, chunk.num_rows))
            start += chunk.num_rows
        rest = table.slice(start)
        self._buffer = [rest] if rest.num_rows else []
        self._buffered = rest.num_rows


# --------------------------------------------------------------------------------------------
# reading


def _fail(path: Path, message: str, field: str | None = None) -> NoReturn:
    raise ShardError(path, message, field)


def read_manifest(directory: str | PathLike[str]) -> ShardManifest:
    """Read manifest.json of ``directory`` and check it against the shard files.

    Checks: format/version, column specs, every listed shard exists and is a readable Parquet
    file whose footer row count and Arrow schema match the manifest, ``total_rows`` is the sum,
    and no unlisted ``*.parquet`` files lie in the directory.

    Raises:
        ShardError: naming the manifest or shard file (and field) at fault.
    """
    directory = Path(directory)
    mpath = directory / MANIFEST_FILE
    if not directory.is_dir():
        _fail(directory, "shard directory does not exist")
    if not mpath.is_file():
        _fail(mpath, "file missing: not a shard directory, or its writer did not finish")
    m = read_json(mpath, error=ShardError)
    if not isinstance(m, dict):
        _fail(mpath, "expected a JSON object")
    for key in ("format", "version", "columns", "shards", "total_rows", "metadata"):
        if key not in m:
            _fail(mpath, "missing required field", key)
    if m["format"] != _FORMAT or m["version"] not in (1, _VERSION):
        _fail(
            mpath,
            f"expected format '{_FORMAT}' version 1 or {_VERSION}, got {m['format']!r} version {m['version']!r}",
            "format",
        )
    if not isinstance(m["columns"], list):
        _fail(mpath, "expected a list", "columns")
    specs = []
    for i, c in enumerate(m["columns"]):
        try:
            specs.append(ColumnSpec(c["name"], c["dtype"], tuple(c["shape"])))
        except (KeyError, TypeError, ValueError) as err:
            _fail(mpath, f"invalid column spec ({err})", f"columns[{i}]")
    if len({s.name for s in specs}) != len(specs):
        _fail(mpath, "duplicate column names", "columns")
    if not isinstance(m["shards"], list):
        _fail(mpath, "expected a list", "shards")
    shards = []
    for i, s in enumerate(m["shards"]):
        if (
            not isinstance(s, dict)
            or not isinstance(s.get("file"), str)
            or "/" in s["file"]
            or not isinstance(s.get("rows"), int)
            or s["rows"] < 1
        ):
            _fail(mpath, 'expected {"file": name, "rows": int >= 1}', f"shards[{i}]")
        shards.append((s["file"], s["rows"]))
    total = sum(r for _, r in shards)
    if m["total_rows"] != total:
        _fail(mpath, f"says {m['total_rows']} but the shards hold {total} rows", "total_rows")
    if not isinstance(m["metadata"], dict):
        _fail(mpath, "expected a JSON object", "metadata")
    expected = pa.schema(
        [pa.field(s.name, s.arrow_type if m["version"] == _VERSION else s.arrow_type_v1, nullable=False) for s in specs]
    )
    for name, rows in shards:
        spath = directory / name
        if not spath.is_file():
            _fail(spath, "listed in manifest.json but missing")
        try:
            meta = pq.read_metadata(spath)
            schema = meta.schema.to_arrow_schema()
        except (pa.ArrowException, OSError) as err:
            _fail(spath, f"not a readable Parquet file ({err})")
        if meta.num_rows != rows:
            _fail(spath, f"manifest.json says {rows} rows, the file holds {meta.num_rows}", "rows")
        got = {f.name: f.type for f in schema}
        for field in expected:
            if got.get(field.name) != field.type:
                _fail(
                    spath,
                    f"manifest.json says {field.type}, the file holds {got.get(field.name, 'no such column')}",
                    f"columns.{field.name}",
                )
        extra = sorted(set(got) - set(expected.names))
        if extra:
            _fail(spath, f"columns {extra} are not in manifest.json", "columns")
    listed = {n for n, _ in shards}
    stray = sorted(p.name for p in directory.glob("*.parquet") if p.name not in listed)
    if stray:
        _fail(directory / stray[0], "Parquet file not listed in manifest.json")
    return ShardManifest(directory, tuple(specs), tuple(shards), total, m["metadata"])


def _arrow_to_numpy(spec: ColumnSpec, col: pa.ChunkedArray | pa.Array) -> np.ndarray:
    if isinstance(col, pa.ChunkedArray):
        col = col.combine_chunks() if col.num_chunks != 1 else col.chunk(0)
    n = len(col)
    if spec.dtype == "str":
        return np.asarray(col.to_numpy(zero_copy_only=False), dtype=object)
    dtype = np.dtype(spec.dtype)
    if spec.shape:
        if n == 0:
            return np.empty((0, *spec.shape), dtype=dtype)
        if pa.types.is_fixed_size_list(col.type):  # version 1
            return np.asarray(col.flatten().to_numpy(zero_copy_only=False), dtype=dtype).reshape(n, *spec.shape)
        width = col.type.byte_width
        buf = np.frombuffer(col.buffers()[1], np.uint8)[col.offset * width : (col.offset + n) * width]
        return buf.view(spec.numpy_dtype).astype(dtype, copy=True).reshape(n, *spec.shape)
    return np.asarray(col.to_numpy(zero_copy_only=False), dtype=dtype)


def _select(manifest: ShardManifest, columns: Sequence[str] | None) -> list[ColumnSpec]:
    if columns is None:
        return list(manifest.columns)
    if isinstance(columns, str):
        raise TypeError("columns: expected a list of column names, got a single string")
    return [manifest.column(c) for c in columns]


def iter_shard_arrays(
    directory: str | PathLike[str], columns: Sequence[str] | None = None, filters: Any = None
) -> Iterator[dict[str, np.ndarray]]:
    """Yield one ``{column: array (rows, *shape)}`` dict per shard, in order (streaming).

    ``filters`` is passed to ``pyarrow.parquet.read_table`` (DNF tuples like
    ``[("take_id", "==", "t0")]`` or a ``pyarrow.compute`` expression) and may name columns that
    are not selected.
    """
    manifest = read_manifest(directory)
    yield from _iter_arrays(manifest, _select(manifest, columns), filters)


def _iter_arrays(manifest: ShardManifest, specs: list[ColumnSpec], filters: Any) -> Iterator[dict[str, np.ndarray]]:
    for name, _ in manifest.shards:
        path = manifest.directory / name
        try:
            table = pq.read_table(path, columns=[s.name for s in specs], filters=filters)
        except (pa.ArrowException, OSError) as err:
            _fail(path, f"cannot read shard ({err})")
        yield {s.name: _arrow_to_numpy(s, table.column(s.name)) for s in specs}


def read_arrays(
    directory: str | PathLike[str], columns: Sequence[str] | None = None, filters: Any = None
) -> dict[str, np.ndarray]:
    """All rows of ``columns`` (default all) as ``{column: array (rows, *shape)}``.

    Array columns are decoded straight from the Arrow buffers (no per-row Python); str columns
    come back as object arrays of ``str``.
    """
    manifest = read_manifest(directory)
    specs = _select(manifest, columns)
    parts: dict[str, list[np.ndarray]] = {s.name: [] for s in specs}
    for chunk in _iter_arrays(manifest, specs, filters):
        for name, arr in chunk.items():
            parts[name].append(arr)
    out = {}
    for s in specs:
        if parts[s.name]:
            out[s.name] = np.concatenate(parts[s.name]) if len(parts[s.name]) > 1 else parts[s.name][0]
        else:
            out[s.name] = np.empty((0, *s.shape), dtype=object if s.dtype == "str" else np.dtype(s.dtype))
    return out


def read_array(directory: str | PathLike[str], column: str, filters: Any = None) -> np.ndarray:
    """One column as an array of shape (rows, *shape) (see :func:`read_arrays`)."""
    if not isinstance(column, str):
        raise TypeError(f"column: expected a column name, got {type(column).__name__}")
    return read_arrays(directory, [column], filters)[column]


def read_shards(
    directory: str | PathLike[str], columns: Sequence[str] | None = None, filters: Any = None
) -> pd.DataFrame:
    """All rows as a DataFrame (RangeIndex). Array columns are object columns whose cells are
    numpy arrays of the recorded per-row shape (views into one block); prefer :func:`read_arrays`
    for numeric work."""
    arrays = read_arrays(directory, columns, filters)
    data = {}
    for name, arr in arrays.items():
        if arr.ndim > 1:
            cells = np.empty(arr.shape[0], dtype=object)
            for i in range(arr.shape[0]):
                cells[i] = arr[i]
            data[name] = cells
        else:
            data[name] = arr
    return pd.DataFrame(data)
