"""Procedural and image textures, evaluated at surface coordinates ``uv`` (metres).

A texture is a callable ``tex(uv) -> rgb``: ``uv`` is a float32 torch tensor (M, 2) of surface
coordinates in metres (see :mod:`reach.render.scene` for how each primitive defines them),
the result a float32 tensor (M, 3) of linear RGB factors in 0..1 that multiply the primitive's
``color``. Because uv is fixed to the surface, the texture is view-consistent (SfM can match it
across cameras). All randomness is a deterministic function of an explicit ``seed``.

Image textures (:class:`ImageTexture`) map an RGB image of physical size ``size = (w, h)`` metres
onto ``uv in [0, w] x [0, h]``: column 0 at u = 0, **row 0 at v = h** (so the image reads
upright and unmirrored when seen from the side the surface normal points to). ``filter="nearest"``
returns the texel containing the point (crisp edges: combine with ray supersampling, see
:func:`reach.render.post.supersample_pixels`, for an area-correct box filter — use this for
ArUco markers); ``filter="bilinear"`` interpolates between texel centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
import torch

__all__ = [
    "Texture",
    "ValueNoise",
    "Checker",
    "Tiles",
    "Wood",
    "ImageTexture",
    "poster_texture",
    "aruco_marker_texture",
]


class Texture:
    """Base class. Subclasses implement ``__call__(uv (M, 2) float32 tensor) -> (M, 3)``."""

    def __call__(self, uv: torch.Tensor) -> torch.Tensor:  # pragma: no cover - abstract
        raise NotImplementedError

    def sample(self, uv) -> np.ndarray:
        """Numpy convenience: uv (..., 2) metres -> (..., 3) float32 RGB."""
        a = np.asarray(uv, dtype=np.float32)
        if a.shape[-1:] != (2,):
            raise ValueError(f"uv: expected shape (..., 2), got {a.shape}")
        with torch.no_grad():
            out = self(_check_uv(torch.from_numpy(a.reshape(-1, 2))))
        return out.numpy().reshape(a.shape[:-1] + (3,))


def _check_uv(uv: torch.Tensor) -> torch.Tensor:
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ValueError(f"uv: expected shape (M, 2), got {tuple(uv.shape)}")
    return uv.to(torch.float32)


def _rgb(c, name: str) -> torch.Tensor:
    a = np.asarray(c, dtype=np.float32)
    if a.shape != (3,):
        raise ValueError(f"{name}: expected an RGB triple, got shape {a.shape}")
    return torch.from_numpy(a.copy())


_M32 = 0xFFFFFFFF
_LATTICE = 256  # value-noise lattice period (cells)


def _hash(ix: torch.Tensor, iy: torch.Tensor, seed: int) -> torch.Tensor:
    """Deterministic integer lattice hash -> float32 uniform in [0, 1). ix, iy int64 tensors."""
    h = (ix * 0x27D4EB2D + iy * 0x165667B1 + (seed * 0x3C6EF372 + 0x9E3779B9)) & _M32
    h = ((h ^ (h >> 15)) * 0x2C1B3C6D) & _M32
    h = ((h ^ (h >> 12)) * 0x297A2D39) & _M32
    h = h ^ (h >> 15)
    return (h & 0xFFFFFF).to(torch.float32) * (1.0 / 16777216.0)


def _lattice(seed: int) -> torch.Tensor:
    """(_LATTICE + 1)^2 flattened table of lattice values in [0, 1) (last row/column wrap)."""
    g = np.random.default_rng(np.random.SeedSequence([0x5EED, int(seed) & _M32])).random((_LATTICE, _LATTICE))
    g = np.pad(g, ((0, 1), (0, 1)), mode="wrap")
    return torch.from_numpy(g.astype(np.float32).reshape(-1))


def _value_noise(x: torch.Tensor, y: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
    """Smooth value noise in [0, 1) on the unit lattice (period _LATTICE); x, y float tensors."""
    fx, fy = torch.floor(x), torch.floor(y)
    tx, ty = x - fx, y - fy
    n = _LATTICE + 1
    i = torch.remainder(fx, _LATTICE).to(torch.int64) + torch.remainder(fy, _LATTICE).to(torch.int64) * n
    sx, sy = tx * tx * (3 - 2 * tx), ty * ty * (3 - 2 * ty)
    v00, v10 = table[i], table[i + 1]
    v01, v11 = table[i + n], table[i + n + 1]
    a = v00 + sx * (v10 - v00)
    b = v01 + sx * (v11 - v01)
    return a + sy * (b - a)


class _Fbm:
    """Fractal sum of value-noise octaves with per-octave lattices derived from ``seed``."""

    def __init__(self, seed: int, octaves: int, gain: float, lacunarity: float):
        self.tables = [_lattice(seed * 131 + o) for o in range(octaves)]
        self.gain, self.lacunarity = gain, lacunarity

    def __call__(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        total = torch.zeros_like(x)
        amp, norm, f = 1.0, 0.0, 1.0
        for o, table in enumerate(self.tables):
            total += amp * _value_noise(x * f + 17.3 * o, y * f - 9.1 * o, table)
            norm += amp
            amp *= self.gain
            f *= self.lacunarity
        return total / norm


def _lerp(a: torch.Tensor, b: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    return a + w[:, None] * (b - a)


@dataclass(frozen=True)
class ValueNoise(Texture):
    """Multi-octave value noise blending ``color_a`` -> ``color_b``.

    cell: feature size of the first octave (metres); octaves, gain, lacunarity: fBm parameters;
    contrast: stretch of the noise around 0.5 (clipped to 0..1).
    """

    seed: int = 0
    cell: float = 0.1
    octaves: int = 4
    gain: float = 0.55
    lacunarity: float = 2.0
    contrast: float = 1.8
    color_a: tuple = (0.25, 0.25, 0.25)
    color_b: tuple = (0.95, 0.95, 0.95)
    _fbm: _Fbm = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.cell <= 0 or self.octaves < 1:
            raise ValueError(f"cell must be > 0 and octaves >= 1, got cell={self.cell}, octaves={self.octaves}")
        object.__setattr__(self, "_fbm", _Fbm(self.seed, self.octaves, self.gain, self.lacunarity))

    def __call__(self, uv):
        uv = _check_uv(uv)
        n = self._fbm(uv[:, 0] / self.cell, uv[:, 1] / self.cell)
        n = ((n - 0.5) * self.contrast + 0.5).clamp(0, 1)
        return _lerp(_rgb(self.color_a, "color_a"), _rgb(self.color_b, "color_b"), n)


@dataclass(frozen=True)
class Checker(Texture):
    """Checkerboard of square cells of side ``cell`` metres; cell (0, 0) is ``color_a``."""

    cell: float = 0.1
    color_a: tuple = (0.1, 0.1, 0.1)
    color_b: tuple = (0.9, 0.9, 0.9)

    def __post_init__(self):
        if self.cell <= 0:
            raise ValueError(f"cell: must be > 0, got {self.cell}")

    def __call__(self, uv):
        uv = _check_uv(uv)
        k = (torch.floor(uv[:, 0] / self.cell) + torch.floor(uv[:, 1] / self.cell)).to(torch.int64) % 2
        return _lerp(_rgb(self.color_a, "color_a"), _rgb(self.color_b, "color_b"), k.to(torch.float32))


@dataclass(frozen=True)
class Tiles(Texture):
    """Rectangular tiles (size (w, h) metres) separated by grout lines of width ``grout``; each
    tile's brightness varies by ``jitter`` (seeded) and carries fine noise of amplitude ``grain``."""

    seed: int = 0
    size: tuple = (0.3, 0.3)
    grout: float = 0.006
    color: tuple = (0.8, 0.78, 0.72)
    grout_color: tuple = (0.35, 0.33, 0.3)
    jitter: float = 0.25
    grain: float = 0.15
    _fbm: _Fbm = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if len(self.size) != 2 or min(self.size) <= 0 or not 0 <= self.grout < min(self.size):
            raise ValueError(
                f"size: expected two positive sizes larger than grout, got size={self.size}, grout={self.grout}"
            )
        object.__setattr__(self, "_fbm", _Fbm(self.seed + 1, 2, 0.5, 2.0))

    def __call__(self, uv):
        uv = _check_uv(uv)
        w, h = self.size
        x, y = uv[:, 0] / w, uv[:, 1] / h
        fx, fy = torch.floor(x), torch.floor(y)
        lx, ly = (x - fx) * w, (y - fy) * h
        g = 0.5 * self.grout
        in_grout = (lx < g) | (lx > w - g) | (ly < g) | (ly > h - g)
        tile_val = _hash(fx.to(torch.int64), fy.to(torch.int64), self.seed)
        fine = self._fbm(uv[:, 0] / 0.02, uv[:, 1] / 0.02)
        bright = 1.0 + self.jitter * (2 * tile_val - 1) + self.grain * (2 * fine - 1)
        col = _rgb(self.color, "color")[None] * bright[:, None]
        out = torch.where(in_grout[:, None], _rgb(self.grout_color, "grout_color")[None], col)
        return out.clamp(0, 1)


