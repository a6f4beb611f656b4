"""A photo's look on top of the ray-cast shading (``AppearanceConfig``): surface texture, exposure, white
balance, vignetting, lens blur and shot noise.

Texture is value noise on the hit's world position, so a surface looks the same from every frame and every
camera; the other terms are drawn per image from the frame's random generator. The default config changes
nothing, so flat-shaded worlds stay bit-identical.
"""

from __future__ import annotations

import numpy as np

from pc2d.sim.config import AppearanceConfig

_PRIMES = np.array([73856093, 19349663, 83492791], dtype=np.int64)


def _lattice(cells: np.ndarray, octave: int) -> np.ndarray:
    """A fixed pseudo-random value in [-1, 1] per integer lattice cell (N, 3): a hash, no stored table."""
    h = (cells.astype(np.int64) * _PRIMES).sum(axis=1) ^ (octave * 2654435761)
    h = (h ^ (h >> 13)) * 1274126177
    return ((h ^ (h >> 16)) & 0xFFFF).astype(np.float64) / 32767.5 - 1.0


def value_noise(points: np.ndarray, scale: float, octave: int = 0) -> np.ndarray:
    """Smooth noise in [-1, 1] at world points (N, 3): trilinear, smoothstep-weighted lattice values of cell
    size ``scale`` (metres)."""
    q = points / scale
    base = np.floor(q)
    f = q - base
    w = f * f * (3 - 2 * f)
    out = np.zeros(len(points))
    for corner in np.ndindex(2, 2, 2):
        c = np.asarray(corner)
        weight = np.prod(np.where(c == 1, w, 1 - w), axis=1)
        out += weight * _lattice(base + c, octave)
    return out


def surface_texture(points: np.ndarray, cfg: AppearanceConfig) -> np.ndarray:
    """Multiplicative texture (N,) around 1 at world points: two octaves (``texture_scale`` and 4x coarser)."""
    if cfg.texture == 0:
        return np.ones(len(points))
    noise = 0.6 * value_noise(points, cfg.texture_scale, 0) + 0.4 * value_noise(points, 4 * cfg.texture_scale, 1)
    return 1.0 + cfg.texture * noise


def _blur(image: np.ndarray, sigma: float) -> np.ndarray:
    from scipy.ndimage import gaussian_filter

    return gaussian_filter(image, sigma=(sigma, sigma, 0), mode="nearest") if sigma > 0 else image


def finish(colour: np.ndarray, cfg: AppearanceConfig, rng: np.random.Generator, scale: float = 1.0) -> np.ndarray:
    """The image (H, W, 3, float, 0..255 scale) as the camera records it: exposure and white balance of this
    frame, vignetting, lens blur (``blur`` at full size x ``scale``), then shot noise."""
    height, width = colour.shape[:2]
    gain = 2.0 ** (cfg.exposure * rng.standard_normal()) * (1 + cfg.white_balance * rng.standard_normal(3))
    out = colour * np.clip(gain, 0.2, 5.0)
    if cfg.vignetting:
        v, u = np.mgrid[0:height, 0:width]
        r2 = ((u - (width - 1) / 2) / (width / 2)) ** 2 + ((v - (height - 1) / 2) / (height / 2)) ** 2
        out = out * (1 - cfg.vignetting * r2 / 2)[..., None]
    out = _blur(out, cfg.blur * scale)
    if cfg.shot_noise:
        out = out + cfg.shot_noise * np.sqrt(np.clip(out, 0, None)) * rng.standard_normal(out.shape)
    return out
