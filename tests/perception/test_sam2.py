"""``segmentation: sam2``: SAM 2 through transformers, from a tiny random-weight checkpoint saved
in transformers' layout and reloaded offline; its prompts and class assembly against independent
computations."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from reach.artifacts.body2d import SEG_CLASSES
from reach.io.errors import FileFieldError
from reach.perception import backends
from reach.perception import body_model as bm
from reach.perception.segmentation import HAND_RADIUS, Sam2Segmentation, hand_boxes, person_box, sam2_classes

transformers = pytest.importorskip("transformers", reason="the 'transformers' extra is not installed")

L_ELBOW, R_ELBOW, L_WRIST, R_WRIST = 7, 8, 9, 10
SIZE = 128  # the tiny model's square input, px


def tiny_sam2_config():
    """SAM 2's architecture (Hiera image encoder, FPN neck, prompt encoder, two-way mask decoder)
    at a 128² input and a few thousand parameters a layer."""
    hiera = transformers.Sam2HieraDetConfig(
        hidden_size=8,
        num_attention_heads=1,
        image_size=[SIZE, SIZE],
        embed_dim_per_stage=[8, 16, 32, 64],
        num_attention_heads_per_stage=[1, 1, 2, 2],
        blocks_per_stage=[1, 1, 2, 1],
        window_size_per_stage=[4, 4, 4, 4],
        global_attention_blocks=[3],
        window_positional_embedding_background_size=[4, 4],
    )
    vision = transformers.Sam2VisionConfig(
        backbone_config=hiera,
        backbone_channel_list=[64, 32, 16, 8],
        backbone_feature_sizes=[[SIZE // 4] * 2, [SIZE // 8] * 2, [SIZE // 16] * 2],
        fpn_hidden_size=32,
    )
    return transformers.Sam2Config(
        vision_config=vision,
        prompt_encoder_config={"hidden_size": 32, "image_size": SIZE, "patch_size": 16},
        mask_decoder_config={"hidden_size": 32, "mlp_dim": 64, "num_attention_heads": 2, "iou_head_hidden_dim": 32},
    )


@pytest.fixture(scope="module")
def external(tmp_path_factory):
    """A ``perception.external`` directory holding ``sam2/``: a random-weight ``Sam2Model``."""
    root = tmp_path_factory.mktemp("external")
    torch.manual_seed(0)
    transformers.Sam2Model(tiny_sam2_config()).eval().save_pretrained(root / "sam2")
    return root


def _body(B: int = 3):
    """A camera's ``RoomBody`` of ``B`` frames: person 1 absent (NaN region), person 2 without a
    right wrist; keypoints inside each region."""
    rng = np.random.default_rng(0)
    regions = np.array([[10, 10, 70, 90], [np.nan] * 4, [50, 20, 110, 100]], float)[:B]
    kp = np.full((B, 17, 3), np.nan)
    for i, r in enumerate(regions):
        if np.isfinite(r).all():
            kp[i, :, 0] = rng.uniform(r[0] + 10, r[2] - 10, 17)
            kp[i, :, 1] = rng.uniform(r[1] + 10, r[3] - 10, 17)
    kp[2, R_WRIST, :2] = np.nan
    seg = np.zeros((B, 40, 30), np.uint8)
    return backends.RoomBody(person_box=regions.copy(), person_score=np.ones(B), keypoints=kp, seg=seg, regions=regions)


def test_sam2_loads_offline_and_segments_each_person_deterministically(external, tmp_path):
    spec = backends.BACKENDS["segmentation"]["sam2"]
    assert spec.missing(tmp_path, external) == []  # needs no pretrained REACH weights
    model = backends.load_backend("segmentation", "sam2", tmp_path, external=external)
    assert isinstance(model, backends.SegmentationBackend) and model.input_size == SIZE
    frames = np.random.default_rng(1).integers(0, 256, (3, 120, 160, 3), dtype=np.uint8)
    body = _body()
    seg = model(frames, body)
    assert seg.shape == body.seg.shape and seg.dtype == np.uint8 and seg.max() < len(SEG_CLASSES)
    assert not seg[1].any()  # no person, nothing segmented
    np.testing.assert_array_equal(model(frames, body), seg)  # deterministic
    # batching does not change a person's result
    one = backends.load_backend("segmentation", "sam2", tmp_path, external=external, batch=1)
    np.testing.assert_array_equal(one(frames, body), seg)


def test_the_preprocessing_is_sam2s_image_processors(external):
    """SAM 2's image processor (which needs torchvision to run) rescales RGB by 1/255 and
    normalises with transformers' ImageNet defaults; on a crop already at the input size that is
    all it does."""
    from transformers.image_utils import IMAGENET_DEFAULT_MEAN, IMAGENET_DEFAULT_STD

    model = Sam2Segmentation(external / "sam2")
    crops = np.random.default_rng(2).integers(0, 256, (2, SIZE, SIZE, 3), dtype=np.uint8)
    rgb = crops[..., ::-1].astype(np.float64) * (1 / 255)
    ref = ((rgb - IMAGENET_DEFAULT_MEAN) / IMAGENET_DEFAULT_STD).transpose(0, 3, 1, 2)
    torch.testing.assert_close(model.preprocess(crops), torch.as_tensor(ref, dtype=torch.float32), rtol=0, atol=1e-5)


def test_the_prompts_are_the_person_and_hand_boxes_in_model_input_px(external):
    model = Sam2Segmentation(external / "sam2")
    body = _body()
    prompts = model.prompts(body, np.array([0, 2]))
    assert prompts.shape == (2, 3, 4)
    for j, i in enumerate((0, 2)):
        r = body.regions[i]
        sx, sy = SIZE / (r[2] - r[0]), SIZE / (r[3] - r[1])  # region edges → input edges -0.5..S-0.5

        def to_input(box, r=r, sx=sx, sy=sy):
            return np.array(
                [
                    (box[0] - r[0]) * sx - 0.5,
                    (box[1] - r[1]) * sy - 0.5,
                    (box[2] - r[0]) * sx - 0.5,
                    (box[3] - r[1]) * sy - 0.5,
                ]
            )

        kp = body.keypoints[i]
        np.testing.assert_allclose(prompts[j, 0], to_input(person_box(kp, r)))
        for k, (elbow, wrist) in enumerate(((L_ELBOW, L_WRIST), (R_ELBOW, R_WRIST))):
            if i == 2 and k == 1:
                assert np.isnan(prompts[j, 2]).all()  # no right wrist
                continue
            fore = kp[wrist, :2] - kp[elbow, :2]
            centre, half = kp[wrist, :2] + 0.3 * fore, HAND_RADIUS * np.linalg.norm(fore)
            np.testing.assert_allclose(prompts[j, 1 + k], to_input(np.r_[centre - half, centre + half]))


def test_the_person_box_is_the_keypoints_extent_grown_and_clipped():
    kp = np.full((17, 3), np.nan)
    kp[0, :2], kp[15, :2] = [50.0, 20.0], [70.0, 120.0]
    np.testing.assert_allclose(person_box(kp, np.array([0.0, 0.0, 200.0, 200.0]), 0.1), [48.0, 10.0, 72.0, 130.0])
    np.testing.assert_allclose(person_box(kp, np.array([49.0, 15.0, 200.0, 125.0]), 0.1), [49.0, 15.0, 72.0, 125.0])
    kp[15] = np.nan  # one keypoint: no extent, the whole region
    np.testing.assert_allclose(person_box(kp, np.array([1.0, 2.0, 3.0, 4.0])), [1.0, 2.0, 3.0, 4.0])
    assert np.isnan(hand_boxes(kp, HAND_RADIUS)).all()


def test_sam2_classes_against_a_loop_over_the_cells():
    rng = np.random.default_rng(3)
    h, w, S = 16, 12, 64
    logits = rng.normal(size=(3, h, w))
    boxes = np.array([[0, 0, 63, 63], [5.0, 10.0, 40.0, 50.0], [20.0, 30.0, 60.0, 63.0]])
    for present in ([True, True, True], [True, False, True], [False, True, True]):
        seg = sam2_classes(logits, np.array(present), boxes, S)
        for v in range(h):
            for u in range(w):
                x, y = (u + 0.5) * S / w - 0.5, (v + 0.5) * S / h - 0.5  # the cell's centre, input px
                hands = [
                    present[k]
                    and logits[k, v, u] > 0
                    and boxes[k, 0] <= x <= boxes[k, 2]
                    and boxes[k, 1] <= y <= boxes[k, 3]
                    for k in (1, 2)
                ]
                if hands[0] and hands[1]:
                    want = "left_hand" if logits[1, v, u] >= logits[2, v, u] else "right_hand"
                elif hands[0] or hands[1]:
                    want = "left_hand" if hands[0] else "right_hand"
                else:
                    want = "body" if present[0] and logits[0, v, u] > 0 else "background"
                assert SEG_CLASSES[seg[v, u]] == want, (present, u, v)


class _BoxOracleSam2:
    """Stands in for ``Sam2Model``: each prompt's mask logit is +1 inside the box it was given
    (-1 outside), at SAM 2's low resolution (input / 4), every object present."""

    def __init__(self, size: int):
        self.size, self.calls = size, []

    def __call__(self, pixel_values, input_boxes, multimask_output):
        assert multimask_output is False and pixel_values.shape[1:] == (3, self.size, self.size)
        self.calls.append(input_boxes.clone())
        n, k = input_boxes.shape[:2]
        c = (torch.arange(self.size // 4) + 0.5) * 4 - 0.5  # low-res cell centres, input px
        x, y = c.view(1, 1, 1, -1), c.view(1, 1, -1, 1)
        b = input_boxes[..., None, None]
        inside = (x >= b[:, :, 0]) & (x <= b[:, :, 2]) & (y >= b[:, :, 1]) & (y <= b[:, :, 3])
        logits = torch.where(inside, 1.0, -1.0)[:, :, None]

        class Out:
            pred_masks = logits
            object_score_logits = torch.ones(n, k, 1)

        return Out()


def _near_an_edge(x: float, y: float, box: np.ndarray, mx: float, my: float) -> bool:
    return min(abs(x - box[0]), abs(x - box[2])) < mx or min(abs(y - box[1]), abs(y - box[3])) < my


def test_the_masks_land_in_the_persons_seg_grid_and_a_missing_hand_is_dropped(external):
    model = Sam2Segmentation(external / "sam2")
    model.model = _BoxOracleSam2(SIZE)
    body = _body()
    frames = np.zeros((3, 120, 160, 3), np.uint8)
    seg = model(frames, body)
    assert len(model.model.calls) == 1 and model.model.calls[0].shape == (2, 3, 4)  # persons 0 and 2, one batch
    prompts = model.prompts(body, np.array([0, 2]))
    for j, i in enumerate((0, 2)):
        h, w = seg.shape[1:]
        region = body.regions[i]
        for v in range(h):
            for u in range(w):
                # the cell's centre in image px, then in input px: which boxes hold it
                xy = bm.crop_to_image(region, (h, w), np.array([u, v], float))
                x, y = bm.image_to_crop(region, (SIZE, SIZE), xy)
                inside = [np.isfinite(b).all() and b[0] <= x <= b[2] and b[1] <= y <= b[3] for b in prompts[j]]
                if any(
                    _near_an_edge(x, y, b, SIZE / w / 2 + 4, SIZE / h / 2 + 4)
                    for b in prompts[j]
                    if np.isfinite(b).all()
                ):
                    continue  # the cell's pooled low-res logits straddle a box edge: either class is right
                want = (
                    "left_hand" if inside[1] else "right_hand" if inside[2] else "body" if inside[0] else "background"
                )
                assert SEG_CLASSES[seg[i, v, u]] == want, (i, u, v)
    assert not (seg[2] == SEG_CLASSES.index("right_hand")).any()  # no right wrist: no right hand


def test_a_sam2_backend_refuses_what_is_not_sam2(external, tmp_path):
    with pytest.raises(backends.BackendUnavailable) as err:
        backends.load_backend("segmentation", "sam2", tmp_path, external=tmp_path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("segmentation backend 'sam2':")
    assert str(tmp_path / "sam2" / "config.json") in msg
    bad = tmp_path / "bad"
    transformers.ViTModel(
        transformers.ViTConfig(hidden_size=8, num_hidden_layers=1, num_attention_heads=2)
    ).save_pretrained(bad / "sam2")
    with pytest.raises(FileFieldError, match=r"config\.json.*model_type 'vit': expected 'sam2'"):
        backends.load_backend("segmentation", "sam2", tmp_path, external=bad)


def test_sam2_runs_at_a_chosen_input_size_with_the_same_weights(external, tmp_path):
    half = backends.load_backend("segmentation", "sam2", tmp_path, external=external, input_size=SIZE // 2)
    full = backends.load_backend("segmentation", "sam2", tmp_path, external=external)
    assert half.input_size == SIZE // 2
    for (name, a), (_, b) in zip(half.model.state_dict().items(), full.model.state_dict().items(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=name)
    frames = np.random.default_rng(4).integers(0, 256, (3, 120, 160, 3), dtype=np.uint8)
    body = _body()
    seg = half(frames, body)
    assert seg.shape == body.seg.shape and not seg[1].any()
    out = half.model(
        pixel_values=torch.zeros(1, 3, SIZE // 2, SIZE // 2), input_boxes=torch.tensor([[[1.0, 1.0, 30.0, 30.0]]])
    )
    assert out.pred_masks.shape[-2:] == (SIZE // 8, SIZE // 8)  # a quarter of the input, as at full size
    with pytest.raises(ValueError, match="multiple of 32"):
        backends.load_backend("segmentation", "sam2", tmp_path, external=external, input_size=100)
