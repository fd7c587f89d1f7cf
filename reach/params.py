"""``params.yaml`` → frozen, typed, validated configuration, read once at the CLI edge.

Every section of ``params.yaml`` is described by a frozen dataclass below. A field's type
annotation is its schema; bounds live in the field's metadata (``ge``/``le``/``gt``/``lt``,
``choices``). :func:`load_params` rejects unknown keys, wrong types and out-of-range values with a
one-line :class:`ParamsError` naming the dotted key, e.g.
``params.yaml: synth.fps: expected a number >= 1, got 0``.

``params.yaml`` stays plain YAML (no interpolation) so that ``dvc exp run -S key=value`` can
rewrite it. A profile (``profiles/*.yaml``) is a set of whole sections of the same schema:
:func:`apply_profile` replaces each section the profile names, and every section a profile
names must state every one of its keys (:func:`check_profile`), so no value of ``params.yaml``
survives inside a section the profile owns. Sections the profile does not name are kept.
``reach params`` exposes it.
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypeVar, cast

import yaml

from reach import variants as VARIANTS
from reach.io.identifiers import RULE as IDENTIFIER_RULE
from reach.io.identifiers import is_identifier

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

_D = TypeVar("_D", bound="DataclassInstance")


class ParamsError(ValueError):
    """A params file has an unknown key, a wrong type or an out-of-range value."""


def _bounded(default: Any, **bounds: Any) -> Any:
    return field(default=default, metadata=bounds)


def _tuple(default: tuple[Any, ...], **bounds: Any) -> Any:
    return field(default_factory=lambda: default, metadata=bounds)


@dataclass(frozen=True)
class BaseParams:
    """Settings shared by every stage."""

    seed: int = _bounded(0, ge=0)


@dataclass(frozen=True)
class SynthParams:
    """The synthetic twin of the REACH capture (``reach synth``).

    ``rooms``: room names (``living_a``, ``living_b``); ``n_subjects`` × ``takes_per_subject``
    takes of ``activities_per_take`` activities lasting ``duration_s`` (s) between a strobe
    lead-in and lead-out of ``strobe_lead_s`` (s) each; cameras record at ``fps`` (Hz):
    ``n_room_cameras`` of the room's 16 mounts at ``room_width`` × ``room_height`` px, and two
    chest fisheyes of ``chest_size``² px and ``chest_fov_deg``. Each camera's clock starts up to
    ``max_start_offset_s`` (s) early, drifts by up to ``max_drift_ppm``, and drops (duplicates)
    each frame with probability ``drop_rate``; ``noise_sigma`` is the sensor noise (fraction of
    full scale). ``window``: which stretch of the scripted activities a take records — ``active``
    the one with the most finger motion (grasps forming and releasing), ``start`` their
    beginning (:func:`reach.synth.activities.simulate_take`); the capture protocol has the
    participant face the room for the strobe: where the activity allows, an ``active`` window is
    one in which a chest camera sees at least ``markers_at_strobe`` ceiling markers through one
    strobe burst (by geometry: :func:`reach.synth.rooms.markers_in_view`; 0 lifts it), so that
    every take's chest cameras can be placed in the world. ``hand_poses``: ``task`` the
    fingers the scripts give (the twin), ``broad`` a new articulation every 0.15–0.4 s from the
    whole repertoire and joint-limit box on the same body and wrists (the perception corpus,
    :mod:`reach.synth.hand_prior`). ``hands``: the hands' surface — ``capsules`` one tapered
    capsule per bone (:func:`reach.synth.assemble.hand_primitives`), ``mesh`` the hand model's
    own skinned mesh, smooth-shaded, with a paler palm and nails
    (:func:`reach.synth.assemble.hand_mesh_primitives`).
    """

    rooms: tuple[str, ...] = _tuple(("living_a", "living_b"), min_len=1, ident=True)
    n_subjects: int = _bounded(20, ge=1, le=200)
    takes_per_subject: int = _bounded(1, ge=1, le=20)
    activities_per_take: int = _bounded(3, ge=1, le=12)
    duration_s: float = _bounded(2.0, gt=0.0, le=3600.0)
    fps: float = _bounded(15.0, ge=1.0, le=240.0)
    n_room_cameras: int = _bounded(4, ge=1, le=16)
    room_width: int = _bounded(2080, ge=32, le=8192)
    room_height: int = _bounded(1560, ge=24, le=8192)
    chest_size: int = _bounded(384, ge=32, le=4096)
    chest_fov_deg: float = _bounded(175.0, ge=90.0, le=200.0)
    noise_sigma: float = _bounded(0.01, ge=0.0, le=0.5)
    max_start_offset_s: float = _bounded(0.5, ge=0.0, le=60.0)
    max_drift_ppm: float = _bounded(50.0, ge=0.0, le=1000.0)
    drop_rate: float = _bounded(0.002, ge=0.0, le=0.2)
    strobe_lead_s: float = _bounded(0.8, gt=0.0, le=60.0)
    window: Literal["start", "active"] = "active"
    markers_at_strobe: int = _bounded(3, ge=0, le=1000)
    hand_poses: Literal["task", "broad"] = "task"
    hands: Literal["capsules", "mesh"] = "capsules"


@dataclass(frozen=True)
class SynthArcticParams:
    """The ARCTIC-layout twin (``reach synth-arctic``): close-range views of hands with a box."""

    n_subjects: int = _bounded(2, ge=1, le=20)
    seqs_per_subject: int = _bounded(2, ge=1, le=20)
    n_frames: int = _bounded(44, ge=2, le=10000)
    width: int = _bounded(320, ge=32, le=4096)
    height: int = _bounded(240, ge=24, le=4096)


@dataclass(frozen=True)
class SplitParams:
    """Subject split (:func:`reach.split.assign_splits`): ``n_val`` validation and ``n_test``
    test subjects, the rest training (paper: 40/5/5). ``method``: ``random`` draws them from
    ``base.seed`` (the paper: "randomly split"); ``last`` takes the last ``n_test`` subjects by
    id for test and the ``n_val`` before them for validation (the demo: the twin's subjects
    alternate between its two rooms, so consecutive subjects put both rooms in every split)."""

    n_val: int = _bounded(3, ge=0, le=1000)
    n_test: int = _bounded(3, ge=0, le=1000)
    method: Literal["last", "random"] = "last"


@dataclass(frozen=True)
class PerceptionParams:
    """The perception backends the pipeline runs, frozen (:mod:`reach.perception.backends`).

    ``weights``: the directory of the pretrained checkpoints (``reach pretrain``; the repository
    ships ``models/perception``, see its model cards). ``body`` / ``body_features`` /
    ``segmentation`` / ``hand_detector`` / ``hand_regressor``: backend names per role (``reach``
    the pretrained models, ``body`` the body backend's own segmentation; ``mediapipe`` needs the
    optional extra; ``vitpose``, ``onnx``, ``resnet``, ``sam2`` and ``hamer``
    official weights you supply). ``external``: the directory of the official weights a user
    supplies (``reach backends`` lists what goes where).
    """

    weights: str = "models/perception"
    body: Literal["reach", "mediapipe", "vitpose", "onnx"] = "reach"
    body_features: Literal["reach", "resnet"] = "reach"
    segmentation: Literal["body", "mediapipe", "sam2"] = "body"
    hand_detector: Literal["reach", "mediapipe"] = "reach"
    hand_regressor: Literal["reach", "hamer"] = "reach"
    external: str = "weights"


@dataclass(frozen=True)
class PretrainParams:
    """``reach pretrain-corpus`` and ``reach pretrain`` (``pretrain/dvc.yaml``): the perception
    models' own training corpus and their training, the analogue of the released weights the
    paper downloads.

    The corpus is the twin's renderer at ``corpus`` settings drawn from ``seed`` (people, their
    motion, the rooms' furniture jitter, cameras and markers), which the twin (``base.seed``) must
    not share; its last ``n_val`` people by id are held out for the model cards' metrics.
    Training draws every ``sample_stride``-th frame of the other people; ``*_steps`` are AdamW
    steps of ``batch`` samples at peak learning rate ``lr`` (one-cycle; the hand regressor:
    ``hand_regressor_batch``, ``hand_regressor_lr``, warm-up + cosine, its network
    ``hand_regressor_backbone``: :class:`reach.perception.hand_regressor.HandRegressorConfig`); ``hand_feature_dim`` is
    the width of the hand feature the tokens use (paper: 1024); ``threads``: torch CPU threads.
    ``hand_detector_widths`` (the chest hand detector's encoder channels at strides 2, 4, 8, 16)
    and ``hand_detector_input`` (its square input, px, of the chest frame; a multiple of 16):
    ``bench/hand_detector_variants.py`` measures which it needs. ``person_detector_input``: the
    room-view person detector's input (h, w px) that each room frame is resized to. ``scale``: input sizes and widths — ``demo`` (96×72 person crops, 64² hand crops, small
    networks) or ``paper`` (ViTPose's 256×192 person crops with a 256-channel ResNet-layer-3-wide
    body feature map, HaMeR's 256² hand crops into a ViT of HaMeR's MANO-head size):
    :func:`reach.perception.run.pretrain_settings`.
    """

    seed: int = _bounded(1000, ge=0)
    corpus: SynthParams = field(default_factory=lambda: SynthParams(n_subjects=96, duration_s=1.5))
    n_val: int = _bounded(8, ge=1, le=1000)
    scale: Literal["demo", "paper"] = "demo"
    sample_stride: int = _bounded(1, ge=1, le=100)
    person_detector_steps: int = _bounded(400, ge=1, le=1_000_000)
    body_steps: int = _bounded(1800, ge=1, le=1_000_000)
    hand_detector_steps: int = _bounded(600, ge=1, le=1_000_000)
    hand_detector_widths: tuple[int, ...] = _tuple((8, 16, 24, 32), min_len=4, ge=1, le=1024)
    hand_detector_input: int = _bounded(192, ge=32, le=2048)
    person_detector_input: tuple[int, ...] = _tuple((90, 120), min_len=2, ge=16, le=4096)
    hand_regressor_steps: int = _bounded(150, ge=1, le=1_000_000)
    batch: int = _bounded(16, ge=1, le=4096)
    lr: float = _bounded(1e-2, gt=0.0, le=1.0)
    hand_regressor_batch: int = _bounded(64, ge=1, le=4096)
    hand_regressor_lr: float = _bounded(1e-3, gt=0.0, le=1.0)
    hand_regressor_backbone: Literal["vit", "cnn"] = "vit"
    hand_feature_dim: int = _bounded(256, ge=8, le=4096)
    threads: int = _bounded(2, ge=1, le=256)

    def __post_init__(self) -> None:
        if len(self.hand_detector_widths) != 4:
            raise ParamsError(
                f"pretrain.hand_detector_widths: expected 4 channel counts (strides 2, 4, 8, 16), "
                f"got {list(self.hand_detector_widths)}"
            )
        if len(self.person_detector_input) != 2:
            raise ParamsError(
                f"pretrain.person_detector_input: expected [height, width] px, got {list(self.person_detector_input)}"
            )
        if self.hand_detector_input % 16:
            raise ParamsError(
                f"pretrain.hand_detector_input: expected a multiple of 16, got {self.hand_detector_input}"
            )


@dataclass(frozen=True)
class Body2dParams:
    """``reach body2d``: every ``frame_stride``-th frame of every room video; a person counts as
    found where the detector's score reaches ``person_score_min``."""

    frame_stride: int = _bounded(1, ge=1, le=1000)
    person_score_min: float = _bounded(0.3, ge=0.0, le=1.0)


