"""The one layout-map picture: which channel wins a cell, and the same palette in both orders."""

from __future__ import annotations

import numpy as np

from objnav.map_picture import PALETTE_BGR, PALETTE_RGB, layout_image


def test_collision_over_obstacle_over_explored_over_unknown() -> None:
    explored = np.array([[False, True, True, True]])
    obstacle = np.array([[False, False, True, True]])
    collision = np.array([[False, False, False, True]])
    image = layout_image(explored, obstacle, collision)
    expected = [PALETTE_BGR[name] for name in ("unknown", "explored", "obstacle", "collision")]
    assert [tuple(int(v) for v in image[0, i]) for i in range(4)] == expected
    rgb = layout_image(explored, obstacle, collision, rgb=True)
    assert np.array_equal(rgb, image[..., ::-1])
    assert PALETTE_RGB["agent"] == PALETTE_BGR["agent"][::-1]
