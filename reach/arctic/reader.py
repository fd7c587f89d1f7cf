"""Reader of ARCTIC's on-disk layout (the real release, or the twin of ``reach synth-arctic``).

Layout (``root`` is ARCTIC's ``data/arctic_data/data`` or ``pipeline/arctic``), as ARCTIC documents
it (``docs/data/data_doc.md``, ``docs/data/README.md``) and its code reads it::

    raw_seqs/sNN/<seq>.mano.npy     a pickled dict ``{"right": {...}, "left": {...}}``, each with
                                    rot (T, 3), pose (T, 45), trans (T, 3), shape (T, 10) or (10,)
                                    (arrays or nested lists); ``fitting_err`` (T,) may be there
                                    too: REACH does not use it, and reads it in no form
    meta/misc.json                  per subject: world2cam (8 × 4 × 4), intris_mat (8 × 3 × 3),
                                    ioi_offset (int), image_size (9 × [w, h], whole numbers, as
                                    ints or floats); other keys ignored
    images/sNN/<seq>/<view>/<image:05d>.jpg   image = frame + ioi_offset; view 0 egocentric
                                    (not read here), views 1–8 allocentric, ``image_size`` px
    cropped_images/sNN/<seq>/<view>/<image:05d>.jpg   the same images cropped around ARCTIC's
                                    per-frame box, 1000 × 1000 px (``scripts_data/crop_images.py``);
                                    their intrinsics need that box, from processed_seqs
    processed_seqs/sNN/<seq>.npy    optional: ARCTIC's preprocessed sequence
                                    (``scripts_data/process_seqs.py``), of which REACH reads
                                    ``cam_coord.{is_valid, left_valid, right_valid}`` (T × 9
                                    views, 0/1) and ``bbox`` (T × 9 × [cx, cy, scale])

Which images are read (:func:`image_source`, ``arctic.images``): ``images/`` or
``cropped_images/`` when named; ``auto`` takes ``images/`` where the sequence has every asked
view there (full resolution, fixed intrinsics), else ``cropped_images/``.

How the masks, the trimmed frames and the cropped intrinsics enter the evaluation:
:mod:`reach.arctic.protocol`.

Conventions (ARCTIC's): ``pose`` is MANO θ relative to the hands mean (ARCTIC's layers use
``flat_hand_mean=False``), ``rot`` the world orientation (axis-angle), ``trans`` MANO's
translation (added to every joint), metres; ``world2cam`` is ``cam_from_world`` (x_cam =
R x_world + t); joints are MANO's 16 + 5 tips, which is the canonical 21 order of
:mod:`reach.body.joints`. The conversion to the flat-hand-mean θ that REACH's labels and
models use happens in one place, :func:`gt_labels` (``θ_flat = θ + hands_mean``).

``.mano.npy`` and processed ``.npy`` files are pickles (``np.load(path, allow_pickle=True).item()``
is how ARCTIC reads them). They are read here with the same result but through the restricted
unpickler of :mod:`reach.body.mano`, which resolves numpy's array reconstruction and nothing
else, so a foreign file cannot run code.

Every problem with a file raises :class:`reach.io.errors.CaptureError` naming the file (and the
field inside it), so the CLI prints one line and exits 1.
"""

from __future__ import annotations

import pickle
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from reach.arctic.protocol import CROP_PX, crop_intrinsics
from reach.body.hand import HandLayer, HandModelData
from reach.body.hand_model import HandModel
from reach.body.joints import to_flat
from reach.io.capture import read_json
from reach.io.errors import CaptureError

__all__ = [
    "SIDES",
    "ALLOCENTRIC_VIEWS",
    "MISC_FILE",
    "IMAGE_DIRS",
    "ArcticSubject",
    "ArcticProcessed",
    "misc_path",
    "read_misc",
    "list_sequences",
    "mano_path",
    "read_mano",
    "processed_path",
    "read_processed",
    "image_source",
    "image_path",
    "read_frames",
    "arctic_cameras",
    "crop_cameras",
    "hand_models",
    "gt_labels",
    "gt_joints",
]

