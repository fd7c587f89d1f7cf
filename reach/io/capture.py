"""The capture layout: the contract between recorded (or synthesised) data and every stage.

A *take directory* holds one recording of one subject in one room::

    <take_dir>/
      room/<camera_id>.mp4     one video per calibrated room camera (and no others)
      chest/left.mp4           concealed chest fisheye cameras
      chest/right.mp4
      calibration.json         intrinsics/extrinsics, chest rig, ceiling markers
      take.json                ids, nominal fps, strobe pattern, activities
      subject.json             subject body/hand measurements

All lengths are metres, angles radians, times seconds. The world frame is z-up; camera frames are
OpenCV (x right, y down, z forward); extrinsics are ``cam_from_world``: ``x_cam = R @ x_world + t``.
Ids (camera, take, room, subject, activity) match ``[A-Za-z0-9][A-Za-z0-9_.-]*``.

calibration.json::

    {"units": "m",
     "room_cameras": {"<camera_id>": {
         "image_size": [w, h],                 # pixels, integers
         "K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],   # pixels; zero skew (OpenCV ignores skew)
         "dist": [k1, k2, p1, p2, k3],         # OpenCV radial-tangential (cv2.projectPoints order)
         "R": 3x3, "t": [3]}},                 # cam_from_world rotation, translation in metres
     "chest_cameras": {"left": {"image_size": [w, h], "K": 3x3, "D": [k1, k2, k3, k4]},
                       "right": {...}},        # Kannala-Brandt, as cv2.fisheye; the pose is per frame
     "chest_rig": {"right_from_left": {"R": 3x3, "t": [3]}},   # x_right = R @ x_left + t (metres)
     "markers": {"dictionary": "DICT_4X4_50",  # a cv2.aruco predefined dictionary name
                 "marker_size": 0.15,          # black-border side length, metres (0.01-2)
                 "corners": {"<id>": [[x, y, z] x 4]}}}   # world corners, metres

Marker corner order is the order ``cv2.aruco.ArucoDetector.detectMarkers`` reports them: the
printed marker's top-left, top-right, bottom-right, bottom-left corner as the pattern image is
drawn by ``cv2.aruco.generateImageMarker`` (row 0 at the top) — clockwise when looking at the
printed face (for a ceiling marker: looking up at it from below). Consequently
``(TR - TL) x (TL - BL)`` is the outward normal of the printed face (pointing into the room for
a ceiling marker), matching the object points ``(-s/2, s/2, 0), (s/2, s/2, 0), (s/2, -s/2, 0),
(-s/2, -s/2, 0)`` used with ``cv2.solvePnP`` (``SOLVEPNP_IPPE_SQUARE``). Ids are decimal strings
without leading zeros, unique, and below the dictionary size; each marker must be a square of
side ``marker_size`` (5 % tolerance), which catches a wrong corner order.

take.json::

    {"take_id": "r0_s01_t00", "room_id": "room0", "subject_id": "s01",
     "fps": 30.0,                 # nominal frame rate of the room videos (each within 1 %)
     "chest_fps": 30.0,           # optional, nominal rate of the chest videos (default: fps)
     "strobe": {"n_flashes_start": 3,     # burst of flashes before the activity (>= 1)
                "n_flashes_end": 3,       # burst after it (>= 0; 0: no end burst, drift unknown)
                "flash_duration_s": 0.1,  # light-on time of one flash
                "flash_period_s": 0.5},   # onset-to-onset time within a burst (> duration)
     "activities": ["reach_shelf", "wipe_table"],   # optional, in performed order
     "notes": "free text"}        # optional

subject.json::

    {"subject_id": "s01", "height_m": 1.75, "hand_length_m": 0.19,   # wrist crease to middle tip
     "hand_width_m": 0.085,       # across the metacarpal heads
     "sex": "female" | "male" | "other",    # optional
     "build": "slim"}             # optional free id (e.g. slim, average, heavy)

Every problem raises :class:`reach.io.errors.CaptureError` naming the file and the field. Unknown
fields are errors too (a misspelt optional field would otherwise be silently ignored); JSON
objects with duplicate keys (e.g. a marker id listed twice) are rejected.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import cv2
import numpy as np

from reach.io.atomic import write_json_atomic
from reach.io.errors import CaptureError, FileFieldError
from reach.io.identifiers import RULE as IDENTIFIER_RULE
from reach.io.identifiers import is_identifier
from reach.io.video import VideoInfo, probe_video

if TYPE_CHECKING:
    from reach.geometry.cameras import FisheyeCamera, PinholeCamera

__all__ = [
    "CALIBRATION_FILE",
    "TAKE_FILE",
    "SUBJECT_FILE",
    "CHEST_SIDES",
    "WORLD_UP",
    "ROTATION_TOL",
    "FPS_REL_TOL",
    "DEFAULT_MAX_START_SPREAD_S",
    "read_json",
    "RoomCameraCalib",
    "ChestCameraCalib",
    "ChestRig",
    "MarkerBoard",
    "Calibration",
    "StrobeInfo",
    "TakeInfo",
    "SubjectInfo",
    "Capture",
    "load_capture",
    "find_captures",
    "check_unique_take_ids",
    "write_capture_metadata",
    "room_video_path",
    "chest_video_path",
]

CALIBRATION_FILE = "calibration.json"
TAKE_FILE = "take.json"
SUBJECT_FILE = "subject.json"
CHEST_SIDES = ("left", "right")
WORLD_UP = np.array([0.0, 0.0, 1.0])
"""the world's up direction (the capture's frame is z-up)."""
ROTATION_TOL = 1e-6
"""max |R^T R - I| and |det R - 1| accepted for a rotation matrix."""
FPS_REL_TOL = 0.01
"""a video's fps may differ from the nominal fps in take.json by this fraction."""
DEFAULT_MAX_START_SPREAD_S = 5.0
"""default allowed spread of room-video frame counts, in seconds of video at the nominal fps."""
MAX_ROOM_EXTENT_M = 100.0
"""camera centres and marker corners farther than this from the world origin mean 'not metres'."""
MARKER_SQUARE_REL_TOL = 0.05