@dataclass(frozen=True)
class Wood(Texture):
    """Wood planks along u: planks ``plank_width`` wide in v with seeded offsets, growth rings
    (period ``ring_period`` metres) warped by noise, dark seams between planks."""

    seed: int = 0
    plank_width: float = 0.15
    ring_period: float = 0.012
    warp: float = 0.02
    color_light: tuple = (0.75, 0.55, 0.35)
    color_dark: tuple = (0.45, 0.28, 0.15)
    seam: float = 0.002
    _warp: _Fbm = field(init=False, repr=False, compare=False)
    _fine: _Fbm = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.plank_width <= 0 or self.ring_period <= 0:
            raise ValueError(f"plank_width and ring_period must be > 0, got {self.plank_width}, {self.ring_period}")
        object.__setattr__(self, "_warp", _Fbm(self.seed + 11, 3, 0.5, 2.0))
        object.__setattr__(self, "_fine", _Fbm(self.seed + 23, 2, 0.5, 2.0))

    def __call__(self, uv):
        uv = _check_uv(uv)
        u, v = uv[:, 0], uv[:, 1]
        plank = torch.floor(v / self.plank_width)
        pid = plank.to(torch.int64)
        off_u = _hash(pid, pid * 0 + 3, self.seed) * 10.0
        off_v = (_hash(pid, pid * 0 + 5, self.seed) - 0.5) * self.plank_width
        lv = v - plank * self.plank_width
        warp = self.warp * (self._warp((u + off_u) / 0.3, lv / 0.05) - 0.5)
        r = torch.abs(lv - 0.5 * self.plank_width + off_v + warp)
        ring = torch.remainder(r / self.ring_period, 1.0)
        ring = ring**3
        fine = self._fine((u + off_u) / 0.004, lv / 0.0008)
        w = (0.65 * ring + 0.35 * fine).clamp(0, 1)
        col = _lerp(_rgb(self.color_light, "color_light"), _rgb(self.color_dark, "color_dark"), w)
        seam = (lv < self.seam) | (lv > self.plank_width - self.seam)
        return torch.where(seam[:, None], col * 0.4, col)