@dataclass(frozen=True)
class SyncParams:
    """``reach sync`` (:mod:`reach.annotate.sync`): takes processed in parallel (``workers``) and
    the flash/duplicate detector's thresholds (defaults fit the twin and real strobes alike).

    ``min_rise``: lowest relative brightening of a row that counts as lit (0.15 = 15 %);
    ``min_peak``: a flash band must brighten some row by at least this much; ``noise_k``: the
    lit threshold is at least this many robust standard deviations of the per-row brightness
    ratio; ``baseline_frames``: window (frames, odd) of the running per-row median baseline;
    ``dup_level``: gray-level change (0-255) counted as a changed pixel by the duplicate test;
    ``dup_ratio``: a frame is a duplicate if it changes fewer than this times the pixels its
    neighbours change, ``dup_min_motion_px``: … and the neighbours change at least this many
    pixels; ``outlier_ms``: edges whose least-squares residual exceeds this (ms) are rejected;
    ``match_tol``: tolerance of flash spacing and cross-camera matching, as a fraction of the
    strobe's flash period; ``max_drift_ppm``: largest plausible clock-rate difference |A − 1|.
    """

    workers: int = _bounded(2, ge=1, le=64)
    min_rise: float = _bounded(0.15, gt=0.0, lt=10.0)
    min_peak: float = _bounded(0.5, gt=0.0, lt=100.0)
    noise_k: float = _bounded(6.0, ge=0.0, le=100.0)
    baseline_frames: int = _bounded(15, ge=3, le=999, odd=True)
    dup_level: int = _bounded(16, ge=0, lt=255)
    dup_ratio: float = _bounded(0.01, ge=0.0, lt=1.0)
    dup_min_motion_px: int = _bounded(50, ge=1, le=10**8)
    outlier_ms: float = _bounded(0.5, gt=0.0, le=1000.0)
    match_tol: float = _bounded(0.25, gt=0.0, lt=0.5)
    max_drift_ppm: float = _bounded(1000.0, gt=0.0, le=1e5)