_MARKER_ID_RE = re.compile(r"^(0|[1-9][0-9]*)$")
_SEXES = ("female", "male", "other")


# --------------------------------------------------------------------------------------------
# field-level validation helpers


class _FieldProblem(ValueError):
    """A validation problem at a (relative) field; turned into CaptureError with the file path."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"field '{field}': {message}" if field else message)


def _problem(field: str, message: str) -> NoReturn:
    raise _FieldProblem(field, message)


def _join(prefix: str, field: str) -> str:
    return f"{prefix}.{field}" if prefix and field else prefix or field


@contextlib.contextmanager
def _within(prefix: str) -> Iterator[None]:
    try:
        yield
    except _FieldProblem as p:
        raise _FieldProblem(_join(prefix, p.field), p.message) from None


@contextlib.contextmanager
def _in_file(path: Path) -> Iterator[None]:
    try:
        yield
    except _FieldProblem as p:
        raise CaptureError(path, p.message, p.field or None) from None


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def _describe(value: Any) -> str:
    text = json.dumps(value) if isinstance(value, (bool, type(None), str)) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_numbers(value: Any, field: str) -> None:
    if isinstance(value, (list, tuple)):
        for v in value:
            _check_numbers(v, field)
    elif isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        _problem(field, f"expected numbers, got {_describe(value)}")


def _array(value: Any, field: str, shape: tuple[int, ...]) -> np.ndarray:
    """Finite float64 read-only array of exactly ``shape`` from nested lists or an array."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            _problem(field, f"expected numbers, got an array of dtype {value.dtype}")
        arr = value.astype(np.float64, copy=True)
    else:
        _check_numbers(value, field)
        try:
            arr = np.array(value, dtype=np.float64)
        except ValueError:
            _problem(field, f"expected shape {shape}, got a ragged nested list")
    if arr.shape != shape:
        _problem(field, f"expected shape {shape}, got {arr.shape}")
    if not np.isfinite(arr).all():
        _problem(field, "contains non-finite values (NaN or inf)")
    arr.setflags(write=False)
    return arr


