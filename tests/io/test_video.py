"""Video probing, streaming reads and the atomic writer, against OpenCV's own sequential decode."""

from __future__ import annotations

import struct
from pathlib import Path

import cv2
import numpy as np
import pytest

from reach.io.errors import CaptureError
from reach.io.video import VideoInfo, VideoWriter, iter_frames, probe_video, read_frames

W, H, N = 32, 24, 10


def _write(path: Path, n: int = N, fps: float = 30.0, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    with VideoWriter(path, fps) as w:
        for _i in range(n):
            # blocky content so the codec keeps frames distinguishable
            small = rng.integers(0, 256, (H // 8, W // 8, 3), dtype=np.uint8)
            w.write(cv2.resize(small, (W, H), interpolation=cv2.INTER_NEAREST))
    return path


def _decode_all(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    cap.release()
    return frames


def _boxes(buf: bytes, start: int, end: int):
    i = start
    while i < end:
        size, typ = struct.unpack(">I4s", buf[i : i + 8])
        yield typ.decode("latin-1"), i, size
        i += size


def _faststart(data: bytes) -> bytes:
    """Move the moov atom in front of mdat (patching chunk offsets), as cameras and web encoders
    write MP4: then a truncated file still has a complete header claiming all frames."""
    top = list(_boxes(data, 0, len(data)))
    _, mo, ms = next(b for b in top if b[0] == "moov")
    moov = bytearray(data[mo : mo + ms])

    def patch(b: bytearray, s: int, e: int) -> None:
        for typ, o, size in _boxes(b, s, e):
            if typ in ("trak", "mdia", "minf", "stbl"):
                patch(b, o + 8, o + size)
            elif typ == "stco":
                (count,) = struct.unpack(">I", b[o + 12 : o + 16])
                for k in range(count):
                    p = o + 16 + 4 * k
                    (v,) = struct.unpack(">I", b[p : p + 4])
                    b[p : p + 4] = struct.pack(">I", v + len(moov))
            assert typ != "co64"

    patch(moov, 8, len(moov))
    out = bytearray()
    for typ, o, size in top:
        if typ == "mdat":
            out += moov
        if typ != "moov":
            out += data[o : o + size]
    return bytes(out)


@pytest.fixture
def video(tmp_path: Path) -> Path:
    return _write(tmp_path / "v.mp4")


@pytest.fixture
def truncated_faststart(tmp_path: Path, video: Path) -> Path:
    fs = _faststart(video.read_bytes())
    full = tmp_path / "fs.mp4"
    full.write_bytes(fs)
    assert len(_decode_all(full)) == N  # the rewrite itself is a valid video
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(fs[: int(len(fs) * 0.7)])
    return cut


def test_probe_valid(video: Path):
    info = probe_video(video)
    assert info == VideoInfo(path=video, frame_count=N, fps=30.0, width=W, height=H)
    assert probe_video(video, verify="count").frame_count == N
    assert info.duration_s == pytest.approx(N / 30.0)


def test_iter_frames_full_matches_opencv(video: Path):
    ref = _decode_all(video)
    got = list(iter_frames(video))
    assert [i for i, _ in got] == list(range(N))
    for (_, f), r in zip(got, ref):
        assert f.dtype == np.uint8 and f.shape == (H, W, 3)
        np.testing.assert_array_equal(f, r)
    # frames are distinct, so index mistakes would be caught
    assert all(not np.array_equal(ref[i], ref[i + 1]) for i in range(N - 1))


@pytest.mark.parametrize(
    "start,stop,stride", [(0, None, 3), (2, 9, 2), (1, 100, 4), (5, 6, 1), (9, None, 5), (3, 3, 1)]
)
def test_iter_frames_stride(video: Path, start, stop, stride):
    ref = _decode_all(video)
    got = list(iter_frames(video, start, stop, stride))
    expected = list(range(N))[start:stop:stride]
    assert [i for i, _ in got] == expected
    for i, f in got:
        np.testing.assert_array_equal(f, ref[i])


def test_iter_frames_bad_args(video: Path):
    with pytest.raises(ValueError, match="stride"):
        list(iter_frames(video, stride=0))
    with pytest.raises(ValueError, match="start"):
        list(iter_frames(video, start=-1))


def test_read_frames_any_order(video: Path):
    ref = np.stack(_decode_all(video))
    idx = [7, 0, 7, 3]
    np.testing.assert_array_equal(read_frames(video, idx), ref[idx])
    with pytest.raises(CaptureError, match=r"frame 10 requested.*10 frames"):
        read_frames(video, [10])
    with pytest.raises(ValueError, match="indices"):
        read_frames(video, [])


def test_truncated_faststart_detected(truncated_faststart: Path):
    cap = cv2.VideoCapture(str(truncated_faststart))
    assert cap.get(cv2.CAP_PROP_FRAME_COUNT) == N  # the header lies
    cap.release()
    decodable = len(_decode_all(truncated_faststart))
    assert 0 < decodable < N
    with pytest.raises(CaptureError, match=rf"header says {N} frames.*{decodable} frames decode") as e:
        probe_video(truncated_faststart)
    assert str(truncated_faststart) in str(e.value)
    with pytest.raises(CaptureError, match=rf"only {decodable} of the {N}"):
        probe_video(truncated_faststart, verify="count")
    # the header-only probe is blind to it, as documented
    assert probe_video(truncated_faststart, verify="header").frame_count == N
    got = []
    with pytest.raises(CaptureError, match=rf"frame {decodable} of {N} could not be decoded") as e:
        for i, _ in iter_frames(truncated_faststart):
            got.append(i)
    assert got == list(range(decodable))
    assert e.value.path == truncated_faststart


def test_truncated_plain_and_garbage(tmp_path: Path, video: Path):
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(video.read_bytes()[: len(video.read_bytes()) // 2])  # moov (at the end) lost
    for bad in (cut, tmp_path / "garbage.mp4"):
        if bad.name == "garbage.mp4":
            bad.write_bytes(b"not a video" * 50)
        with pytest.raises(CaptureError, match="cannot open video") as e:
            probe_video(bad)
        assert e.value.path == bad
        with pytest.raises(CaptureError):
            list(iter_frames(bad))


def test_missing_file(tmp_path: Path):
    with pytest.raises(CaptureError, match="missing") as e:
        probe_video(tmp_path / "nope.mp4")
    assert "nope.mp4" in str(e.value)


def test_writer_atomic_and_checks(tmp_path: Path):
    out = tmp_path / "sub" / "w.mp4"
    _write(out, n=3, seed=1)
    before = out.read_bytes()
    with pytest.raises(RuntimeError, match="boom"):
        with VideoWriter(out, 30.0) as w:
            w.write(np.zeros((H, W, 3), np.uint8))
            raise RuntimeError("boom")
    assert out.read_bytes() == before
    assert sorted(p.name for p in out.parent.iterdir()) == ["w.mp4"]  # no temp left behind

    with pytest.raises(ValueError, match=r"frame: expected shape \(24, 32, 3\).*\(24, 30, 3\)"):
        with VideoWriter(out, 30.0) as w:
            w.write(np.zeros((H, W, 3), np.uint8))
            w.write(np.zeros((H, 30, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        with VideoWriter(out, 30.0) as w:
            w.write(np.zeros((H, W, 3), np.float32))
    with pytest.raises(ValueError, match="no frames"):
        with VideoWriter(out, 30.0):
            pass
    with pytest.raises(ValueError, match="fps"):
        VideoWriter(out, 0.0)
    assert out.read_bytes() == before
    assert sorted(p.name for p in out.parent.iterdir()) == ["w.mp4"]
    assert probe_video(out).frame_count == 3
