"""User-supplied top-down body models (reach.perception.topdown): an ONNX model built here from
ONNX operators whose keypoints are known (the crop's brightest spot), and a tiny random-weight
ViTPose saved in transformers' layout and reloaded offline."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from stage_closure import ROOT

from reach import paths
from reach.io.errors import FileFieldError
from reach.perception import backends

WEIGHTS = ROOT / paths.PERCEPTION
BOX = np.array([200.0, 100.0, 260.0, 260.0])  # a person box in a 480×640 frame, xyxy px
SPOT = (231, 152)  # the bright spot inside it (x, y)


def _frames(spot=SPOT, n: int = 2) -> np.ndarray:
    f = np.zeros((n, 480, 640, 3), np.uint8)
    x, y = spot
    f[:, y - 4 : y + 5, x - 4 : x + 5] = 255
    return f


def _onnx_model(path: Path, kind: str, hw=(64, 48)) -> Path:
    """An ONNX top-down "model" whose every keypoint is the crop's brightest spot: a heatmap
    (channel mean, 2×2 average pool, tiled to 17) or SimCC vectors (the row/column maxima of the
    channel mean, upsampled ×2 nearest, tiled to 17)."""
    onnx = pytest.importorskip("onnx", reason="the onnx package builds the test model")
    h = onnx.helper
    H, W = hw
    T = onnx.TensorProto.FLOAT
    nodes = [h.make_node("ReduceMean", ["input"], ["gray"], axes=[1], keepdims=1)]
    inits = []
    if kind == "heatmap":
        nodes += [
            h.make_node("AveragePool", ["gray"], ["pooled"], kernel_shape=[2, 2], strides=[2, 2]),
            h.make_node("Expand", ["pooled", "hm_shape"], ["heatmaps"]),
        ]
        inits.append(h.make_tensor("hm_shape", onnx.TensorProto.INT64, [4], [1, 17, H // 2, W // 2]))
        outputs = [h.make_tensor_value_info("heatmaps", T, [1, 17, H // 2, W // 2])]
    else:
        for axis, name, n in ((2, "x", W), (3, "y", H)):
            nodes += [
                h.make_node("ReduceMax", ["gray"], [f"{name}_prof"], axes=[axis], keepdims=0),  # (1, 1, n)
                h.make_node("Resize", [f"{name}_prof", "", "scales"], [f"{name}_up"], mode="nearest"),
                h.make_node("Expand", [f"{name}_up", f"{name}_shape"], [f"simcc_{name}"]),
            ]
            inits.append(h.make_tensor(f"{name}_shape", onnx.TensorProto.INT64, [3], [1, 17, 2 * n]))
        inits.append(h.make_tensor("scales", T, [3], [1.0, 1.0, 2.0]))
        outputs = [h.make_tensor_value_info(f"simcc_{a}", T, [1, 17, 2 * n]) for a, n in (("x", W), ("y", H))]
    graph = h.make_graph(nodes, "topdown", [h.make_tensor_value_info("input", T, [1, 3, H, W])], outputs, inits)
    model = h.make_model(graph, opset_imports=[h.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, path)
    return path


@pytest.mark.parametrize("kind, tol_px", [("heatmap", 4.5), ("simcc", 4.5)])
def test_onnx_keypoints_land_on_the_spot_the_model_points_at(tmp_path, kind, tol_px):
    """The crop (box × 1.25 at the input's aspect), the normalisation and the decoding together
    put every keypoint on the spot (a 9-px square), in image px."""
    pytest.importorskip("onnxruntime", reason="the 'onnx' extra is not installed")
    from reach.perception.topdown import OnnxKeypoints

    model = OnnxKeypoints(_onnx_model(tmp_path / "body.onnx", kind))
    frames = _frames()
    kp = model(frames, np.stack([BOX, BOX + [-20, 10, -20, 10]]))
    assert kp.shape == (2, 17, 3)
    err = np.linalg.norm(kp[..., :2] - SPOT, axis=-1)
    assert err.max() < tol_px, err.max()
    assert np.all((kp[..., 2] > 0) & (kp[..., 2] <= 1))
    np.testing.assert_array_equal(model(frames, np.stack([BOX, BOX])), model(frames, np.stack([BOX, BOX])))


def test_the_onnx_backend_runs_on_the_pretrained_boxes_and_names_bad_models(tmp_path):
    pytest.importorskip("onnxruntime", reason="the 'onnx' extra is not installed")
    from reach.perception.topdown import OnnxKeypoints

    with pytest.raises(
        backends.BackendUnavailable, match=rf"body backend 'onnx': weight file {tmp_path / 'body.onnx'}"
    ):
        backends.load_backend("body", "onnx", WEIGHTS, external=tmp_path)
    _onnx_model(tmp_path / "body.onnx", "simcc")
    body = backends.load_backend("body", "onnx", WEIGHTS, external=tmp_path, score_min=0.0)
    assert isinstance(body, backends.BodyBackend)
    frames = _frames()
    frames[:, 120:250, 215:245] = 120  # a grey "person" around the spot
    bg = np.zeros((480, 640, 3), np.uint8) if body.needs_background else None
    out = body(frames, background=bg)
    assert out.keypoints.shape == (2, 17, 3) and out.seg.ndim == 3
    np.testing.assert_allclose(out.keypoints, OnnxKeypoints(tmp_path / "body.onnx")(frames, out.person_box))

    (tmp_path / "bad.onnx").write_bytes(b"not a model")
    with pytest.raises(FileFieldError, match=r"bad\.onnx.*onnxruntime cannot load it"):
        OnnxKeypoints(tmp_path / "bad.onnx")


def _tiny_vitpose(directory: Path, zero_head: bool = False) -> Path:
    tf = pytest.importorskip("transformers", reason="the 'transformers' extra is not installed")
    import torch

    torch.manual_seed(0)
    backbone = tf.VitPoseBackboneConfig(
        image_size=[64, 48], patch_size=[16, 16], hidden_size=32, num_hidden_layers=2, num_attention_heads=2
    )
    model = tf.VitPoseForPoseEstimation(
        tf.VitPoseConfig(backbone_config=backbone, num_labels=17, use_simple_decoder=True)
    )
    if zero_head:  # a flat heatmap: every keypoint at the crop's first cell
        for p in model.head.parameters():
            torch.nn.init.zeros_(p)
    model.save_pretrained(directory)
    tf.VitPoseImageProcessor(size={"height": 64, "width": 48}).save_pretrained(directory)
    return directory


def test_vitpose_from_a_local_directory_offline(tmp_path, monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    _tiny_vitpose(tmp_path / "vitpose")
    body = backends.load_backend("body", "vitpose", WEIGHTS, external=tmp_path, score_min=0.0)
    assert isinstance(body, backends.BodyBackend)
    frames = _frames()
    boxes = np.stack([BOX, BOX])
    kp = body.keypoints(frames, boxes)
    assert kp.shape == (2, 17, 3) and np.isfinite(kp).all() and np.all((kp[..., 2] >= 0) & (kp[..., 2] <= 1))
    np.testing.assert_array_equal(kp, body.keypoints(frames, boxes))  # deterministic
    # the crop is the box's: within it, grown by the processor's 1.25 at the model's aspect
    assert np.all((kp[..., 0] > 200 - 60) & (kp[..., 0] < 260 + 60) & (kp[..., 1] > 100 - 40) & (kp[..., 1] < 260 + 40))


def test_vitpose_reads_boxes_as_image_px(tmp_path):
    """With a flat heatmap every keypoint sits at the same place relative to the box, so moving
    the box (xyxy) by (dx, dy) moves every keypoint by exactly that, and growing it about its
    centre scales their offsets from the centre."""
    from reach.perception.topdown import VitPoseKeypoints

    model = VitPoseKeypoints(_tiny_vitpose(tmp_path / "vitpose", zero_head=True))
    frames = _frames()
    kp = model(frames, np.stack([BOX, BOX + [37, -21, 37, -21]]))
    np.testing.assert_allclose(kp[1, :, :2] - kp[0, :, :2], np.tile([37.0, -21.0], (17, 1)), atol=1e-3)
    c = 0.5 * (BOX[:2] + BOX[2:])
    big = np.concatenate([c - (BOX[2:] - BOX[:2]), c + (BOX[2:] - BOX[:2])])
    kp2 = model(frames[:1], big[None])
    np.testing.assert_allclose(kp2[0, :, :2] - c, 2 * (kp[0, :, :2] - c), atol=1e-3)


def test_a_vitpose_directory_without_coco_keypoints_is_refused(tmp_path):
    tf = pytest.importorskip("transformers", reason="the 'transformers' extra is not installed")
    from reach.perception.topdown import VitPoseKeypoints

    backbone = tf.VitPoseBackboneConfig(image_size=[64, 48], hidden_size=32, num_hidden_layers=1, num_attention_heads=2)
    tf.VitPoseForPoseEstimation(tf.VitPoseConfig(backbone_config=backbone, num_labels=2)).save_pretrained(tmp_path)
    tf.VitPoseImageProcessor(size={"height": 64, "width": 48}).save_pretrained(tmp_path)
    with pytest.raises(FileFieldError, match=r"config\.json.*2 keypoints, expected COCO's 17"):
        VitPoseKeypoints(tmp_path)