def _number(value: Any, field: str, lo: float, hi: float, *, lo_open: bool = False, unit: str = "") -> float:
    """A finite number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``); ``unit`` names the unit in errors."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        _problem(field, f"expected a number, got {_describe(value)}")
    x = float(value)
    if not math.isfinite(x):
        _problem(field, f"expected a finite number, got {x}")
    if (x <= lo if lo_open else x < lo) or x > hi:
        suffix = f" (in {unit})" if unit else ""
        _problem(field, f"{x} is out of range: expected {lo} {'<' if lo_open else '<='} value <= {hi}{suffix}")
    return x


def _integer(value: Any, field: str, lo: int, hi: int | None = None) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        _problem(field, f"expected an integer, got {_describe(value)}")
    x = int(value)
    if x < lo or (hi is not None and x > hi):
        _problem(field, f"{x} is out of range: expected {lo} <= value" + (f" <= {hi}" if hi is not None else ""))
    return x


def _ident(value: Any, field: str) -> str:
    if not is_identifier(value):
        _problem(field, f"expected an id ({IDENTIFIER_RULE}), got {_describe(value)}")
    return value


def _rotation(value: Any, field: str) -> np.ndarray:
    R = _array(value, field, (3, 3))
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > ROTATION_TOL:
        _problem(field, f"not orthonormal: max |R^T R - I| = {err:.3g} > {ROTATION_TOL:g}")
    det = float(np.linalg.det(R))
    if abs(det - 1.0) > ROTATION_TOL:
        _problem(field, f"determinant is {det:.6f}, a rotation needs +1 (this is a reflection)")
    return R


def _image_size(value: Any, field: str) -> tuple[int, int]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        _problem(field, f"expected [width, height], got {_describe(value)}")
    return (_integer(value[0], field, 1, 65536), _integer(value[1], field, 1, 65536))


def _intrinsics(value: Any, field: str, width: int, height: int) -> np.ndarray:
    K = _array(value, field, (3, 3))
    if K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1 or K[0, 1] != 0:
        _problem(field, f"expected [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (zero skew), got {K.tolist()}")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        _problem(field, f"focal lengths must be > 0 pixels, got fx={K[0, 0]}, fy={K[1, 1]}")
    if not (0 <= K[0, 2] <= width and 0 <= K[1, 2] <= height):
        _problem(field, f"principal point ({K[0, 2]}, {K[1, 2]}) lies outside the {width}x{height} image")
    return K


def _keys(obj: Any, field: str, required: Sequence[str], optional: Sequence[str] = ()) -> dict[str, Any]:
    if not isinstance(obj, Mapping):
        _problem(field, f"expected a JSON object, got {_describe(obj)}")
    for key in required:
        if key not in obj:
            _problem(_join(field, key), "missing required field")
    allowed = set(required) | set(optional)
    for key in obj:
        if key not in allowed:
            _problem(_join(field, key), f"unknown field (allowed: {', '.join(sorted(allowed))})")
    return dict(obj)


def _arr_list(a: np.ndarray) -> list[Any]:
    nested: list[Any] = a.tolist()  # the arrays here have ndim >= 1
    return nested


# --------------------------------------------------------------------------------------------
# strict JSON reading


class _JsonObject(dict[str, Any]):
    duplicates: tuple[str, ...] = ()


def _pairs_hook(pairs: list[tuple[str, Any]]) -> _JsonObject:
    obj = _JsonObject()
    dups = []
    for key, value in pairs:
        if key in obj:
            dups.append(key)
        obj[key] = value
    if dups:
        obj.duplicates = tuple(dups)
    return obj


def _find_duplicates(value: Any, where: str) -> tuple[str, str] | None:
    if isinstance(value, _JsonObject):
        if value.duplicates:
            return where, value.duplicates[0]
        for key, sub in value.items():
            found = _find_duplicates(sub, _join(where, key))
            if found:
                return found
    elif isinstance(value, list):
        for i, sub in enumerate(value):
            found = _find_duplicates(sub, f"{where}[{i}]")
            if found:
                return found
    return None


def read_json(path: str | PathLike[str], error: type[FileFieldError] = CaptureError) -> Any:
    """Parse a JSON file strictly: duplicate keys in any object are an error.

    NaN/Infinity literals are parsed (so that validation can name the field holding them).

    Raises:
        error (default CaptureError): file missing, not UTF-8, invalid JSON (with line/column), or a
            duplicate key (naming the object that holds it and the key).
    """
    path = Path(path)
    if not path.is_file():
        raise error(path, "file missing")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise error(path, f"not UTF-8 text ({err.reason} at byte {err.start})") from None
    try:
        obj = json.loads(text, object_pairs_hook=_pairs_hook)
    except json.JSONDecodeError as err:
        raise error(path, f"invalid JSON at line {err.lineno} column {err.colno}: {err.msg}") from None
    found = _find_duplicates(obj, "")
    if found:
        where, key = found
        raise error(path, f"duplicate key '{key}' (each key may appear once)", where or None)
    return obj


# --------------------------------------------------------------------------------------------
# calibration


@dataclass(frozen=True, eq=False)
class RoomCameraCalib:
    """A fixed room camera: pinhole + OpenCV distortion, pose cam_from_world.

    Attributes:
        camera_id: id; also the video file name ``room/<camera_id>.mp4``.
        width, height: image size in pixels.
        K: (3, 3) intrinsics in pixels. dist: (5,) ``k1, k2, p1, p2, k3``.
        R: (3, 3) rotation cam_from_world. t: (3,) translation, metres.
    Arrays are stored as read-only float64; construction validates (``ValueError`` naming the field).
    """

    camera_id: str
    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray

    def __post_init__(self) -> None:
        _set(self, "camera_id", _ident(self.camera_id, "camera_id"))
        w, h = _image_size((self.width, self.height), "image_size")
        _set(self, "width", w)
        _set(self, "height", h)
        _set(self, "K", _intrinsics(self.K, "K", w, h))
        _set(self, "dist", _array(self.dist, "dist", (5,)))
        _set(self, "R", _rotation(self.R, "R"))
        _set(self, "t", _array(self.t, "t", (3,)))
        dist_m = float(np.linalg.norm(self.center))
        if dist_m > MAX_ROOM_EXTENT_M:
            _problem("t", f"camera centre -R^T t is {dist_m:.1f} m from the world origin; units must be metres")

    @property
    def center(self) -> np.ndarray:
        """(3,) camera centre in world coordinates, metres: ``-R^T t``."""
        center: np.ndarray = -self.R.T @ self.t
        return center

    @classmethod
    def from_dict(cls, camera_id: str, d: Mapping[str, Any]) -> RoomCameraCalib:
        """Build from the JSON object of ``room_cameras.<camera_id>`` (fields relative to it)."""
        d = _keys(d, "", ("image_size", "K", "dist", "R", "t"))
        w, h = _image_size(d["image_size"], "image_size")
        return cls(camera_id, w, h, d["K"], d["dist"], d["R"], d["t"])

    def to_dict(self) -> dict[str, Any]:
        return {
            "image_size": [self.width, self.height],
            "K": _arr_list(self.K),
            "dist": _arr_list(self.dist),
            "R": _arr_list(self.R),
            "t": _arr_list(self.t),
        }

    def to_camera(self) -> PinholeCamera:
        """This camera as a ``reach.geometry.cameras.PinholeCamera``."""
        from reach.geometry.cameras import PinholeCamera

        return PinholeCamera(
            width=self.width,
            height=self.height,
            K=self.K.copy(),
            dist=self.dist.copy(),
            R=self.R.copy(),
            t=self.t.copy(),
        )


@dataclass(frozen=True, eq=False)
class ChestCameraCalib:
    """A chest fisheye camera (Kannala-Brandt as ``cv2.fisheye``); its pose is estimated per frame.

    Attributes:
        side: ``"left"`` or ``"right"``; video ``chest/<side>.mp4``.
        width, height: image size in pixels. K: (3, 3) pixels. D: (4,) ``k1..k4``.
        fov_deg: full field of view of the lens (degrees); rays beyond half of it are invalid.
    """

    side: str
    width: int
    height: int
    K: np.ndarray
    D: np.ndarray
    fov_deg: float = 175.0

    def __post_init__(self) -> None:
        if self.side not in CHEST_SIDES:
            _problem("side", f"expected 'left' or 'right', got {_describe(self.side)}")
        w, h = _image_size((self.width, self.height), "image_size")
        _set(self, "width", w)
        _set(self, "height", h)
        _set(self, "K", _intrinsics(self.K, "K", w, h))
        _set(self, "D", _array(self.D, "D", (4,)))
        _set(self, "fov_deg", _number(self.fov_deg, "fov_deg", 10.0, 360.0))

    @classmethod
    def from_dict(cls, side: str, d: Mapping[str, Any]) -> ChestCameraCalib:
        d = _keys(d, "", ("image_size", "K", "D"), ("fov_deg",))
        w, h = _image_size(d["image_size"], "image_size")
        return cls(side, w, h, d["K"], d["D"], d.get("fov_deg", 175.0))

    def to_dict(self) -> dict[str, Any]:
        return {
            "image_size": [self.width, self.height],
            "K": _arr_list(self.K),
            "D": _arr_list(self.D),
            "fov_deg": self.fov_deg,
        }

    def to_camera(self, R: np.ndarray | None = None, t: np.ndarray | None = None) -> FisheyeCamera:
        """This camera as a ``reach.geometry.cameras.FisheyeCamera`` with pose cam_from_world
        ``(R, t)`` (default identity: the chest pose is per frame and set by the caller)."""
        from reach.geometry.cameras import FisheyeCamera

        R = np.eye(3) if R is None else np.asarray(R, dtype=np.float64)
        t = np.zeros(3) if t is None else np.asarray(t, dtype=np.float64)
        return FisheyeCamera(
            width=self.width,
            height=self.height,
            K=self.K.copy(),
            D=self.D.copy(),
            R=R,
            t=t,
            max_theta=float(np.radians(self.fov_deg / 2)),
        )


@dataclass(frozen=True, eq=False)
class ChestRig:
    """Rigid transform from the left chest camera frame to the right one:
    ``x_right = R @ x_left + t`` (t in metres, 0 < |t| <= 1)."""

    R: np.ndarray
    t: np.ndarray

    def __post_init__(self) -> None:
        _set(self, "R", _rotation(self.R, "right_from_left.R"))
        _set(self, "t", _array(self.t, "right_from_left.t", (3,)))
        baseline = float(np.linalg.norm(self.t))
        if not 0.0 < baseline <= 1.0:
            _problem(
                "right_from_left.t", f"baseline |t| = {baseline:.4g} m; expected 0 < |t| <= 1 m (units must be metres)"
            )

    def right_from_world(self, R_left: np.ndarray, t_left: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Right camera pose (cam_from_world, (3,3) and (3,)) from the left camera's pose."""
        R_left = np.asarray(R_left, dtype=np.float64)
        t_left = np.asarray(t_left, dtype=np.float64)
        if R_left.shape != (3, 3) or t_left.shape != (3,):
            raise ValueError(f"R_left, t_left: expected shapes (3, 3) and (3,), got {R_left.shape} and {t_left.shape}")
        return self.R @ R_left, self.R @ t_left + self.t

    def matrix(self) -> np.ndarray:
        """``right_from_left`` as a ``(4, 4)`` homogeneous transform (metres)."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R, self.t
        return T

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ChestRig:
        d = _keys(d, "", ("right_from_left",))
        rfl = _keys(d["right_from_left"], "right_from_left", ("R", "t"))
        return cls(rfl["R"], rfl["t"])

    def to_dict(self) -> dict[str, Any]:
        return {"right_from_left": {"R": _arr_list(self.R), "t": _arr_list(self.t)}}


def _aruco_dictionary_size(name: Any, field: str) -> int:
    valid = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and isinstance(getattr(cv2.aruco, n), int))
    if not isinstance(name, str) or name not in valid:
        _problem(
            field,
            f"unknown ArUco dictionary {_describe(name)}; expected a cv2.aruco predefined name "
            f"such as DICT_4X4_50, DICT_6X6_250, DICT_ARUCO_ORIGINAL",
        )
    return int(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name)).bytesList.shape[0])


@dataclass(frozen=True, eq=False)
class MarkerBoard:
    """Ceiling ArUco markers at known world positions.

    Attributes:
        dictionary: cv2.aruco predefined dictionary name, e.g. ``"DICT_4X4_50"``.
        marker_size: side length in metres (0.01-2).
        corners: marker id -> (4, 3) world corners (metres) in detector order TL, TR, BR, BL
            (see the module docstring), sorted by id.
    """

    dictionary: str
    marker_size: float
    corners: Mapping[int, np.ndarray]

    def __post_init__(self) -> None:
        n_ids = _aruco_dictionary_size(self.dictionary, "dictionary")
        s = _number(self.marker_size, "marker_size", 0.01, 2.0, unit="metres")
        _set(self, "marker_size", s)
        if not isinstance(self.corners, Mapping) or len(self.corners) == 0:
            _problem("corners", "expected at least one marker")
        out: dict[int, np.ndarray] = {}
        for key in sorted(self.corners, key=lambda k: (not isinstance(k, (int, np.integer)), k)):
            mid = _integer(key, "corners", 0)
            fld = f"corners.{mid}"
            if mid >= n_ids:
                _problem(fld, f"marker id {mid} does not exist in {self.dictionary} (ids 0..{n_ids - 1})")
            c = _array(self.corners[key], fld, (4, 3))
            far = float(np.linalg.norm(c, axis=1).max())
            if far > MAX_ROOM_EXTENT_M:
                _problem(fld, f"corner {far:.1f} m from the world origin; units must be metres")
            sides = np.linalg.norm(c - np.roll(c, -1, axis=0), axis=1)
            diags = np.linalg.norm(c[:2] - c[2:], axis=1)
            tol = MARKER_SQUARE_REL_TOL * s
            normal = np.cross(c[1] - c[0], c[0] - c[3])
            off_plane = abs(float(np.dot(c[2] - c[0], normal / max(np.linalg.norm(normal), 1e-12))))
            if (
                np.abs(sides - s).max() > tol
                or np.abs(diags - s * math.sqrt(2)).max() > tol * math.sqrt(2)
                or off_plane > tol
            ):
                _problem(
                    fld,
                    f"corners do not form a {s} m square in the order TL, TR, BR, BL "
                    f"(side lengths {np.round(sides, 4).tolist()}, diagonals {np.round(diags, 4).tolist()})",
                )
            out[mid] = c
        _set(self, "corners", out)

    @property
    def ids(self) -> np.ndarray:
        """(n,) int64 marker ids, ascending."""
        return np.array(sorted(self.corners), dtype=np.int64)

    def corners_array(self) -> tuple[np.ndarray, np.ndarray]:
        """``(ids (n,) int64, corners (n, 4, 3) float64 metres)`` in ascending id order."""
        ids = self.ids
        return ids, np.stack([self.corners[int(i)] for i in ids])

    def normal(self, marker_id: int) -> np.ndarray:
        """(3,) unit outward normal of the printed face of ``marker_id`` (world frame)."""
        c = self.corners[int(marker_id)]
        n = np.cross(c[1] - c[0], c[0] - c[3])
        unit: np.ndarray = n / np.linalg.norm(n)
        return unit

    def aruco_dictionary(self) -> cv2.aruco.Dictionary:
        """The ``cv2.aruco.Dictionary`` object."""
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MarkerBoard:
        d = _keys(d, "", ("dictionary", "marker_size", "corners"))
        corners = d["corners"]
        if not isinstance(corners, Mapping):
            _problem("corners", f"expected an object mapping marker id to 4 corners, got {_describe(corners)}")
        parsed = {}
        for key, value in corners.items():
            if not _MARKER_ID_RE.match(key):
                _problem(f"corners.{key}", "marker ids must be decimal integers without leading zeros")
            parsed[int(key)] = value
        return cls(d["dictionary"], d["marker_size"], parsed)

    def to_dict(self) -> dict[str, Any]:
        return {
            "dictionary": self.dictionary,
            "marker_size": self.marker_size,
            "corners": {str(k): _arr_list(v) for k, v in self.corners.items()},
        }


@dataclass(frozen=True, eq=False)
class Calibration:
    """Everything in calibration.json. ``room_cameras`` is sorted by id; ``chest_cameras`` has
    exactly the keys ``"left"`` and ``"right"``."""

    room_cameras: Mapping[str, RoomCameraCalib]
    chest_cameras: Mapping[str, ChestCameraCalib]
    chest_rig: ChestRig
    markers: MarkerBoard
    units: str = "m"

    def __post_init__(self) -> None:
        if self.units != "m":
            _problem("units", f'expected "m" (metres), got {_describe(self.units)}')
        if not isinstance(self.room_cameras, Mapping) or len(self.room_cameras) == 0:
            _problem("room_cameras", "expected at least one room camera")
        cam: RoomCameraCalib | ChestCameraCalib
        for key, cam in self.room_cameras.items():
            if not isinstance(cam, RoomCameraCalib) or cam.camera_id != key:
                _problem(f"room_cameras.{key}", "expected a RoomCameraCalib with the same camera_id")
        if not isinstance(self.chest_cameras, Mapping) or set(self.chest_cameras) != set(CHEST_SIDES):
            got = sorted(self.chest_cameras) if isinstance(self.chest_cameras, Mapping) else self.chest_cameras
            _problem("chest_cameras", f"expected exactly 'left' and 'right', got {got}")
        for key, cam in self.chest_cameras.items():
            if not isinstance(cam, ChestCameraCalib) or cam.side != key:
                _problem(f"chest_cameras.{key}", "expected a ChestCameraCalib with the same side")
        _set(self, "room_cameras", {k: self.room_cameras[k] for k in sorted(self.room_cameras)})
        _set(self, "chest_cameras", {k: self.chest_cameras[k] for k in CHEST_SIDES})

    @property
    def room_camera_ids(self) -> list[str]:
        return list(self.room_cameras)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Calibration:
        """Build from the parsed JSON; raises ``_FieldProblem`` (a ValueError) with the field path."""
        d = _keys(d, "", ("units", "room_cameras", "chest_cameras", "chest_rig", "markers"))
        if d["units"] != "m":
            _problem("units", f'expected "m" (metres), got {_describe(d["units"])}')
        rooms = d["room_cameras"]
        if not isinstance(rooms, Mapping):
            _problem("room_cameras", f"expected an object mapping camera id to calibration, got {_describe(rooms)}")
        room = {}
        for cam_id, cd in rooms.items():
            with _within(f"room_cameras.{cam_id}"):
                room[cam_id] = RoomCameraCalib.from_dict(cam_id, cd)
        chest_d = _keys(d["chest_cameras"], "chest_cameras", CHEST_SIDES)
        chest = {}
        for side in CHEST_SIDES:
            with _within(f"chest_cameras.{side}"):
                chest[side] = ChestCameraCalib.from_dict(side, chest_d[side])
        with _within("chest_rig"):
            rig = ChestRig.from_dict(d["chest_rig"])
        with _within("markers"):
            markers = MarkerBoard.from_dict(d["markers"])
        return cls(room, chest, rig, markers, d["units"])

    def to_dict(self) -> dict[str, Any]:
        return {
            "units": self.units,
            "room_cameras": {k: v.to_dict() for k, v in self.room_cameras.items()},
            "chest_cameras": {k: v.to_dict() for k, v in self.chest_cameras.items()},
            "chest_rig": self.chest_rig.to_dict(),
            "markers": self.markers.to_dict(),
        }

    @classmethod
    def from_json(cls, path: str | PathLike[str]) -> Calibration:
        """Read and validate calibration.json; raises CaptureError naming the file and field."""
        path = Path(path)
        d = read_json(path)
        with _in_file(path):
            return cls.from_dict(d)

    def to_json(self, path: str | PathLike[str]) -> None:
        """Write atomically (sorted keys, indent 2)."""
        write_json_atomic(path, self.to_dict())


# --------------------------------------------------------------------------------------------
# take and subject


@dataclass(frozen=True, eq=False)
class StrobeInfo:
    """Strobe pattern: a burst of ``n_flashes_start`` flashes before the activity and
    ``n_flashes_end`` after it; each flash is on for ``flash_duration_s``, onsets within a burst are
    ``flash_period_s`` apart (seconds)."""

    n_flashes_start: int
    n_flashes_end: int
    flash_duration_s: float
    flash_period_s: float

    def __post_init__(self) -> None:
        _set(self, "n_flashes_start", _integer(self.n_flashes_start, "n_flashes_start", 1, 100))
        _set(self, "n_flashes_end", _integer(self.n_flashes_end, "n_flashes_end", 0, 100))
        dur = _number(self.flash_duration_s, "flash_duration_s", 0.0, 10.0, lo_open=True, unit="seconds")
        per = _number(self.flash_period_s, "flash_period_s", 0.0, 60.0, lo_open=True, unit="seconds")
        if per <= dur:
            _problem("flash_period_s", f"{per} s must exceed flash_duration_s ({dur} s) so flashes are separable")
        _set(self, "flash_duration_s", dur)
        _set(self, "flash_period_s", per)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> StrobeInfo:
        d = _keys(d, "", ("n_flashes_start", "n_flashes_end", "flash_duration_s", "flash_period_s"))
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        return {
            "n_flashes_start": self.n_flashes_start,
            "n_flashes_end": self.n_flashes_end,
            "flash_duration_s": self.flash_duration_s,
            "flash_period_s": self.flash_period_s,
        }


@dataclass(frozen=True, eq=False)
class TakeInfo:
    """Everything in take.json (see the module docstring). ``chest_fps=None`` means ``fps``."""

    take_id: str
    room_id: str
    subject_id: str
    fps: float
    strobe: StrobeInfo
    activities: tuple[str, ...] = ()
    chest_fps: float | None = None
    notes: str = ""

    def __post_init__(self) -> None:
        for name in ("take_id", "room_id", "subject_id"):
            _set(self, name, _ident(getattr(self, name), name))
        _set(self, "fps", _number(self.fps, "fps", 1.0, 1000.0))
        if self.chest_fps is not None:
            _set(self, "chest_fps", _number(self.chest_fps, "chest_fps", 1.0, 1000.0))
        if not isinstance(self.strobe, StrobeInfo):
            _problem("strobe", "expected a StrobeInfo")
        if isinstance(self.activities, str) or not isinstance(self.activities, Sequence):
            _problem("activities", f"expected a list of activity names, got {_describe(self.activities)}")
        _set(self, "activities", tuple(_ident(a, f"activities[{i}]") for i, a in enumerate(self.activities)))
        if not isinstance(self.notes, str):
            _problem("notes", f"expected a string, got {_describe(self.notes)}")

    @property
    def nominal_chest_fps(self) -> float:
        return self.fps if self.chest_fps is None else self.chest_fps

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TakeInfo:
        d = _keys(d, "", ("take_id", "room_id", "subject_id", "fps", "strobe"), ("activities", "chest_fps", "notes"))
        with _within("strobe"):
            strobe = StrobeInfo.from_dict(d["strobe"])
        activities = d.get("activities")
        return cls(
            d["take_id"],
            d["room_id"],
            d["subject_id"],
            d["fps"],
            strobe,
            () if activities is None else activities,
            d.get("chest_fps"),
            d.get("notes") or "",
        )

    def to_dict(self) -> dict[str, Any]:
        out = {
            "take_id": self.take_id,
            "room_id": self.room_id,
            "subject_id": self.subject_id,
            "fps": self.fps,
            "strobe": self.strobe.to_dict(),
            "activities": list(self.activities),
        }
        if self.chest_fps is not None:
            out["chest_fps"] = self.chest_fps
        if self.notes:
            out["notes"] = self.notes
        return out

    @classmethod
    def from_json(cls, path: str | PathLike[str]) -> TakeInfo:
        path = Path(path)
        d = read_json(path)
        with _in_file(path):
            return cls.from_dict(d)

    def to_json(self, path: str | PathLike[str]) -> None:
        write_json_atomic(path, self.to_dict())


@dataclass(frozen=True, eq=False)
class SubjectInfo:
    """Everything in subject.json: metres; ``hand_length_m`` wrist crease to middle fingertip
    (0.1-0.3, and 6-16 % of the height), ``hand_width_m`` across the metacarpal heads (0.04-0.15,
    below the length)."""

    subject_id: str
    height_m: float
    hand_length_m: float
    hand_width_m: float
    sex: str | None = None
    build: str | None = None

    def __post_init__(self) -> None:
        _set(self, "subject_id", _ident(self.subject_id, "subject_id"))
        h = _number(self.height_m, "height_m", 0.5, 2.5, unit="metres")
        hl = _number(self.hand_length_m, "hand_length_m", 0.1, 0.3, unit="metres")
        hw = _number(self.hand_width_m, "hand_width_m", 0.04, 0.15, unit="metres")
        if not 0.06 <= hl / h <= 0.16:
            _problem("hand_length_m", f"{hl} m is {100 * hl / h:.1f} % of height_m {h} m; expected 6-16 %")
        if hw >= hl:
            _problem("hand_width_m", f"{hw} m is not below hand_length_m {hl} m")
        _set(self, "height_m", h)
        _set(self, "hand_length_m", hl)
        _set(self, "hand_width_m", hw)
        if self.sex is not None and self.sex not in _SEXES:
            _problem("sex", f"expected one of {', '.join(_SEXES)}, got {_describe(self.sex)}")
        if self.build is not None:
            _ident(self.build, "build")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SubjectInfo:
        d = _keys(d, "", ("subject_id", "height_m", "hand_length_m", "hand_width_m"), ("sex", "build"))
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        out = {
            "subject_id": self.subject_id,
            "height_m": self.height_m,
            "hand_length_m": self.hand_length_m,
            "hand_width_m": self.hand_width_m,
        }
        if self.sex is not None:
            out["sex"] = self.sex
        if self.build is not None:
            out["build"] = self.build
        return out

    @classmethod
    def from_json(cls, path: str | PathLike[str]) -> SubjectInfo:
        path = Path(path)
        d = read_json(path)
        with _in_file(path):
            return cls.from_dict(d)

    def to_json(self, path: str | PathLike[str]) -> None:
        write_json_atomic(path, self.to_dict())


# --------------------------------------------------------------------------------------------
# the take directory


def room_video_path(take_dir: str | PathLike[str], camera_id: str) -> Path:
    """``<take_dir>/room/<camera_id>.mp4``."""
    return Path(take_dir) / "room" / f"{camera_id}.mp4"


def chest_video_path(take_dir: str | PathLike[str], side: str) -> Path:
    """``<take_dir>/chest/<side>.mp4`` for side ``"left"``/``"right"``."""
    if side not in CHEST_SIDES:
        raise ValueError(f"side: expected 'left' or 'right', got {side!r}")
    return Path(take_dir) / "chest" / f"{side}.mp4"


@dataclass(frozen=True, eq=False)
class Capture:
    """A validated take directory.

    Attributes:
        root: the take directory.
        calibration, take, subject: parsed metadata.
        room_videos: camera id -> video path (sorted by id). chest_videos: side -> video path.
        room_video_info, chest_video_info: probed :class:`VideoInfo` per video, or None when loaded
            with ``check_videos=False``.
    """

    root: Path
    calibration: Calibration
    take: TakeInfo
    subject: SubjectInfo
    room_videos: Mapping[str, Path]
    chest_videos: Mapping[str, Path]
    room_video_info: Mapping[str, VideoInfo] | None = None
    chest_video_info: Mapping[str, VideoInfo] | None = None

    @property
    def room_camera_ids(self) -> list[str]:
        return list(self.room_videos)

    def room_camera(self, camera_id: str) -> PinholeCamera:
        """``PinholeCamera`` of room camera ``camera_id`` (KeyError listing the ids if unknown)."""
        try:
            calib = self.calibration.room_cameras[camera_id]
        except KeyError:
            raise KeyError(f"{self.root}: no room camera {camera_id!r}; have {self.room_camera_ids}") from None
        return calib.to_camera()

    def chest_camera(self, side: str, R: np.ndarray | None = None, t: np.ndarray | None = None) -> FisheyeCamera:
        """``FisheyeCamera`` of chest camera ``side`` with pose (R, t) cam_from_world (default identity)."""
        if side not in CHEST_SIDES:
            raise ValueError(f"side: expected 'left' or 'right', got {side!r}")
        return self.calibration.chest_cameras[side].to_camera(R, t)


def _check_video(
    info: VideoInfo, width: int, height: int, nominal_fps: float, calib_field: str, fps_field: str
) -> None:
    if (info.width, info.height) != (width, height):
        raise CaptureError(
            info.path,
            f"video is {info.width}x{info.height} but calibration.json {calib_field}.image_size is [{width}, {height}]",
            "image_size",
        )
    if abs(info.fps - nominal_fps) > FPS_REL_TOL * nominal_fps:
        raise CaptureError(
            info.path,
            f"video runs at {info.fps:g} fps but take.json {fps_field} is {nominal_fps:g} "
            f"(must agree within {100 * FPS_REL_TOL:g} %)",
            "fps",
        )


def load_capture(
    take_dir: str | PathLike[str],
    check_videos: bool = True,
    max_frame_count_spread: int | None = None,
) -> Capture:
    """Load and validate a take directory.

    Always: the three JSON files (schemas above), ``take.subject_id == subject.subject_id``,
    ``take.take_id`` = the folder's name (of its resolved path, for a link), one
    ``room/<id>.mp4`` per calibrated room camera and no uncalibrated ones, both chest videos.
    With ``check_videos``: every video opens and decodes to its last frame (:func:`probe_video`),
    its size equals the calibrated ``image_size``, its fps the nominal fps within 1 %, and the room
    videos' frame counts differ by at most ``max_frame_count_spread`` frames (default
    ``round(DEFAULT_MAX_START_SPREAD_S * fps)``: cameras start at different times and drop frames).

    Raises:
        CaptureError: naming the file and field of the first problem found.
    """
    root = Path(take_dir)
    if not root.is_dir():
        raise CaptureError(root, "take directory does not exist")
    calibration = Calibration.from_json(root / CALIBRATION_FILE)
    take = TakeInfo.from_json(root / TAKE_FILE)
    subject = SubjectInfo.from_json(root / SUBJECT_FILE)
    if take.subject_id != subject.subject_id:
        raise CaptureError(
            root / SUBJECT_FILE,
            f"'{subject.subject_id}' differs from take.json subject_id '{take.subject_id}'",
            "subject_id",
        )
    if take.take_id != root.resolve().name:
        raise CaptureError(
            root / TAKE_FILE,
            f"'{take.take_id}' differs from the take's folder name "
            f"'{root.resolve().name}' (stages name their outputs by take_id)",
            "take_id",
        )

    room_videos = {cid: room_video_path(root, cid) for cid in calibration.room_cameras}
    chest_videos = {side: chest_video_path(root, side) for side in CHEST_SIDES}
    for cid, p in room_videos.items():
        if not p.is_file():
            raise CaptureError(p, f"video file missing for room camera '{cid}' (calibration.json room_cameras.{cid})")
    for side, p in chest_videos.items():
        if not p.is_file():
            raise CaptureError(
                p, f"video file missing for chest camera '{side}' (calibration.json chest_cameras.{side})"
            )
    extra = sorted(p for p in (root / "room").glob("*.mp4") if p.stem not in room_videos)
    if extra:
        raise CaptureError(
            extra[0], f"video has no calibration: calibration.json room_cameras has no '{extra[0].stem}'"
        )

    room_info = chest_info = None
    cam: RoomCameraCalib | ChestCameraCalib
    if check_videos:
        room_info = {}
        for cid, p in room_videos.items():
            info = probe_video(p)
            cam = calibration.room_cameras[cid]
            _check_video(info, cam.width, cam.height, take.fps, f"room_cameras.{cid}", "fps")
            room_info[cid] = info
        chest_info = {}
        for side, p in chest_videos.items():
            info = probe_video(p)
            cam = calibration.chest_cameras[side]
            _check_video(
                info,
                cam.width,
                cam.height,
                take.nominal_chest_fps,
                f"chest_cameras.{side}",
                "chest_fps" if take.chest_fps is not None else "fps",
            )
            chest_info[side] = info
        spread_max = (
            round(DEFAULT_MAX_START_SPREAD_S * take.fps)
            if max_frame_count_spread is None
            else int(max_frame_count_spread)
        )
        counts = {cid: info.frame_count for cid, info in room_info.items()}
        spread = max(counts.values()) - min(counts.values())
        if spread > spread_max:
            listing = ", ".join(f"{cid}: {n}" for cid, n in counts.items())
            raise CaptureError(
                root / "room",
                f"room videos' frame counts differ by {spread} frames ({listing}), "
                f"more than max_frame_count_spread={spread_max}",
                "frame_count",
            )
    return Capture(
        root=root,
        calibration=calibration,
        take=take,
        subject=subject,
        room_videos=room_videos,
        chest_videos=chest_videos,
        room_video_info=room_info,
        chest_video_info=chest_info,
    )


def find_captures(*roots: str | PathLike[str]) -> list[Path]:
    """The take directories (those holding a take.json) given by ``roots``: each root is a take
    directory itself or a folder searched for them at any depth; sorted per root, in root order.

    This is the one take discovery of every stage. Hidden directories (names starting with
    ``.``, e.g. unfinished atomic writes) are skipped and a take directory is not searched
    further. Symbolic links to folders are followed (a dataset may live on another disk), each
    real folder once, so a link cycle cannot loop.

    Raises:
        CaptureError: a root is not a directory, or no take directory is found.
    """
    found: list[Path] = []
    seen: set[str] = set()
    for root in map(Path, roots):
        if not root.is_dir():
            raise CaptureError(root, "captures root does not exist or is not a directory")
        mine = []
        for dirpath, dirnames, filenames in os.walk(root, followlinks=True):
            real = os.path.realpath(dirpath)
            if real in seen:
                dirnames.clear()
                continue
            seen.add(real)
            if TAKE_FILE in filenames:
                mine.append(Path(dirpath))
                dirnames.clear()
            else:
                dirnames[:] = [d for d in dirnames if not d.startswith(".")]
        found += sorted(mine)
    if not found:
        raise CaptureError(
            Path(roots[0]) if roots else Path("."), f"no take directory (a folder holding {TAKE_FILE}) found"
        )
    check_unique_take_ids(found)
    return found


def check_unique_take_ids(takes: list[Path]) -> None:
    """Raise :class:`CaptureError` when two take directories would share a take id (= the
    resolved folder's name, which :func:`load_capture` enforces), since their outputs would land
    in one folder and one would be lost."""
    first: dict[str, Path] = {}
    for take in takes:
        name = Path(take).resolve().name
        if name in first:
            raise CaptureError(
                Path(take) / TAKE_FILE, f"take_id '{name}' is also the take id of {first[name]}", "take_id"
            )
        first[name] = Path(take)


def write_capture_metadata(
    take_dir: str | PathLike[str], calibration: Calibration, take: TakeInfo, subject: SubjectInfo
) -> None:
    """Write calibration.json, take.json and subject.json into ``take_dir`` (each atomically).

    Raises:
        ValueError: ``take.subject_id != subject.subject_id`` (nothing is written).
    """
    if take.subject_id != subject.subject_id:
        raise ValueError(f"subject: subject_id '{subject.subject_id}' differs from take.subject_id '{take.subject_id}'")
    root = Path(take_dir)
    root.mkdir(parents=True, exist_ok=True)
    calibration.to_json(root / CALIBRATION_FILE)
    take.to_json(root / TAKE_FILE)
    subject.to_json(root / SUBJECT_FILE)


#: fewest frames a video must hold for the stages (the keypoint interpolation needs two)
MIN_VIDEO_FRAMES = 2


def check_capture_for_stages(take_dir: str | PathLike[str], *, min_views: int) -> str:
    """Validate a take as the stages will read it — :func:`load_capture` with its videos, then
    every video decoded to its end against its header's frame count, at least
    :data:`MIN_VIDEO_FRAMES` frames per video, and at least ``min_views`` room cameras (the
    triangulation's ``min_views``). Returns a one-line description of the take.

    Raises:
        CaptureError: naming the file (and field) of the first problem found.
    """
    from reach.io.video import probe_video

    cap = load_capture(take_dir, check_videos=True)
    n_room = len(cap.room_videos)
    if n_room < min_views:
        raise CaptureError(
            Path(take_dir) / CALIBRATION_FILE,
            f"{n_room} room camera(s), but triangulate.min_views is {min_views}: no joint could be triangulated",
            "room_cameras",
        )
    videos = {
        **{f"room {c}": p for c, p in cap.room_videos.items()},
        **{f"chest {s}": p for s, p in cap.chest_videos.items()},
    }
    counts = {}
    for name, path in videos.items():
        info = probe_video(path, verify="count")  # raises when fewer frames decode than the header says
        if info.frame_count < MIN_VIDEO_FRAMES:
            raise CaptureError(path, f"{info.frame_count} frame(s); the stages need at least {MIN_VIDEO_FRAMES}")
        counts[name] = info.frame_count
    return (
        f"take {cap.take.take_id}, room {cap.take.room_id}, {n_room} room cameras "
        f"({', '.join(f'{c.split()[1]}: {n} frames' for c, n in counts.items() if c.startswith('room'))}), "
        f"{len(cap.chest_videos)} chest cameras, {len(cap.calibration.markers.corners)} markers"
    )
