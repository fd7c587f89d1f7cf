"""MANO loader: restricted unpickling (no chumpy, nothing executed), fields, left fix, layer."""

import builtins
import dataclasses
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest
import torch
from mano_fixture import write_mano_pkl

from reach.body.hand import HandLayer
from reach.body.joints import MANO_PARENTS
from reach.body.mano import MANO_TIP_VERTEX_IDS, UnsafePickleError, load_mano, load_restricted_pickle
from reach.io.errors import FileFieldError

F64 = torch.float64


@pytest.mark.parametrize("legacy,protocol", [(True, 2), (False, 2), (True, 0)])
def test_fixture_loads_without_chumpy_and_matches_the_arrays(tmp_path, mano_arrays, legacy, protocol):
    path = write_mano_pkl(tmp_path / "MANO_RIGHT.pkl", mano_arrays, legacy_globals=legacy, protocol=protocol)
    assert "chumpy" not in sys.modules
    raw = load_restricted_pickle(path)
    assert "chumpy" not in sys.modules and "chumpy.ch" not in sys.modules
    assert raw["bs_style"] == "lbs" and raw["bs_type"] == "lrotmin"
    for key in ("v_template", "J_regressor", "weights", "posedirs", "shapedirs", "hands_mean", "hands_coeffs", "J"):
        np.testing.assert_array_equal(raw[key], mano_arrays[key], err_msg=key)
    np.testing.assert_array_equal(raw["f"], mano_arrays["f"])

    data = load_mano(path)
    assert data.side == "right" and data.name == "mano"
    np.testing.assert_array_equal(data.v_template, mano_arrays["v_template"])
    np.testing.assert_array_equal(data.faces, mano_arrays["f"].astype(np.int64))
    np.testing.assert_array_equal(data.joint_regressor, mano_arrays["J_regressor"])
    np.testing.assert_array_equal(data.shapedirs, mano_arrays["shapedirs"])
    np.testing.assert_array_equal(data.posedirs, mano_arrays["posedirs"])
    np.testing.assert_array_equal(data.hands_mean, mano_arrays["hands_mean"])
    # MANO's native joint order is the canonical one: kintree parents == canonical parents
    kin = mano_arrays["kintree_table"][0].copy()
    kin[0] = -1
    assert np.array_equal(kin, MANO_PARENTS) and np.array_equal(data.parents, MANO_PARENTS)


def test_unused_derived_chumpy_entries_are_skipped_but_required_ones_fail(tmp_path, mano_arrays):
    derived = ("Ch", {"a": np.zeros(3), "_dirty_vars": set()})  # e.g. a chumpy expression, no 'x'
    path = write_mano_pkl(tmp_path / "MANO_RIGHT.pkl", mano_arrays, extra={"pose": derived})
    assert "pose" not in load_restricted_pickle(path, required=("v_template",))
    assert load_mano(path).num_vertices == 778
    with pytest.raises(FileFieldError, match="field 'pose': .*derived chumpy expression"):
        load_restricted_pickle(path)
    bad = dict(mano_arrays)
    path = write_mano_pkl(tmp_path / "MANO_RIGHT.pkl", bad, extra={"v_template": derived})
    with pytest.raises(FileFieldError, match="field 'v_template'"):
        load_mano(path)


def test_tip_conventions(mano_pkl):
    assert tuple(load_mano(mano_pkl).tip_vertex_ids) == (744, 320, 443, 554, 671)
    assert tuple(load_mano(mano_pkl, tips="manopth").tip_vertex_ids) == (745, 317, 444, 556, 673)
    assert MANO_TIP_VERTEX_IDS["manopth"]["left"] == (745, 317, 445, 556, 673)
    with pytest.raises(ValueError, match="tips"):
        load_mano(mano_pkl, tips="mine")


