"""Video probing, streaming reads and atomic writes (OpenCV's FFmpeg backend).

Frames are BGR ``uint8`` arrays of shape (H, W, 3), indexed from 0 in decode order.

Frame counts: ``CAP_PROP_FRAME_COUNT`` comes from the container header and stays at the full
count when the file was truncated after the header was written (moov-first / "faststart" MP4 cut
short by a full disk or an interrupted copy). :func:`probe_video` therefore verifies the header
count by decoding the last frame (``verify="last"``, one seek — the default), or counts every frame
with ``grab()`` (``verify="count"``, decodes the whole file; used automatically when the header
has no count). A file whose header count cannot be confirmed raises :class:`CaptureError` saying
how many frames actually decode.

Reads never hold more than one frame in memory beyond what the caller keeps; skipped frames are
``grab()``-ed (decoded without the colour conversion and copy), never ``read()``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from types import TracebackType
from typing import Literal

import cv2
import numpy as np

from reach.io.atomic import _remove, _temp_sibling
from reach.io.errors import CaptureError

__all__ = ["VideoInfo", "probe_video", "iter_frames", "read_frames", "VideoWriter"]


@dataclass(frozen=True)
class VideoInfo:
    """What :func:`probe_video` learned about a video file.

    Attributes:
        path: the file.
        frame_count: number of decodable frames (verified, see module docstring).
        fps: nominal frame rate from the container (frames per second).
        width, height: frame size in pixels.
    """

    path: Path
    frame_count: int
    fps: float
    width: int
    height: int

    @property
    def duration_s(self) -> float:
        """``frame_count / fps`` in seconds."""
        return self.frame_count / self.fps


def _open(path: Path) -> cv2.VideoCapture:
    if not path.is_file():
        raise CaptureError(path, "video file missing")
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    if not cap.isOpened():
        cap.release()
        raise CaptureError(path, "cannot open video (not a video file, or header corrupt/truncated)")
    return cap


def _count_by_grabbing(cap: cv2.VideoCapture) -> int:
    n = 0
    while cap.grab():
        n += 1
    return n


def probe_video(path: str | PathLike[str], verify: Literal["last", "count", "header"] = "last") -> VideoInfo:
    """Open ``path`` and return its :class:`VideoInfo`.

    Args:
        path: video file.
        verify: ``"last"`` (default) decodes the header's last frame to confirm the count;
            ``"count"`` decodes every frame and uses the decoded count; ``"header"`` trusts the
            header (fast, blind to truncation).

    Raises:
        CaptureError: missing file, unreadable/corrupt file, zero frames, non-positive fps, or
            fewer decodable frames than the header claims (truncated file).
    """
    if verify not in ("last", "count", "header"):
        raise ValueError(f"verify: expected 'last', 'count' or 'header', got {verify!r}")
    path = Path(path)
    cap = _open(path)
    try:
        header_count = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        width = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if not np.isfinite(fps) or fps <= 0:
            raise CaptureError(path, f"video reports fps={fps}; expected a positive frame rate")
        if width <= 0 or height <= 0:
            raise CaptureError(path, f"video reports frame size {width}x{height}")
        if verify == "count" or header_count <= 0:
            count = _count_by_grabbing(cap)
            if header_count > 0 and count < header_count:
                raise CaptureError(
                    path,
                    f"only {count} of the {header_count} frames in the header decode (file truncated or corrupt)",
                )
        else:
            count = header_count
            if verify == "last":
                cap.set(cv2.CAP_PROP_POS_FRAMES, header_count - 1)
                ok, frame = cap.read()
                if not ok or frame is None:
                    cap.release()
                    cap = _open(path)
                    decodable = _count_by_grabbing(cap)
                    raise CaptureError(
                        path,
                        f"header says {header_count} frames but the last one does not decode; "
                        f"{decodable} frames decode (file truncated or corrupt)",
                    )
        if count <= 0:
            raise CaptureError(path, "video has no decodable frames")
    finally:
        cap.release()
    return VideoInfo(path=path, frame_count=count, fps=fps, width=width, height=height)


def iter_frames(
    path: str | PathLike[str], start: int = 0, stop: int | None = None, stride: int = 1
) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(index, frame)`` for ``index in range(start, stop, stride)``, streaming.

    ``frame`` is BGR uint8 (H, W, 3). ``stop=None`` or a ``stop`` beyond the header's frame count
    means "to the end" (as in slicing). Frames before ``start`` and between strides are skipped
    with ``grab()`` (exact, no seeking; cost grows with ``start``).

    Raises:
        ValueError: ``start < 0``, ``stop < 0`` or ``stride < 1``.
        CaptureError: the file cannot be opened, or a frame before the header's end fails to
            decode (names the frame index).
    """
    if start < 0 or (stop is not None and stop < 0) or stride < 1:
        raise ValueError(
            f"start/stop/stride: expected start >= 0, stop >= 0, stride >= 1, got {start}, {stop}, {stride}"
        )
    path = Path(path)
    cap = _open(path)
    try:
        header_count = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        end = header_count if header_count > 0 else None
        if stop is not None:
            end = stop if end is None else min(stop, end)
        if end is not None:
            if end <= start:
                return
            end = start + (end - 1 - start) // stride * stride + 1  # stop after the last wanted frame

        def fail(i: int) -> CaptureError:
            total = f" of {header_count}" if header_count > 0 else ""
            return CaptureError(path, f"frame {i}{total} could not be decoded (file truncated or corrupt)")

        i = 0
        while end is None or i < end:
            wanted = i >= start and (i - start) % stride == 0
            if not cap.grab():
                if header_count > 0:
                    raise fail(i)
                return  # no header count: the end of the stream is the end of the video
            if wanted:
                ok, frame = cap.retrieve()
                if not ok or frame is None:
                    raise fail(i)
                yield i, frame
            i += 1
    finally:
        cap.release()


