"""Surface textures and sensor noise for the camera renderer, fast enough for video.

A texture is a periodic tile (TILE_PX square) sampled bilinearly where a surface point
lands on it: the tile is fixed to the surface (the floor to the world, an object to its
body), so it streams and turns with the surface. Sampling goes through OpenCV's fixed-point
remap, whose integer part is wrapped with a bit mask (the tile is a power of two), so no
pixel takes the slow out-of-range path. Sensor noise comes from a Gaussian bank read at a
random offset and a random row pitch each frame: every frame's noise is white, and no
shift of one frame's noise matches the next (a coherent noise shift would pull the
optical flow).
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

TILE_PX = 512                 # a power of two: the remap's integer part wraps by masking
NOISE_PX_PER_SCALE = 24.0     # a noise tile's grain: this many tile pixels per scale
PATTERN_PX_PER_SCALE = 32.0   # stripes and checkers: a bar this many tile pixels wide
KINDS = ("none", "noise", "stripes", "checker")
_MAX_MAP = 30000.0            # tile coordinates beyond this leave int16: wrapped by hand


@functools.lru_cache(maxsize=16)
def noise_tile(seed: int) -> np.ndarray:
    """A periodic, smooth noise tile in [-1, 1] (white noise low-passed in Fourier)."""
    rng = np.random.default_rng(seed)
    f = np.fft.fft2(rng.normal(size=(TILE_PX, TILE_PX)))
    k = np.fft.fftfreq(TILE_PX)
    kk = np.hypot(*np.meshgrid(k, k))
    # a mix of scales, strongest around one texture scale (NOISE_PX_PER_SCALE px)
    f *= np.exp(-(kk * NOISE_PX_PER_SCALE / 2.0) ** 2) + 0.35 * np.exp(-(kk * 4.0) ** 2)
    t = np.real(np.fft.ifft2(f))
    return (t / (3 * t.std())).clip(-1, 1).astype(np.float32)


def px_per_m(kind: str, scale_m: float) -> float:
    """Tile pixels per metre of surface for a texture of ``kind`` and ``scale_m``."""
    check_kind(kind)
    return (NOISE_PX_PER_SCALE if kind == "noise" else PATTERN_PX_PER_SCALE) / scale_m


def check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise ValueError(f"unknown texture {kind!r} ({', '.join(KINDS)})")


@functools.lru_cache(maxsize=32)
def tile(kind: str, seed: int) -> np.ndarray:
    """The tile of a texture, values in [-1, 1] (TILE_PX square, float32)."""
    check_kind(kind)
    if kind == "noise":
        return noise_tile(seed)
    i = np.arange(TILE_PX)
    bars = (i // int(PATTERN_PX_PER_SCALE)) % 2 == 0
    if kind == "stripes":
        return np.broadcast_to(np.where(bars, 1.0, -1.0), (TILE_PX, TILE_PX)).astype(np.float32)
    if kind == "checker":
        return np.where(bars[None, :] == bars[:, None], 1.0, -1.0).astype(np.float32)
    return np.zeros((TILE_PX, TILE_PX), np.float32)


@functools.lru_cache(maxsize=32)
def coloured_tile(kind: str, seed: int, colour: tuple[int, int, int], gain: float
                  ) -> np.ndarray:
    """BGR uint8 tile ``colour * (1 + gain * texture)``, one wrapped pixel wider on the far
    sides so bilinear sampling at the seam reads the tile's start (TILE_PX + 1 square)."""
    t = tile(kind, seed)
    bgr = np.asarray(colour, np.float32)[None, None] * (1.0 + gain * t[..., None])
    bgr = np.clip(bgr + 0.5, 0, 255).astype(np.uint8)
    return cv2.copyMakeBorder(bgr, 0, 1, 0, 1, cv2.BORDER_WRAP)