def test_left_shapedirs_fix(tmp_path, mano_arrays):
    path = write_mano_pkl(tmp_path / "MANO_LEFT.pkl", mano_arrays)
    fixed = load_mano(path)
    assert fixed.side == "left"
    np.testing.assert_array_equal(fixed.shapedirs[:, 0], -mano_arrays["shapedirs"][:, 0])
    np.testing.assert_array_equal(fixed.shapedirs[:, 1:], mano_arrays["shapedirs"][:, 1:])
    raw = load_mano(path, fix_left_shapedirs=False)
    np.testing.assert_array_equal(raw.shapedirs, mano_arrays["shapedirs"])
    right = load_mano(write_mano_pkl(tmp_path / "MANO_RIGHT.pkl", mano_arrays))
    np.testing.assert_array_equal(right.shapedirs, mano_arrays["shapedirs"])  # never touched


def test_side_must_be_known(tmp_path, mano_arrays):
    path = write_mano_pkl(tmp_path / "hand.pkl", mano_arrays)
    with pytest.raises(ValueError, match="infer the side"):
        load_mano(path)
    assert load_mano(path, side="left").side == "left"


class _Evil:
    def __init__(self, fn, arg):
        self.fn, self.arg = fn, arg

    def __reduce__(self):
        return (self.fn, (self.arg,))


def _evil_payloads(sentinel):
    cmd = f"touch {sentinel}"
    code = f"open({str(sentinel)!r}, 'w').close()"
    return {
        "os.system": _Evil(os.system, cmd),
        "builtins.eval": _Evil(builtins.eval, code),
        "builtins.exec": _Evil(builtins.exec, code),
        "subprocess.check_call": _Evil(subprocess.check_call, ["touch", str(sentinel)]),
        "builtins.getattr": _Evil(builtins.getattr, "os"),
    }


@pytest.mark.parametrize(
    "which", ["os.system", "builtins.eval", "builtins.exec", "subprocess.check_call", "builtins.getattr"]
)
def test_malicious_pickles_are_refused_without_running_anything(tmp_path, mano_arrays, which):
    sentinel = tmp_path / "pwned"
    evil = _evil_payloads(sentinel)[which]
    good = dict(mano_arrays)
    good["hands_coeffs"] = evil  # hidden inside an otherwise plausible model
    path = tmp_path / "MANO_RIGHT.pkl"
    path.write_bytes(pickle.dumps(good, protocol=2))
    with pytest.raises(UnsafePickleError) as err:
        load_mano(path)
    mod, name = which.rsplit(".", 1)
    names = {mod, "posix", "nt", "builtins", "__builtin__", "commands"}  # py2 names under protocol 2
    assert any(f"'{m}.{name}'" in str(err.value) for m in names), str(err.value)
    assert str(path) in str(err.value)
    assert not sentinel.exists()
    with pytest.raises(UnsafePickleError):
        load_restricted_pickle(path)
    assert not sentinel.exists()


def test_reconstructor_and_codecs_are_restricted(tmp_path):
    # protocol-0 object pickles go through copy_reg._reconstructor: only stand-ins pass
    path = tmp_path / "p0.pkl"
    path.write_bytes(b"ccopy_reg\n_reconstructor\n(c__builtin__\nset\nc__builtin__\nobject\nNtR.")
    with pytest.raises(UnsafePickleError, match="_reconstructor"):
        load_restricted_pickle(path)
    path.write_bytes(b"\x80\x02c_codecs\nencode\nX\x03\x00\x00\x00abcX\x06\x00\x00\x00base64\x86R.")
    with pytest.raises(UnsafePickleError, match="encode"):
        load_restricted_pickle(path)


