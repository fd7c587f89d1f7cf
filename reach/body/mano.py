"""Official MANO model files (MANO_RIGHT.pkl / MANO_LEFT.pkl) -> :class:`HandModelData`.

The pkl files are Python-2 pickles that reference ``chumpy`` (for ``shapedirs``) and scipy
sparse matrices (``J_regressor``). They are read with :class:`RestrictedUnpickler`, which
resolves only numpy's array/dtype reconstruction helpers, ``set``/``frozenset``, and maps every
``chumpy.*`` class and the scipy CSC/CSR matrix classes to inert stand-ins whose pickled state
is turned into plain arrays afterwards. Any other global (``os.system``, ``builtins.eval``, ...)
raises :class:`UnsafePickleError` naming it, before anything is called. chumpy is never imported.

Conventions applied here:

* Joint order: MANO's native order (``kintree_table``) is the smplx order and maps 1:1 onto
  canonical joints 0..15 (:mod:`reach.body.joints`); the loader checks the tree.
* Fingertips (canonical joints 16..20: thumb, index, middle, ring, pinky) are mesh vertices:
  ``tips='smplx'`` (default) uses smplx's ``VERTEX_IDS['mano']`` = 744, 320, 443, 554, 671,
  which is what ARCTIC's joints use (smplx 0.1.28 with the vertex-joint selector enabled);
  ``tips='manopth'`` uses 745, 317, 444, 556, 673 (right) / 745, 317, 445, 556, 673 (left), the
  manopth convention also used by InterHand2.6M-style code.
* Left-hand fix: MANO_LEFT's ``shapedirs[:, 0, :]`` has the wrong sign (smplx issue #48);
  it is negated unless ``fix_left_shapedirs=False``.
* Pose correctives are MANO's: feature ``(R_j - I)`` row-major for joints 1..15, ``posedirs``
  ``(778, 3, 135)``.
"""

from __future__ import annotations

import codecs
import pickle
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from reach.body.hand import HandModelData, anatomical_frames
from reach.body.joints import MANO_PARENTS, NUM_MANO_JOINTS
from reach.io.errors import FileFieldError

__all__ = [
    "UnsafePickleError",
    "RestrictedUnpickler",
    "load_restricted_pickle",
    "load_mano",
    "MANO_TIP_VERTEX_IDS",
]

#: Fingertip vertex ids (thumb, index, middle, ring, pinky) per convention and side.
MANO_TIP_VERTEX_IDS: dict[str, dict[str, tuple[int, int, int, int, int]]] = {
    "smplx": {"right": (744, 320, 443, 554, 671), "left": (744, 320, 443, 554, 671)},
    "manopth": {"right": (745, 317, 444, 556, 673), "left": (745, 317, 445, 556, 673)},
}


class UnsafePickleError(pickle.UnpicklingError):
    """A pickle referenced a global that the restricted unpickler does not allow."""


class _StandIn:
    """Inert placeholder for a pickled chumpy object or scipy sparse matrix: keeps the state."""

    source: str = ""
    state: Any = None

    def __setstate__(self, state: Any) -> None:
        self.state = state

    def __reduce__(self) -> Any:  # never re-pickle a stand-in
        raise TypeError(f"stand-in for {self.source} cannot be pickled")


class _ChumpyStandIn(_StandIn):
    pass


class _SparseStandIn(_StandIn):
    pass


_STANDIN_TYPES: dict[tuple[str, str], type] = {}


def _standin(base: type, module: str, name: str) -> type:
    key = (module, name)
    if key not in _STANDIN_TYPES:
        _STANDIN_TYPES[key] = type(name, (base,), {"source": f"{module}.{name}"})
    return _STANDIN_TYPES[key]


def _safe_reconstructor(cls: Any, base: Any, state: Any) -> Any:
    """``copy_reg._reconstructor`` restricted to stand-ins (protocol 0/1 object pickles)."""
    if not (isinstance(cls, type) and issubclass(cls, _StandIn)) or base is not object or state is not None:
        raise UnsafePickleError(f"copy_reg._reconstructor called with {cls!r}, {base!r}: refused")
    return cls()


def _safe_codecs_encode(obj: Any, encoding: str = "utf-8", errors: str = "strict") -> bytes:
    """``_codecs.encode`` as Python 3 protocol-2 pickles use it for bytes: latin-1 text only."""
    if not isinstance(obj, str) or codecs.lookup(encoding).name != "iso8859-1" or errors != "strict":
        raise UnsafePickleError(f"_codecs.encode({type(obj).__name__}, {encoding!r}) refused")
    return obj.encode("latin-1")


def _numpy_reconstruct() -> Any:
    try:
        from numpy._core.multiarray import _reconstruct, scalar
    except ImportError:  # numpy < 2
        from numpy.core.multiarray import _reconstruct, scalar  # type: ignore[no-redef]
    return _reconstruct, scalar


