"""Test helpers for reach.body: a fake MANO pkl writer and an independent naive LBS reference.

Imported by tests/body/conftest.py and the tests (the directory is on sys.path under pytest).
"""

from __future__ import annotations

import pickle
import sys
import types
from pathlib import Path

import numpy as np
import scipy.sparse
from scipy.spatial.transform import Rotation

N_V, N_F, N_J = 778, 1538, 16
MANO_KINTREE = np.array(
    [[4294967295, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14], list(range(16))], dtype=np.int64
)


def _fake_chumpy_class() -> type:
    class Ch:  # mimics chumpy.ch.Ch's pickled state (chumpy's __getstate__ drops _parents/_cache)
        def __init__(self, x: np.ndarray | None = None, state: dict | None = None):
            self._state = (
                state
                if state is not None
                else {
                    "x": x,
                    "_dirty_vars": {"x"},
                    "_itr": None,
                    "_depends_on_deps": {},
                    "_make_dense": False,
                    "_make_sparse": False,
                }
            )

        def __getstate__(self) -> dict:
            return self._state

    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    return Ch


def make_mano_arrays(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Arrays with the structure of MANO_RIGHT.pkl (random values, metres)."""
    v = rng.normal(scale=0.04, size=(N_V, 3))
    w = rng.random((N_V, N_J)) ** 4
    w /= w.sum(axis=1, keepdims=True)
    reg = np.zeros((N_J, N_V))
    for j in range(N_J):
        idx = rng.choice(N_V, size=12, replace=False)
        reg[j, idx] = rng.random(12) + 0.1
    reg /= reg.sum(axis=1, keepdims=True)
    comps = np.linalg.qr(rng.normal(size=(45, 45)))[0]
    return {
        "v_template": v,
        "f": rng.integers(0, N_V, size=(N_F, 3)).astype(np.uint32),
        "J_regressor": reg,
        "weights": w,
        "posedirs": rng.normal(scale=1e-3, size=(N_V, 3, 135)),
        "shapedirs": rng.normal(scale=1e-2, size=(N_V, 3, 10)),
        "kintree_table": MANO_KINTREE.copy(),
        "hands_components": comps,
        "hands_mean": rng.normal(scale=0.2, size=45),
        "hands_coeffs": rng.normal(size=(1554, 45)),
        "J": reg @ v,
    }


def write_mano_pkl(
    path: Path, arrays: dict[str, np.ndarray], legacy_globals: bool = True, protocol: int = 2, extra: dict | None = None
) -> Path:
    """Pickle (protocol 2 by default) like the official file: shapedirs as a chumpy ``Ch`` (through a fake
    ``chumpy.ch`` module that is removed again), J_regressor as a scipy CSC matrix, strings
    'bs_style'/'bs_type'. ``legacy_globals`` rewrites the numpy/scipy globals to their
    Python-2-era module paths (numpy.core.multiarray, scipy.sparse.csc). ``extra`` entries are
    added as they are; an entry ``("Ch", value)`` becomes a chumpy object with that state dict."""
    ch_cls = _fake_chumpy_class()
    mod_pkg, mod_ch = types.ModuleType("chumpy"), types.ModuleType("chumpy.ch")
    mod_ch.Ch = ch_cls
    mod_pkg.ch = mod_ch
    d: dict[str, object] = dict(arrays)
    d["shapedirs"] = ch_cls(arrays["shapedirs"])
    d["J_regressor"] = scipy.sparse.csc_matrix(arrays["J_regressor"])
    d["bs_style"], d["bs_type"] = "lbs", "lrotmin"
    for k, v in (extra or {}).items():
        d[k] = ch_cls(state=v[1]) if isinstance(v, tuple) and v[0] == "Ch" else v
    assert "chumpy" not in sys.modules
    sys.modules["chumpy"], sys.modules["chumpy.ch"] = mod_pkg, mod_ch
    try:
        blob = pickle.dumps(d, protocol=protocol)
    finally:
        del sys.modules["chumpy"], sys.modules["chumpy.ch"]
    if legacy_globals:
        for new, old in (
            (b"cnumpy._core.multiarray\n_reconstruct\n", b"cnumpy.core.multiarray\n_reconstruct\n"),
            (b"cscipy.sparse._csc\ncsc_matrix\n", b"cscipy.sparse.csc\ncsc_matrix\n"),
        ):
            assert new in blob
            blob = blob.replace(new, old)
    assert b"cchumpy.ch\nCh\n" in blob
    path.write_bytes(blob)
    return path


def naive_lbs(data, global_orient, hand_pose, betas, transl, flat_hand_mean: bool):
    """Per-sample, per-vertex LBS with 4x4 matrices and scipy rotations (float64 numpy).

    Returns (joints (21, 3), vertices (V, 3), global rotations (16, 3, 3)).
    """
    pose = hand_pose if flat_hand_mean else hand_pose + data.hands_mean
    full = np.concatenate([global_orient, pose]).reshape(16, 3)
    rots = Rotation.from_rotvec(full).as_matrix()
    nb = data.shapedirs.shape[2]
    b = np.zeros(nb)
    b[: len(betas)] = betas
    v_shaped = data.v_template + np.einsum("vck,k->vc", data.shapedirs, b)
    if data.joint_regressor is not None:
        rest = data.joint_regressor @ v_shaped
    else:
        rest = data.joint_template + np.einsum("jck,k->jc", data.joint_shapedirs, b)
    v_posed = v_shaped.copy()
    if data.posedirs is not None:
        feat = np.concatenate([(rots[j] - np.eye(3)).ravel() for j in range(1, 16)])
        v_posed += np.einsum("vck,k->vc", data.posedirs, feat)
    parents = data.parents
    G = [None] * 16
    for j in range(16):
        T = np.eye(4)
        T[:3, :3] = rots[j]
        T[:3, 3] = rest[j] - (rest[parents[j]] if j else 0.0)
        G[j] = T if j == 0 else G[parents[j]] @ T
    skin = []
    for j in range(16):
        back = np.eye(4)
        back[:3, 3] = -rest[j]
        skin.append(G[j] @ back)
    verts = np.empty_like(v_posed)
    for i in range(len(v_posed)):
        M = np.zeros((4, 4))
        for j in range(16):
            if data.weights[i, j]:
                M += data.weights[i, j] * skin[j]
        verts[i] = (M @ np.append(v_posed[i], 1.0))[:3]
    joints = np.concatenate([np.stack([g[:3, 3] for g in G]), verts[data.tip_vertex_ids]])
    return joints + transl, verts + transl, np.stack([g[:3, :3] for g in G])


def write_mano_dir(d: Path, seed: int = 7) -> Path:
    """A directory with fake ``MANO_RIGHT.pkl`` and ``MANO_LEFT.pkl`` (different random arrays)."""
    d.mkdir(parents=True, exist_ok=True)
    write_mano_pkl(d / "MANO_RIGHT.pkl", make_mano_arrays(np.random.default_rng(seed)))
    write_mano_pkl(d / "MANO_LEFT.pkl", make_mano_arrays(np.random.default_rng(seed + 1)))
    return d