def value(kind: str, u: np.ndarray, v: np.ndarray, scale_m: float, seed: int) -> np.ndarray:
    """The texture in [-1, 1] (float32) at surface coordinates ``u``, ``v`` (m): for static
    layers, computed once."""
    k = np.float32(px_per_m(kind, scale_m))
    if kind == "none":
        return np.zeros(np.shape(u), np.float32)
    mu = np.mod(np.asarray(u, np.float32) * k, TILE_PX).astype(np.float32)
    mv = np.mod(np.asarray(v, np.float32) * k, TILE_PX).astype(np.float32)
    padded = cv2.copyMakeBorder(tile(kind, seed), 0, 1, 0, 1, cv2.BORDER_WRAP)
    flat_u, flat_v = mu.reshape(1, -1), mv.reshape(1, -1)
    out = np.empty(flat_u.shape, np.float32)
    step = 32000                     # remap's maps stay below 32767 columns
    for a in range(0, flat_u.shape[1], step):
        out[:, a:a + step] = cv2.remap(padded, flat_u[:, a:a + step], flat_v[:, a:a + step],
                                       cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(np.shape(u))


def sample(tile_bgr: np.ndarray, x: np.ndarray, y: np.ndarray, k: float, angle: float,
           t: tuple[float, float], bound_m: float) -> np.ndarray:
    """A tile (from :func:`coloured_tile`) painted on plane points ``x``, ``y`` (m, float32
    arrays of one image region, none farther than ``bound_m`` from the origin): the point
    p is at surface coordinates R(angle) p + t (m), ``k`` tile pixels per metre. BGR
    uint8, the region's shape."""
    c, s = k * math.cos(angle), k * math.sin(angle)
    gx, gy = (k * t[0]) % TILE_PX, (k * t[1]) % TILE_PX
    mu = cv2.addWeighted(x, c, y, -s, gx)
    mv = cv2.addWeighted(x, s, y, c, gy)
    if k * bound_m + TILE_PX > _MAX_MAP:
        mu, mv = np.mod(mu, TILE_PX).astype(np.float32), np.mod(mv, TILE_PX).astype(np.float32)
    m1, m2 = cv2.convertMaps(mu, mv, cv2.CV_16SC2)
    np.bitwise_and(m1, TILE_PX - 1, out=m1)
    return cv2.remap(tile_bgr, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


class NoiseBank:
    """Additive Gaussian sensor noise (sigma gray levels) for frames of one shape."""

    PITCH_SPREAD = 1024        # row pitches vary over this many bytes
    OFFSETS = 1 << 20          # starting offsets vary over this many bytes

    def __init__(self, shape: tuple[int, ...], sigma: float, seed: int = 0) -> None:
        self.shape = shape
        self.row = int(np.prod(shape[1:]))
        n = self.OFFSETS + shape[0] * (self.row + self.PITCH_SPREAD) + self.row
        g = np.rint(np.random.default_rng(seed).normal(0.0, sigma, n)).clip(-255, 255)
        self.pos = np.maximum(g, 0).astype(np.uint8)
        self.neg = np.maximum(-g, 0).astype(np.uint8)

    def _view(self, bank: np.ndarray, offset: int, pitch: int) -> np.ndarray:
        inner = self.shape[1:]
        strides = (pitch, *(int(np.prod(inner[i + 1:])) for i in range(len(inner))))
        return np.lib.stride_tricks.as_strided(bank[offset:], self.shape, strides,
                                               writeable=False)

    def add(self, img: np.ndarray, seed: int) -> np.ndarray:
        """``img`` (uint8, the bank's shape) plus noise, saturated to 0..255; in place."""
        rng = np.random.default_rng(seed)
        offset = int(rng.integers(self.OFFSETS))
        pitch = self.row + int(rng.integers(self.PITCH_SPREAD))
        cv2.add(img, self._view(self.pos, offset, pitch), dst=img)
        cv2.subtract(img, self._view(self.neg, offset, pitch), dst=img)
        return img


@functools.lru_cache(maxsize=4)
def noise_bank(shape: tuple[int, ...], sigma: float) -> NoiseBank:
    """The shared bank for frames of ``shape`` at ``sigma`` (built once, about 0.1 s)."""
    return NoiseBank(shape, sigma)
