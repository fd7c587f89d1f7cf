"""Benchmark of `reach sync` flash detection: frames/s of :func:`reach.annotate.sync.scan_video`
on a 640x480 video lit by the twin's strobe (rolling shutter, 15 fps, 90 frames), against plain
decoding of the same file; one OpenCV thread (as each sync worker runs).

Usage: python bench/bench_sync.py [--write]   (--write: also write bench/results/sync.json)
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from reach.annotate.sync import scan_video
from reach.io.video import VideoWriter, iter_frames
from reach.synth.timing import CameraClock, Strobe

WIDTH, HEIGHT, FPS, FRAMES = 640, 480, 15.0, 90
DEMO_FRAMES = 10 * 6 * 89  # 10 takes x 6 videos x ~89 frames, all counted at 640x480 (chest ones are 384x384)


def write_video(path: Path) -> None:
    """Textured background, a scrolling band (motion), sensor noise, strobe row gains."""
    rng = np.random.default_rng(0)
    clock = CameraClock(
        start_s=-0.2, drift_ppm=20.0, fps=FPS, n_frames=FRAMES, readout_s=0.8 / FPS, exposure_s=0.2 / FPS
    )
    strobe = Strobe.bracketing(5.6, 0.8)
    gains = strobe.row_gains(clock, clock.frame_times(), HEIGHT)
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    background = 110 + 40 * np.sin(x / 23.0) * np.cos(y / 17.0) + rng.normal(0, 10, (HEIGHT, WIDTH))
    band = 120 + 60 * np.sin(np.add.outer(np.arange(60) / 9.0, np.arange(WIDTH) / 13.0))
    with VideoWriter(path, FPS, (WIDTH, HEIGHT)) as video:
        for k, t in enumerate(clock.frame_times()):
            img = background.copy()
            img[200:260] = np.roll(band, int(60 * t), axis=1)
            img = img * gains[k][:, None] + rng.normal(0, 2.0, img.shape)
            video.write(np.repeat(np.clip(img, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2))


def best_of(fn, reps: int) -> float:
    """Best of ``reps`` timed calls after one warm-up (the machine is shared)."""
    fn()
    best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(write: bool) -> dict:
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "cam.mp4"
        write_video(path)
        scan = scan_video(path)
        decode_s = best_of(lambda: sum(1 for _ in iter_frames(path)), 3)
        scan_s = best_of(lambda: scan_video(path), 3)
    result = {
        "resolution": f"{WIDTH}x{HEIGHT}",
        "frames": FRAMES,
        "flash_events_found": len(scan.events),
        "scan_frames_per_s": FRAMES / scan_s,
        "decode_only_frames_per_s": FRAMES / decode_s,
        "detection_ms_per_frame_beyond_decoding": 1e3 * (scan_s - decode_s) / FRAMES,
        "demo_scan_seconds_one_core_upper_bound": DEMO_FRAMES * scan_s / FRAMES,
        "timing": "best of 3 after a warm-up, one OpenCV thread (the machine is shared)",
    }
    print(json.dumps(result, indent=1))
    if write:
        out = Path(__file__).parent / "results" / "sync.json"
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1) + "\n")
    return result


if __name__ == "__main__":
    main("--write" in sys.argv[1:])