@dataclass(frozen=True)
class ChestPoseParams:
    """``reach chest-pose`` (:mod:`reach.annotate.chest_pose`): takes in parallel (``workers``).

    Markers: ``upsample`` view pixels per raw pixel in the virtual re-read views;
    ``max_marker_err_deg`` marker outlier threshold (RMS corner angle) in PnP and alignment;
    ``min_pnp_markers`` markers needed for a ``pnp`` frame and for a frame to seed the alignment.
    SfM: ``keyframe_stride``; ``max_features`` SIFT features per keyframe; ``overlap`` sequential
    matching neighbours; ``init_min_tri_angle_deg`` of the initial pair; ``lens_margin_deg``
    features closer than this to the lens' edge are masked out; ``seed`` for RANSAC/mapping;
    ``densify_missing``: when keyframes stay unregistered, map again with every frame within one
    stride of them (kept if it registers more keyframes). ``track_frames``: every other frame is
    localised in the map (PnP on its matches to the keyframes' 3D points) instead of interpolated.
    Alignment: ``min_align_frames`` frames with a marker pose needed to align a model;
    ``max_model_disagreement_m`` a model whose aligned centres differ from the marker PnP
    centres by more than this (median) is rejected.
    Pose graph (``pose_graph``): after the rigid alignment, every keyframe pose is refined against
    the marker corner rays (``ray_sigma_deg``) while consecutive keyframes keep the SfM relative
    motion (``graph_rot_sigma_deg``, ``graph_trans_sigma_m`` per keyframe step); False keeps the
    paper's rigid alignment only.
    Fusion: ``max_interp_gap`` largest gap (frames) bridged by interpolation. ``rig_fill``: frames
    still unposed take the other chest camera's pose through the calibrated rig, on the sync time
    base (:func:`reach.annotate.chest_pose.fill_from_rig`).
    """

    workers: int = _bounded(2, ge=1, le=64)
    upsample: float = _bounded(4.0, ge=1.0, le=16.0)
    max_marker_err_deg: float = _bounded(1.0, gt=0.0, le=20.0)
    min_pnp_markers: int = _bounded(2, ge=1, le=50)
    keyframe_stride: int = _bounded(3, ge=1, le=100)
    max_features: int = _bounded(1024, ge=64, le=65536)
    overlap: int = _bounded(5, ge=1, le=100)
    init_min_tri_angle_deg: float = _bounded(8.0, ge=0.1, le=60.0)
    lens_margin_deg: float = _bounded(2.0, ge=0.0, le=45.0)
    seed: int = _bounded(0, ge=0)
    densify_missing: bool = True
    track_frames: bool = True
    min_align_frames: int = _bounded(5, ge=2, le=100000)
    max_model_disagreement_m: float = _bounded(0.15, gt=0.0, le=100.0)
    pose_graph: bool = True
    ray_sigma_deg: float = _bounded(0.2, gt=0.0, le=10.0)
    graph_rot_sigma_deg: float = _bounded(0.1, gt=0.0, le=10.0)
    graph_trans_sigma_m: float = _bounded(0.003, gt=0.0, le=1.0)
    max_interp_gap: int = _bounded(8, ge=1, le=100000)
    rig_fill: bool = True


