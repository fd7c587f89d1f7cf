"""Camera clocks and the strobe of the twin: when each camera captures, and what the flash does.

Every camera of a take runs on its own clock. Its recorded frame ``k`` starts exposing row 0 at
the *true* time (seconds, the take's time axis)::

    t_k = start_s + k · (1 + drift_ppm · 1e-6) / fps

so its own notion of time, ``k / fps``, relates to true time by ``t = a · (k / fps) + b`` with
``a = 1 + drift_ppm · 1e-6`` and ``b = start_s`` — the model that ``reach sync`` recovers.

Dropped frames are modelled the way constant-frame-rate encoders handle them: the slot is
filled with a copy of the previous frame (so frame indices stay on the clock, and the content
of a dropped slot is that of the slot before). Rows are read out top to bottom (rolling
shutter): row ``r`` of frame ``k`` exposes during ``[t_k + r·readout_s/H, … + exposure_s]``.
The strobe is a list of short flashes; a row's brightness gain is proportional to the share of
its exposure window that a flash covers, which is what makes sub-frame timing possible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraClock:
    """One camera's capture timing on the take's true time axis.

    Attributes:
        start_s: true time (s) at which frame 0 starts exposing row 0.
        drift_ppm: clock-rate error (parts per million); positive = the camera's frame period is
            longer than nominal.
        fps: nominal frame rate (Hz) the camera believes it records at.
        n_frames: number of frames in the video.
        dropped: sorted frame indices whose content is a copy of the previous frame.
        readout_s: rolling-shutter readout time of one frame, row 0 to last row (s).
        exposure_s: exposure time of each row (s).
    """

    start_s: float
    drift_ppm: float
    fps: float
    n_frames: int
    dropped: tuple[int, ...] = ()
    readout_s: float = 0.0
    exposure_s: float = 0.0

    def __post_init__(self) -> None:
        if self.fps <= 0 or self.n_frames < 1:
            raise ValueError(f"CameraClock: fps must be > 0 and n_frames >= 1, got {self.fps}, {self.n_frames}")
        if any(not 0 < d < self.n_frames for d in self.dropped):
            raise ValueError("CameraClock: dropped frame indices must lie in 1..n_frames-1")
        period = 1.0 / self.fps
        if self.readout_s < 0 or self.exposure_s < 0 or self.readout_s + self.exposure_s > period * 1.0001:
            raise ValueError("CameraClock: readout_s + exposure_s must fit in one frame period")

    @property
    def rate(self) -> float:
        """``a`` of ``t_true = a · t_cam + b``."""
        return 1.0 + self.drift_ppm * 1e-6

    def frame_times(self) -> np.ndarray:
        """True start time (s) of every frame slot, shape (n_frames,)."""
        return self.start_s + np.arange(self.n_frames) * self.rate / self.fps

    def source_frames(self) -> np.ndarray:
        """Index of the slot whose image each recorded frame is, shape (n_frames,): itself,
        or for a dropped slot the one before (never two drops in a row)."""
        source = np.arange(self.n_frames)
        source[list(self.dropped)] -= 1
        return source

    def content_times(self) -> np.ndarray:
        """True time (s) whose scene each recorded frame shows, shape (n_frames,).

        Equal to :meth:`frame_times` except at dropped slots, which repeat the previous frame.
        """
        return self.frame_times()[self.source_frames()]

    def row_times(self, height: int) -> np.ndarray:
        """Offset (s) of each row's exposure start from the frame's start, shape (height,)."""
        return np.arange(height) * (self.readout_s / height)


def sample_clock(
    rng: np.random.Generator,
    *,
    fps: float,
    duration_s: float,
    max_start_offset_s: float,
    max_drift_ppm: float,
    drop_rate: float,
    readout_fraction: float = 0.8,
    exposure_fraction: float = 0.2,
) -> CameraClock:
    """Draw a camera clock that covers the true interval ``[0, duration_s]``.

    The camera starts up to ``max_start_offset_s`` before true time 0 and stops after
    ``duration_s``; its drift is uniform in ±max_drift_ppm; each frame is dropped (duplicated)
    independently with probability ``drop_rate``, never two in a row and never frame 0.
    Readout plus exposure span the whole frame period by default, as in video mode, so a
    flash always lands in some row of some frame.
    """
    start = -rng.uniform(0.0, max_start_offset_s) if max_start_offset_s > 0 else 0.0
    drift = rng.uniform(-max_drift_ppm, max_drift_ppm)
    rate = 1.0 + drift * 1e-6
    n_frames = int(np.ceil((duration_s - start) * fps / rate)) + 1
    drops = np.flatnonzero(rng.random(n_frames) < drop_rate)
    dropped: list[int] = []
    for d in drops:
        if d >= 1 and (not dropped or d - dropped[-1] > 1):
            dropped.append(int(d))
    period = 1.0 / fps
    return CameraClock(
        start_s=float(start),
        drift_ppm=float(drift),
        fps=fps,
        n_frames=n_frames,
        dropped=tuple(dropped),
        readout_s=readout_fraction * period,
        exposure_s=exposure_fraction * period,
    )


@dataclass(frozen=True)
class Strobe:
    """Flash events on the true time axis.

    Attributes:
        times_s: start time (s) of each flash, shape (F,).
        duration_s: how long each flash lasts (s).
        gain: the flash's irradiance relative to the room's light: a row exposed for
            ``exposure_s`` that sees the whole flash gets ``1 + gain · duration_s / exposure_s``
            times brighter (a strobe is far brighter than room light; rows saturate).
        spurious: other bright events the cameras see, not the strobe's (a photo flash, a lamp
            switched on and off, a reflection): ``(start s, duration s, gain)`` each. They light
            rows as flashes do but are not part of the sync truth (:meth:`frames_touched`).
    """

    times_s: tuple[float, ...]
    duration_s: float = 0.004
    gain: float = 20.0
    spurious: tuple[tuple[float, float, float], ...] = ()

    @staticmethod
    def bracketing(
        duration_s: float, lead_s: float, n_each: int = 2, period_s: float = 0.25, flash_duration_s: float = 0.004
    ) -> Strobe:
        """Bursts of ``n_each`` flashes ``period_s`` apart, centred in the first and in the last
        ``lead_s`` of a take lasting ``duration_s`` — the paper's strobe before and after each
        capture."""
        burst = (np.arange(n_each) - (n_each - 1) / 2) * period_s
        if burst[-1] - burst[0] + flash_duration_s >= lead_s:
            raise ValueError(f"Strobe.bracketing: {n_each} flashes {period_s} s apart do not fit in lead_s={lead_s}")
        times = np.concatenate([lead_s / 2 + burst, duration_s - lead_s / 2 + burst])
        return Strobe(times_s=tuple(float(t) for t in times), duration_s=flash_duration_s)

    def bursts(self, max_gap_s: float = 0.5) -> tuple[tuple[float, float], ...]:
        """``(start, end)`` true times (s) of each run of flashes at most ``max_gap_s`` apart, from
        the first flash's start to the last one's end (spurious events are not the strobe's)."""
        times = np.sort(np.asarray(self.times_s, float))
        if times.size == 0:
            return ()
        runs = np.split(times, np.flatnonzero(np.diff(times) > max_gap_s) + 1)
        return tuple((float(r[0]), float(r[-1] + self.duration_s)) for r in runs)

    def row_gains(self, clock: CameraClock, frame_times: np.ndarray, height: int) -> np.ndarray:
        """Per-frame, per-row brightness factor ``1 + gain · overlap / exposure``.

        Args:
            clock: the camera's clock (readout and exposure).
            frame_times: (K,) true start times of the frames of interest (s).
            height: image rows.
        Returns:
            (K, height) float factors, 1.0 where no flash falls into a row's exposure.
        """
        if clock.exposure_s <= 0:
            raise ValueError("Strobe.row_gains: the clock needs a positive exposure_s")
        row_start = np.asarray(frame_times, float)[:, None] + clock.row_times(height)[None, :]
        row_end = row_start + clock.exposure_s
        gains = np.ones_like(row_start)
        events = [(t, self.duration_s, self.gain) for t in self.times_s] + list(self.spurious)
        for t, duration, gain in events:
            overlap = np.clip(np.minimum(row_end, t + duration) - np.maximum(row_start, t), 0.0, None)
            gains += gain * overlap / clock.exposure_s
        return gains

    def frames_touched(self, clock: CameraClock, height: int) -> np.ndarray:
        """Indices of this camera's recorded frames any row of which shows a flash (the truth of
        sync): slots exposed during a flash, as recorded — a dropped slot repeats the image
        before it, flash or not."""
        times = clock.frame_times()
        lo = times - self.duration_s
        hi = times + clock.readout_s * (height - 1) / height + clock.exposure_s
        hit = np.zeros(len(times), bool)
        for t in self.times_s:
            hit |= (t < hi) & (t > lo)
        return np.flatnonzero(hit[clock.source_frames()])