def test_malformed_files_name_the_file_and_field(tmp_path, mano_arrays):
    bad = dict(mano_arrays)
    del bad["weights"]
    p = write_mano_pkl(tmp_path / "MANO_RIGHT.pkl", bad)
    with pytest.raises(FileFieldError, match=r"MANO_RIGHT\.pkl: field 'weights': missing"):
        load_mano(p)
    bad = dict(mano_arrays)
    bad["posedirs"] = bad["posedirs"][:, :, :100]
    p = write_mano_pkl(tmp_path / "MANO_RIGHT.pkl", bad)
    with pytest.raises(FileFieldError, match=r"field 'posedirs': expected shape \(778, 3, 135\)"):
        load_mano(p)
    bad = dict(mano_arrays)
    bad["kintree_table"] = bad["kintree_table"][:, [0, 2, 1] + list(range(3, 16))]
    p = write_mano_pkl(tmp_path / "MANO_RIGHT.pkl", bad)
    with pytest.raises(FileFieldError, match="kintree_table"):
        load_mano(p)
    (tmp_path / "list.pkl").write_bytes(pickle.dumps([1, 2], protocol=2))
    with pytest.raises(FileFieldError, match="top level"):
        load_restricted_pickle(tmp_path / "list.pkl")
    (tmp_path / "trunc.pkl").write_bytes(pickle.dumps(mano_arrays, protocol=2)[:5000])
    with pytest.raises(FileFieldError, match="not a readable pickle"):
        load_restricted_pickle(tmp_path / "trunc.pkl")


@pytest.mark.parametrize("flat", [True, False])
def test_mano_layer_matches_the_naive_reference_with_pose_correctives(mano_pkl, lbs_reference, flat):
    data = load_mano(mano_pkl)
    layer = HandLayer(data, flat_hand_mean=flat, dtype=F64)
    rng = np.random.default_rng(21)
    go = torch.as_tensor(rng.normal(size=(2, 3)))
    hp = torch.as_tensor(0.5 * rng.normal(size=(2, 45)))
    betas = torch.as_tensor(rng.normal(size=(2, 10)))
    t = torch.as_tensor(rng.normal(size=(2, 3)))
    out = layer(go, hp, betas, t)
    for i in range(2):
        j, v, g = lbs_reference(data, go[i].numpy(), hp[i].numpy(), betas[i].numpy(), t[i].numpy(), flat)
        np.testing.assert_allclose(out.vertices[i].numpy(), v, atol=1e-12)
        np.testing.assert_allclose(out.joints[i].numpy(), j, atol=1e-12)
        np.testing.assert_allclose(out.global_rotations[i].numpy(), g, atol=1e-12)
    # the wrist sits at J0(betas) + transl, whatever the orientation
    j0 = data.joint_regressor[0] @ (data.v_template + data.shapedirs @ betas[0].numpy())
    np.testing.assert_allclose(out.joints[0, 0].numpy(), j0 + t[0].numpy(), atol=1e-12)
    np.testing.assert_allclose(out.joints[:, 16:].numpy(), out.vertices[:, [744, 320, 443, 554, 671]].numpy())


def test_mano_zero_pose_is_template_and_posedirs_matter(mano_pkl):
    data = load_mano(mano_pkl)
    layer = HandLayer(data, flat_hand_mean=True, dtype=F64)
    z3, z45 = torch.zeros(1, 3, dtype=F64), torch.zeros(1, 45, dtype=F64)
    out = layer(z3, z45)
    np.testing.assert_allclose(out.vertices[0].numpy(), data.v_template, atol=1e-14)
    np.testing.assert_allclose(out.joints[0, :16].numpy(), data.joint_regressor @ data.v_template, atol=1e-14)
    # pose correctives act only away from the flat pose
    hp = torch.as_tensor(0.5 * np.random.default_rng(1).normal(size=(1, 45)))
    no_pd = HandLayer(dataclasses.replace(data, posedirs=None), flat_hand_mean=True, dtype=F64)
    torch.testing.assert_close(no_pd(z3, z45).vertices, out.vertices, rtol=0, atol=1e-14)
    assert (layer(z3, hp).vertices - no_pd(z3, hp).vertices).abs().max() > 1e-4