@dataclass(frozen=True)
class TriangulateParams:
    """``reach triangulate``: ``method`` (``consensus`` or the paper's pairwise rule) written as
    the joints (both are kept); ``tau_m`` pair agreement and ``accept_m`` acceptance (m);
    ``conf_min`` lowest 2D keypoint confidence used; ``min_views`` cameras an accepted joint is
    triangulated from (2 views cannot outvote a wrong detection); ``rolling_shutter``: time keypoints by
    their row (real sensors; the twin renders each frame's geometry at one instant);
    ``resolve_sides``: per frame, mirror the views whose detector named left and right the other
    way round (:func:`reach.geometry.robust_triangulation.mirrored_views`), then keep the skeleton
    whose nose is in front (:func:`reach.body.coco.facing`)."""

    method: Literal["consensus", "paper"] = "consensus"
    tau_m: float = _bounded(0.15, gt=0.0, le=2.0)
    accept_m: float = _bounded(0.10, gt=0.0, le=2.0)
    conf_min: float = _bounded(0.3, ge=0.0, le=1.0)
    min_views: int = _bounded(3, ge=2, le=64)
    rolling_shutter: bool = False
    resolve_sides: bool = True


@dataclass(frozen=True)
class AnnotateParams:
    """``reach annotate-hands``: detector ``score_min`` for a hand to count as seen, ``box_scale``
    FoV factor of the virtual crop over the box's longer side (paper: 1, the box as detected;
    the demo's 1.25 keeps the fingertips of a loose box in the crop) — the hand regressor is
    trained on crops of the same factor (``reach pretrain`` reads it too);
    ``neighbour_weight`` of the ±1 frame estimates in the fusion (0: each frame's own);
    ``batch`` frames per detector batch; the hand keypoint's division of the forearm is chosen
    among ``ratios`` (0 elbow, 1 wrist) on ``ratio_frames`` frames per take and side;
    ``max_marker_gap_s``: chest frames posed farther (s) from a marker-posed frame are not used
    (the pose confidence ``marker_gap_s`` of ``reach chest-pose``; the SfM drifts between them)."""

    score_min: float = _bounded(0.3, ge=0.0, le=1.0)
    box_scale: float = _bounded(1.25, gt=0.1, le=4.0)
    neighbour_weight: float = _bounded(0.5, ge=0.0, le=1.0)
    batch: int = _bounded(32, ge=1, le=4096)
    ratios: tuple[float, ...] = _tuple(
        (0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0), min_len=1, ge=0.0, le=1.0
    )
    ratio_frames: int = _bounded(24, ge=1, le=100000)
    max_marker_gap_s: float = _bounded(0.5, gt=0.0, le=1e9)


@dataclass(frozen=True)
class AnnotationAccuracyParams:
    """``reach annotation-accuracy``: the paper's manual protocol on ``n_manual`` random frames,
    with ``click_noise_px`` of noise (px of an image ``click_reference_width_px`` wide, scaled to
    each camera) on the truth's 2D projections in views where at least ``clear_px`` hand pixels
    are visible."""

    n_manual: int = _bounded(100, ge=1, le=100000)
    click_noise_px: float = _bounded(2.0, ge=0.0, le=50.0)
    click_reference_width_px: int = _bounded(2704, ge=1, le=100000)
    clear_px: int = _bounded(30, ge=0, le=100000)


@dataclass(frozen=True)
class TokensParams:
    """``reach tokens``: every ``stride``-th reference frame (paper: 4 at 60 FPS → 15 FPS); the
    training ``labels`` (``annotations`` from ``reach annotate-hands``, or the twin's ``truth``
    to study label noise); ``conf_min`` keypoint confidence for the person's height and the
    hand crops; ``crop_px`` side of the stored hand crops (the baselines' image input);
    ``sides``: each view's left and right as the body backend named them (``detected``) or
    agreed across the room views and told apart by the head's facing (``room``,
    :func:`reach.body.sides.room_sides`; also in ``reach infer``); ``threads``: torch
    CPU threads."""

    stride: int = _bounded(1, ge=1, le=1000)
    labels: Literal["annotations", "truth"] = "annotations"
    sides: Literal["detected", "room"] = "room"
    conf_min: float = _bounded(0.3, ge=0.0, le=1.0)
    crop_px: int = _bounded(64, ge=4, le=512)
    threads: int = _bounded(2, ge=1, le=256)


