"""Camera post-processing of rendered linear RGB images (all randomness via explicit Generators).

Order of a typical camera: supersampled render -> :func:`downsample` -> (optional
:func:`blend_subframes` of sub-frame renders for motion blur) -> :func:`vignette` ->
:func:`add_sensor_noise` -> :func:`to_uint8_bgr`. Compression artefacts come from the video writer.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import cv2
import numpy as np

from .raycast import RenderResult

__all__ = ["supersample_pixels", "downsample", "blend_subframes", "vignette", "add_sensor_noise", "to_uint8_bgr"]


def _image(x, name: str) -> np.ndarray:
    a = np.asarray(x)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"{name}: expected shape (H, W, 3), got {a.shape}")
    return a


def _factor(f) -> int:
    if int(f) != f or f < 1:
        raise ValueError(f"factor: expected a positive integer, got {f!r}")
    return int(f)


def supersample_pixels(height: int, width: int, factor: int) -> np.ndarray:
    """Sub-pixel sample positions for antialiasing.

    Returns (height*factor, width*factor, 2) float64 pixel coordinates (x, y) in the OpenCV
    convention (pixel (i, j) covers [j-0.5, j+0.5] x [i-0.5, i+0.5]): a factor x factor grid of
    sample centres per pixel. Unproject them with the exact camera model, render, then
    :func:`downsample` with the same factor. Odd factors put a sample exactly at each pixel centre.
    """
    f = _factor(factor)
    if height < 1 or width < 1:
        raise ValueError(f"height, width: must be >= 1, got {height}, {width}")
    off = (np.arange(f) + 0.5) / f - 0.5
    xs = (np.arange(width)[:, None] + off[None]).reshape(-1)
    ys = (np.arange(height)[:, None] + off[None]).reshape(-1)
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx, gy], -1)


def downsample(result: RenderResult, factor: int) -> RenderResult:
    """Box-filter a render made with :func:`supersample_pixels` rays back to pixel resolution.

    color: mean of the factor x factor samples (background/invalid samples included);
    t, label, instance, normal: those of the sample at offset (factor//2, factor//2) of each
    pixel — the pixel centre for odd factors, so geometry buffers stay exact per pixel.
    """
    f = _factor(factor)
    c = _image(result.color, "result.color")
    hh, ww = c.shape[:2]
    if hh % f or ww % f:
        raise ValueError(f"result: shape {c.shape[:2]} is not a multiple of factor {f}")
    h, w = hh // f, ww // f
    color = c.reshape(h, f, w, f, 3).mean(axis=(1, 3), dtype=np.float64).astype(np.float32)
    k = f // 2

    def pick(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a[k::f, k::f])

    return RenderResult(color, pick(result.t), pick(result.label), pick(result.instance), pick(result.normal))


def blend_subframes(frames: Sequence[np.ndarray], weights=None) -> np.ndarray:
    """Motion blur: weighted mean of sub-frame linear images (each (H, W, 3)); weights default
    to uniform (normalised to sum 1). Returns float32 (H, W, 3)."""
    if len(frames) == 0:
        raise ValueError("frames: expected at least one frame")
    fr = [_image(f, f"frames[{i}]") for i, f in enumerate(frames)]
    if any(f.shape != fr[0].shape for f in fr):
        raise ValueError(f"frames: all frames must share one shape, got {[f.shape for f in fr]}")
    w = np.ones(len(fr)) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (len(fr),) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError(f"weights: expected {len(fr)} non-negative weights with positive sum, got {w}")
    w = w / w.sum()
    out = np.zeros(fr[0].shape, np.float64)
    for wi, f in zip(w, fr):
        out += wi * f
    return out.astype(np.float32)


def vignette(
    image: np.ndarray, strength: float = 0.4, power: float = 2.0, center=None, radius: float | None = None
) -> np.ndarray:
    """Multiply by ``max(0, 1 - strength * (r / radius) ** power)``; r = distance (px) to
    ``center`` (x, y) (default image centre), radius default = half the image diagonal.
    For a fisheye, pass the image-circle centre and radius."""
    img = _image(image, "image")
    if not 0 <= strength <= 1 or power <= 0:
        raise ValueError(f"strength in [0, 1] and power > 0 required, got {strength}, {power}")
    h, w = img.shape[:2]
    cx, cy = ((w - 1) / 2, (h - 1) / 2) if center is None else (float(center[0]), float(center[1]))
    rad = 0.5 * np.hypot(w, h) if radius is None else float(radius)
    if rad <= 0:
        raise ValueError(f"radius: must be > 0, got {radius}")
    y, x = np.mgrid[0:h, 0:w]
    fac = np.clip(1 - strength * (np.hypot(x - cx, y - cy) / rad) ** power, 0, None)
    return (img * fac[..., None]).astype(np.float32)


def add_sensor_noise(
    image: np.ndarray, rng: np.random.Generator, *, photons: float = 800.0, read_sigma: float = 0.004
) -> np.ndarray:
    """Shot + read noise on a linear image (H, W, 3).

    Shot noise is the Gaussian approximation of Poisson with ``photons`` electrons at value 1.0
    (std sqrt(x / photons)); read noise is Gaussian with std ``read_sigma``. Returns float32,
    not clipped. rng: the only source of randomness.
    """
    img = _image(image, "image")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    if photons <= 0 or read_sigma < 0:
        raise ValueError(f"photons > 0 and read_sigma >= 0 required, got {photons}, {read_sigma}")
    x = img.astype(np.float32)
    shot = np.sqrt(np.clip(x, 0, None) / photons) * rng.standard_normal(x.shape, dtype=np.float32)
    read = read_sigma * rng.standard_normal(x.shape, dtype=np.float32)
    return x + shot + read


def _encode(x: np.ndarray, gamma: float | str, tonemap: str) -> np.ndarray:
    """The reference transfer: non-negative float32 ``x`` -> uint8 code (tone map, gamma, round)."""
    x = x / (1 + x) if tonemap == "reinhard" else np.minimum(x, 1)
    if gamma == "srgb":
        x = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    else:
        x = np.power(x, 1 / float(gamma))
    return np.round(x * 255).astype(np.uint8)


_BUCKET_SHIFT = 15  # a bucket: the float32 bit patterns that share their top 17 bits


@functools.cache
def _code_table(gamma: float | str, tonemap: str) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`_encode` as a lookup on float32 bit patterns, exact: ``(code (B,) uint8, step (B,)
    uint32)``, the code of bucket ``b = bits >> 15`` being ``code[b] + (bits >= step[b])``.

    Each bucket's first pattern gives its code; a bucket whose code changes before the next
    bucket's is evaluated pattern by pattern, which finds its one step (the transfer is
    monotone). ``None`` where some bucket holds more than one step (a gamma so steep that the
    table would not be exact): the caller then evaluates :func:`_encode` directly.
    """
    n = 1 << (32 - 1 - _BUCKET_SHIFT)  # sign bit clear: every non-negative pattern, inf and NaN
    finite = 0x7F800000 >> _BUCKET_SHIFT  # the first bucket of inf and NaN: they encode as inf
    starts = (np.arange(n + 1, dtype=np.uint64) << _BUCKET_SHIFT).clip(max=0x7F800000).astype(np.uint32)
    with np.errstate(invalid="ignore", over="ignore"):
        at = _encode(starts.view(np.float32), gamma, tonemap)
        code, step = at[:-1].copy(), np.full(n, 0xFFFFFFFF, np.uint32)
        inside = np.arange(1 << _BUCKET_SHIFT, dtype=np.uint32)
        for b in np.flatnonzero(at[:finite] != at[1 : finite + 1]):
            bits = starts[b] + inside
            codes = _encode(bits.view(np.float32), gamma, tonemap)
            changes = np.flatnonzero(np.diff(codes.astype(np.int16)))
            if len(changes) > 1 or int(codes[-1]) - int(codes[0]) not in (0, 1):
                return None
            if len(changes):  # else the step is the next bucket's first pattern
                step[b] = bits[changes[0] + 1]
    return code, step


def to_uint8_bgr(
    image: np.ndarray, *, exposure: float = 1.0, gamma: float | str = "srgb", tonemap: str = "clip"
) -> np.ndarray:
    """Linear RGB (H, W, 3) -> uint8 BGR (OpenCV order).

    exposure: linear gain; tonemap: "clip" (clip to 0..1) or "reinhard" (x / (1 + x));
    gamma: "srgb" (the sRGB transfer curve) or a float g (x ** (1/g)). The transfer is looked
    up per float32 bit pattern (:func:`_code_table`), with exactly the codes of evaluating it
    (``tests/render/test_render_post.py``); non-finite values are not checked.
    """
    img = _image(image, "image")
    if tonemap not in ("clip", "reinhard"):
        raise ValueError(f"tonemap: expected 'clip' or 'reinhard', got {tonemap!r}")
    if not (gamma == "srgb" or (isinstance(gamma, (int, float)) and not isinstance(gamma, bool) and gamma > 0)):
        raise ValueError(f"gamma: expected 'srgb' or a positive float, got {gamma!r}")
    x = np.clip(img.astype(np.float32) * float(exposure), 0, None)
    table = _code_table(gamma if gamma == "srgb" else float(gamma), tonemap)
    if table is None:
        return np.ascontiguousarray(_encode(x, gamma, tonemap)[..., ::-1])
    code, step = table
    bits = x.view(np.uint32)
    bits &= np.uint32(0x7FFFFFFF)  # -0.0 -> 0.0
    bucket = bits >> np.uint32(_BUCKET_SHIFT)
    rgb = np.take(code, bucket)
    rgb += bits >= np.take(step, bucket)
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
