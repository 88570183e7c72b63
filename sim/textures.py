"""Procedural fabric textures for garments and furniture (solid, stripes, plaid, knit; heather, gingham, dots).

Textures are drawn with numpy from the scene's random generator and written as PNGs
that PyBullet's TinyRenderer maps through the meshes' UVs. Nothing is downloaded.
"""
from __future__ import annotations

import colorsys
from pathlib import Path

import cv2
import numpy as np

PATTERNS: tuple[str, ...] = ("solid", "stripes", "plaid", "knit")  # the training sim's (category priors index these)
# Looks the training sim never draws, for the real-like domain: melange yarn, woven checks, printed dots.
ALL_PATTERNS: tuple[str, ...] = PATTERNS + ("heather", "gingham", "dots")


def random_colour(rng: np.random.Generator, saturation: tuple[float, float] = (0.25, 0.9),
                  value: tuple[float, float] = (0.25, 0.95)) -> np.ndarray:
    """A random RGB colour in [0, 1], drawn in HSV so dark, pale and vivid fabrics all occur."""
    h = rng.uniform(0, 1)
    s = rng.uniform(*saturation)
    v = rng.uniform(*value)
    return np.array(colorsys.hsv_to_rgb(h, s, v))


def _weave_noise(rng: np.random.Generator, size: int, strength: float) -> np.ndarray:
    """Fine multiplicative noise with a thread-scale grain, (size, size)."""
    fine = rng.normal(0.0, 1.0, (size, size))
    grain = cv2.GaussianBlur(rng.normal(0.0, 1.0, (size, size)), (0, 0), 2.0) * 2.0
    yy, xx = np.mgrid[0:size, 0:size]
    threads = 0.5 * (np.sin(xx * np.pi / 1.5) * np.sin(yy * np.pi / 1.5))
    return 1.0 + strength * (0.5 * fine + 0.3 * grain + 0.2 * threads)


def fabric_texture(rng: np.random.Generator, pattern: str, size: int = 128, period_px: float | None = None,
                   saturation: tuple[float, float] = (0.25, 0.9), value: tuple[float, float] = (0.25, 0.95)) -> np.ndarray:
    """(size, size, 3) uint8 RGB texture of the named pattern with random colours."""
    if pattern not in ALL_PATTERNS:
        raise ValueError(f"unknown fabric pattern '{pattern}'; allowed: {list(ALL_PATTERNS)}")
    base = random_colour(rng, saturation, value)
    accent = random_colour(rng, saturation, value)
    period = period_px or rng.uniform(size / 12, size / 4)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64)
    img = np.broadcast_to(base, (size, size, 3)).copy()
    if pattern == "stripes":
        angle = rng.choice([0.0, np.pi / 2, rng.uniform(0, np.pi)])
        coord = xx * np.cos(angle) + yy * np.sin(angle)
        band = (np.mod(coord, period) < period * rng.uniform(0.25, 0.6))
        img[band] = accent
    elif pattern == "plaid":
        width = period * rng.uniform(0.2, 0.45)
        vert = np.mod(xx, period) < width
        horiz = np.mod(yy, period) < width
        img[vert ^ horiz] = 0.5 * (base + accent)
        img[vert & horiz] = accent
        thin = (np.abs(np.mod(xx, period) - period * 0.7) < 1) | (np.abs(np.mod(yy, period) - period * 0.7) < 1)
        img[thin] = np.clip(accent * 0.5 + 0.5, 0, 1)
    elif pattern == "knit":
        # Interlocking V loops of a stockinette knit: a chevron ripple across columns.
        col = np.mod(xx, 6.0)
        chevron = 0.5 + 0.5 * np.cos(2 * np.pi * (yy / 5.0 + np.abs(col - 3.0) / 6.0))
        img = img * (0.75 + 0.25 * chevron)[..., None]
    elif pattern == "heather":
        # Melange: fibres of two shades twisted together, streaked along the yarn direction.
        fibres = cv2.GaussianBlur(rng.uniform(0.0, 1.0, (size, size)), (0, 0), sigmaX=3.0, sigmaY=0.6)
        mix = np.clip((fibres - fibres.mean()) / (fibres.std() + 1e-9) * 0.5 + 0.5, 0.0, 1.0)
        img = base * (1 - mix[..., None]) + np.clip(base * 1.35 + 0.08, 0, 1) * mix[..., None]
    elif pattern == "gingham":
        # Woven check: a pale ground, half-tone bands one way and the other, full tone where they cross.
        ground = np.clip(0.25 * base + 0.75, 0, 1)
        vert = np.mod(xx, period) < period / 2
        horiz = np.mod(yy, period) < period / 2
        img = np.broadcast_to(ground, (size, size, 3)).copy()
        img[vert ^ horiz] = 0.5 * (ground + base)
        img[vert & horiz] = base
    elif pattern == "dots":
        # Printed polka dots on a grid offset every other row.
        row = np.floor(yy / period)
        cx = np.mod(xx + (row % 2) * period / 2, period) - period / 2
        cy = np.mod(yy, period) - period / 2
        img[cx ** 2 + cy ** 2 < (period * rng.uniform(0.18, 0.32)) ** 2] = accent
    img = img * _weave_noise(rng, size, 0.08 if pattern != "knit" else 0.12)[..., None]
    return np.clip(np.rint(img * 255), 0, 255).astype(np.uint8)


def upholstery_texture(rng: np.random.Generator, colour: np.ndarray, size: int = 128) -> np.ndarray:
    """A woven upholstery or bedding texture around ``colour``: weave grain and soft mottling."""
    mottle = cv2.GaussianBlur(rng.normal(0.0, 1.0, (size, size)), (0, 0), size / 16) * 6.0
    img = colour[None, None, :] * (_weave_noise(rng, size, 0.1) + 0.05 * mottle)[..., None]
    return np.clip(np.rint(img * 255), 0, 255).astype(np.uint8)


def wood_texture(rng: np.random.Generator, size: int = 128) -> np.ndarray:
    """Floorboards: planks of slightly different tone with grain streaks."""
    base = np.array(colorsys.hsv_to_rgb(rng.uniform(0.05, 0.11), rng.uniform(0.3, 0.6), rng.uniform(0.35, 0.75)))
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64)
    plank_w = size / rng.integers(3, 6)
    plank = np.floor(yy / plank_w)
    tone = 1.0 + 0.12 * np.sin(plank * 12.9898 + rng.uniform(0, 6))
    grain = 1.0 + 0.06 * np.sin(xx / rng.uniform(2, 5) + 3 * np.sin(yy / 7.0 + plank))
    seam = np.mod(yy, plank_w) < 1.0
    img = base[None, None, :] * (tone * grain)[..., None]
    img[seam] *= 0.6
    return np.clip(np.rint(img * 255), 0, 255).astype(np.uint8)


def save_texture(texture: np.ndarray, path: Path) -> Path:
    """Write an RGB texture as PNG (PyBullet loads textures from files)."""
    if not cv2.imwrite(str(path), cv2.cvtColor(texture, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write texture {path}")
    return path
