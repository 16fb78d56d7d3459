"""Scene -> files pybullet can load: one OBJ per body, coloured through one palette texture.

pybullet's EGL renderer ignores per-vertex colours and ``Kd`` materials of meshes, so
every part's colour is a texel of a shared palette PNG and each vertex's UV points at
its part's texel (all three vertices of a triangle share it, so filtering cannot blend).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from services.sim.core.meshes import RGB, Part
from services.sim.core.scene import Scene

PALETTE_SIDE = 64
PALETTE_FILE = "palette.png"


@dataclass(frozen=True)
class Body:
    obj_path: str
    instance_id: int  # 0: structure


@dataclass(frozen=True)
class RenderAssets:
    """What a renderer process needs: files on disk and the body -> instance mapping."""

    directory: str
    bodies: tuple[Body, ...]
    floor_z_m: float


class Palette:
    def __init__(self) -> None:
        self.index: dict[RGB, int] = {}

    def uv(self, rgb: RGB) -> tuple[float, float]:
        i = self.index.setdefault(rgb, len(self.index))
        if i >= PALETTE_SIDE * PALETTE_SIDE:
            raise ValueError("scene has more colours than the palette holds")
        row, col = divmod(i, PALETTE_SIDE)
        return (col + 0.5) / PALETTE_SIDE, 1.0 - (row + 0.5) / PALETTE_SIDE

    def image_bgr(self) -> np.ndarray:
        img = np.zeros((PALETTE_SIDE, PALETTE_SIDE, 3), np.uint8)
        for rgb, i in self.index.items():
            row, col = divmod(i, PALETTE_SIDE)
            img[row, col] = rgb[::-1]
        return img


def _write_obj(path: Path, parts: list[Part], palette: Palette) -> None:
    lines = ["mtllib palette.mtl", "usemtl palette"]
    vt_lines: list[str] = []
    face_lines: list[str] = []
    offset = 1
    for i, part in enumerate(parts):
        u, v = palette.uv(part.rgb)
        vt_lines.append(f"vt {u:.6f} {v:.6f}")
        verts = np.asarray(part.mesh.vertices)
        lines.extend(f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in verts)
        faces = np.asarray(part.mesh.faces) + offset
        face_lines.extend(f"f {a}/{i + 1} {b}/{i + 1} {c}/{i + 1}" for a, b, c in faces)
        offset += len(verts)
    path.write_text("\n".join(lines + vt_lines + face_lines) + "\n")


def export_assets(scene: Scene, directory: Path) -> RenderAssets:
    """Write the scene's OBJ files and palette into ``directory`` (created if needed)."""
    directory.mkdir(parents=True, exist_ok=True)
    palette = Palette()
    bodies = []
    structure = directory / "structure.obj"
    _write_obj(structure, scene.structure, palette)
    bodies.append(Body(str(structure), 0))
    for obj in scene.objects:
        path = directory / f"instance_{obj.instance_id:04d}.obj"
        _write_obj(path, list(obj.parts), palette)
        bodies.append(Body(str(path), obj.instance_id))
    (directory / "palette.mtl").write_text(
        "newmtl palette\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nmap_Kd palette.png\n"
    )
    cv2.imwrite(str(directory / PALETTE_FILE), palette.image_bgr())
    return RenderAssets(str(directory), tuple(bodies), scene.floor_z_m)
