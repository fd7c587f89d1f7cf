"""``reach sync``: strobe synchronisation of a take's cameras.

Every camera of a take runs on its own clock. Its frame ``k`` starts exposing row 0 at
``k / fps`` on its own clock (``fps`` is the camera's nominal rate from take.json), and this stage
finds for each camera the affine map onto the *reference* clock (the first room camera id,
sorted, whose frame ``k`` starts at ``k / fps``)::

    t_ref = A · (k / fps) + B          (seconds; A: rate ratio, B: offset)

from the strobe flashed before and after the take (take.json ``strobe``).

Flash detection (:func:`scan_video`). Per frame, the gray image is box-averaged 4:1 along
each row and a robust per-row statistic is taken: the median of the row's pixels that are not
black in the first frames (the black border of a fisheye). Its ratio to a running median of the
same row over ``baseline_frames`` neighbouring frames is 1 where no flash is seen. A rolling
shutter exposes rows one after another, so a flash shorter than a frame lights a *band* of rows
(and may straddle two frames: the bottom of one and the top of the next). Rows brighter than
``1 + max(min_rise, noise_k · σ)`` (σ: robust spread of the ratio) are lit; a band must reach
``1 + min_peak`` somewhere. Its two edges are located to a fraction of a row where the ratio
crosses the threshold. With ``ρ`` the readout time (row 0 to row H) and ``u = row / H``, the edges
start exposing at camera times

    bottom (last lit row):  k/fps + u ρ       = φ          (the flash's end: independent of exposure)
    top    (first lit row): k/fps + u ρ + w   = φ          (w: exposure + flash duration)

where φ is the flash's time on that camera's clock (up to a constant shared by all cameras).
Rows whose baseline is so bright that a flash would saturate them cannot show one: a band may
run through them, but no edge is taken next to them.

Assumptions: ``ρ`` and ``w`` are unknown but shared by the cameras of one kind (room cameras
of one image height; chest cameras likewise) and are estimated from the data together with
everything else; another kind's values are tied to the reference kind's with a 2 ms standard
deviation, which only matters where its own flashes cannot separate ``ρ`` from ``w`` (each
flash showing one edge at the same place). The strobe's onsets within a burst are
``flash_period_s`` apart; |A - 1| <= ``max_drift_ppm``, far below ``match_tol ·
flash_period_s / take duration``; the flash is brighter than the room. A global-shutter
camera, which lights whole frames, gives no edges and fails.

Time models (:func:`solve_time_models`). Which flash events are the strobe's follows a burst
model: a burst is ``n_flashes`` flashes ``flash_period_s`` apart, each lighting a band as long
as the camera kind's band time ``w`` (exposure + flash), and the interval from the start to the
end burst is the same on every camera's clock up to drift.
Each camera's readings are the start/end burst pairs its events fill on the period grid; the
reference camera's reading that the most flash edges of all cameras agree with fixes the
interval, and each camera takes its largest reading that agrees (:func:`_choose_bursts`). Other
bright events — a photo flash, a lamp, a reflection seen by a few cameras, before, inside,
beside or after the bursts, even in the same frames as a flash (every band of a frame is an
event) — fit no reading the cameras share. This is done first on coarse times (readout = one
frame period, w = 0), which give each kind's ``ρ`` and ``w`` (robustly: edges more than 3 ms
off are left out); then again on the edge times those give, where a flash must lie within 3 ms
of its slot, edge by edge (a band widened by an overlapping bright event keeps the edge that
fits), until the choice holds. Each camera's numbering is aligned with the reference camera's by
the only index shift that makes both bursts agree on one offset. Then one linear least-squares
problem over all cameras estimates every camera's ``A``, ``B``, each camera kind's ``ρ`` and
``w``, and each flash's time ``G`` on the reference clock, from ``A·φ + B = G`` for every edge
and ``G_i - G_j = (i - j) · flash_period_s`` within a burst; the drift ``A - 1`` and the offset
come with their standard deviations from its covariance (each edge at least 0.1 ms).
While an edge's residual exceeds ``outlier_ms``, one edge of the worst camera is rejected (the
one whose removal leaves the smallest residual with a plausible drift). A camera with no flash,
one flash, only one of two bursts, spacing that does not fit the pattern, an ambiguous
numbering, or flashes that stay inconsistent is reported ``"failed"`` with its reason (never
given a zero offset); if the reference camera fails, the take fails with a
:class:`CaptureError` naming its video.

Dropped frames (:func:`find_dropped`): a slot whose image equals the previous one up to
compression noise — fewer than ``dup_ratio`` times as many pixels changing by more than
``dup_level`` gray levels as in the neighbouring frames, which must show motion (at least
``dup_min_motion_px`` such pixels). A still scene makes a copy undetectable (and harmless).

Outputs per take under ``<out>/<take_id>/``: ``time_model.json`` and the synchronised frame table
``frames/`` (shards; one row per reference frame and camera: ``ref_frame``, ``time_ref``,
``camera``, ``frame`` (nearest frame of that camera, -1 if none within half its frame period, or
a dropped duplicate, or the camera failed), ``dt_s`` (that frame's reference time minus
``time_ref``; NaN where ``frame`` is -1)).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import cv2
import numpy as np

from reach.io.capture import CHEST_SIDES, Capture, StrobeInfo
from reach.io.errors import CaptureError
from reach.io.video import iter_frames
from reach.params import SyncParams

__all__ = [
    "SyncParams",
    "Edge",
    "FlashEvent",
    "VideoFlashes",
    "SyncResult",
    "scan_video",
    "find_dropped",
    "solve_time_models",
    "sync_take",
    "frame_table",
    "chest_camera_id",
]

#: Gray level below which a pixel of the first frames counts as outside the image (fisheye border).
DARK_LEVEL = 16
#: Fewest valid box-averaged columns for a row to be measured.
MIN_VALID_COLUMNS = 4
#: Columns averaged into one before the per-row median.
COLUMN_BOX = 4
#: Frames whose pixel-wise maximum defines the valid-pixel mask.
MASK_FRAMES = 8
#: Gray level at which a row statistic saturates (a row whose baseline times the lit threshold
#: reaches it cannot show a flash).
SATURATED = 250
#: Fewest rows of a flash band.
MIN_BAND_ROWS = 3
#: Half-width (frames) of the neighbourhood whose motion level judges a frame a duplicate.
DUP_NEIGHBOURS = 4


def chest_camera_id(side: str) -> str:
    """Camera id of a chest camera in the time model: ``chest_left`` / ``chest_right``."""
    return f"chest_{side}"


# --------------------------------------------------------------------------------------------
# Flash detection in one video
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Edge:
    """One edge of a flash band.

    Attributes:
        frame: frame index.
        row: fractional row (0 = top row) where the brightness ratio crosses the threshold.
        top: True for the first lit row (rising edge), False for the last lit row.
    """

    frame: int
    row: float
    top: bool


@dataclass(frozen=True)
class FlashEvent:
    """One flash as seen by one camera: the (non-duplicate) frames it lights, in order, and the
    band edges visible in them (none where the band runs off the image or into the readout gap)."""

    frames: tuple[int, ...]
    edges: tuple[Edge, ...]
    peak: float


@dataclass(frozen=True)
class VideoFlashes:
    """What :func:`scan_video` found in one video.

    Attributes:
        path: the video.
        n_frames, height: frame count and image rows.
        threshold: brightness ratio above which a row counted as lit.
        lit_frames: every frame showing a flash band (duplicates of a lit frame included).
        dropped_frames: frames detected as copies of the previous frame.
        events: the flashes, in time order.
        seeing: ``(n_frames, height)`` bool, the rows of each frame that would show a flash (in
            the image, dark enough to brighten by ``min_peak`` unsaturated, the frame not a
            dropped copy); None when not measured. What tells "no flash here" from "blind here".
    """

    path: Path
    n_frames: int
    height: int
    threshold: float
    lit_frames: tuple[int, ...]
    dropped_frames: tuple[int, ...]
    events: tuple[FlashEvent, ...]
    seeing: np.ndarray | None = field(default=None, compare=False, repr=False)


def _measure(path: Path, dup_level: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One decoding pass: per-row statistic (K, H) float32, valid rows (H,) bool, and per frame the
    number of pixels whose gray level changed by more than ``dup_level`` since the previous frame
    (K,) int64 (0 for frame 0)."""
    stats, changed = [], []
    pending: list[np.ndarray] = []  # box-averaged frames waiting for the mask
    mask = None
    prev = None

    def row_stat(small: np.ndarray) -> np.ndarray:
        invalid, fill = mask
        small = small.copy()
        np.copyto(small, fill, where=invalid)  # half of the invalid pixels 0, half 255: median unchanged
        return np.sort(small, axis=1, kind="stable")[:, small.shape[1] // 2]

    def make_mask(frames: list[np.ndarray]):
        invalid = np.max(frames, axis=0) < DARK_LEVEL
        parity = np.cumsum(invalid, axis=1) % 2
        fill = np.where(parity == 1, 0, 255).astype(np.uint8)
        return invalid, fill

    for _, frame in iter_frames(path):
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        h, w = gray.shape
        small = cv2.resize(gray, (max(w // COLUMN_BOX, 1), h), interpolation=cv2.INTER_AREA)
        changed.append(
            0
            if prev is None
            else cv2.countNonZero(cv2.threshold(cv2.absdiff(gray, prev), dup_level, 255, cv2.THRESH_BINARY)[1])
        )
        prev = gray
        if mask is None:
            pending.append(small)
            if len(pending) == MASK_FRAMES:
                mask = make_mask(pending)
                stats.extend(row_stat(s) for s in pending)
                pending = []
        else:
            stats.append(row_stat(small))
    if mask is None:  # short video: the mask from all of its frames
        if not pending:
            raise CaptureError(path, "video has no decodable frames")
        mask = make_mask(pending)
        stats.extend(row_stat(s) for s in pending)
    valid_rows = (~mask[0]).sum(axis=1) >= min(MIN_VALID_COLUMNS, mask[0].shape[1])
    return np.asarray(stats, np.float32), valid_rows, np.asarray(changed, np.int64)


def _brightness_ratio(stats: np.ndarray, valid_rows: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-row statistic over its running temporal median, (K, H) (1 on unmeasured rows), and
    that baseline (K, H) in gray levels."""
    from scipy.ndimage import median_filter  # here: evaluation imports this module for its time models

    base = median_filter(stats, size=(min(window, len(stats) | 1), 1), mode="nearest")
    ok = (base >= DARK_LEVEL / 2) & valid_rows[None, :]
    return np.where(ok, stats / np.maximum(base, 1.0), 1.0), base


def _bands(ratio: np.ndarray, blind: np.ndarray, lo: int, hi: int, threshold: float, min_peak: float):
    """The flash bands of one frame's row ratios (H,) within the measured rows ``lo..hi``, top
    to bottom (two flashes, or a flash and another bright event, can light two bands of one
    frame).

    ``blind`` (H,) marks rows too bright to show a flash (their baseline times the threshold
    saturates): a band may run through them, but an edge next to one (or at ``lo``/``hi``) is
    not an edge. Returns ``[(top_row | None, bottom_row | None, peak)]`` with fractional edge
    rows, one per run of lit rows that qualifies (at least ``MIN_BAND_ROWS`` lit rows, one
    brightened by ``min_peak``).
    """
    seg, dark = ratio[lo : hi + 1], blind[lo : hi + 1]
    lit = seg > threshold
    if not lit.any():
        return []
    d = np.diff(np.concatenate([[0], (lit | dark).astype(np.int8), [0]]))
    out = []
    for s, e in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1):
        on = lit[s : e + 1]
        if on.sum() < MIN_BAND_ROWS:
            continue
        peak = float(seg[s : e + 1][on].max())
        if peak < 1.0 + min_peak:
            continue
        top = bottom = None
        if s > 0 and lit[s]:  # crossing between rows s-1 (below) and s (above)
            top = float(lo + s - 1 + (threshold - seg[s - 1]) / (seg[s] - seg[s - 1]))
        if e < len(seg) - 1 and lit[e]:
            bottom = float(lo + e + (seg[e] - threshold) / (seg[e] - seg[e + 1]))
        out.append((top, bottom, peak))
    return out


def find_dropped(changed: np.ndarray, lit: Sequence[int], options: SyncParams = SyncParams()) -> np.ndarray:
    """Frames that are copies of the previous frame.

    Args:
        changed: (K,) per frame, pixels changed by more than ``dup_level`` since the previous
            frame (entry 0 unused).
        lit: frames showing a flash (their changes are not motion).
    Returns:
        sorted (D,) int64 frame indices: frames changing fewer than ``dup_ratio`` times the median
        of their flash-free neighbours (within ``DUP_NEIGHBOURS`` frames), which must reach
        ``dup_min_motion_px``. A frame after a lit frame is judged against the flash's own change.
    """
    changed = np.asarray(changed)
    if changed.ndim != 1:
        raise ValueError(f"changed: expected shape (K,), got {changed.shape}")
    n = len(changed)
    lit_set = {int(k) for k in lit}
    clean = np.array([j not in lit_set and j - 1 not in lit_set for j in range(n)])
    clean[:1] = False
    out = []
    for k in range(1, n):
        lo, hi = max(1, k - DUP_NEIGHBOURS), min(n, k + DUP_NEIGHBOURS + 1)
        idx = [j for j in range(lo, hi) if j != k and clean[j]]
        level = float(np.median(changed[idx])) if idx else 0.0
        if k - 1 in lit_set:
            level = max(level, float(changed[k - 1]))
        if level >= options.dup_min_motion_px and changed[k] <= options.dup_ratio * level:
            out.append(k)
    return np.asarray(out, np.int64)


def scan_video(path: str | PathLike[str], options: SyncParams = SyncParams()) -> VideoFlashes:
    """Find flash bands, their edges, and dropped frames in one video (one decoding pass).

    Raises:
        CaptureError: the video is missing or cannot be decoded.
    """
    path = Path(path)
    stats, valid_rows, changed = _measure(path, options.dup_level)
    n, height = stats.shape
    if not valid_rows.any():
        return VideoFlashes(path, n, height, np.inf, (), (), ())
    rows = np.flatnonzero(valid_rows)
    lo, hi = int(rows[0]), int(rows[-1])
    ratio, base = _brightness_ratio(stats, valid_rows, options.baseline_frames)
    sigma = 1.4826 * float(np.median(np.abs(ratio[:, lo : hi + 1] - 1.0)))
    threshold = 1.0 + max(options.min_rise, options.noise_k * sigma)
    blind = base * threshold >= SATURATED
    bands = [_bands(ratio[k], blind[k], lo, hi, threshold, options.min_peak) for k in range(n)]
    lit = [k for k in range(n) if bands[k]]
    dropped = find_dropped(changed, lit, options)
    drop_set = set(dropped.tolist())
    events: list[FlashEvent] = []
    chain: list[tuple[int, tuple]] = []  # (frame, band) of the event being followed

    def close() -> None:
        if not chain:
            return
        (k0, first), (k1, last) = chain[0], chain[-1]
        edges = ([Edge(k0, first[0], True)] if first[0] is not None else []) + (
            [Edge(k1, last[1], False)] if last[1] is not None else []
        )
        events.append(FlashEvent(tuple(k for k, _ in chain), tuple(edges), max(b[2] for _, b in chain)))
        chain.clear()

    for k in lit:
        if k in drop_set:
            continue
        for j, band in enumerate(bands[k]):
            prev_k, prev = chain[-1] if chain else (None, None)
            runs_on = j == 0 and prev_k == k - 1 and prev[1] is None and band[0] is None
            if not runs_on:  # else the band runs off the bottom of one frame into the top of the next
                close()
            chain.append((k, band))
    close()
    seeing = valid_rows[None, :] & (base * (1.0 + options.min_peak) < SATURATED) & (base >= DARK_LEVEL / 2)
    seeing[list(drop_set)] = False
    return VideoFlashes(path, n, height, threshold, tuple(lit), tuple(dropped.tolist()), tuple(events), seeing)


# --------------------------------------------------------------------------------------------
# Time models of a take
# --------------------------------------------------------------------------------------------

#: Weight of the weak prior (readout = one frame period, w = 0) of the reference camera kind,
#: relative to one edge: it only decides what the data leave open.
WEAK_PRIOR = 1e-3
#: Other camera kinds' readout and band time are tied to the reference kind's with this standard
#: deviation (s): negligible when their own flashes determine them, decisive when they do not
#: (e.g. every flash of that kind shows only one edge at the same place in the frame).
SENSOR_TIE_S = 0.002
#: Standard deviation (s) of one edge's time, the unit weight of the least squares.
EDGE_SIGMA_S = 1e-4
#: How far (s) a flash may lie from its burst's slot once the sensors are known: 30 edge sigmas,
#: far below the spacing of the strobe's flashes and far above the timing noise.
FINE_TOL_S = 0.003
#: Most rounds of choosing the bursts on the measured sensors and measuring them again.
FINE_PASSES = 4


class _Failed(Exception):
    """A camera cannot be synchronised; the message is the reason."""


@dataclass
class _Cam:
    """Solver state of one camera."""

    cam_id: str
    fps: float
    group: str
    scan: VideoFlashes
    reason: str | None = None
    bursts: list | None = None  # per burst: [(event, flash index)], indices on the reference's numbering
    dropped_edges: set | None = None  # {(burst, event position, edge position)} rejected as outliers

    @property
    def period(self) -> float:
        return 1.0 / self.fps

    def edges(self):
        """Yield (burst, flash index, key, edge) for every edge not rejected."""
        for b, burst in enumerate(self.bursts):
            for e_i, (event, i) in enumerate(burst):
                for g_i, edge in enumerate(event.edges):
                    key = (b, e_i, g_i)
                    if key not in (self.dropped_edges or ()):
                        yield b, i, key, edge


class _LeastSquares:
    """A sparse-by-dict linear least-squares problem with named unknowns."""

    def __init__(self) -> None:
        self.cols: dict = {}
        self.rows: list[tuple[dict, float, object]] = []

    def add(self, coef: Mapping, rhs: float, tag=None) -> None:
        self.rows.append(({self.cols.setdefault(k, len(self.cols)): v for k, v in coef.items()}, rhs, tag))

    def _system(self) -> tuple[np.ndarray, np.ndarray]:
        M = np.zeros((len(self.rows), len(self.cols)))
        y = np.zeros(len(self.rows))
        for r, (coef, rhs, _) in enumerate(self.rows):
            for j, v in coef.items():
                M[r, j] = v
            y[r] = rhs
        return M, y

    def solve(self) -> tuple[dict, np.ndarray, list]:
        """Returns ({unknown: value}, residuals of the tagged rows, their tags)."""
        M, y = self._system()
        sol = np.linalg.lstsq(M, y, rcond=None)[0]
        tagged = [r for r, row in enumerate(self.rows) if row[2] is not None]
        res = M[tagged] @ sol - y[tagged]
        return {k: float(sol[j]) for k, j in self.cols.items()}, res, [self.rows[r][2] for r in tagged]

    def sigmas(self, unit_s: float) -> dict:
        """Standard deviation of every unknown: ``s² (MᵀM)⁻¹`` with ``s`` the residuals' RMS
        per degree of freedom, but at least ``unit_s`` (one row's assumed standard deviation):
        the edges' errors are not all independent noise (rows are discrete, video is compressed),
        so the floor keeps the figure an honest bound rather than an optimistic one."""
        M, y = self._system()
        sol = np.linalg.lstsq(M, y, rcond=None)[0]
        dof = len(y) - np.linalg.matrix_rank(M)
        s2 = max(float(np.sum((M @ sol - y) ** 2)) / dof if dof > 0 else 0.0, unit_s**2)
        cov = s2 * np.linalg.pinv(M.T @ M)
        return {k: float(np.sqrt(max(cov[j, j], 0.0))) for k, j in self.cols.items()}


def _add_sensor_priors(ls: _LeastSquares, cams: list[_Cam], ref: _Cam) -> None:
    """Weak prior on the reference kind's readout and band time; the other kinds tied to it."""
    tie = EDGE_SIGMA_S / SENSOR_TIE_S
    for g in sorted({c.group for c in cams}):
        for name, prior in (("rho", ref.period), ("w", 0.0)):
            if g == ref.group:
                ls.add({(name, g): WEAK_PRIOR}, WEAK_PRIOR * prior)
            else:
                ls.add({(name, g): tie, (name, ref.group): -tie}, 0.0)


def _edge_time(edge: Edge, cam: _Cam, rho: float, w: float) -> float:
    """Camera-clock time φ (s) of the flash from one edge, given readout ρ and band time w."""
    return edge.frame * cam.period + edge.row / cam.scan.height * rho + (w if edge.top else 0.0)


def _event_time(event: FlashEvent, cam: _Cam, rho: float, w: float) -> float:
    return float(np.mean([_edge_time(e, cam, rho, w) for e in event.edges]))


@dataclass(frozen=True)
class _Burst:
    """One reading of some of a camera's flash events as one strobe burst: ``members`` are
    (position in the camera's time-sorted events, slot 0..size-1, positions of the event's edges
    that fit the slot); ``slot0`` the camera time (s) of slot 0."""

    slot0: float
    members: tuple[tuple[int, int, tuple[int, ...]], ...]


def _burst_candidates(edge_times: list[np.ndarray], period: float, size: int, tol_s: float) -> list[_Burst]:
    """Every reading of flash events as one burst of ``size`` slots ``period`` apart, from
    ``edge_times`` (per event, time-sorted: the flash time (s) each of its edges gives): for each
    edge and each slot it could fill, per slot the event with an edge nearest to it within
    ``tol_s``, with those of its edges within ``tol_s``. An event's two edges disagree when
    another bright event overlaps the flash (the band's far edge is the other event's): the
    edge that still fits the slot is kept."""
    out: dict[tuple, _Burst] = {}
    for times in edge_times:
        for t in times:
            for j in range(size):
                members = []
                for i in range(size):
                    slot = t + (i - j) * period
                    near = [(float(np.abs(ts - slot).min()), k) for k, ts in enumerate(edge_times)]
                    d, k = min(near)
                    if d <= tol_s:
                        members.append((k, i, tuple(np.flatnonzero(np.abs(edge_times[k] - slot) <= tol_s).tolist())))
                key = tuple(members)
                if key not in out:
                    offs = [edge_times[k][g] - i * period for k, i, gs in members for g in gs]
                    out[key] = _Burst(float(np.mean(offs)), key)
    return list(out.values())


def _camera_events(cam: _Cam, rho: float, w: float) -> tuple[list[FlashEvent], list[np.ndarray]]:
    """A camera's flash events with band edges, sorted by time, and per event the flash time (s)
    on its clock that each edge gives at readout ``rho`` and band time ``w``. Raises _Failed when
    there are fewer than two."""
    events = [e for e in cam.scan.events if e.edges]
    n_found = len(cam.scan.events)
    if n_found == 0:
        raise _Failed("no flash found")
    if not events:
        raise _Failed(f"{n_found} flash(es) found but none shows a band edge (global shutter or saturated video?)")
    if len(events) == 1:
        raise _Failed("only one flash found")
    times = [np.array([_edge_time(g, cam, rho, w) for g in e.edges]) for e in events]
    order = np.argsort([t.mean() for t in times], kind="stable")
    return [events[i] for i in order], [times[i] for i in order]


def _readings(edge_times: list[np.ndarray], strobe: StrobeInfo, tol_s: float) -> list[tuple[_Burst, ...]]:
    """A camera's readings of the strobe: a start burst, and (when the strobe has one) an end
    burst wholly after it."""
    period = strobe.flash_period_s
    starts = _burst_candidates(edge_times, period, strobe.n_flashes_start, tol_s)
    if not strobe.n_flashes_end:
        return [(s,) for s in starts]
    ends = _burst_candidates(edge_times, period, strobe.n_flashes_end, tol_s)
    return [(s, e) for s in starts for e in ends if max(m[0] for m in s.members) < min(m[0] for m in e.members)]


def _size(reading: tuple[_Burst, ...]) -> int:
    """Edges a reading uses."""
    return sum(len(gs) for b in reading for _, _, gs in b.members)


def _interval(reading: tuple[_Burst, ...]) -> float:
    """Coarse time (s) from the start burst's slot 0 to the end burst's."""
    return reading[-1].slot0 - reading[0].slot0


def _choose_bursts(
    cams: list[_Cam], ref: _Cam, strobe: StrobeInfo, tol_s: float, max_drift: float, sensors: Mapping | None = None
) -> None:
    """Which of each camera's flash events are the strobe's, and which flash of its burst each is.

    The burst model: a burst is ``n_flashes`` flashes ``flash_period_s`` apart (each within
    ``tol_s``), and the interval from the start to the end burst is the same on every camera's
    clock up to drift (within ``tol_s + 2 · max_drift · interval``). Bright events that are not
    the strobe's (a photo flash, a lamp, a reflection seen by a few cameras; before, inside or
    after the bursts) fit no reading the other cameras share. Of the reference camera's
    readings, the one the most flash events of all cameras agree with is taken; each camera
    still in the race then takes its largest reading agreeing with it (``c.bursts``, flashes
    numbered within each burst) or gets ``c.reason`` naming what it lacks. With no end burst,
    each camera takes its largest start burst (the earliest of equals). Event times use each
    kind's readout and band time from ``sensors`` ({group: (ρ, w)}), or one frame period and 0
    (coarse) without. Raises _Failed for the reference camera."""
    period = strobe.flash_period_s
    data = {}
    for c in cams:
        if c.reason is not None:
            continue
        rho, w = sensors[c.group] if sensors is not None else (c.period, 0.0)
        try:
            events, times = _camera_events(c, rho, 0.0 if np.isnan(w) else w)
            span = float(times[-1].mean() - times[0].mean())
            if strobe.n_flashes_end and span < (max(strobe.n_flashes_start, strobe.n_flashes_end) - 0.5) * period:
                raise _Failed(
                    f"all {len(events)} flashes fall into one burst but take.json strobe has two "
                    "(drift cannot be measured)"
                )
            readings = _readings(times, strobe, tol_s)
            if not readings:
                what = "a burst" if not strobe.n_flashes_end else "a start and an end burst"
                raise _Failed(
                    f"its {len(events)} flash events at {[round(float(t.mean()), 3) for t in times]} s hold no {what} of "
                    f"{strobe.n_flashes_start} flashes {period} s apart"
                )
        except _Failed as err:
            if c is ref:
                raise
            c.reason = str(err)
            continue
        data[c.cam_id] = (events, readings)

    def slack(target: float) -> float:
        return tol_s + 2.0 * max_drift * abs(target)

    def agreeing(readings, target: float) -> list:
        return [r for r in readings if abs(_interval(r) - target) <= slack(target)]

    target = 0.0
    if strobe.n_flashes_end:
        # per camera its readings' intervals, sorted, with their sizes: the largest agreeing
        # size is a window of that order (readings grow with the square of a camera's events)
        by_interval = []
        for _, rs in data.values():
            iv, sz = np.array([_interval(r) for r in rs]), np.array([_size(r) for r in rs])
            order = np.argsort(iv)
            by_interval.append((iv[order], sz[order]))

        def support(r) -> tuple[int, int]:
            t, d = _interval(r), slack(_interval(r))
            windows = [sz[np.searchsorted(iv, t - d) : np.searchsorted(iv, t + d, "right")] for iv, sz in by_interval]
            return sum(int(w.max()) if len(w) else 0 for w in windows), _size(r)

        target = _interval(max(data[ref.cam_id][1], key=support))
    for c in cams:
        if c.cam_id not in data:
            continue
        events, readings = data[c.cam_id]
        if strobe.n_flashes_end:
            fits = agreeing(readings, target)
            if not fits:
                c.reason = (
                    f"none of its {len(events)} flash events form a start and an end burst consistent with the "
                    f"reference camera's ({target:.3f} s apart)"
                )
                continue
            best = max(fits, key=lambda r: (_size(r), -abs(_interval(r) - target)))
        else:
            best = max(readings, key=lambda r: (_size(r), -r[0].slot0))
        c.bursts = [
            [
                (FlashEvent(events[k].frames, tuple(events[k].edges[g] for g in gs), events[k].peak), i)
                for k, i, gs in b.members
            ]
            for b in best
        ]


def _fit_sensors(cams: list[_Cam], ref: _Cam, period: float) -> dict[str, tuple[float, float]]:
    """Readout ρ and band time w per camera kind from the within-burst spacing alone:
    ``k·P + u·ρ + [top]·w = c_(camera, burst) + i · period``. Robust: while an edge's residual
    exceeds :data:`FINE_TOL_S`, the worst edge is left out (an edge of another bright event
    merged with a flash, on coarse times), up to a third of them."""
    left_out: set = set()
    while True:
        ls = _LeastSquares()
        for c in cams:
            for b, i, key, e in c.edges():
                if (c.cam_id, key) in left_out:
                    continue
                coef = {("rho", c.group): e.row / c.scan.height, ("c", c.cam_id, b): -1.0}
                if e.top:
                    coef[("w", c.group)] = 1.0
                ls.add(coef, i * period - e.frame * c.period, (c.cam_id, key))
        _add_sensor_priors(ls, cams, ref)
        sol, res, tags = ls.solve()
        if not len(res):
            break
        worst = int(np.argmax(np.abs(res)))
        n_edges = len(res) + len(left_out)
        if abs(res[worst]) <= FINE_TOL_S or len(left_out) + 1 > n_edges / 3:
            break
        left_out.add(tags[worst])
    return {g: (sol[("rho", g)], sol.get(("w", g), 0.0)) for g in {c.group for c in cams}}


def _align_indices(cam: _Cam, ref: _Cam, sensors, strobe: StrobeInfo, tol: float) -> None:
    """Renumber ``cam``'s flashes onto the reference's numbering: the index shift per burst that
    keeps every burst within its flash count and makes all bursts agree on one clock offset.
    Raises _Failed when no shift, or more than one, fits."""
    period = strobe.flash_period_s
    sizes = [strobe.n_flashes_start, strobe.n_flashes_end]
    options = []
    for b, (mine, theirs) in enumerate(zip(cam.bursts, ref.bursts)):
        ref_i = np.array([i for _, i in theirs])
        anchor = np.mean([_event_time(e, ref, *sensors[ref.group]) - i * period for e, i in theirs])
        mine_t = np.array([_event_time(e, cam, *sensors[cam.group]) for e, _ in mine])
        mine_i = np.array([i for _, i in mine])
        cands = []
        for s in range(-sizes[b] + 1, sizes[b]):
            idx = np.concatenate([ref_i, mine_i + s])
            if idx.max() - idx.min() < sizes[b]:
                cands.append((s, float(np.mean(anchor + (mine_i + s) * period - mine_t))))
        options.append(cands)
    if len(options) == 1:
        fits = [(s,) for s, _ in options[0]]
    else:
        fits = [(s0, s1) for s0, o0 in options[0] for s1, o1 in options[1] if abs(o0 - o1) <= tol * period]
    if len(fits) > 1:  # e.g. one flash seen per burst: keep the numberings whose unseen flashes it could not see
        fits = [f for f in fits if not _sees_missing_flash(cam, f, sensors[cam.group], sizes, period)] or fits
    if len(fits) != 1:
        raise _Failed(
            "cannot number its flashes consistently with the reference camera "
            f"({'no' if not fits else len(fits)} consistent alignments)"
        )
    cam.bursts = [[(e, i + s) for e, i in burst] for burst, s in zip(cam.bursts, fits[0])]


def _sees_missing_flash(cam: _Cam, shifts, sensor: tuple[float, float], sizes, period: float) -> bool:
    """Whether numbering ``cam``'s flashes with ``shifts`` (per burst) puts a flash it did not
    record onto rows of a frame that would have shown it: the rows whose exposure starts within
    ``[φ - w, φ]`` of the flash time φ (readout ρ, band time w: ``sensor``), less
    ``MIN_BAND_ROWS`` at each end, holding ``2 · MIN_BAND_ROWS`` rows that see (``scan.seeing``).
    False when that cannot be told (no band time, or no ``seeing``)."""
    rho, w = sensor
    seeing, H = cam.scan.seeing, cam.scan.height
    if seeing is None or not np.isfinite(w) or not rho > 0:
        return False
    for burst, s, size in zip(cam.bursts, shifts, sizes):
        seen = {i + s for _, i in burst}
        anchor = np.mean([_event_time(e, cam, rho, w) - (i + s) * period for e, i in burst])
        for u in set(range(size)) - seen:
            phi = anchor + u * period
            for k in range(int(np.floor((phi - w - rho) / cam.period)), int(np.floor(phi / cam.period)) + 1):
                if not 0 <= k < len(seeing):
                    continue
                lo = int(np.ceil((phi - w - k * cam.period) * H / rho)) + MIN_BAND_ROWS
                hi = int(np.floor((phi - k * cam.period) * H / rho)) - MIN_BAND_ROWS
                if seeing[k, max(lo, 0) : min(hi, H - 1) + 1].sum() >= 2 * MIN_BAND_ROWS:
                    return True
    return False


def _joint_system(live: list[_Cam], ref: _Cam, strobe: StrobeInfo) -> _LeastSquares:
    """The joint least squares of the cameras ``live`` (the module docstring); edge rows are
    tagged (camera, edge key)."""
    fix_rate = strobe.n_flashes_end == 0
    ls = _LeastSquares()
    for c in live:
        for b, i, key, e in c.edges():
            t_frame = e.frame * c.period
            coef = {("rho", c.group): e.row / c.scan.height, ("G", b, i): -1.0}
            if e.top:
                coef[("w", c.group)] = 1.0
            if c is not ref:
                coef[("B", c.cam_id)] = 1.0
                if not fix_rate:
                    coef[("alpha", c.cam_id)] = t_frame
            ls.add(coef, -t_frame, (c, key))
    flashes = sorted(k for k in ls.cols if k[0] == "G")
    for b in sorted({k[1] for k in flashes}):
        idx = [k[2] for k in flashes if k[1] == b]
        for i in idx[1:]:
            ls.add({("G", b, i): 1.0, ("G", b, idx[0]): -1.0}, (i - idx[0]) * strobe.flash_period_s)
    _add_sensor_priors(ls, live, ref)
    return ls


def _solve_joint(live: list[_Cam], ref: _Cam, strobe: StrobeInfo):
    """One solve of the joint least squares: ({unknown: value}, edge residuals (s), their tags)."""
    return _joint_system(live, ref, strobe).solve()


def _joint_fit(cams: list[_Cam], ref: _Cam, strobe: StrobeInfo, outlier_s: float, max_drift: float):
    """The joint least squares over the cameras still in the race (see the module docstring).

    While some edge's residual exceeds ``outlier_s``, one edge of the camera with the worst
    residual is rejected: of its edges above ``outlier_s`` (at most four, worst first), the one
    whose removal leaves every burst seen and every drift ``|A - 1| <= max_drift`` with the
    smallest remaining residual (with two flashes per burst, a late flash and its partner have
    equal residuals; only the drift tells them apart). A camera left without an edge in some
    burst, with an implausible drift, or whose kind's readout comes out implausible, gets
    ``reason`` and is left out. Returns ({camera: (A, B)}, {group: (ρ, w or NaN)}, {camera:
    residuals (s)}, {camera: events used}); each model is (A, B, σ_A, σ_B), the σ from the least
    squares' covariance (0 for the reference and for a rate the strobe cannot measure). Raises
    _Failed for the reference camera."""
    for c in cams:
        c.dropped_edges = set()

    def fail(cam: _Cam, msg: str) -> None:
        if cam is ref:
            raise _Failed(msg)
        cam.reason = msg

    def score(live: list[_Cam], cam: _Cam, key) -> tuple:
        cam.dropped_edges.add(key)
        try:
            if len({b for b, _, _, _ in cam.edges()}) < len(cam.bursts):
                return (2, 0.0)
            sol, res, _ = _solve_joint(live, ref, strobe)
            drifts = [abs(sol.get(("alpha", c.cam_id), 0.0)) for c in live]
            return (int(max(drifts) > max_drift), float(np.abs(res).max()))
        finally:
            cam.dropped_edges.discard(key)

    while True:
        live = [c for c in cams if c.reason is None]
        sol, res, tags = _solve_joint(live, ref, strobe)
        worst = int(np.argmax(np.abs(res)))
        if abs(res[worst]) > outlier_s:
            cam = tags[worst][0]
            cands = sorted(
                ((abs(r), key) for r, (c, key) in zip(res, tags) if c is cam and abs(r) > outlier_s), reverse=True
            )[:4]
            scores = [score(live, cam, key) for _, key in cands]
            best = int(np.argmin([s[0] * 1e9 + s[1] for s in scores]))
            cam.dropped_edges.add(cands[best][1])
            if scores[best][0] == 2:
                fail(
                    cam,
                    f"flash events inconsistent with the other cameras (residual "
                    f"{1e3 * abs(res[worst]):.1f} ms > {1e3 * outlier_s:g} ms)",
                )
            continue
        drifting = [c for c in live if abs(sol.get(("alpha", c.cam_id), 0.0)) > max_drift]
        if drifting:
            for c in drifting:
                fail(c, f"clock drift {1e6 * sol[('alpha', c.cam_id)]:.0f} ppm exceeds {1e6 * max_drift:g} ppm")
            continue
        sensors = {g: (sol[("rho", g)], sol.get(("w", g), float("nan"))) for g in sorted({c.group for c in live})}
        implausible = [
            g for g, (rho, _) in sensors.items() if not 0 < rho <= 1.05 * next(c.period for c in live if c.group == g)
        ]
        if implausible:
            g = implausible[0]
            for c in live:
                if c.group == g:
                    fail(
                        c,
                        f"estimated rolling-shutter readout {1e3 * sensors[g][0]:.2f} ms of '{g}' "
                        "cameras is implausible",
                    )
            continue
        models, resid, used = {}, {}, {}
        sig = _joint_system(live, ref, strobe).sigmas(EDGE_SIGMA_S)
        for c in live:
            models[c.cam_id] = (
                1.0 + sol.get(("alpha", c.cam_id), 0.0),
                sol.get(("B", c.cam_id), 0.0),
                sig.get(("alpha", c.cam_id), 0.0),
                sig.get(("B", c.cam_id), 0.0),
            )
            resid[c.cam_id] = np.array([r for r, (cam, _) in zip(res, tags) if cam is c])
            used[c.cam_id] = len({key[:2] for _, _, key, _ in c.edges()})
        return models, sensors, resid, used


def solve_time_models(
    scans: Mapping[str, VideoFlashes],
    fps: Mapping[str, float],
    groups: Mapping[str, str],
    reference: str,
    strobe: StrobeInfo,
    options: SyncParams = SyncParams(),
) -> dict:
    """Time model of every camera relative to ``reference`` from its flash events.

    Args:
        scans: camera id -> :func:`scan_video` result.
        fps: camera id -> nominal frame rate (Hz).
        groups: camera id -> kind sharing readout and exposure (e.g. ``room_480``).
        reference: the reference camera id (a key of ``scans``).
        strobe: the take's strobe pattern.
    Returns:
        ``{"reference", "fps", "cameras": {id: {"status", "reason", "A", "B", "drift_ppm",
        "drift_sigma_ppm", "offset_sigma_ms", "fps", "n_events", "rms_residual_ms", "flash_frames",
        "dropped_frames"}}, "sensors": {group: {"readout_s", "band_s", "cameras"}}, "model"}``;
        ``drift_ppm`` is ``(A - 1)·10⁶`` and the ``*_sigma_*`` its and ``B``'s standard deviations
        (least-squares covariance); failed cameras have these and ``rms_residual_ms`` None.
    Raises:
        CaptureError: the reference camera cannot be synchronised (names its video).
    """
    if reference not in scans:
        raise ValueError(f"reference: {reference!r} is not among the cameras {sorted(scans)}")
    tol = options.match_tol
    cams = [_Cam(cid, float(fps[cid]), groups[cid], scans[cid]) for cid in scans]
    ref = next(c for c in cams if c.cam_id == reference)
    try:
        # Coarse times find the bursts well enough to measure the sensors; the times they give
        # then tell the strobe's flashes from other bright events to a few milliseconds. A bright
        # event merged with a flash biases the first sensor estimate, so choose and measure again
        # until the choice holds.
        max_drift, period = 1e-6 * options.max_drift_ppm, strobe.flash_period_s
        _choose_bursts(cams, ref, strobe, tol * period, max_drift)
        candidates = [c for c in cams if c.reason is None]
        sensors = _fit_sensors(candidates, ref, period)
        for _ in range(FINE_PASSES):
            previous = [c.bursts for c in candidates]
            for c in candidates:
                c.reason = None
            _choose_bursts(candidates, ref, strobe, FINE_TOL_S, max_drift, sensors)
            live = [c for c in candidates if c.reason is None]
            sensors = _fit_sensors(live, ref, period)
            if [c.bursts for c in candidates] == previous:
                break
        for c in live:
            if c is not ref:
                try:
                    _align_indices(c, ref, sensors, strobe, tol)
                except _Failed as err:
                    c.reason = str(err)
        models, sensors, resid, used = _joint_fit(
            cams, ref, strobe, 1e-3 * options.outlier_ms, 1e-6 * options.max_drift_ppm
        )
    except _Failed as err:
        raise CaptureError(
            ref.scan.path, f"reference camera '{reference}': {err}; cannot synchronise the take"
        ) from None
    cameras = {}
    for c in cams:
        entry = {
            "status": "ok" if c.reason is None else "failed",
            "reason": c.reason,
            "fps": c.fps,
            "A": None,
            "B": None,
            "drift_ppm": None,
            "drift_sigma_ppm": None,
            "offset_sigma_ms": None,
            "n_events": len(c.scan.events),
            "rms_residual_ms": None,
            "flash_frames": list(c.scan.lit_frames),
            "dropped_frames": list(c.scan.dropped_frames),
        }
        if c.reason is None:
            a, b, sa, sb = models[c.cam_id]
            entry.update(
                A=a,
                B=b,
                drift_ppm=1e6 * (a - 1.0),
                drift_sigma_ppm=1e6 * sa,
                offset_sigma_ms=1e3 * sb,
                n_events=used[c.cam_id],
                rms_residual_ms=float(1e3 * np.sqrt(np.mean(resid[c.cam_id] ** 2))),
            )
        cameras[c.cam_id] = entry
    sensor_out = {
        g: {
            "readout_s": rho,
            "band_s": None if np.isnan(w) else w,
            "cameras": sorted(c.cam_id for c in cams if c.group == g and c.reason is None),
        }
        for g, (rho, w) in sensors.items()
    }
    return {
        "reference": reference,
        "fps": ref.fps,
        "cameras": cameras,
        "sensors": sensor_out,
        "model": "t_ref = A * (k / fps) + B: seconds on the reference camera's clock at which frame k "
        "(of that camera, nominal rate fps) starts exposing its first row",
    }


# --------------------------------------------------------------------------------------------
# Frame table, evaluation helpers
# --------------------------------------------------------------------------------------------


def frame_table(model: Mapping, n_frames: Mapping[str, int]) -> dict[str, np.ndarray]:
    """The synchronised frame table: for every reference frame and every camera (in the model's
    order) the nearest frame of that camera (see the module docstring).

    Args:
        model: a time model (:func:`solve_time_models`).
        n_frames: camera id -> frame count of its video.
    Returns:
        columns ``ref_frame`` (R,) int64, ``time_ref`` (R,) float64 s, ``camera`` (R,) str,
        ``frame`` (R,) int64, ``dt_s`` (R,) float64 s; R = reference frames × cameras.
    """
    ref = model["reference"]
    k_ref = np.arange(n_frames[ref], dtype=np.int64)
    t_ref = k_ref / model["fps"]
    parts = {"ref_frame": [], "time_ref": [], "camera": [], "frame": [], "dt_s": []}
    for cam, entry in model["cameras"].items():
        frame = np.full(len(k_ref), -1, np.int64)
        dt = np.full(len(k_ref), np.nan)
        if entry["status"] == "ok":
            a, b, fps = entry["A"], entry["B"], entry["fps"]
            k = np.rint((t_ref - b) * fps / a).astype(np.int64)
            t_k = a * k / fps + b
            ok = (k >= 0) & (k < n_frames[cam]) & (np.abs(t_k - t_ref) <= 0.5 * a / fps + 1e-12)
            ok &= ~np.isin(k, entry["dropped_frames"])
            frame[ok], dt[ok] = k[ok], t_k[ok] - t_ref[ok]
        parts["ref_frame"].append(k_ref)
        parts["time_ref"].append(t_ref)
        parts["camera"].append(np.full(len(k_ref), cam, dtype=object))
        parts["frame"].append(frame)
        parts["dt_s"].append(dt)
    return {name: np.concatenate(v) for name, v in parts.items()}


# --------------------------------------------------------------------------------------------
# A take, the stage
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SyncResult:
    """Result of :func:`sync_take`: the time model (JSON-ready dict) and the frame table columns."""

    take_id: str
    time_model: dict
    frames: dict[str, np.ndarray]
    seconds: float


def sync_take(capture: Capture, options: SyncParams = SyncParams()) -> SyncResult:
    """Synchronise every camera of one take, loaded with its videos probed
    (:func:`reach.io.capture.load_capture`); reads only the videos.

    Raises:
        CaptureError: a corrupt video, or a reference camera that cannot be synchronised.
    """
    t0 = time.perf_counter()
    if capture.room_video_info is None or capture.chest_video_info is None:
        raise ValueError("capture: load it with check_videos=True (the frame counts are needed)")
    info = {**capture.room_video_info}
    videos = {**capture.room_videos}
    fps = {cid: capture.take.fps for cid in capture.room_videos}
    groups = {}
    for cid, inf in capture.room_video_info.items():
        groups[cid] = f"room_{inf.height}"
    for side in CHEST_SIDES:
        cid = chest_camera_id(side)
        videos[cid], info[cid] = capture.chest_videos[side], capture.chest_video_info[side]
        fps[cid] = capture.take.nominal_chest_fps
        groups[cid] = f"chest_{info[cid].height}"
    reference = sorted(capture.room_videos)[0]
    scans = {cid: scan_video(path, options) for cid, path in videos.items()}
    model = solve_time_models(scans, fps, groups, reference, capture.take.strobe, options)
    model = {"take_id": capture.take.take_id, **model}
    frames = frame_table(model, {cid: s.n_frames for cid, s in scans.items()})
    return SyncResult(capture.take.take_id, model, frames, time.perf_counter() - t0)