_RECONSTRUCT, _SCALAR = _numpy_reconstruct()
_NUMPY_MODULES = ("numpy.core.multiarray", "numpy._core.multiarray")
_SPARSE_MODULES = (
    "scipy.sparse",
    "scipy.sparse.csc",
    "scipy.sparse._csc",
    "scipy.sparse.csr",
    "scipy.sparse._csr",
)
_SPARSE_NAMES = ("csc_matrix", "csr_matrix", "csc_array", "csr_array")


class RestrictedUnpickler(pickle.Unpickler):
    """``pickle.Unpickler`` that resolves only an allow-list of globals (module docstring).

    Allowed: ``numpy.core.multiarray._reconstruct`` / ``.scalar`` (also under ``numpy._core``),
    ``numpy.ndarray``, ``numpy.dtype``, ``set``, ``frozenset``, ``copy_reg._reconstructor``
    (stand-ins only), ``_codecs.encode`` (latin-1 only). Mapped to stand-ins: ``chumpy.*``
    classes, ``scipy.sparse`` CSC/CSR matrix classes. Everything else: :class:`UnsafePickleError`.
    """

    def find_class(self, module: str, name: str) -> Any:
        if module in _NUMPY_MODULES and name == "_reconstruct":
            return _RECONSTRUCT
        if module in _NUMPY_MODULES and name == "scalar":
            return _SCALAR
        if module == "numpy" and name == "ndarray":
            return np.ndarray
        if module == "numpy" and name == "dtype":
            return np.dtype
        if module in ("__builtin__", "builtins") and name in ("set", "frozenset"):
            return set if name == "set" else frozenset
        if module in ("__builtin__", "builtins") and name == "object":
            return object
        if module in ("copy_reg", "copyreg") and name == "_reconstructor":
            return _safe_reconstructor
        if module == "_codecs" and name == "encode":
            return _safe_codecs_encode
        if (module == "chumpy" or module.startswith("chumpy.")) and name.isidentifier():
            return _standin(_ChumpyStandIn, module, name)
        if module in _SPARSE_MODULES and name in _SPARSE_NAMES:
            return _standin(_SparseStandIn, module, name)
        raise UnsafePickleError(f"refusing to unpickle global '{module}.{name}' (not on the allow-list)")


def _sparse_to_dense(obj: _SparseStandIn, path: Path, key: str) -> np.ndarray:
    st = obj.state
    if not isinstance(st, dict):
        raise FileFieldError(path, f"{obj.source} without a state dict", key)
    shape = st.get("_shape", st.get("shape"))
    import scipy.sparse  # here: only real MANO files hold one, and it costs every process 0.3 s

    try:
        data, indices, indptr = (np.asarray(st[k]) for k in ("data", "indices", "indptr"))
        shape = tuple(int(s) for s in shape)
        cls = scipy.sparse.csr_matrix if obj.source.split(".")[-1].startswith("csr") else scipy.sparse.csc_matrix
        return np.asarray(cls((data, indices, indptr), shape=shape).toarray(), dtype=np.float64)
    except (KeyError, TypeError, ValueError) as e:
        raise FileFieldError(path, f"invalid sparse matrix ({obj.source}): {e}", key) from None


def _to_plain(value: Any, path: Path, key: str) -> Any:
    """Stand-ins -> numpy arrays; arrays must be numeric; str/bytes/numbers pass."""
    if isinstance(value, _ChumpyStandIn):
        st = value.state
        if not isinstance(st, dict) or "x" not in st:
            raise FileFieldError(
                path, f"{value.source} is a derived chumpy expression (no 'x'); cannot be evaluated", key
            )
        return _to_plain(st["x"], path, key)
    if isinstance(value, _SparseStandIn):
        return _sparse_to_dense(value, path, key)
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biuf":
            raise FileFieldError(path, f"array of dtype {value.dtype} is not numeric", key)
        return value
    if isinstance(value, (str, bytes, int, float, np.generic)) or value is None:
        return value
    if isinstance(value, (list, tuple)):
        return type(value)(_to_plain(v, path, key) for v in value)
    if isinstance(value, dict):
        return {k: _to_plain(v, path, f"{key}.{k}") for k, v in value.items()}
    raise FileFieldError(path, f"unsupported value of type {type(value).__name__}", key)


