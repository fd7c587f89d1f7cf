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


def _naive_uint8_bgr(image, exposure=1.0, gamma="srgb", tonemap="clip"):
    """The transfer evaluated formula by formula, in float32 as the renderer computes."""
    x = np.clip(np.asarray(image, np.float32) * np.float32(exposure), 0, None)
    x = x / (1 + x) if tonemap == "reinhard" else np.minimum(x, 1)
    if gamma == "srgb":
        x = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    else:
        x = np.power(x, 1 / gamma)
    return np.round(x * 255).astype(np.uint8)[..., ::-1]


@pytest.mark.filterwarnings("ignore:.*encountered:RuntimeWarning")  # huge patterns overflow the formula
@pytest.mark.parametrize(
    "kw", [{}, {"exposure": 1.7}, {"gamma": 2.2}, {"gamma": 1.0}, {"tonemap": "reinhard"}, {"gamma": 0.3}]
)
def test_to_uint8_bgr_equals_the_formula_on_every_kind_of_value(kw):
    """The looked-up transfer gives exactly the formula's codes: on random linear values, on
    random float32 bit patterns of every magnitude, and on the patterns next to each code step."""
    rng = np.random.default_rng(3)
    linear = rng.uniform(-0.1, 1.3, (64, 96, 3)).astype(np.float32)
    patterns = rng.integers(0, 0x7F800000, (200, 300, 3), dtype=np.uint32).view(np.float32)
    samples = [linear, patterns, -patterns]
    code = lambda bits: _naive_uint8_bgr(bits.view(np.float32)[:, None, None].repeat(3, 2), **kw)[:, 0, 0]  # noqa: E731
    probe = np.linspace(0, 1.05, 5000, dtype=np.float32).view(np.uint32)
    i = np.flatnonzero(np.diff(code(probe).astype(int)))
    lo, hi = probe[i].astype(np.int64), probe[i + 1].astype(np.int64)  # a code step between each pair
    while (hi - lo > 1).any():  # bisect on the bit patterns to the exact step
        mid = (lo + hi) // 2
        same = code(mid.astype(np.uint32)) == code(lo.astype(np.uint32))
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    near = (hi[:, None] + np.arange(-2, 2)).clip(0).astype(np.uint32).view(np.float32)
    samples.append(near.ravel()[: near.size // 3 * 3].reshape(-1, 1, 3))
    for x in samples:
        np.testing.assert_array_equal(to_uint8_bgr(x, **kw), _naive_uint8_bgr(x, **kw))
    if kw.get("tonemap", "clip") == "clip":
        assert to_uint8_bgr(np.array([[[np.inf, -0.0, 0.0]]], np.float32), **kw).tolist() == [[[0, 0, 255]]]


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