SIDES = ("left", "right")
"""hand order of every array here (REACH's: 0 left, 1 right)."""
ALLOCENTRIC_VIEWS = tuple(range(1, 9))
IMAGE_DIRS = ("images", "cropped_images")
"""the two image folders of ARCTIC's release: full frames, and the 1000 × 1000 crops."""
MISC_FILE = Path("meta") / "misc.json"
ROTATION_TOL = 1e-4
"""max |R^T R - I| accepted for the rotation of a world2cam (ARCTIC stores float32-rounded ones)."""
_N_ALLO = len(ALLOCENTRIC_VIEWS)
_MANO_FIELDS = {"rot": 3, "pose": 45, "trans": 3, "shape": 10}


# --------------------------------------------------------------------------------------------
# meta/misc.json


@dataclass(frozen=True, eq=False)
class ArcticSubject:
    """One subject's cameras from ``meta/misc.json``.

    Attributes:
        world2cam: ``(8, 4, 4)`` cam_from_world of the allocentric views 1–8 (metres).
        K: ``(8, 3, 3)`` their intrinsics (px; ``intris_mat`` in the file).
        ioi_offset: image index = frame + ``ioi_offset``.
        image_size: ``[w, h]`` per view 0–8 (index = view id; view 0 egocentric).
    """

    world2cam: np.ndarray
    K: np.ndarray
    ioi_offset: int
    image_size: list[list[int]]

    def size(self, view: int) -> tuple[int, int]:
        """``(width, height)`` px of allocentric ``view`` (1–8)."""
        _check_view(view)
        w, h = self.image_size[view]
        return int(w), int(h)


def _check_view(view: int) -> None:
    if isinstance(view, bool) or not isinstance(view, (int, np.integer)) or int(view) not in ALLOCENTRIC_VIEWS:
        raise ValueError(f"view: expected an allocentric view id 1–8, got {view!r}")


def misc_path(root: str | PathLike[str]) -> Path:
    return Path(root) / MISC_FILE


def _matrices(value: Any, path: Path, field: str, shape: tuple[int, ...]) -> np.ndarray:
    def numbers(v: Any) -> bool:
        if isinstance(v, list):
            return all(numbers(x) for x in v)
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if not isinstance(value, list) or not numbers(value):
        raise CaptureError(path, f"expected nested lists of numbers of shape {shape}", field)
    try:
        arr = np.array(value, dtype=np.float64)
    except ValueError:
        raise CaptureError(path, f"expected shape {shape}, got a ragged nested list", field) from None
    if arr.shape != shape:
        raise CaptureError(path, f"expected shape {shape}, got {arr.shape}", field)
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise CaptureError(path, f"contains non-finite values (NaN or inf), first at index {bad}", field)
    return arr


def _subject(sid: str, d: Any, path: Path) -> ArcticSubject:
    if not isinstance(d, Mapping):
        raise CaptureError(path, f"expected a JSON object, got {type(d).__name__}", sid)
    for key in ("world2cam", "intris_mat", "ioi_offset", "image_size"):
        if key not in d:
            raise CaptureError(path, "missing required field", f"{sid}.{key}")
    w2c = _matrices(d["world2cam"], path, f"{sid}.world2cam", (_N_ALLO, 4, 4))
    for v in range(_N_ALLO):
        f = f"{sid}.world2cam[{v}]"
        if not np.allclose(w2c[v, 3], [0, 0, 0, 1], atol=1e-6):
            raise CaptureError(path, f"last row must be [0, 0, 0, 1], got {w2c[v, 3].tolist()}", f)
        R = w2c[v, :3, :3]
        err = float(np.abs(R.T @ R - np.eye(3)).max())
        if err > ROTATION_TOL or np.linalg.det(R) < 0:
            raise CaptureError(
                path, f"rotation part is not a rotation (max |R^T R - I| = {err:.3g}, det = {np.linalg.det(R):.4f})", f
            )
    K = _matrices(d["intris_mat"], path, f"{sid}.intris_mat", (_N_ALLO, 3, 3))
    for v in range(_N_ALLO):
        k = K[v]
        if not (k[0, 0] > 0 and k[1, 1] > 0) or np.any(k[2] != [0, 0, 1]) or k[1, 0] != 0:
            raise CaptureError(
                path,
                f"expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got {k.tolist()}",
                f"{sid}.intris_mat[{v}]",
            )
    off = d["ioi_offset"]
    if isinstance(off, bool) or not isinstance(off, int) or off < 0:
        raise CaptureError(path, f"expected an integer >= 0, got {off!r}", f"{sid}.ioi_offset")
    sizes = d["image_size"]
    if (
        not isinstance(sizes, list)
        or len(sizes) != _N_ALLO + 1
        or not all(isinstance(s, list) and len(s) == 2 and all(_pixel_count(x) for x in s) for s in sizes)
    ):
        raise CaptureError(
            path,
            f"expected {_N_ALLO + 1} pairs [w, h] of positive whole numbers of pixels, ints or floats (views 0–8)",
            f"{sid}.image_size",
        )
    return ArcticSubject(world2cam=w2c, K=K, ioi_offset=int(off), image_size=[[int(x) for x in s] for s in sizes])


