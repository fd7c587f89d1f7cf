"""Strobe sync: tiny synthetic videos lit by the twin's own strobe/clock model, with known
offsets, drifts and dropped frames, must give back the clocks; failures are explicit."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from reach.annotate.accuracy import sync_errors_ms
from reach.annotate.sync import (
    find_dropped,
    frame_table,
    scan_video,
    solve_time_models,
    sync_take,
)
from reach.artifacts.sync import frame_times_ref
from reach.io.capture import (
    Calibration,
    ChestCameraCalib,
    ChestRig,
    MarkerBoard,
    RoomCameraCalib,
    StrobeInfo,
    SubjectInfo,
    TakeInfo,
    load_capture,
    write_capture_metadata,
)
from reach.io.errors import CaptureError
from reach.io.shards import read_arrays
from reach.io.video import VideoWriter
from reach.params import ParamsError, SyncParams, parse_params
from reach.stages.sync import sync_takes
from reach.synth.timing import CameraClock, Strobe

FPS = 15.0
PERIOD = 1.0 / FPS
W = 64
FLASH_PERIOD = 0.25
STROBE = Strobe(times_s=(0.30, 0.55, 2.80, 3.05), duration_s=0.004, gain=20.0)
STROBE_INFO = StrobeInfo(2, 2, 0.004, FLASH_PERIOD)


def clock(start_s: float, drift_ppm: float, dropped=(), n_frames: int = 55) -> CameraClock:
    return CameraClock(
        start_s=start_s,
        drift_ppm=drift_ppm,
        fps=FPS,
        n_frames=n_frames,
        dropped=tuple(dropped),
        readout_s=0.8 * PERIOD,
        exposure_s=0.2 * PERIOD,
    )


def render_video(
    path: Path,
    clk: CameraClock,
    strobe: Strobe,
    height: int,
    seed: int = 0,
    fisheye: bool = False,
    bright_rows: int = 0,
) -> None:
    """A static smooth background and a checkered strip scrolling sideways (the motion that
    betrays a duplicated frame), lit by the strobe's rolling-shutter row gains, with sensor
    noise; a dropped slot repeats the previous image. ``fisheye`` blacks out all but a disc;
    the top ``bright_rows`` rows are near saturation (a lit ceiling: a flash cannot show there)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:W].astype(float)
    background = 105 + 35 * np.sin(x / 7.0 + seed) * np.cos(y / 11.0)
    background[:bright_rows] = 248.0
    strip = np.where((np.add.outer(np.arange(16) // 4, np.arange(W) // 5)) % 2 == 0, 50.0, 190.0)
    gains = strobe.row_gains(clk, clk.frame_times(), height)
    disc = (x - (W - 1) / 2) ** 2 / (W / 2) ** 2 + (y - (height - 1) / 2) ** 2 / (height / 2) ** 2 <= 1.0
    dropped = set(clk.dropped)
    image = None
    with VideoWriter(path, FPS, (W, height)) as video:
        for k, t in enumerate(clk.content_times()):
            if k not in dropped:
                img = background.copy()
                y0 = height // 2 - 8
                img[y0 : y0 + 16, :] = np.roll(strip, int(round(40.0 * t)), axis=1)  # 2.7 px per frame
                img = img * gains[k][:, None] + rng.normal(0, 1.5, img.shape)
                if fisheye:
                    img[~disc] = 0.0
                image = np.repeat(np.clip(img, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)
            video.write(image)


def true_model(clocks: dict[str, CameraClock], ref: str) -> dict[str, tuple[float, float]]:
    """A, B of t_ref = A·k/fps + B from the true clocks (t = a·k/fps + b)."""
    a_r, b_r = clocks[ref].rate, clocks[ref].start_s
    return {c: (k.rate / a_r, (k.start_s - b_r) / a_r) for c, k in clocks.items()}


def clocks_json(clocks: dict[str, CameraClock]) -> dict:
    return {
        "cameras": {
            c: {"start_s": k.start_s, "drift_ppm": k.drift_ppm, "fps": k.fps, "n_frames": k.n_frames}
            for c, k in clocks.items()
        }
    }


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    """Three room cameras (one with two dropped frames, one right after a flash) and a shorter
    fisheye-like camera of another kind, with offsets up to 0.35 s and drifts up to 400 ppm."""
    root = tmp_path_factory.mktemp("rig")
    clocks = {
        "cam00": clock(-0.12, 35.0),
        "cam01": clock(-0.35, -400.0, dropped=(17, 40)),
        "cam02": clock(-0.05, 250.0, n_frames=52),
        "chest_left": clock(-0.21, 120.0),
    }
    lit = STROBE.frames_touched(clocks["cam01"], 160)  # also drop the slot after the first lit frame
    clocks["cam01"] = clock(-0.35, -400.0, dropped=tuple(sorted((17, 40, int(lit[0]) + 1))))
    heights = {"cam00": 160, "cam01": 160, "cam02": 160, "chest_left": 128}
    paths = {}
    for i, (cam, clk) in enumerate(clocks.items()):
        paths[cam] = root / f"{cam}.mp4"
        render_video(paths[cam], clk, STROBE, heights[cam], seed=i, fisheye=cam.startswith("chest"))
    scans = {cam: scan_video(p) for cam, p in paths.items()}
    return clocks, heights, paths, scans


def test_scan_finds_flash_frames_and_dropped_frames(rig):
    clocks, heights, _, scans = rig
    for cam, scan in scans.items():
        truth = set(STROBE.frames_touched(clocks[cam], heights[cam]).tolist())
        found = set(scan.lit_frames)
        assert found <= truth, cam
        # A frame the flash touches only in a sliver of rows may go unseen, never a whole band.
        gains = STROBE.row_gains(clocks[cam], clocks[cam].frame_times(), heights[cam])[clocks[cam].source_frames()]
        strong = {k for k in truth if (gains[k] > 1.5).sum() >= 6}
        assert strong <= found, (cam, strong - found)
        assert list(scan.dropped_frames) == list(clocks[cam].dropped), cam
        assert len(scan.events) == 4, cam
    # The copy right after a lit frame shows the flash too, but is not a second flash.
    touched = set(STROBE.frames_touched(clocks["cam01"], 160).tolist())
    (dup,) = [d for d in clocks["cam01"].dropped if d - 1 in touched]
    assert dup in scans["cam01"].lit_frames
    assert all(dup not in e.frames for e in scans["cam01"].events)


def test_time_models_recover_offset_and_drift(rig):
    clocks, _, _, scans = rig
    groups = {"cam00": "room", "cam01": "room", "cam02": "room", "chest_left": "chest"}
    model = solve_time_models(scans, {c: FPS for c in scans}, groups, "cam00", STROBE_INFO)
    truth = true_model(clocks, "cam00")
    for cam, (a, b) in truth.items():
        entry = model["cameras"][cam]
        assert entry["status"] == "ok", entry["reason"]
        assert entry["A"] == pytest.approx(a, abs=5e-5), cam
        assert entry["B"] == pytest.approx(b, abs=2.5e-4), cam
        assert entry["rms_residual_ms"] < 0.2
        assert entry["dropped_frames"] == list(clocks[cam].dropped)
    errors = sync_errors_ms(model, clocks_json(clocks))
    assert max(errors.values()) < 0.25, errors
    # The recovered drift is the injected one, not noise: 400 ppm over 2.5 s is 1 ms.
    assert (model["cameras"]["cam01"]["A"] - 1) * 1e6 == pytest.approx(-400 - 35, abs=100)
    assert model["sensors"]["room"]["readout_s"] == pytest.approx(0.8 * PERIOD, rel=0.01)


def test_camera_without_flash_or_with_one_flash_fails(rig, tmp_path):
    clocks, _, paths, scans = rig
    dark = tmp_path / "dark.mp4"
    render_video(dark, clock(-0.1, 0.0), Strobe(times_s=()), 160, seed=7)
    single = tmp_path / "single.mp4"
    render_video(single, clock(-0.1, 0.0), Strobe(times_s=(0.55,)), 160, seed=8)
    one_burst = tmp_path / "one_burst.mp4"
    render_video(one_burst, clock(-0.1, 0.0), Strobe(times_s=(0.30, 0.55)), 160, seed=9)
    all_scans = {
        "cam00": scans["cam00"],
        "cam01": scans["cam01"],
        "dark": scan_video(dark),
        "single": scan_video(single),
        "one_burst": scan_video(one_burst),
    }
    model = solve_time_models(
        all_scans, {c: FPS for c in all_scans}, {c: "room" for c in all_scans}, "cam00", STROBE_INFO
    )
    cams = model["cameras"]
    assert cams["cam01"]["status"] == "ok"
    for cam, words in (("dark", "no flash"), ("single", "only one flash"), ("one_burst", "one burst")):
        assert cams[cam]["status"] == "failed"
        assert words in cams[cam]["reason"], cams[cam]["reason"]
        assert cams[cam]["A"] is None and cams[cam]["B"] is None
    assert cams["dark"]["flash_frames"] == []
    with pytest.raises(ValueError, match="not synchronised: no flash"):
        frame_times_ref(model, "dark", [0, 1])


def test_reference_without_flash_is_a_capture_error(rig, tmp_path):
    _, _, _, scans = rig
    dark = tmp_path / "ref_dark.mp4"
    render_video(dark, clock(-0.1, 0.0), Strobe(times_s=()), 160, seed=3)
    bad = {"cam00": scan_video(dark), "cam01": scans["cam01"]}
    with pytest.raises(CaptureError, match=r"ref_dark\.mp4: reference camera 'cam00': no flash found"):
        solve_time_models(bad, {c: FPS for c in bad}, {c: "room" for c in bad}, "cam00", STROBE_INFO)


def test_inconsistent_flashes_are_rejected_not_averaged(rig, tmp_path):
    """A camera whose end burst comes 0.1 s late relative to its start burst (not this strobe)
    fails; one whose last flash alone is 20 ms late keeps its other three flashes."""
    clocks, _, _, scans = rig
    shifted = tmp_path / "shifted.mp4"
    render_video(shifted, clock(-0.1, 0.0), Strobe(times_s=(0.30, 0.55, 2.90, 3.15)), 160, seed=4)
    late = tmp_path / "late.mp4"
    late_clock = clock(-0.1, 0.0)
    render_video(late, late_clock, Strobe(times_s=(0.30, 0.55, 2.80, 3.07)), 160, seed=5)
    all_scans = {
        "cam00": scans["cam00"],
        "cam02": scans["cam02"],
        "shifted": scan_video(shifted),
        "late": scan_video(late),
    }
    model = solve_time_models(
        all_scans, {c: FPS for c in all_scans}, {c: "room" for c in all_scans}, "cam00", STROBE_INFO
    )
    cams = model["cameras"]
    assert cams["cam02"]["status"] == "ok"
    assert cams["shifted"]["status"] == "failed" and "consistent" in cams["shifted"]["reason"]
    assert cams["late"]["status"] == "ok" and cams["late"]["n_events"] == 3
    errors = sync_errors_ms(
        model,
        clocks_json({"cam00": clocks["cam00"], "cam02": clocks["cam02"], "shifted": late_clock, "late": late_clock}),
    )
    assert errors["late"] < 0.5 and np.isnan(errors["shifted"])


def test_find_dropped_flags_copies_only_where_the_scene_moves():
    moving = [0, 300, 280, 1, 310, 290, 300]  # frame 3 repeats frame 2
    flash = [5000, 0, 320, 300, 290]  # frame 7 is lit, frame 8 copies it
    still = [0] * 10  # a still scene: copies are undecidable
    changed = np.array(moving + flash + still + [4000, 280, 300])  # frame 22: not lit, no copy
    got = find_dropped(changed, [7], SyncParams())
    assert got.tolist() == [3, 8]
    with pytest.raises(ValueError, match="changed"):
        find_dropped(changed[:, None], [])


def test_frame_table_matches_a_naive_loop():
    model = {
        "reference": "a",
        "fps": 10.0,
        "cameras": {
            "a": {"status": "ok", "A": 1.0, "B": 0.0, "fps": 10.0, "dropped_frames": [3]},
            "b": {"status": "ok", "A": 1.001, "B": -0.234, "fps": 12.0, "dropped_frames": [5]},
            "c": {
                "status": "failed",
                "reason": "no flash found",
                "A": None,
                "B": None,
                "fps": 10.0,
                "dropped_frames": [],
            },
        },
    }
    n = {"a": 20, "b": 22, "c": 20}
    table = frame_table(model, n)
    assert len(table["camera"]) == 60
    for r in range(60):
        cam, kr = table["camera"][r], table["ref_frame"][r]
        t = kr / 10.0
        assert table["time_ref"][r] == t
        best, best_dt = -1, np.nan
        if model["cameras"][cam]["status"] == "ok":
            e = model["cameras"][cam]
            times = [e["A"] * k / e["fps"] + e["B"] for k in range(n[cam])]
            k = int(np.argmin([abs(x - t) for x in times]))
            if abs(times[k] - t) <= 0.5 * e["A"] / e["fps"] and k not in e["dropped_frames"]:
                best, best_dt = k, times[k] - t
        assert table["frame"][r] == best, (cam, kr)
        np.testing.assert_allclose(table["dt_s"][r], best_dt, atol=1e-12)
    np.testing.assert_allclose(frame_times_ref(model, "b", [0, 12]), [-0.234, 1.001 - 0.234])


def write_capture(root: Path, clocks: dict[str, CameraClock], heights: dict[str, int]) -> Path:
    """A take directory around videos rendered by :func:`render_video` (room cams + chest)."""
    K = lambda h: [[40.0, 0.0, W / 2], [0.0, 40.0, h / 2], [0.0, 0.0, 1.0]]  # noqa: E731
    room = {}
    for i, cid in enumerate(c for c in clocks if c.startswith("cam")):
        ang = 2 * math.pi * i / 3
        c = np.array([2 * math.cos(ang), 2 * math.sin(ang), 2.4])
        z = np.array([0.0, 0.0, 1.0]) - c
        z /= np.linalg.norm(z)
        x = np.cross(z, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z])
        room[cid] = RoomCameraCalib(cid, W, heights[cid], K(heights[cid]), [0.0] * 5, R, -R @ c)
    chest = {
        s: ChestCameraCalib(s, W, heights[f"chest_{s}"], K(heights[f"chest_{s}"]), [0.0] * 4) for s in ("left", "right")
    }
    h = 0.075
    corners = np.array([[-h, -h, 2.5], [h, -h, 2.5], [h, h, 2.5], [-h, h, 2.5]])
    calib = Calibration(
        room, chest, ChestRig(np.eye(3), [-0.12, 0.0, 0.0]), MarkerBoard("DICT_4X4_50", 0.15, {1: corners})
    )
    write_capture_metadata(
        root, calib, TakeInfo(root.name, "room0", "s01", FPS, STROBE_INFO), SubjectInfo("s01", 1.7, 0.18, 0.08)
    )
    for i, (cam, clk) in enumerate(clocks.items()):
        path = root / "room" / f"{cam}.mp4" if cam.startswith("cam") else root / "chest" / f"{cam[6:]}.mp4"
        render_video(path, clk, STROBE, heights[cam], seed=10 + i, fisheye=cam.startswith("chest"))
    return root


def test_run_sync_writes_time_model_and_frame_table(tmp_path):
    clocks = {
        "cam00": clock(-0.2, 0.0),
        "cam01": clock(-0.05, 200.0, dropped=(30,)),
        "chest_left": clock(-0.3, -150.0),
        "chest_right": clock(-0.1, 60.0, n_frames=53),
    }
    heights = {"cam00": 160, "cam01": 160, "chest_left": 128, "chest_right": 128}
    take = write_capture(tmp_path / "captures" / "t001", clocks, heights)
    summaries = sync_takes([take], tmp_path / "sync", SyncParams(workers=1))
    assert summaries[0]["take_id"] == "t001" and summaries[0]["failed"] == {}
    model = json.loads((tmp_path / "sync" / "t001" / "time_model.json").read_text())
    assert model["reference"] == "cam00" and model["fps"] == FPS
    assert set(model["cameras"]) == set(clocks)
    errors = sync_errors_ms(model, clocks_json(clocks))
    assert max(errors.values()) < 0.5, errors
    table = read_arrays(tmp_path / "sync" / "t001" / "frames")
    assert len(table["ref_frame"]) == 55 * 4
    m = table["camera"] == "cam01"
    assert 30 not in table["frame"][m]
    # Where a frame is given, its true time lies within half a frame of the reference frame's.
    for cam in clocks:
        sel = (table["camera"] == cam) & (table["frame"] >= 0)
        a_r, b_r = clocks["cam00"].rate, clocks["cam00"].start_s
        true_ref = (clocks[cam].frame_times()[table["frame"][sel]] - b_r) / a_r
        assert np.all(np.abs(true_ref - table["time_ref"][sel]) <= 0.5 * PERIOD + 1e-3), cam
        np.testing.assert_allclose(table["dt_s"][sel], true_ref - table["time_ref"][sel], atol=1e-3)
    assert not any(p.name.startswith(".") for p in (tmp_path / "sync").iterdir())


def test_corrupt_video_is_a_capture_error_naming_it(tmp_path):
    clocks = {"cam00": clock(-0.2, 0.0), "chest_left": clock(-0.3, 0.0), "chest_right": clock(-0.1, 0.0)}
    heights = {"cam00": 160, "chest_left": 128, "chest_right": 128}
    take = write_capture(tmp_path / "t002", clocks, heights)
    video = take / "chest" / "right.mp4"
    video.write_bytes(video.read_bytes()[: video.stat().st_size // 2])
    with pytest.raises(CaptureError, match=r"right\.mp4"):
        sync_take(load_capture(take))
    with pytest.raises(CaptureError, match=r"right\.mp4"):
        sync_takes([take], tmp_path / "out", SyncParams(workers=1))
    assert not (tmp_path / "out").exists()


def test_params_validated():
    with pytest.raises(ParamsError, match=r"sync\.baseline_frames: expected an odd integer"):
        parse_params({"sync": {"baseline_frames": 4}})
    with pytest.raises(ParamsError, match=r"sync\.match_tol"):
        parse_params({"sync": {"match_tol": 0.7}})


def test_default_twin_take_within_a_millisecond(twin_take):
    take, truth_dir = twin_take
    result = sync_take(load_capture(take))
    truth = json.loads((truth_dir / "clocks.json").read_text())
    errors = sync_errors_ms(result.time_model, truth)
    assert set(errors) == set(truth["cameras"]) - {result.time_model["reference"]}
    assert max(errors.values()) < 1.0, errors
    for cam, entry in result.time_model["cameras"].items():
        assert set(entry["flash_frames"]) <= set(truth["cameras"][cam]["flash_frames"]), cam


def hard_take(root: Path, seed: int, n_spurious: int, *, max_drift_ppm: float = 200.0, drop_rate: float = 0.03):
    """A take of four room cameras and two chest fisheyes as the twin's strobe lights them
    (2 + 2 flashes 0.25 s apart in 0.8 s lead-ins of a 3.6 s take), each camera starting up to
    0.5 s early, drifting up to ``max_drift_ppm`` and dropping each frame with ``drop_rate``; and
    ``n_spurious`` other bright events anywhere in the take (2–80 ms, 3–20× the room's light),
    half of them seen by every camera, the others by one to three. Returns (clocks, scans)."""
    rng = np.random.default_rng(seed)
    duration, lead = 3.6, 0.8
    strobe = Strobe.bracketing(duration, lead)
    cams = [f"cam{i:02d}" for i in range(4)] + ["chest_left", "chest_right"]
    n = int(np.ceil((duration + 0.6) * FPS))
    clocks = {}
    for c in cams:
        nf = n - int(rng.integers(0, 3))
        drops = [int(k) for k in np.flatnonzero(rng.random(nf) < drop_rate) if k > 0]
        drops = [d for i, d in enumerate(drops) if i == 0 or d - drops[i - 1] > 1]  # never two in a row
        clocks[c] = CameraClock(
            start_s=-rng.uniform(0, 0.5),
            drift_ppm=rng.uniform(-max_drift_ppm, max_drift_ppm),
            fps=FPS,
            n_frames=nf,
            dropped=tuple(drops),
            readout_s=0.8 * PERIOD,
            exposure_s=0.2 * PERIOD,
        )
    events = []
    for _ in range(n_spurious):
        seen = set(cams) if rng.random() < 0.5 else set(rng.choice(cams, size=int(rng.integers(1, 4)), replace=False))
        event = (
            rng.uniform(-0.3, duration + 0.3),
            float(rng.choice([0.002, 0.004, 0.01, 0.03, 0.08])),
            rng.uniform(3, 20),
        )
        events.append((event, seen))
    scans = {}
    for i, c in enumerate(cams):
        lit = Strobe(strobe.times_s, strobe.duration_s, strobe.gain, tuple(e for e, seen in events if c in seen))
        path = root / f"{c}.mp4"
        render_video(
            path, clocks[c], lit, 128 if c.startswith("chest") else 160, seed=10 * seed + i, fisheye=c[0] == "h"
        )
        scans[c] = scan_video(path)
    return clocks, scans


def test_hard_takes_sync_every_camera_within_a_millisecond(tmp_path):
    """Ten takes at 200 ppm drift, 3 % dropped frames and two spurious bright events each
    (before, inside, beside or after the bursts): every camera of every take synchronises, its
    worst frame within 1 ms, and the drift's reported uncertainty covers its error."""
    worst, z = [], []
    for seed in range(10):
        root = tmp_path / f"take{seed}"
        root.mkdir()
        clocks, scans = hard_take(root, seed, n_spurious=2)
        groups = {c: "chest" if c.startswith("chest") else "room" for c in scans}
        model = solve_time_models(scans, {c: FPS for c in scans}, groups, "cam00", STROBE_INFO)
        failed = {c: e["reason"] for c, e in model["cameras"].items() if e["status"] != "ok"}
        assert not failed, (seed, failed)
        worst.append(max(sync_errors_ms(model, clocks_json(clocks)).values()))
        for cam, entry in model["cameras"].items():
            if cam != "cam00":
                true_ppm = 1e6 * (clocks[cam].rate / clocks["cam00"].rate - 1)
                z.append(abs(entry["drift_ppm"] - true_ppm) / entry["drift_sigma_ppm"])
    assert max(worst) < 1.0, worst
    assert max(z) < 3.0, np.round(z, 1)  # the drift's σ bounds its error


def test_spurious_flashes_beside_inside_and_over_the_bursts_are_not_the_strobe(tmp_path):
    """Other bright events, placed where they hurt: a long lamp flash ending 35 ms before the
    first strobe flash (the same frames show both bands), a short flash 30 ms after the last one
    (as short as the strobe's) in two cameras, and one mid-take in one camera. Every camera
    still synchronises to a fraction of a millisecond from the strobe's own flashes."""
    clocks = {
        "cam00": clock(-0.12, 35.0),
        "cam01": clock(-0.35, -190.0, dropped=(17,)),
        "cam02": clock(-0.05, 160.0),
        "chest_left": clock(-0.21, 120.0),
    }
    spurious = {
        "cam00": ((0.19, 0.075, 15.0), (3.084, 0.004, 20.0)),
        "cam01": ((0.19, 0.075, 15.0), (3.084, 0.004, 20.0), (1.6, 0.01, 8.0)),
        "cam02": ((0.19, 0.075, 15.0),),
        "chest_left": ((0.19, 0.075, 15.0),),
    }
    scans = {}
    for i, (cam, clk) in enumerate(clocks.items()):
        lit = Strobe(STROBE.times_s, STROBE.duration_s, STROBE.gain, spurious[cam])
        render_video(
            tmp_path / f"{cam}.mp4",
            clk,
            lit,
            128 if cam.startswith("chest") else 160,
            seed=i,
            fisheye=cam.startswith("chest"),
        )
        scans[cam] = scan_video(tmp_path / f"{cam}.mp4")
    assert len(scans["cam01"].events) > 4  # the strobe's four flashes and more
    groups = {c: "chest" if c.startswith("chest") else "room" for c in clocks}
    model = solve_time_models(scans, {c: FPS for c in scans}, groups, "cam00", STROBE_INFO)
    assert all(e["status"] == "ok" for e in model["cameras"].values()), model["cameras"]
    errors = sync_errors_ms(model, clocks_json(clocks))
    assert max(errors.values()) < 0.5, errors


def test_one_flash_per_burst_is_numbered_by_where_the_other_could_not_be_seen(tmp_path):
    """A camera whose top rows are saturated (a bright ceiling) catches the second flash of each
    burst only there, so it records the first flash of each burst alone; with the bursts a whole
    number of frames apart, "the first of each" and "the second of each" fit its clock equally.
    Only the first leaves the unseen flashes on rows that could not show them: it is chosen,
    and the camera synchronises to the reference's accuracy."""
    strobe = Strobe(times_s=(0.30, 0.55, 0.30 + 40 * PERIOD, 0.55 + 40 * PERIOD), duration_s=0.004, gain=20.0)
    clocks = {"cam00": clock(-0.12, 0.0), "chest_left": clock(0.55 - 9.05 * PERIOD, 0.0)}  # flash 2 at 5 % of a frame
    scans = {}
    for i, (cam, clk) in enumerate(clocks.items()):
        render_video(tmp_path / f"{cam}.mp4", clk, strobe, 128, seed=i, bright_rows=24 if cam != "cam00" else 0)
        scans[cam] = scan_video(tmp_path / f"{cam}.mp4")
    assert len(scans["cam00"].events) == 4 and len(scans["chest_left"].events) == 2
    groups = {"cam00": "room", "chest_left": "chest"}
    model = solve_time_models(scans, {c: FPS for c in scans}, groups, "cam00", STROBE_INFO)
    assert model["cameras"]["chest_left"]["status"] == "ok", model["cameras"]["chest_left"]["reason"]
    assert max(sync_errors_ms(model, clocks_json(clocks)).values()) < 0.5
    # without the rows it can see, the two numberings stay ambiguous: a failure, not a guess
    blind = {c: dataclasses.replace(v, seeing=None) for c, v in scans.items()}
    model = solve_time_models(blind, {c: FPS for c in scans}, groups, "cam00", STROBE_INFO)
    assert "2 consistent alignments" in model["cameras"]["chest_left"]["reason"]


def test_two_bands_in_one_frame_are_two_events(tmp_path):
    """A flash 30 ms after a 5 ms bright event, both within one frame's readout: the rolling
    shutter shows them as two bands of the same frame, and both are found with their edges."""
    clk = clock(-0.1, 0.0)
    t0 = clk.frame_times()[25] + 0.015  # 15 ms into frame 25's readout
    render_video(tmp_path / "two.mp4", clk, Strobe((t0 + 0.03,), 0.004, 20.0, ((t0, 0.005, 20.0),)), 160)
    scan = scan_video(tmp_path / "two.mp4")
    assert [e.frames for e in scan.events] == [(25,), (25,)]
    (a, b) = scan.events
    assert [g.top for g in a.edges] == [True, False] and [g.top for g in b.edges] == [True, False]
    assert a.edges[1].row < b.edges[0].row  # the first band ends above the second
