"""Mesh parts: coloured trimesh primitives and the palettes objects draw their colours from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

RGB = tuple[int, int, int]
Size = tuple[float, float, float]


@dataclass(frozen=True)
class Part:
    mesh: trimesh.Trimesh
    rgb: RGB


WOODS: tuple[RGB, ...] = ((150, 105, 65), (118, 80, 50), (190, 150, 100), (90, 60, 40), (205, 180, 140))
FABRICS: tuple[RGB, ...] = (
    (70, 90, 130),
    (130, 60, 60),
    (90, 110, 80),
    (150, 140, 125),
    (60, 60, 65),
    (170, 120, 70),
    (110, 85, 120),
)
WHITE: RGB = (236, 236, 232)
STEEL: RGB = (180, 182, 186)
BLACK: RGB = (22, 22, 26)
DARK: RGB = (55, 55, 60)
LEAVES: tuple[RGB, ...] = ((50, 120, 45), (70, 140, 60), (35, 95, 40), (95, 150, 55))
POTS: tuple[RGB, ...] = ((175, 90, 55), (200, 195, 185), (60, 60, 70), (150, 110, 80))
BRIGHT: tuple[RGB, ...] = (
    (200, 50, 50),
    (40, 90, 170),
    (230, 190, 60),
    (60, 150, 90),
    (150, 60, 140),
    (230, 120, 40),
    (240, 240, 230),
)


def pick(rng: np.random.Generator, palette: tuple[RGB, ...]) -> RGB:
    base = palette[int(rng.integers(len(palette)))]
    jitter = rng.integers(-12, 13, size=3)
    return tuple(int(np.clip(c + j, 0, 255)) for c, j in zip(base, jitter, strict=True))  # type: ignore[return-value]


def box(size: Size, center: tuple[float, float, float], rgb: RGB) -> Part:
    mesh = trimesh.creation.box(extents=size)
    mesh.apply_translation(center)
    return Part(mesh, rgb)


def cylinder(
    radius: float,
    height: float,
    center: tuple[float, float, float],
    rgb: RGB,
    axis: str = "z",
    sections: int = 16,
) -> Part:
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    if axis == "y":
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    mesh.apply_translation(center)
    return Part(mesh, rgb)


def sphere(radius: float, center: tuple[float, float, float], rgb: RGB) -> Part:
    mesh = trimesh.creation.icosphere(subdivisions=1, radius=radius)
    mesh.apply_translation(center)
    return Part(mesh, rgb)


def four_legs(w: float, d: float, h: float, thick: float, rgb: RGB, inset: float = 0.03) -> list[Part]:
    xs, ys = w / 2 - inset - thick / 2, d / 2 - inset - thick / 2
    return [box((thick, thick, h), (sx * xs, sy * ys, h / 2), rgb) for sx in (-1, 1) for sy in (-1, 1)]