def read_frames(path: str | PathLike[str], indices: Sequence[int] | np.ndarray) -> np.ndarray:
    """Return the frames at ``indices`` (any order, repeats allowed) as (len(indices), H, W, 3) uint8.

    Decodes once up to ``max(indices)``, keeping only the requested frames.

    Raises:
        ValueError: ``indices`` empty, not 1-D integers, or negative.
        CaptureError: a requested index is past the end of the video, or decoding fails.
    """
    idx = np.asarray(indices)
    if idx.ndim != 1 or idx.size == 0 or idx.dtype.kind not in "iu":
        raise ValueError(f"indices: expected a non-empty 1-D integer sequence, got shape {idx.shape} dtype {idx.dtype}")
    if idx.min() < 0:
        raise ValueError(f"indices: expected non-negative frame indices, got {int(idx.min())}")
    path = Path(path)
    last = int(idx.max())
    cap = _open(path)
    header_count = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
    cap.release()
    if header_count > 0 and last >= header_count:
        raise CaptureError(path, f"frame {last} requested but the video has {header_count} frames")
    want_set = set(np.unique(idx).tolist())
    frames: dict[int, np.ndarray] = {}
    for i, frame in iter_frames(path, 0, last + 1):
        if i in want_set:
            frames[i] = frame
    if last not in frames:  # only reachable without a header count
        raise CaptureError(path, f"frame {last} requested but the video ends before it")
    return np.stack([frames[int(i)] for i in idx])


class VideoWriter:
    """Write BGR uint8 frames to an MP4 file atomically (``mp4v`` codec).

    Use as a context manager: frames go to a hidden temp file next to ``path`` which is renamed
    onto ``path`` when the block exits without an exception (and at least one frame was written);
    on an exception the temp file is deleted and any previous ``path`` is untouched. ``close()``
    commits explicitly; ``abort()`` discards.

    Args:
        path: output file (``.mp4``).
        fps: frame rate, > 0.
        size: ``(width, height)``; default: taken from the first frame.
        fourcc: four-character codec code. ``"mp4v"`` works with the bundled OpenCV; ``"avc1"``
            (H.264) does not.

    Every frame must be (H, W, 3) uint8 with the same H, W (``ValueError`` otherwise; OpenCV
    itself would silently drop such frames).
    """

    def __init__(
        self,
        path: str | PathLike[str],
        fps: float,
        size: tuple[int, int] | None = None,
        fourcc: str = "mp4v",
    ):
        if not np.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps: expected a positive frame rate, got {fps}")
        if size is not None and (len(size) != 2 or min(int(size[0]), int(size[1])) <= 0):
            raise ValueError(f"size: expected (width, height) > 0, got {size}")
        if len(fourcc) != 4:
            raise ValueError(f"fourcc: expected 4 characters, got {fourcc!r}")
        self.path = Path(path)
        self.fps = float(fps)
        self.size = None if size is None else (int(size[0]), int(size[1]))
        self.fourcc = fourcc
        self.frames_written = 0
        self._tmp = _temp_sibling(self.path, "tmp")
        self._writer: cv2.VideoWriter | None = None
        self._closed = False

    def _open(self) -> None:
        assert self.size is not None  # write() sets it before the first _open()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        writer = cv2.VideoWriter(
            str(self._tmp),
            cv2.CAP_FFMPEG,
            cv2.VideoWriter_fourcc(*self.fourcc),  # type: ignore[attr-defined]  # exists at runtime, missing from the stubs
            self.fps,
            self.size,
        )
        if not writer.isOpened():
            writer.release()
            _remove(self._tmp)
            raise RuntimeError(f"{self.path}: OpenCV cannot open a video writer with fourcc {self.fourcc!r}")
        self._writer = writer

    def write(self, frame: np.ndarray) -> None:
        """Append one BGR uint8 frame of shape (H, W, 3)."""
        if self._closed:
            raise RuntimeError(f"{self.path}: write() after close()")
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"frame: expected (H, W, 3) uint8 BGR, got shape {frame.shape} dtype {frame.dtype}")
        if self.size is None:
            self.size = (frame.shape[1], frame.shape[0])
        if (frame.shape[1], frame.shape[0]) != self.size:
            raise ValueError(
                f"frame: expected shape ({self.size[1]}, {self.size[0]}, 3) like the video, got {frame.shape}"
            )
        if self._writer is None:
            self._open()
        assert self._writer is not None  # _open() sets it or raises
        self._writer.write(np.ascontiguousarray(frame))
        self.frames_written += 1

    def close(self) -> None:
        """Finish the file and rename it onto ``path``. Raises ``ValueError`` if no frame was written."""
        if self._closed:
            return
        self._closed = True
        if self._writer is None:
            raise ValueError(f"{self.path}: no frames were written; refusing to create an empty video")
        self._writer.release()
        try:
            cap = cv2.VideoCapture(str(self._tmp), cv2.CAP_FFMPEG)
            n = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT))) if cap.isOpened() else -1
            cap.release()
            if n != self.frames_written:
                raise RuntimeError(f"{self.path}: wrote {self.frames_written} frames but the file holds {n}")
            os.replace(self._tmp, self.path)
        except BaseException:
            _remove(self._tmp)
            raise

    def abort(self) -> None:
        """Discard everything written so far; ``path`` is left as it was."""
        self._closed = True
        if self._writer is not None:
            self._writer.release()
        _remove(self._tmp)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