@dataclass(frozen=True, eq=False)
class ImageTexture(Texture):
    """An RGB image (H, W, 3) (uint8 -> /255, float as linear 0..1; (H, W) grey is expanded;
    stored as float32 (H, W, 3) in ``image``) covering ``uv in [0, size[0]] x [0, size[1]]``
    metres; row 0 at v = size[1].

    filter: "nearest" | "bilinear"; wrap: "clamp" | "repeat" (outside the image).
    """

    image: np.ndarray
    size: tuple
    filter: str = "bilinear"
    wrap: str = "clamp"
    _tex: torch.Tensor = field(init=False, repr=False)

    def __post_init__(self):
        img = np.asarray(self.image)
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        if img.ndim != 3 or img.shape[2] != 3 or img.shape[0] < 1 or img.shape[1] < 1:
            raise ValueError(f"image: expected shape (H, W, 3) or (H, W), got {np.asarray(self.image).shape}")
        img = np.ascontiguousarray(img.astype(np.float32) / 255.0 if img.dtype == np.uint8 else img.astype(np.float32))
        if len(self.size) != 2 or min(self.size) <= 0:
            raise ValueError(f"size: expected (width, height) metres > 0, got {self.size}")
        if self.filter not in ("nearest", "bilinear"):
            raise ValueError(f"filter: expected 'nearest' or 'bilinear', got {self.filter!r}")
        if self.wrap not in ("clamp", "repeat"):
            raise ValueError(f"wrap: expected 'clamp' or 'repeat', got {self.wrap!r}")
        object.__setattr__(self, "image", img)
        object.__setattr__(self, "_tex", torch.from_numpy(img))

    def _index(self, i: torch.Tensor, n: int) -> torch.Tensor:
        return torch.remainder(i, n) if self.wrap == "repeat" else i.clamp(0, n - 1)

    def __call__(self, uv):
        uv = _check_uv(uv)
        h, w = self._tex.shape[:2]
        x = uv[:, 0] / self.size[0] * w  # continuous texel coordinates, texel centres at +0.5
        y = (1.0 - uv[:, 1] / self.size[1]) * h
        if self.filter == "nearest":
            ix = self._index(torch.floor(x).to(torch.int64), w)
            iy = self._index(torch.floor(y).to(torch.int64), h)
            return self._tex[iy, ix]
        x, y = x - 0.5, y - 0.5
        x0, y0 = torch.floor(x), torch.floor(y)
        ax, ay = (x - x0)[:, None], (y - y0)[:, None]
        ix0, iy0 = x0.to(torch.int64), y0.to(torch.int64)
        ix1, iy1 = self._index(ix0 + 1, w), self._index(iy0 + 1, h)
        ix0, iy0 = self._index(ix0, w), self._index(iy0, h)
        t = self._tex
        top = t[iy0, ix0] * (1 - ax) + t[iy0, ix1] * ax
        bot = t[iy1, ix0] * (1 - ax) + t[iy1, ix1] * ax
        return top * (1 - ay) + bot * ay


