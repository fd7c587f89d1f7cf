"""Camera post-processing: seeded noise, tone mapping to BGR, vignetting, sub-frame blending,
supersampling grid and box downsampling."""

import numpy as np
import pytest

from reach.render import (
    RenderResult,
    add_sensor_noise,
    blend_subframes,
    downsample,
    supersample_pixels,
    to_uint8_bgr,
    vignette,
)


def test_noise_same_seed_identical_different_seed_different():
    img = np.full((60, 80, 3), 0.4, np.float32)
    a = add_sensor_noise(img, np.random.default_rng(1))
    b = add_sensor_noise(img, np.random.default_rng(1))
    c = add_sensor_noise(img, np.random.default_rng(2))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).mean() > 1e-3
    assert np.array_equal(to_uint8_bgr(a), to_uint8_bgr(b)) and not np.array_equal(to_uint8_bgr(a), to_uint8_bgr(c))


def test_noise_statistics_follow_shot_and_read_model():
    rng = np.random.default_rng(0)
    for level in (0.05, 0.5):
        img = np.full((200, 200, 3), level, np.float32)
        out = add_sensor_noise(img, rng, photons=500.0, read_sigma=0.01)
        expect = np.sqrt(level / 500.0 + 0.01**2)
        assert abs(out.std() / expect - 1) < 0.03
        assert abs(out.mean() - level) < 3 * expect / np.sqrt(out.size) * 10


def test_to_uint8_bgr_order_and_srgb_curve():
    img = np.array([[[1.0, 0.0, 0.0], [0.5, 0.5, 0.5], [2.0, -1.0, 0.002]]], np.float32)
    out = to_uint8_bgr(img)
    assert out.dtype == np.uint8
    np.testing.assert_array_equal(out[0, 0], [0, 0, 255])  # red -> last channel
    assert out[0, 1, 0] == round(255 * (1.055 * 0.5 ** (1 / 2.4) - 0.055))  # 188
    np.testing.assert_array_equal(out[0, 2], [round(255 * 12.92 * 0.002), 0, 255])
    g = to_uint8_bgr(img, gamma=2.0, exposure=0.5)
    assert g[0, 1, 0] == round(255 * 0.25**0.5)
    r = to_uint8_bgr(img, tonemap="reinhard")
    assert r[0, 2, 2] == round(255 * (1.055 * (2 / 3) ** (1 / 2.4) - 0.055))


def test_vignette_and_blend():
    img = np.ones((101, 201, 3), np.float32)
    v = vignette(img, strength=0.5, power=2.0, center=(100, 50), radius=100.0)
    assert v[50, 100, 0] == 1.0
    np.testing.assert_allclose(v[50, 0, 0], 0.5, atol=1e-6)
    np.testing.assert_allclose(v[50, 50, 0], 1 - 0.5 * 0.25, atol=1e-6)
    a, b = np.zeros((4, 4, 3), np.float32), np.ones((4, 4, 3), np.float32)
    np.testing.assert_allclose(blend_subframes([a, b]), 0.5)
    np.testing.assert_allclose(blend_subframes([a, b], weights=[3, 1]), 0.25)
    with pytest.raises(ValueError, match="frames"):
        blend_subframes([a, np.ones((3, 4, 3))])


@pytest.mark.parametrize("factor", [1, 2, 3])
def test_supersample_grid_and_downsample(factor):
    h, w = 5, 7
    pix = supersample_pixels(h, w, factor)
    assert pix.shape == (h * factor, w * factor, 2)
    centres = pix.reshape(h, factor, w, factor, 2).mean((1, 3))
    gy, gx = np.mgrid[0:h, 0:w]
    np.testing.assert_allclose(centres, np.stack([gx, gy], -1), atol=1e-12)
    k = factor // 2
    if factor % 2:
        np.testing.assert_array_equal(pix[k::factor, k::factor], np.stack([gx, gy], -1))
    rng = np.random.default_rng(0)
    big = RenderResult(
        rng.random((h * factor, w * factor, 3)).astype(np.float32),
        rng.random((h * factor, w * factor)).astype(np.float32),
        rng.integers(0, 5, (h * factor, w * factor)).astype(np.int16),
        rng.integers(0, 50, (h * factor, w * factor)).astype(np.int32),
        rng.random((h * factor, w * factor, 3)).astype(np.float32),
    )
    small = downsample(big, factor)
    ref = np.zeros((h, w, 3))
    for i in range(h):
        for j in range(w):
            ref[i, j] = big.color[i * factor : (i + 1) * factor, j * factor : (j + 1) * factor].mean((0, 1))
    np.testing.assert_allclose(small.color, ref, atol=1e-6)
    np.testing.assert_array_equal(small.label, big.label[k::factor, k::factor])
    np.testing.assert_array_equal(small.instance, big.instance[k::factor, k::factor])
    with pytest.raises(ValueError, match="factor"):
        downsample(big, 4) if factor == 3 else downsample(big, 0)
