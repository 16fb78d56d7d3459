"""Object meshes built from parts (trimesh), one builder per category.

Each builder takes the instance's size ``(width_m, depth_m, height_m)`` and a random
generator (colours) and returns parts in the object's local frame: origin at the
centre of the footprint on the floor, +x across the object, +y towards its front
(where a person sits or stands), +z up.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh

from services.sim.core.parts import (
    BLACK,
    BRIGHT,
    DARK,
    FABRICS,
    LEAVES,
    POTS,
    RGB,
    STEEL,
    WHITE,
    WOODS,
    Part,
    Size,
    box,
    cylinder,
    four_legs,
    pick,
    sphere,
)

__all__ = ["BUILDERS", "RGB", "Builder", "Part", "Size", "box"]


def chair(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    frame, seat = pick(rng, WOODS), pick(rng, FABRICS)
    seat_h = 0.45
    parts = four_legs(w, d, seat_h - 0.05, 0.04, frame)
    parts.append(box((w, d, 0.06), (0, 0, seat_h - 0.03), seat))
    parts.append(box((w, 0.05, h - seat_h), (0, -d / 2 + 0.025, seat_h + (h - seat_h) / 2), frame))
    return parts


def couch(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    fabric, cushion, legs = pick(rng, FABRICS), pick(rng, FABRICS), pick(rng, WOODS)
    arm = 0.18
    parts = four_legs(w, d, 0.08, 0.05, legs, inset=0.05)
    parts.append(box((w, d, 0.30), (0, 0, 0.23), fabric))
    parts.append(box((w, 0.22, h - 0.38), (0, -d / 2 + 0.11, 0.38 + (h - 0.38) / 2), fabric))
    for sx in (-1, 1):
        parts.append(box((arm, d, 0.30), (sx * (w / 2 - arm / 2), 0, 0.53), fabric))
    seat_w = (w - 2 * arm) / 2
    for sx in (-1, 1):
        parts.append(box((seat_w - 0.02, d - 0.26, 0.12), (sx * seat_w / 2, 0.1, 0.44), cushion))
    return parts


def bed(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    frame, blanket = pick(rng, WOODS), pick(rng, FABRICS)
    parts = [box((w, d, 0.30), (0, 0, 0.15), frame)]
    parts.append(box((w - 0.06, d - 0.1, 0.22), (0, 0.02, 0.41), WHITE))
    parts.append(box((w - 0.02, d * 0.66, 0.24), (0, d / 2 - d * 0.33 - 0.02, 0.44), blanket))
    parts.append(box((w, 0.07, h), (0, -d / 2 + 0.035, h / 2), frame))
    pillow_w = (w - 0.2) / (2 if w > 1.2 else 1)
    for i in range(2 if w > 1.2 else 1):
        x = (i - (0.5 if w > 1.2 else 0)) * (pillow_w + 0.05)
        parts.append(box((pillow_w, 0.35, 0.12), (x, -d / 2 + 0.3, 0.58), (245, 245, 240)))
    return parts


def toilet(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    parts = [box((w, 0.18, h - 0.4), (0, -d / 2 + 0.09, 0.4 + (h - 0.4) / 2), WHITE)]
    parts.append(box((w * 0.9, 0.2, 0.05), (0, -d / 2 + 0.1, h + 0.025), (225, 225, 222)))
    parts.append(cylinder(w * 0.45, 0.36, (0, 0.06, 0.18), WHITE, sections=20))
    parts.append(box((w * 0.6, d - 0.3, 0.3), (0, -d / 2 + 0.15 + (d - 0.3) / 2, 0.15), WHITE))
    parts.append(cylinder(w * 0.47, 0.03, (0, 0.06, 0.375), (210, 210, 205), sections=20))
    parts.append(box((0.05, 0.02, 0.02), (w * 0.3, -d / 2 + 0.19, h - 0.05), STEEL))
    return parts


def potted_plant(s: Size, rng: np.random.Generator) -> list[Part]:
    w, _, h = s
    pot, leaf = pick(rng, POTS), pick(rng, LEAVES)
    pot_h = min(0.35, 0.3 * h)
    parts = [cylinder(w * 0.3, pot_h, (0, 0, pot_h / 2), pot)]
    parts.append(cylinder(0.02, h * 0.4, (0, 0, pot_h + h * 0.2), (90, 70, 40), sections=6))
    for _ in range(int(rng.integers(4, 8))):
        r = float(rng.uniform(0.25, 0.4)) * w
        cx, cy = rng.uniform(-0.25, 0.25, size=2) * w
        cz = float(rng.uniform(pot_h + (h - pot_h) * 0.35, h - r))
        parts.append(sphere(r, (float(cx), float(cy), max(cz, pot_h + r * 0.5)), pick(rng, (leaf,))))
    return parts


def tv(s: Size, rng: np.random.Generator, pedestal: bool = True) -> list[Part]:
    w, d, h = s
    stand_h = 0.08 if pedestal else 0.0
    screen_h = h - stand_h
    parts = [box((w, 0.05, screen_h), (0, 0, stand_h + screen_h / 2), DARK)]
    parts.append(box((w - 0.04, 0.01, screen_h - 0.04), (0, 0.03, stand_h + screen_h / 2), BLACK))
    if pedestal:
        parts.append(box((0.06, 0.04, stand_h + 0.1), (0, -0.02, (stand_h + 0.1) / 2), DARK))
        parts.append(box((w * 0.35, d, 0.02), (0, 0, 0.01), DARK))
    return parts


def table(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    wood = pick(rng, WOODS)
    return [*four_legs(w, d, h - 0.04, 0.06, wood, inset=0.06), box((w, d, 0.04), (0, 0, h - 0.02), wood)]


def coffee_table(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    wood = pick(rng, WOODS)
    parts = [*four_legs(w, d, h - 0.04, 0.05, wood), box((w, d, 0.04), (0, 0, h - 0.02), wood)]
    parts.append(box((w - 0.1, d - 0.1, 0.02), (0, 0, 0.12), pick(rng, WOODS)))
    return parts


def desk(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    wood, panel = pick(rng, WOODS), pick(rng, (WHITE, DARK, *WOODS))
    parts = [box((w, d, 0.04), (0, 0, h - 0.02), wood)]
    parts.append(box((0.04, d - 0.04, h - 0.04), (-w / 2 + 0.02, 0, (h - 0.04) / 2), panel))
    drawer_w = 0.4
    parts.append(box((drawer_w, d - 0.04, h - 0.04), (w / 2 - drawer_w / 2, 0, (h - 0.04) / 2), panel))
    for z in (0.2, 0.45):
        parts.append(box((0.12, 0.02, 0.02), (w / 2 - drawer_w / 2, d / 2, z), STEEL))
    return parts


def cabinet(s: Size, rng: np.random.Generator, top: RGB | None = None) -> list[Part]:
    w, d, h = s
    body = pick(rng, (WHITE, *WOODS, DARK))
    parts = [box((w, d - 0.02, h - 0.04), (0, -0.01, (h - 0.04) / 2), body)]
    parts.append(box((w + 0.02, d + 0.02, 0.04), (0, 0, h - 0.02), top or pick(rng, (DARK, *WOODS))))
    doors = max(1, round(w / 0.5))
    for i in range(doors):
        x = -w / 2 + (i + 0.5) * w / doors
        parts.append(box((w / doors - 0.02, 0.01, h - 0.12), (x, d / 2 - 0.015, (h - 0.04) / 2), body))
        parts.append(
            box((0.02, 0.02, 0.12), (x + (0.15 if i % 2 == 0 else -0.15) * w / doors, d / 2, h - 0.2), STEEL)
        )
    return parts


def sink(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    parts = cabinet((w, d, h), rng, top=pick(rng, ((210, 205, 195), DARK, (120, 120, 125))))
    parts.append(box((min(0.5, w - 0.2), d * 0.55, 0.03), (0, 0.02, h + 0.005), (140, 150, 160)))
    parts.append(cylinder(0.02, 0.25, (0, -d / 2 + 0.08, h + 0.12), STEEL, sections=8))
    parts.append(box((0.03, 0.18, 0.03), (0, -d / 2 + 0.17, h + 0.23), STEEL))
    return parts


def refrigerator(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    body = pick(rng, (WHITE, STEEL, DARK))
    split = h * 0.62
    parts = [box((w, d, h), (0, 0, h / 2), body)]
    parts.append(box((w - 0.01, 0.01, 0.015), (0, d / 2 + 0.005, split), BLACK))
    handle = BLACK if body != DARK else STEEL
    parts.append(box((0.025, 0.04, 0.5), (w / 2 - 0.08, d / 2 + 0.02, split + 0.35), handle))
    parts.append(box((0.025, 0.04, 0.35), (w / 2 - 0.08, d / 2 + 0.02, split - 0.3), handle))
    return parts


def oven(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    body = pick(rng, (WHITE, STEEL, DARK))
    parts = [box((w, d, h - 0.02), (0, 0, (h - 0.02) / 2), body), box((w, d, 0.02), (0, 0, h - 0.01), BLACK)]
    parts.append(box((w * 0.8, 0.01, h * 0.38), (0, d / 2 + 0.005, h * 0.42), BLACK))
    parts.append(box((w * 0.7, 0.04, 0.025), (0, d / 2 + 0.02, h * 0.68), STEEL))
    for i in range(4):
        parts.append(cylinder(0.02, 0.03, (-w * 0.3 + i * w * 0.2, d / 2 + 0.015, h * 0.85), DARK, axis="y"))
        bx, by = (-1 if i % 2 else 1) * w * 0.22, (-1 if i < 2 else 1) * d * 0.22
        parts.append(cylinder(0.08, 0.01, (bx, by, h + 0.005), DARK, sections=12))
    return parts


def microwave(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    body = pick(rng, (WHITE, STEEL, BLACK))
    parts = [box((w, d, h), (0, 0, h / 2), body)]
    parts.append(box((w * 0.62, 0.01, h * 0.7), (-w * 0.12, d / 2 + 0.005, h / 2), (30, 30, 30)))
    parts.append(box((w * 0.18, 0.01, h * 0.7), (w * 0.34, d / 2 + 0.005, h / 2), DARK))
    return parts


def laptop(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, _h = s
    shell = pick(rng, (STEEL, DARK, (200, 200, 205)))
    parts = [box((w, d, 0.02), (0, 0, 0.01), shell), box((w * 0.85, d * 0.45, 0.002), (0, 0.03, 0.021), DARK)]
    lid = trimesh.creation.box(extents=(w, 0.012, d))
    lid.apply_transform(trimesh.transformations.rotation_matrix(-0.3, (1, 0, 0)))
    lid.apply_translation((0, -d / 2 + 0.01 - np.sin(0.3) * d / 2, 0.02 + np.cos(0.3) * d / 2))
    screen = trimesh.creation.box(extents=(w * 0.9, 0.002, d * 0.85))
    screen.apply_transform(trimesh.transformations.rotation_matrix(-0.3, (1, 0, 0)))
    screen.apply_translation((0, -d / 2 + 0.018 - np.sin(0.3) * d / 2, 0.02 + np.cos(0.3) * d / 2))
    return [*parts, Part(lid, shell), Part(screen, (30, 40, 70))]


def book(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    cover = pick(rng, BRIGHT)
    return [
        box((w, d, h), (0, 0, h / 2), cover),
        box((w - 0.01, d - 0.012, h - 0.01), (0.006, 0, h / 2), WHITE),
    ]


def clock(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, _ = s
    r = w / 2
    parts = [cylinder(r, d, (0, 0, r), pick(rng, (DARK, *WOODS, (180, 40, 40))), axis="y", sections=24)]
    parts.append(cylinder(r * 0.88, 0.01, (0, d / 2, r), WHITE, axis="y", sections=24))
    parts.append(box((0.012, 0.01, r * 0.7), (0, d / 2 + 0.01, r + r * 0.3), BLACK))
    parts.append(box((r * 0.5, 0.01, 0.012), (r * 0.22, d / 2 + 0.01, r), BLACK))
    return parts


def vase(s: Size, rng: np.random.Generator) -> list[Part]:
    w, _, h = s
    glaze = pick(rng, BRIGHT)
    parts = [cylinder(w / 2, h * 0.65, (0, 0, h * 0.325), glaze, sections=16)]
    parts.append(cylinder(w * 0.25, h * 0.35, (0, 0, h * 0.825), glaze, sections=12))
    parts.append(sphere(w * 0.22, (0, 0, h + w * 0.1), pick(rng, ((220, 60, 90), (240, 200, 50), WHITE))))
    return parts


def bench(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    wood = pick(rng, WOODS)
    return [
        box((w, d, 0.05), (0, 0, h - 0.025), wood),
        *[box((0.05, d, h - 0.05), (sx * (w / 2 - 0.08), 0, (h - 0.05) / 2), DARK) for sx in (-1, 1)],
    ]


def nightstand(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    wood = pick(rng, WOODS)
    parts = [box((w, d, h), (0, 0, h / 2), wood)]
    for z in (h * 0.3, h * 0.7):
        parts.append(box((w - 0.06, 0.01, h * 0.35), (0, d / 2 + 0.005, z), pick(rng, (wood,))))
        parts.append(sphere(0.018, (0, d / 2 + 0.02, z), STEEL))
    return parts


def wardrobe(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    wood = pick(rng, (*WOODS, WHITE))
    parts = [
        box((w, d, h), (0, 0, h / 2), wood),
        box((0.012, 0.01, h - 0.1), (0, d / 2 + 0.005, h / 2), DARK),
    ]
    for sx in (-1, 1):
        parts.append(box((0.02, 0.03, 0.3), (sx * 0.06, d / 2 + 0.015, h * 0.55), STEEL))
    parts.append(box((w, d + 0.02, 0.08), (0, 0, 0.04), DARK))
    return parts


def bathtub(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    parts = [
        box((w, 0.08, h), (0, -d / 2 + 0.04, h / 2), WHITE),
        box((w, 0.08, h), (0, d / 2 - 0.04, h / 2), WHITE),
    ]
    parts += [box((0.08, d, h), (sx * (w / 2 - 0.04), 0, h / 2), WHITE) for sx in (-1, 1)]
    parts.append(box((w - 0.16, d - 0.16, 0.1), (0, 0, 0.05), WHITE))
    parts.append(box((w - 0.16, d - 0.16, 0.02), (0, 0, h * 0.55), (150, 190, 215)))
    parts.append(cylinder(0.025, 0.2, (0, -d / 2 + 0.05, h + 0.1), STEEL, sections=8))
    return parts


def bookshelf(s: Size, rng: np.random.Generator) -> list[Part]:
    w, d, h = s
    wood = pick(rng, WOODS)
    parts = [box((0.03, d, h), (sx * (w / 2 - 0.015), 0, h / 2), wood) for sx in (-1, 1)]
    parts.append(box((w, 0.02, h), (0, -d / 2 + 0.01, h / 2), wood))
    shelves = max(3, round(h / 0.38))
    gap = h / shelves
    for i in range(shelves + 1):
        parts.append(box((w - 0.06, d, 0.025), (0, 0, min(i * gap, h - 0.0125) + 0.0125), wood))
        if i == shelves:
            break
        x = -w / 2 + 0.05
        while x < w / 2 - 0.1 and rng.random() < 0.92:
            bw, bh = float(rng.uniform(0.03, 0.07)), float(rng.uniform(0.6, 0.85)) * gap
            parts.append(box((bw, d * 0.8, bh), (x + bw / 2, 0, i * gap + 0.025 + bh / 2), pick(rng, BRIGHT)))
            x += bw + 0.004
    return parts


Builder = Callable[[Size, np.random.Generator], list[Part]]

BUILDERS: dict[str, Builder] = {
    "chair": chair,
    "couch": couch,
    "potted plant": potted_plant,
    "bed": bed,
    "toilet": toilet,
    "tv": tv,
    "dining table": table,
    "coffee table": coffee_table,
    "desk": desk,
    "cabinet": cabinet,
    "sink": sink,
    "refrigerator": refrigerator,
    "oven": oven,
    "microwave": microwave,
    "laptop": laptop,
    "book": book,
    "clock": clock,
    "vase": vase,
    "bench": bench,
    "nightstand": nightstand,
    "wardrobe": wardrobe,
    "bathtub": bathtub,
    "bookshelf": bookshelf,
}