def load_restricted_pickle(path: str | PathLike[str], required: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Read a MANO/SMPL-style pkl with :class:`RestrictedUnpickler` into ``{key: array | str}``.

    chumpy objects become their ``x`` array, sparse matrices dense float64 arrays. With
    ``required`` given, only those keys must convert; other keys that cannot be converted
    (e.g. a derived chumpy expression) are left out. Raises :class:`UnsafePickleError` for a
    disallowed global (whatever the key), :class:`reach.io.errors.FileFieldError` (a
    ``ValueError``) for a malformed file.
    """
    p = Path(path)
    with open(p, "rb") as fh:
        try:
            raw = RestrictedUnpickler(fh, encoding="latin1").load()
        except UnsafePickleError as e:
            raise UnsafePickleError(f"{p}: {e}") from None
        except (pickle.UnpicklingError, EOFError, TypeError, ValueError, AttributeError) as e:
            raise FileFieldError(p, f"not a readable pickle: {type(e).__name__}: {e}") from None
    if not isinstance(raw, dict):
        raise FileFieldError(p, f"expected a dict at the top level, got {type(raw).__name__}")
    out: dict[str, Any] = {}
    for k, v in raw.items():
        key = k.decode("latin-1") if isinstance(k, bytes) else str(k)
        try:
            out[key] = _to_plain(v, p, key)
        except FileFieldError:
            if required is None or key in required:
                raise
    return out


def _field(d: dict[str, Any], path: Path, key: str, shape: tuple[int | None, ...]) -> np.ndarray:
    if key not in d:
        raise FileFieldError(path, "missing", key)
    a = d[key]
    if not isinstance(a, np.ndarray):
        raise FileFieldError(path, f"expected an array, got {type(a).__name__}", key)
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise FileFieldError(path, f"expected shape {want}, got {a.shape}", key)
    return np.asarray(a, dtype=np.float64) if a.dtype.kind == "f" else a


_MANO_KEYS = ("v_template", "f", "J_regressor", "weights", "posedirs", "shapedirs", "hands_mean", "kintree_table")


def load_mano(
    path: str | PathLike[str],
    *,
    side: str | None = None,
    tips: str = "smplx",
    fix_left_shapedirs: bool = True,
) -> HandModelData:
    """Load MANO_RIGHT.pkl / MANO_LEFT.pkl as :class:`HandModelData` for :class:`HandLayer`.

    Args:
        path: the pkl file.
        side: "right" / "left"; None infers it from the file name (``RIGHT`` / ``LEFT``).
        tips: fingertip vertex convention, "smplx" (744, 320, 443, 554, 671; ARCTIC) or
            "manopth" (745, 317, 444 (left 445), 556, 673). See the module docstring.
        fix_left_shapedirs: negate ``shapedirs[:, 0, :]`` of a left model (known MANO_LEFT bug).

    Returns:
        HandModelData with ``v_template (778, 3)``, ``faces (1538, 3)``, dense
        ``joint_regressor (16, 778)``, ``weights (778, 16)``, ``posedirs (778, 3, 135)``,
        ``shapedirs (778, 3, 10)``, ``hands_mean (45,)`` and anatomical joint frames estimated
        from the rest joints. The model frame and units are MANO's (metres).
    """
    p = Path(path)
    if side is None:
        stem = p.name.upper()
        if ("RIGHT" in stem) == ("LEFT" in stem):
            raise ValueError(f"{p}: cannot infer the side from the file name; pass side='right'|'left'")
        side = "right" if "RIGHT" in stem else "left"
    if side not in ("right", "left"):
        raise ValueError(f"side: expected 'right' or 'left', got {side!r}")
    if tips not in MANO_TIP_VERTEX_IDS:
        raise ValueError(f"tips: expected one of {sorted(MANO_TIP_VERTEX_IDS)}, got {tips!r}")

    d = load_restricted_pickle(p, required=_MANO_KEYS)
    v_template = _field(d, p, "v_template", (None, 3))
    n_v = v_template.shape[0]
    faces = _field(d, p, "f", (None, 3))
    if faces.dtype.kind not in "iu":
        raise FileFieldError(p, f"expected integer vertex indices, got {faces.dtype}", "f")
    j_reg = _field(d, p, "J_regressor", (NUM_MANO_JOINTS, n_v))
    weights = _field(d, p, "weights", (n_v, NUM_MANO_JOINTS))
    posedirs = _field(d, p, "posedirs", (n_v, 3, 9 * (NUM_MANO_JOINTS - 1)))
    shapedirs = _field(d, p, "shapedirs", (n_v, 3, None)).copy()
    hands_mean = _field(d, p, "hands_mean", (45,))
    kintree = _field(d, p, "kintree_table", (2, NUM_MANO_JOINTS)).astype(np.int64)
    parents = kintree[0].copy()
    parents[0] = -1  # the root's parent is stored as 2**32 - 1
    if not np.array_equal(kintree[1], np.arange(NUM_MANO_JOINTS)) or not np.array_equal(parents, MANO_PARENTS):
        raise FileFieldError(
            p,
            f"kinematic tree {kintree.tolist()} is not MANO's (expected parents {MANO_PARENTS.tolist()})",
            "kintree_table",
        )
    if side == "left" and fix_left_shapedirs:
        shapedirs[:, 0, :] *= -1.0
    tip_ids = np.array(MANO_TIP_VERTEX_IDS[tips][side], dtype=np.int64)
    if tip_ids.max() >= n_v:
        raise FileFieldError(p, f"{n_v} vertices: the '{tips}' fingertip ids need 778", "v_template")
    rest = np.concatenate([j_reg @ v_template, v_template[tip_ids]])
    try:
        return HandModelData(
            name="mano",
            side=side,
            v_template=v_template,
            faces=faces.astype(np.int64),
            weights=weights,
            shapedirs=shapedirs,
            hands_mean=hands_mean,
            tip_vertex_ids=tip_ids,
            joint_frames=anatomical_frames(rest, side),
            joint_regressor=j_reg,
            posedirs=posedirs,
        )
    except ValueError as e:
        raise FileFieldError(p, str(e)) from None