@dataclass(frozen=True)
class ReachNetParams:
    """REACH-Net's architecture (:class:`reach.models.reach_net.ReachNetConfig`; the input widths
    come from the tokens). Paper: Pose Encoder 6 × 8 heads × 256, encoder–decoder 6 layers × 4
    heads × 1024 (``profiles/paper.yaml``)."""

    pose_dim: int = _bounded(64, ge=8, le=4096)
    pose_layers: int = _bounded(2, ge=1, le=48)
    pose_heads: int = _bounded(4, ge=1, le=64)
    dim: int = _bounded(128, ge=8, le=8192)
    layers: int = _bounded(2, ge=1, le=48)
    heads: int = _bounded(4, ge=1, le=64)
    mlp_ratio: float = _bounded(2.0, gt=0.0, le=16.0)
    ray_freqs: int = _bounded(4, ge=1, le=16)
    dropout: float = _bounded(0.0, ge=0.0, lt=1.0)


@dataclass(frozen=True)
class StageParams:
    """One training stage: AdamW ``steps`` with ``cameras`` (N) views per sample, at learning rate
    ``lr`` (None: ``train.lr``)."""

    steps: int = _bounded(400, ge=1, le=10_000_000)
    cameras: int = _bounded(4, ge=1, le=16)
    lr: float | None = _bounded(None, gt=0.0, le=1.0)


@dataclass(frozen=True)
class LossParams:
    """The λ of the six losses (paper: all 1, ``C`` 0.1)."""

    R: float = _bounded(1.0, ge=0.0)
    T: float = _bounded(1.0, ge=0.0)
    beta: float = _bounded(1.0, ge=0.0)
    theta: float = _bounded(1.0, ge=0.0)
    J: float = _bounded(1.0, ge=0.0)
    C: float = _bounded(0.1, ge=0.0)


@dataclass(frozen=True)
class TrainParams:
    """``reach train --stage 1|2`` (:mod:`reach.training`): ``sequences`` temporal batches of
    ``frames`` frames per step (paper: 8 × 4), AdamW ``lr`` / ``weight_decay`` (paper: 2e-5 /
    1e-4 for both stages; the default params train under 2 % of the paper's steps with half its
    batch, so they use a larger rate, 3e-4 then 1e-4 in stage 2, stronger weight decay and dropout
    against overfitting), gradient clipping, validation and checkpoint intervals; ``s1`` / ``s2``
    the two stages (paper: N = 4, then 2; a stage's ``lr`` overrides ``lr``)."""

    sequences: int = _bounded(8, ge=1, le=4096)
    frames: int = _bounded(4, ge=1, le=256)
    lr: float = _bounded(3e-4, gt=0.0, le=1.0)
    weight_decay: float = _bounded(1e-4, ge=0.0, le=1.0)
    grad_clip: float = _bounded(1.0, gt=0.0)
    val_every: int = _bounded(100, ge=1)
    ckpt_every: int = _bounded(100, ge=1)
    threads: int = _bounded(2, ge=1, le=256)
    s1: StageParams = field(default_factory=lambda: StageParams(steps=400, cameras=4))
    s2: StageParams = field(default_factory=lambda: StageParams(steps=400, cameras=2))
    loss: LossParams = field(default_factory=LossParams)


@dataclass(frozen=True)
class AblationParams:
    """One ablation of REACH-Net (``reach train --ablation NAME``): the switches of
    :class:`reach.models.reach_net.ReachNetConfig` it turns off and, for the single-view variant,
    ``cameras`` (N in both stages; None: the stages' own)."""

    cameras: int | None = _bounded(None, ge=1, le=16)
    use_body: bool = True
    autoregressive: bool = True
    ray_after_first: bool = True


@dataclass(frozen=True)
class CrossRoomParams:
    """The cross-room experiment: REACH-Net trained (both stages) on ``train_room`` only and
    tested on ``test_room``'s test takes."""

    train_room: str = _bounded("living_a", ident=True)
    test_room: str = _bounded("living_b", ident=True)


@dataclass(frozen=True)
class BaselinesParams:
    """``reach baseline NAME``: the baselines train single-view for ``steps`` (None: as many
    as REACH-Net's stage 2, as the paper fine-tunes them) at AdamW rate ``lr``. The paper states
    no rate for the baselines: its profile fine-tunes them at REACH-Net's 2e-5; the demo's
    3e-4 is REACH-Net's demo stage-1 rate, since in the demo their heads start from scratch."""

    names: tuple[Literal[tuple(VARIANTS.BASELINES)], ...] = _tuple(tuple(VARIANTS.BASELINES), min_len=1)  # type: ignore[valid-type]
    steps: int | None = _bounded(None, ge=1, le=10_000_000)
    lr: float = _bounded(3e-4, gt=0.0, le=1.0)