def _pixel_count(x: Any) -> bool:
    """A width or height of ``image_size``: a whole number in (0, 65536], as an int or a float
    (ARCTIC's code reads them through ``np.array`` / ``torch.FloatTensor``, so ``2800.0`` is 2800)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    return bool(np.isfinite(x)) and float(x).is_integer() and 0 < x <= 65536


def read_misc(root: str | PathLike[str]) -> dict[str, ArcticSubject]:
    """``meta/misc.json`` → ``{subject: ArcticSubject}``, validated.

    Raises:
        CaptureError: the file is missing, not JSON, or a subject misses a key or holds a matrix
            of the wrong shape or non-finite values (the message names the file and the field).
    """
    path = misc_path(root)
    raw = read_json(path, CaptureError)
    if not isinstance(raw, Mapping) or not raw:
        raise CaptureError(path, "expected a JSON object {subject: {world2cam, intris_mat, ioi_offset, image_size}}")
    return {str(sid): _subject(str(sid), d, path) for sid, d in sorted(raw.items())}


# --------------------------------------------------------------------------------------------
# raw_seqs/sNN/<seq>.mano.npy


def mano_path(root: str | PathLike[str], subject: str, seq: str) -> Path:
    return Path(root) / "raw_seqs" / subject / f"{seq}.mano.npy"


def list_sequences(root: str | PathLike[str], subjects: Sequence[str] | None = None) -> list[tuple[str, str]]:
    """Every ``(subject, seq)`` with a ``raw_seqs/<subject>/<seq>.mano.npy`` (sorted), of
    ``subjects`` (default all).

    Raises:
        CaptureError: no ``raw_seqs`` directory, a requested subject has none, or none at all.
    """
    base = Path(root) / "raw_seqs"
    if not base.is_dir():
        raise CaptureError(base, "directory missing (is arctic.root the ARCTIC data root?)")
    found = sorted(
        (d.name, f.name[: -len(".mano.npy")]) for d in base.iterdir() if d.is_dir() for f in d.glob("*.mano.npy")
    )
    if subjects is not None:
        missing = sorted(set(subjects) - {s for s, _ in found})
        if missing:
            raise CaptureError(base, f"no sequences of subject(s) {missing}")
        found = [(s, q) for s, q in found if s in set(subjects)]
    if not found:
        raise CaptureError(base, "no <subject>/<seq>.mano.npy files")
    return found


def _load_pickled_npy(path: Path) -> Any:
    """What ``np.load(path, allow_pickle=True)`` returns for a pickled object array, through the
    restricted unpickler (numpy arrays only)."""
    from reach.body.mano import RestrictedUnpickler, UnsafePickleError

    with open(path, "rb") as fh:
        try:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
            else:
                shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
        except (ValueError, OSError, EOFError) as err:
            raise CaptureError(path, f"not a .npy file ({err})") from None
        if dtype != np.dtype(object):
            raise CaptureError(
                path, f"expected a pickled dict (dtype object), got an array of dtype {dtype} shape {shape}"
            )
        try:
            obj = RestrictedUnpickler(fh, encoding="latin1").load()
        except UnsafePickleError as err:
            raise CaptureError(path, str(err)) from None
        except (pickle.UnpicklingError, EOFError, TypeError, ValueError, AttributeError, IndexError) as err:
            raise CaptureError(path, f"not a readable pickle ({type(err).__name__}: {err})") from None
    if isinstance(obj, np.ndarray) and obj.dtype == object and obj.shape == ():
        return obj.item()
    return obj


def _load_pickled_dict(path: Path, holds: str) -> Mapping:
    """The pickled dict of the ``.npy`` file ``path`` (``holds``: what it should hold, for the
    error message); CaptureError naming the file when it is missing, unreadable or no dict."""
    if not path.is_file():
        raise CaptureError(path, "file missing")
    raw = _load_pickled_npy(path)
    if not isinstance(raw, Mapping):
        raise CaptureError(path, f"expected a dict with {holds}, got {type(raw).__name__}")
    return raw


def _numeric(a: Any, path: Path, field: str) -> np.ndarray:
    """A numeric array, or nested lists of numbers (``torch.FloatTensor`` reads both in ARCTIC's
    ``src/arctic/preprocess_dataset.py``), as float64."""
    if isinstance(a, np.ndarray):
        if a.dtype.kind not in "iuf":
            raise CaptureError(path, f"expected a numeric array, got an array of dtype {a.dtype}", field)
        return np.asarray(a, np.float64)
    if isinstance(a, (list, tuple)):
        try:
            arr = np.array(a, dtype=np.float64)
        except (ValueError, TypeError):
            raise CaptureError(
                path, "expected a numeric array or nested lists of numbers, got a ragged or non-numeric list", field
            ) from None
        return arr
    raise CaptureError(path, f"expected a numeric array, got {type(a).__name__}", field)


def read_mano(root: str | PathLike[str], subject: str, seq: str) -> dict[str, dict[str, np.ndarray]]:
    """One sequence's MANO parameters ``{side: {rot (T,3), pose (T,45), trans (T,3), shape (T,10)}}``
    (float64; arrays or nested lists in the file; ``shape`` given as ``(10,)`` is broadcast to every
    frame, as ARCTIC's ``.repeat(num_frames, 1)``; ``pose`` hands-mean-relative, as in the file).

    ``fitting_err`` is not read: ARCTIC's documentation lists it, its preprocessing only takes its
    ``len`` (``src/arctic/preprocess_dataset.py``), and REACH never uses it, so it may be absent or
    of any form.

    Raises:
        CaptureError: the file is missing or not a pickled dict of both hands with these fields,
            shapes and finite values (naming the file and the field).
    """
    path = mano_path(root, subject, seq)
    raw = _load_pickled_dict(path, "'right' and 'left'")
    out: dict[str, dict[str, np.ndarray]] = {}
    T = None
    for side in SIDES:
        if side not in raw:
            raise CaptureError(path, "missing required field", side)
        d = raw[side]
        if not isinstance(d, Mapping):
            raise CaptureError(path, f"expected a dict of arrays, got {type(d).__name__}", side)
        hand = {}
        for key in _MANO_FIELDS:
            if key not in d:
                raise CaptureError(path, "missing required field", f"{side}.{key}")
            hand[key] = _numeric(d[key], path, f"{side}.{key}")
        T = len(hand["rot"]) if T is None else T
        if hand["shape"].shape == (10,):
            hand["shape"] = np.broadcast_to(hand["shape"], (T, 10)).copy()
        for key, width in _MANO_FIELDS.items():
            if hand[key].shape != (T, width):
                raise CaptureError(path, f"expected shape ({T}, {width}), got {hand[key].shape}", f"{side}.{key}")
        for key, a in hand.items():
            if not np.isfinite(a).all():
                raise CaptureError(
                    path,
                    f"contains non-finite values (NaN or inf), first at frame "
                    f"{int(np.argwhere(~np.isfinite(a))[0][0])}",
                    f"{side}.{key}",
                )
        out[side] = hand
    if T == 0:
        raise CaptureError(path, "holds no frames")
    return out


# --------------------------------------------------------------------------------------------
# processed_seqs/sNN/<seq>.npy


@dataclass(frozen=True, eq=False)
class ArcticProcessed:
    """What REACH reads of one ARCTIC processed sequence (``src/arctic/processing.py``).

    Attributes:
        is_valid, left_valid, right_valid: ``(T, 9)`` bool per MANO frame and view id 0–8
            (``forward_valid``; column 0 is the egocentric view, 1–8 the allocentric ones).
        bbox: ``(T, 9, 3)`` ARCTIC's crop box per frame and view, ``(cx, cy, scale)`` in full-image
            px with side ``200 · scale`` (``forward_define_bbox``): the cropped images' frame.
    """

    is_valid: np.ndarray
    left_valid: np.ndarray
    right_valid: np.ndarray
    bbox: np.ndarray


_N_VIEWS = _N_ALLO + 1


def processed_path(root: str | PathLike[str], subject: str, seq: str) -> Path:
    return Path(root) / "processed_seqs" / subject / f"{seq}.npy"


def read_processed(root: str | PathLike[str], subject: str, seq: str, n_frames: int) -> ArcticProcessed:
    """The valid masks and crop boxes of ``processed_seqs/<subject>/<seq>.npy`` (a pickled dict
    ``{"cam_coord": {"is_valid", "left_valid", "right_valid", ...}, "bbox", ...}``, the layout
    ARCTIC documents for a split's ``data_dict`` entries), for a sequence of ``n_frames`` MANO
    frames. The masks may hold more view columns than 9 (the documentation counts 10); the first
    9 are views 0–8. Other keys are ignored.

    Raises:
        CaptureError: the file is missing or unreadable, a field is missing, not of ``n_frames``
            rows, a mask holds values other than 0/1, or a box is non-finite or not of positive
            scale (naming the file and the field).
    """
    path = processed_path(root, subject, seq)
    raw = _load_pickled_dict(path, "'cam_coord' and 'bbox'")
    cam = raw.get("cam_coord")
    if cam is None:
        raise CaptureError(path, "missing required field", "cam_coord")
    if not isinstance(cam, Mapping):
        raise CaptureError(path, f"expected a dict of arrays, got {type(cam).__name__}", "cam_coord")
    masks = {}
    for key in ("is_valid", "left_valid", "right_valid"):
        field = f"cam_coord.{key}"
        if key not in cam:
            raise CaptureError(path, "missing required field", field)
        a = cam[key]
        if isinstance(a, np.ndarray) and a.dtype == bool:
            a = a.astype(np.float64)
        a = _numeric(a, path, field)
        if a.ndim != 2 or a.shape[0] != n_frames or a.shape[1] < _N_VIEWS:
            raise CaptureError(
                path, f"expected shape ({n_frames}, views >= {_N_VIEWS}) (the MANO file's frames), got {a.shape}", field
            )
        if not np.isin(a, (0.0, 1.0)).all():
            bad = np.argwhere(~np.isin(a, (0.0, 1.0)))[0].tolist()
            raise CaptureError(path, f"expected 0/1 values, got {float(a[tuple(bad)])} at index {bad}", field)
        masks[key] = a[:, :_N_VIEWS] == 1.0
    if "bbox" not in raw:
        raise CaptureError(path, "missing required field", "bbox")
    box = _numeric(raw["bbox"], path, "bbox")
    if box.ndim != 3 or box.shape[0] != n_frames or box.shape[1] < _N_VIEWS or box.shape[2] != 3:
        raise CaptureError(
            path, f"expected shape ({n_frames}, views >= {_N_VIEWS}, 3) [cx, cy, scale], got {box.shape}", "bbox"
        )
    box = box[:, :_N_VIEWS]
    if not np.isfinite(box).all():
        raise CaptureError(
            path,
            f"contains non-finite values (NaN or inf), first at index {np.argwhere(~np.isfinite(box))[0].tolist()}",
            "bbox",
        )
    if not (box[:, 1:, 2] > 0).all():
        bad = np.argwhere(box[:, 1:, 2] <= 0)[0]
        raise CaptureError(
            path,
            f"expected a positive scale, got {box[bad[0], bad[1] + 1, 2]} at frame {bad[0]}, view {bad[1] + 1}",
            "bbox",
        )
    return ArcticProcessed(bbox=box, **masks)


# --------------------------------------------------------------------------------------------
# images


def _check_source(source: str) -> None:
    if source not in IMAGE_DIRS:
        raise ValueError(f"source: expected one of {IMAGE_DIRS}, got {source!r}")


def image_path(
    root: str | PathLike[str],
    subject: str,
    seq: str,
    view: int,
    frame: int,
    misc: ArcticSubject,
    source: str = "images",
) -> Path:
    """``<source>/<subject>/<seq>/<view>/<frame + ioi_offset:05d>.jpg`` (``source``: ``images`` or
    ``cropped_images``, the same names in both; ``src/datasets/arctic_dataset.py`` swaps the folder)."""
    _check_view(view)
    _check_source(source)
    return Path(root) / source / subject / seq / str(int(view)) / f"{int(frame) + misc.ioi_offset:05d}.jpg"


def image_source(root: str | PathLike[str], subject: str, seq: str, views: Sequence[int], choice: str = "auto") -> str:
    """Which image folder the sequence is read from (``arctic.images``): ``choice`` when it names
    one of :data:`IMAGE_DIRS`; for ``auto``, ``images`` where ``images/<subject>/<seq>/<view>/``
    exists for every view of ``views`` (full resolution, one camera per view), else
    ``cropped_images`` where that does.

    Raises:
        CaptureError: ``auto`` and neither folder holds every view (naming the full-image folder).
        ValueError: ``choice`` is none of ``auto``, ``images``, ``cropped_images``.
    """
    if choice in IMAGE_DIRS:
        return choice
    if choice != "auto":
        raise ValueError(f"images: expected 'auto' or one of {IMAGE_DIRS}, got {choice!r}")
    for source in IMAGE_DIRS:
        if all((Path(root) / source / subject / seq / str(int(v))).is_dir() for v in views):
            return source
    raise CaptureError(
        Path(root) / "images" / subject / seq,
        f"no image folder of every view {list(views)} of {subject}/{seq}, in images/ or cropped_images/",
    )


def read_frames(
    root: str | PathLike[str],
    subject: str,
    seq: str,
    view: int,
    frames: Sequence[int],
    misc: ArcticSubject,
    source: str = "images",
) -> np.ndarray:
    """``(B, H, W, 3)`` BGR uint8 images of allocentric ``view`` at the MANO ``frames``, from
    ``images/`` (the ``image_size`` of ``misc.json``) or ``cropped_images/`` (1000 × 1000 px).

    Raises:
        CaptureError: an image is missing, cannot be decoded, or is not of that size (naming the
            image).
    """
    if source == "cropped_images":
        w, h = CROP_PX, CROP_PX
        said = f"ARCTIC's allocentric crops are {w}x{h} (scripts_data/crop_images.py)"
    else:
        w, h = misc.size(view)
        said = f"meta/misc.json says {w}x{h} for view {view}"
    out = np.empty((len(frames), h, w, 3), np.uint8)
    for i, f in enumerate(frames):
        path = image_path(root, subject, seq, view, f, misc, source)
        if not path.is_file():
            raise CaptureError(
                path, f"image missing (frame {int(f)} of {subject}/{seq}, view {view}, ioi_offset {misc.ioi_offset})"
            )
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            raise CaptureError(path, "could not be decoded (not a JPEG, truncated or corrupt)")
        if img.shape[:2] != (h, w):
            raise CaptureError(path, f"image is {img.shape[1]}x{img.shape[0]} px, {said}")
        out[i] = img
    return out


def _rotation(R: np.ndarray) -> np.ndarray:
    """``R`` as it is where it is a rotation to 1e-9, else the nearest rotation (SVD): a world2cam
    that :func:`read_misc` accepted (float32-rounded, within :data:`ROTATION_TOL`) is not one to
    the 1e-6 a ``PinholeCamera`` asks of it."""
    R = np.asarray(R, np.float64)
    if np.abs(R.T @ R - np.eye(3)).max() <= 1e-9 and abs(np.linalg.det(R) - 1) <= 1e-9:
        return R.copy()
    U, _, Vt = np.linalg.svd(R)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def arctic_cameras(misc: ArcticSubject):
    """The allocentric views 1–8 as ``PinholeCamera`` s (list index = view − 1; no distortion:
    ARCTIC's images are undistorted; float32-rounded rotations snapped to the nearest rotation).
    The egocentric view 0 moves with the head and is skipped."""
    from reach.geometry.cameras import PinholeCamera

    cams = []
    for v in ALLOCENTRIC_VIEWS:
        w, h = misc.size(v)
        T = misc.world2cam[v - 1]
        cams.append(
            PinholeCamera(
                width=w, height=h, K=misc.K[v - 1].copy(), dist=np.zeros(5), R=_rotation(T[:3, :3]), t=T[:3, 3].copy()
            )
        )
    return cams


def crop_cameras(misc: ArcticSubject, view: int, bbox: np.ndarray) -> list:
    """Per frame, allocentric ``view``'s camera for its cropped image: 1000 × 1000 px, the view's
    pose, the intrinsics :func:`reach.arctic.protocol.crop_intrinsics` of the processed boxes
    ``bbox (F, 3)`` of that view (:attr:`ArcticProcessed.bbox` ``[frames, view]``)."""
    from reach.geometry.cameras import PinholeCamera

    _check_view(view)
    T = misc.world2cam[view - 1]
    Ks = crop_intrinsics(misc.K[view - 1], np.asarray(bbox, np.float64).reshape(-1, 3))
    return [
        PinholeCamera(width=CROP_PX, height=CROP_PX, K=k, dist=np.zeros(5), R=_rotation(T[:3, :3]), t=T[:3, 3].copy())
        for k in Ks
    ]


# --------------------------------------------------------------------------------------------
# hands


def hand_models(mano_dir: str | PathLike[str] | None = None) -> dict[str, HandModelData]:
    """ARCTIC's hand model per side, the one its MANO parameters are in: real MANO from
    ``mano_dir/MANO_{LEFT,RIGHT}.pkl`` when given (``arctic.mano_dir``; fingertips in the smplx
    convention ARCTIC uses), else the built-in reach-hand of the twin's size, which reproduces
    the twin's joints exactly (:class:`reach.body.hand_model.HandModel`).

    Raises:
        CaptureError: a MANO file is missing or malformed.
    """
    return HandModel(None if mano_dir is None else Path(mano_dir)).models()


def gt_labels(
    mano: Mapping[str, Mapping[str, np.ndarray]], hands: Mapping[str, HandModelData]
) -> dict[str, np.ndarray]:
    """REACH label columns ``(T, 2, …)`` (hand 0 left, 1 right) from one sequence's MANO params.

    ``label_hand_pose`` is **flat-hand-mean** (``θ_file + hands_mean`` of the side's model, the
    boundary between ARCTIC's and REACH's conventions); ``label_global_orient`` world axis-angle;
    ``label_betas`` the shape; ``label_joints`` world joints (m, canonical 21 = ARCTIC order)
    through a flat-hand-mean layer with ``trans`` as MANO's translation; ``label_valid`` all True
    (:func:`read_mano` rejects non-finite values).
    """
    T = len(mano[SIDES[0]]["rot"])
    cols = {
        "label_valid": np.ones((T, 2), bool),
        "label_global_orient": np.zeros((T, 2, 3)),
        "label_hand_pose": np.zeros((T, 2, 45)),
        "label_betas": np.zeros((T, 2, 10)),
        "label_joints": np.zeros((T, 2, 21, 3)),
    }
    for h, side in enumerate(SIDES):
        m, data = mano[side], hands[side]
        flat = to_flat(np.asarray(m["pose"], np.float64), data.hands_mean)
        layer = HandLayer(data, flat_hand_mean=True, dtype=torch.float64)
        betas = np.asarray(m["shape"], np.float64)[:, : layer.num_betas]
        with torch.no_grad():
            j = layer(
                torch.as_tensor(m["rot"], dtype=torch.float64),
                torch.as_tensor(flat),
                torch.as_tensor(betas),
                torch.as_tensor(m["trans"], dtype=torch.float64),
            ).joints.numpy()
        cols["label_global_orient"][:, h] = m["rot"]
        cols["label_hand_pose"][:, h] = flat
        cols["label_betas"][:, h, : betas.shape[1]] = betas
        cols["label_joints"][:, h] = j
    return cols


def gt_joints(mano: Mapping[str, Mapping[str, np.ndarray]], hands: Mapping[str, HandModelData]) -> np.ndarray:
    """World joints ``(T, 2, 21, 3)`` (m; hand 0 left, 1 right) of both hands: see :func:`gt_labels`."""
    return gt_labels(mano, hands)["label_joints"]
