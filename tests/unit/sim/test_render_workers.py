"""At most ``render_workers`` scenes keep a render process; a parked scene renders again on demand."""

from __future__ import annotations

import numpy as np

from services.sim.core.agent import AgentState
from services.sim.core.render_worker import IsolatedRenderer
from services.sim.settings import SimSettings
from services.sim.world import LoadedScene, World


def _inside(loaded: LoadedScene) -> AgentState:
    x_m, y_m = np.asarray(loaded.scene.rooms[0].polygon_xy, float).mean(axis=0)
    return AgentState(float(x_m), float(y_m), 0.3, 0.0)


def test_only_the_latest_scenes_keep_a_render_process() -> None:
    world = World(SimSettings(render_workers=1, scene_cache_size=4, isolate_renderer="always"))
    try:
        first = world.scene("procgen:100000")
        before = first.render(_inside(first))
        second = world.scene("procgen:100001")
        second.render(_inside(second))
        assert isinstance(first.renderer, IsolatedRenderer) and isinstance(second.renderer, IsolatedRenderer)
        assert second.renderer.running and not first.renderer.running
        again = world.scene("procgen:100000")  # still loaded: its renderer restarts when asked
        assert again is first and not second.renderer.running
        after = first.render(_inside(first))
        np.testing.assert_array_equal(after.semantic, before.semantic)
        np.testing.assert_array_equal(after.depth_m, before.depth_m)
        assert sorted(world.info()["scenes_loaded"]) == ["procgen:100000", "procgen:100001"]
    finally:
        world.close()