@dataclass(frozen=True)
class EvaluateParams:
    """``reach evaluate``: multiview models see ``n_cameras`` cameras of each test take, those
    whose views hold the person most often (:func:`reach.evaluation.eval_cameras`; the paper says
    only that 2 to 4 of the 16 are used); per-clip means over ``clip_s`` windows feed the
    significance tests."""

    n_cameras: int = _bounded(2, ge=1, le=16)
    clip_s: float = _bounded(1.0, gt=0.0, le=3600.0)


@dataclass(frozen=True)
class ArcticParams:
    """``reach arctic``: REACH-Net's zero-shot evaluation on ARCTIC (:mod:`reach.arctic.zero_shot`).

    ``root``: the ARCTIC data root (``raw_seqs/``, ``meta/misc.json``, ``images/``; default the
    twin of ``reach synth-arctic``); ``views``: the allocentric views (1–8) REACH-Net sees, in
    order (the first is its reference camera; stage 2 is trained with N = 2); ``mano_dir``: a
    directory with MANO_LEFT.pkl / MANO_RIGHT.pkl for real ARCTIC, the model of its ground
    truth (None: the built-in hand of the twin's size; REACH-Net's predictions are posed with
    its labels' model, :func:`reach.body.hand_model.labels_hand_model`); ``trim_frames``: the images ARCTIC's splits drop at each end of a
    sequence (10, ``src/arctic/split.py``; only the frames between are evaluated);
    ``images``: the image folder read, ``images`` (full frames), ``cropped_images`` (ARCTIC's
    1000 × 1000 crops, which need ``processed_seqs/``) or ``auto`` (``images`` where the
    sequence has them, else ``cropped_images``)."""

    root: str = "pipeline/arctic"
    views: tuple[int, ...] = _tuple((1, 5), min_len=1)
    mano_dir: str | None = None
    trim_frames: int = _bounded(10, ge=0, le=100000)
    images: Literal["auto", "images", "cropped_images"] = "auto"

    def __post_init__(self) -> None:
        bad = [v for v in self.views if not 1 <= v <= 8]
        if bad:
            raise ParamsError(f"arctic.views: expected allocentric view ids 1..8, got {list(self.views)}")


@dataclass(frozen=True)
class Params:
    """The whole ``params.yaml``."""

    base: BaseParams = field(default_factory=BaseParams)
    synth: SynthParams = field(default_factory=SynthParams)
    synth_arctic: SynthArcticParams = field(default_factory=SynthArcticParams)
    split: SplitParams = field(default_factory=SplitParams)
    perception: PerceptionParams = field(default_factory=PerceptionParams)
    pretrain: PretrainParams = field(default_factory=PretrainParams)
    body2d: Body2dParams = field(default_factory=Body2dParams)
    sync: SyncParams = field(default_factory=SyncParams)
    chest_pose: ChestPoseParams = field(default_factory=ChestPoseParams)
    triangulate: TriangulateParams = field(default_factory=TriangulateParams)
    annotate: AnnotateParams = field(default_factory=AnnotateParams)
    annotation_accuracy: AnnotationAccuracyParams = field(default_factory=AnnotationAccuracyParams)
    tokens: TokensParams = field(default_factory=TokensParams)
    reach_net: ReachNetParams = field(default_factory=ReachNetParams)
    train: TrainParams = field(default_factory=TrainParams)
    evaluate: EvaluateParams = field(default_factory=EvaluateParams)
    ablations: dict[str, AblationParams] = field(
        default_factory=lambda: {
            "no_multiview": AblationParams(cameras=1),
            "no_body": AblationParams(use_body=False),
            "no_autoregressive": AblationParams(autoregressive=False),
            "no_ray_embedding": AblationParams(ray_after_first=False),
        }
    )
    baselines: BaselinesParams = field(default_factory=BaselinesParams)
    cross_room: CrossRoomParams = field(default_factory=CrossRoomParams)
    arctic: ArcticParams = field(default_factory=ArcticParams)


#: the sections that map names to entries (``ablations``) rather than keys to values
MAPPING_SECTIONS = frozenset(
    name for name, tp in typing.get_type_hints(Params).items() if typing.get_origin(tp) is dict
)


# --------------------------------------------------------------------------------------------
# Generic validation
# --------------------------------------------------------------------------------------------


def _describe(bounds: Mapping[str, Any]) -> str:
    words = {"ge": ">=", "gt": ">", "le": "<=", "lt": "<"}
    return " and ".join(f"{words[k]} {v}" for k, v in bounds.items() if k in words)


def _check_bounds(value: Any, bounds: Mapping[str, Any], key: str, src: str, kind: str) -> None:
    ok = (
        ("ge" not in bounds or value >= bounds["ge"])
        and ("gt" not in bounds or value > bounds["gt"])
        and ("le" not in bounds or value <= bounds["le"])
        and ("lt" not in bounds or value < bounds["lt"])
    )
    if not ok:
        raise ParamsError(f"{src}: {key}: expected {kind} {_describe(bounds)}, got {value!r}")