def poster_texture(rng: np.random.Generator, size=(0.6, 0.8), pixels: int = 256, n_shapes: int = 14) -> ImageTexture:
    """A random "poster": coloured rectangles, blobs (ellipses) and lines on a pale background.

    rng: numpy Generator (the only randomness); size: (w, h) metres; pixels: image height.
    Returns a bilinear ImageTexture of that physical size.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    if len(size) != 2 or min(size) <= 0 or pixels < 8:
        raise ValueError(f"size/pixels: expected (w, h) > 0 and pixels >= 8, got {size}, {pixels}")
    hp = int(pixels)
    wp = max(8, int(round(hp * size[0] / size[1])))
    img = np.empty((hp, wp, 3), np.float32)
    img[:] = rng.uniform(0.6, 0.95, 3)
    for _ in range(n_shapes):
        col = tuple(float(c) for c in rng.uniform(0.02, 0.98, 3))
        kind = rng.integers(3)
        cx, cy = int(rng.integers(wp)), int(rng.integers(hp))
        if kind == 0:
            dx, dy = int(rng.integers(wp // 12, wp // 3 + 2)), int(rng.integers(hp // 12, hp // 3 + 2))
            cv2.rectangle(img, (cx - dx, cy - dy), (cx + dx, cy + dy), col, -1)
        elif kind == 1:
            ax = (int(rng.integers(wp // 16, wp // 4 + 2)), int(rng.integers(hp // 16, hp // 4 + 2)))
            cv2.ellipse(img, (cx, cy), ax, float(rng.uniform(0, 180)), 0, 360, col, -1, cv2.LINE_AA)
        else:
            p2 = (int(rng.integers(wp)), int(rng.integers(hp)))
            cv2.line(img, (cx, cy), p2, col, int(rng.integers(1, max(2, hp // 40) + 1)), cv2.LINE_AA)
    b = max(1, hp // 40)
    cv2.rectangle(img, (0, 0), (wp - 1, hp - 1), (0.05, 0.05, 0.05), b)
    return ImageTexture(np.clip(img, 0, 1), (float(size[0]), float(size[1])), filter="bilinear")


def aruco_marker_texture(
    dictionary_name: str,
    marker_id: int,
    pixels: int,
    *,
    marker_size: float = 0.15,
    quiet_zone: float = 0.25,
    filter: str = "nearest",
) -> ImageTexture:
    """ArUco marker image texture with a white quiet zone.

    dictionary_name: e.g. "DICT_4X4_50" (a ``cv2.aruco`` constant name); marker_id: id in it;
    pixels: side of the marker (black border included) in texels; marker_size: physical side of
    the black square (metres); quiet_zone: white margin on each side as a fraction of the marker
    side. The returned texture's ``size`` is the full side ``marker_size * (1 + 2 * quiet_zone)``
    (square): put it on a quad with half-extents ``size / 2``, centred on the marker centre.
    """
    code = getattr(cv2.aruco, str(dictionary_name), None)
    if not isinstance(code, int) or not str(dictionary_name).startswith("DICT_"):
        raise ValueError(f"dictionary_name: unknown ArUco dictionary {dictionary_name!r}")
    dictionary = cv2.aruco.getPredefinedDictionary(code)
    n_ids = dictionary.bytesList.shape[0]
    if not 0 <= int(marker_id) < n_ids:
        raise ValueError(f"marker_id: {marker_id} not in [0, {n_ids}) for {dictionary_name}")
    if pixels < dictionary.markerSize + 2 or marker_size <= 0 or quiet_zone < 0:
        raise ValueError(f"pixels/marker_size/quiet_zone out of range: {pixels}, {marker_size}, {quiet_zone}")
    marker = cv2.aruco.generateImageMarker(dictionary, int(marker_id), int(pixels), borderBits=1)
    pad = int(math.ceil(quiet_zone * pixels))
    img = cv2.copyMakeBorder(marker, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    side = marker_size * img.shape[0] / pixels
    return ImageTexture(img, (side, side), filter=filter)
