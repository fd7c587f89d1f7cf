"""Camera clocks and strobe: capture times, dropped-frame duplication, rolling-shutter gains."""

import numpy as np
import pytest

from reach.synth.timing import CameraClock, Strobe, sample_clock


def test_frame_times_follow_offset_and_drift():
    clock = CameraClock(start_s=-0.3, drift_ppm=40.0, fps=30.0, n_frames=100)
    k = np.arange(100)
    np.testing.assert_allclose(clock.frame_times(), -0.3 + k * (1 + 40e-6) / 30.0, rtol=0, atol=1e-12)


def test_dropped_frames_repeat_previous_content():
    clock = CameraClock(start_s=0.0, drift_ppm=0.0, fps=10.0, n_frames=6, dropped=(2, 4))
    np.testing.assert_allclose(clock.content_times(), [0.0, 0.1, 0.1, 0.3, 0.3, 0.5])


def test_sample_clock_covers_the_take_and_never_drops_twice_in_a_row():
    rng = np.random.default_rng(3)
    for _ in range(20):
        clock = sample_clock(rng, fps=30, duration_s=5.0, max_start_offset_s=0.5, max_drift_ppm=50, drop_rate=0.2)
        times = clock.frame_times()
        assert times[0] <= 0.0 and times[-1] >= 5.0
        assert abs(clock.drift_ppm) <= 50
        assert all(b - a > 1 for a, b in zip(clock.dropped, clock.dropped[1:]))


def test_row_gains_match_a_naive_loop():
    clock = CameraClock(start_s=0.0, drift_ppm=0.0, fps=30.0, n_frames=30, readout_s=0.8 / 30, exposure_s=0.2 / 30)
    strobe = Strobe(times_s=(0.1234, 0.5), duration_s=0.003, gain=2.0)
    times = clock.frame_times()
    height = 48
    gains = strobe.row_gains(clock, times, height)
    for k, t0 in enumerate(times):
        for r in range(height):
            a = t0 + r * clock.readout_s / height
            b = a + clock.exposure_s
            expect = 1.0
            for f in strobe.times_s:
                expect += 2.0 * max(0.0, min(b, f + 0.003) - max(a, f)) / clock.exposure_s
            assert gains[k, r] == pytest.approx(expect, abs=1e-12)
    lit = np.flatnonzero((gains > 1).any(axis=1))
    np.testing.assert_array_equal(lit, strobe.frames_touched(clock, height))
    # A flash mid-readout lights only rows from the one exposing at that instant onwards.
    k = int(np.floor(0.1234 * 30))
    first_lit_row = np.flatnonzero(gains[k] > 1)[0]
    assert first_lit_row > 0


def test_bracketing_puts_flashes_in_the_lead_in_and_out():
    s = Strobe.bracketing(duration_s=10.0, lead_s=1.0, n_each=2, period_s=0.25)
    assert len(s.times_s) == 4
    assert all(t < 1.0 for t in s.times_s[:2]) and all(t > 9.0 for t in s.times_s[2:])


def test_bracketing_refuses_bursts_longer_than_the_lead():
    with pytest.raises(ValueError, match="do not fit"):
        Strobe.bracketing(duration_s=10.0, lead_s=0.5, n_each=3, period_s=0.3)


def test_a_dropped_slot_shows_the_flash_of_the_image_it_repeats():
    clock = CameraClock(
        start_s=0.0, drift_ppm=0.0, fps=10.0, n_frames=10, dropped=(3, 6), readout_s=0.08, exposure_s=0.02
    )
    strobe = Strobe(times_s=(0.205, 0.605), duration_s=0.004)  # during slots 2 and 6
    touched = strobe.frames_touched(clock, height=100)
    # slot 3 repeats slot 2 (flashed); slot 6 was dropped, so its flash was never recorded
    np.testing.assert_array_equal(touched, [2, 3])
    np.testing.assert_array_equal(clock.source_frames(), [0, 1, 2, 2, 4, 5, 5, 7, 8, 9])