def _coerce(value: Any, tp: Any, bounds: Mapping[str, Any], key: str, src: str) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return _build(cast("type[DataclassInstance]", tp), value, key, src)  # an annotation: a class
    if origin is Literal:
        choices = typing.get_args(tp)
        if value not in choices:
            raise ParamsError(f"{src}: {key}: expected one of {list(choices)}, got {value!r}")
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _coerce(value, inner, bounds, key, src)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ParamsError(f"{src}: {key}: expected a list, got {value!r}")
        (inner, _ellipsis) = typing.get_args(tp)
        if len(value) < bounds.get("min_len", 0):
            raise ParamsError(f"{src}: {key}: expected at least {bounds['min_len']} item(s), got {len(value)}")
        items = tuple(
            _coerce(v, inner, {k: b for k, b in bounds.items() if k != "min_len"}, f"{key}[{i}]", src)
            for i, v in enumerate(value)
        )
        if len(set(items)) != len(items):
            raise ParamsError(f"{src}: {key}: items must be unique, got {list(value)}")
        return items
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ParamsError(f"{src}: {key}: expected a mapping, got {value!r}")
        _k, inner = typing.get_args(tp)
        bad = [k for k in value if not is_identifier(k)]
        if bad:  # the names become dvc stage names, paths and words of shell commands
            raise ParamsError(f"{src}: {key}: {bad[0]!r} is not a name ({IDENTIFIER_RULE})")
        return types.MappingProxyType({str(k): _coerce(v, inner, {}, f"{key}.{k}", src) for k, v in value.items()})
    if tp is bool:
        if not isinstance(value, bool):
            raise ParamsError(f"{src}: {key}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParamsError(f"{src}: {key}: expected an integer, got {value!r}")
        _check_bounds(value, bounds, key, src, "an integer")
        if bounds.get("odd") and value % 2 == 0:
            raise ParamsError(f"{src}: {key}: expected an odd integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamsError(f"{src}: {key}: expected a number, got {value!r}")
        if value != value or value in (float("inf"), float("-inf")):
            raise ParamsError(f"{src}: {key}: expected a finite number, got {value!r}")
        _check_bounds(float(value), bounds, key, src, "a number")
        return float(value)
    if tp is str:
        if not isinstance(value, str) or not value:
            raise ParamsError(f"{src}: {key}: expected a non-empty string, got {value!r}")
        if "choices" in bounds and value not in bounds["choices"]:
            raise ParamsError(f"{src}: {key}: expected one of {list(bounds['choices'])}, got {value!r}")
        if bounds.get("ident") and not is_identifier(value):
            raise ParamsError(f"{src}: {key}: {value!r} is not a name ({IDENTIFIER_RULE})")
        return value
    raise TypeError(f"unsupported params annotation {tp!r} at {key}")  # programming error


def _build(cls: type[_D], raw: Any, prefix: str, src: str) -> _D:
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        raise ParamsError(f"{src}: {prefix or 'top level'}: expected a mapping, got {raw!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(raw) - set(fields))
    if unknown:
        where = f"{prefix}." if prefix else ""
        raise ParamsError(f"{src}: {where}{unknown[0]}: unknown key (known: {', '.join(sorted(fields))})")
    values = {}
    for name, f in fields.items():
        if name in raw:
            key = f"{prefix}.{name}" if prefix else name
            values[name] = _coerce(raw[name], hints[name], f.metadata, key, src)
    return cls(**values)


def parse_params(raw: Any, src: str = "params.yaml") -> Params:
    """Validate a parsed params mapping. Missing keys take the dataclass defaults."""
    return _build(Params, raw, "", src)


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, which also reads YAML 1.2's exponent floats without a dot (``2e-05``):
    ``dvc exp run -S train.lr=2e-5`` writes them so, and YAML 1.1 would read a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*(\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789")
)


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a plain-YAML mapping, with errors that name the file."""
    path = Path(path)
    if not path.is_file():
        raise ParamsError(f"{path}: file not found")
    try:
        raw = yaml.load(path.read_text(), Loader=_Loader)  # a SafeLoader: no Python objects
    except yaml.YAMLError as exc:
        raise ParamsError(f"{path}: not valid YAML ({exc.__class__.__name__}: {str(exc).splitlines()[0]})") from None
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ParamsError(f"{path}: expected a mapping at the top level")
    return raw


def load_params(path: Path | str = "params.yaml") -> Params:
    """Read and validate ``params.yaml`` (once, at the CLI edge)."""
    path = Path(path)
    return parse_params(read_yaml(path), src=str(path))


def _missing_keys(cls: DataclassInstance | type[DataclassInstance], raw: Any, prefix: str = "") -> list[str]:
    """The dotted keys of dataclass ``cls`` that the mapping ``raw`` does not state, recursively
    through nested sections and the entries of mapping sections such as ``ablations``."""
    if not isinstance(raw, Mapping):
        return []  # a type error, reported by parse_params
    hints = typing.get_type_hints(cls)
    missing = []
    for f in dataclasses.fields(cls):
        key, tp = f"{prefix}{f.name}", hints[f.name]
        if f.name not in raw:
            missing.append(key)
        elif dataclasses.is_dataclass(tp):
            missing += _missing_keys(tp, raw[f.name], key + ".")
        elif typing.get_origin(tp) is dict and isinstance(raw[f.name], Mapping):
            entry = typing.get_args(tp)[1]
            for name, value in raw[f.name].items():
                missing += _missing_keys(entry, value, f"{key}.{name}.")
    return missing


def check_profile(profile: Mapping[str, Any], src: str) -> None:
    """Refuse (:class:`ParamsError`) a profile that names a section without stating every one of
    its keys: a profile owns whole sections, so that no value of ``params.yaml`` can survive in
    a section it names (the demo's stage-2 rate once outlived the paper profile's ``train.lr``)."""
    sections = sorted(f.name for f in dataclasses.fields(Params))
    unknown = sorted(set(profile) - set(sections))
    if unknown:
        raise ParamsError(f"{src}: {unknown[0]}: unknown key (known: {', '.join(sections)})")
    missing = [k for k in _missing_keys(Params, profile) if "." in k]  # keys of the sections it names
    if missing:
        section = missing[0].split(".")[0]
        mine = [k for k in missing if k.split(".")[0] == section]
        shown = ", ".join(mine[:6]) + (f" and {len(mine) - 6} more" if len(mine) > 6 else "")
        raise ParamsError(f"{src}: {section}: a profile states every key of each section it names; missing {shown}")


def apply_profile(base: Mapping[str, Any], profile: Mapping[str, Any], src: str = "profile") -> dict[str, Any]:
    """``base`` (a params mapping) with each section that ``profile`` names replaced whole.

    The profile is checked first (:func:`check_profile`); validate the result with
    :func:`parse_params`."""
    check_profile(profile, src)
    return {**base, **profile}


def to_plain(cfg: Any) -> Any:
    """A validated :class:`Params` (or any part of it) as plain YAML-ready values: dataclasses
    and mapping proxies become dicts, tuples lists — what :func:`parse_params` reads back."""
    if dataclasses.is_dataclass(cfg):
        return {f.name: to_plain(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    if isinstance(cfg, Mapping):
        return {str(k): to_plain(v) for k, v in cfg.items()}
    if isinstance(cfg, (tuple, list)):
        return [to_plain(v) for v in cfg]
    return cfg


def flatten(raw: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` → ``{"a.b": 1}`` — the key form of ``dvc exp run -S``."""
    flat: dict[str, Any] = {}
    for key, value in raw.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, dotted + "."))
        else:
            flat[dotted] = value
    return flat


# --------------------------------------------------------------------------------------------
# A stage's view of the params
# --------------------------------------------------------------------------------------------


class UndeclaredParamError(ParamsError):
    """A stage read a params key that it does not declare (its ``PARAMS``, which is its
    ``dvc.yaml`` ``params:`` list): dvc would not rerun it when that key changes."""


class ScopedParams:
    """A read-only view of a validated :class:`Params` (or a part of it) that lets a stage read
    only the dotted keys it declares, e.g. ``("base.seed", "train.s1", "reach_net")``.

    Reading a declared key, or anything below it, gives the real value; reading a key above a
    declared one (``cfg.train`` when only ``train.s1`` is declared) gives a narrower view;
    anything else raises :class:`UndeclaredParamError` naming the key and the stage. Mapping
    sections (``ablations``) are read with ``[name]`` and ``in``."""

    __slots__ = ("_keys", "_path", "_stage", "_value")

    def __init__(self, value: Any, keys: tuple[str, ...], stage: str, path: str = "") -> None:
        object.__setattr__(self, "_value", value)
        object.__setattr__(self, "_keys", keys)
        object.__setattr__(self, "_stage", stage)
        object.__setattr__(self, "_path", path)

    def _child(self, name: str, value: Any) -> Any:
        dotted = f"{self._path}.{name}" if self._path else name
        if any(dotted == k or dotted.startswith(k + ".") for k in self._keys):
            return value
        if any(k.startswith(dotted + ".") for k in self._keys):
            return ScopedParams(value, self._keys, self._stage, dotted)
        raise UndeclaredParamError(
            f"stage {self._stage} read params key {dotted!r}, which it does not declare "
            f"(its PARAMS and dvc.yaml params: {', '.join(self._keys)})"
        )

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return self._child(name, getattr(self._value, name))

    def __getitem__(self, name: str) -> Any:
        return self._child(name, self._value[name])

    def __contains__(self, name: object) -> bool:
        return name in self._value

    def __iter__(self) -> Any:
        return iter(self._value)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("params are read-only")

    def __repr__(self) -> str:
        return f"ScopedParams({self._stage}: {self._path or 'params'} limited to {', '.join(self._keys)})"


def scoped(cfg: Params, keys: tuple[str, ...], stage: str) -> Any:
    """``cfg`` as stage ``stage`` may read it: only ``keys`` (see :class:`ScopedParams`). Each key
    must name a section or a key of the schema (a typo here would hide a dependency)."""
    for key in keys:
        node: Any = cfg
        for part in key.split("."):
            if isinstance(node, Mapping) and part in node:
                node = node[part]
            elif dataclasses.is_dataclass(node) and part in {f.name for f in dataclasses.fields(node)}:
                node = getattr(node, part)
            elif isinstance(node, Mapping):
                have = ", ".join(map(str, node)) or "none"
                raise ParamsError(f"stage {stage}: params {key.rsplit('.', 1)[0]} has no entry {part!r} (have {have})")
            else:
                raise ParamsError(f"stage {stage} declares params key {key!r}, which is not in the params")
    return ScopedParams(cfg, keys, stage)
