"""Gibson scenes through the simulator: rendered from many poses, stepped, measured."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest

from objnav.contracts.common import Action, Camera
from objnav.contracts.gibson import GIBSON_PROTOCOL
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from services.sim.core.agent import AgentState
from services.sim.settings import SimSettings
from services.sim.world import World

SCENE = "gibson:Benevolence"
HEADINGS = 8


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    w = World(SimSettings())
    yield w
    w.close()


@pytest.fixture(scope="module")
def wide_world() -> Iterator[World]:
    """Depth kept from 1 cm to 40 m, so a pixel without a reading is one that hit nothing."""
    w = World(SimSettings(), camera=Camera(min_depth_m=0.01, max_depth_m=40.0))
    yield w
    w.close()


def test_renders_from_many_poses_inside_a_closed_house(wide_world: World) -> None:
    loaded = wide_world.scene(SCENE)
    ids = {o.instance_id for o in loaded.scene.objects}
    cells = np.argwhere(loaded.nav.navigable)
    rng = np.random.default_rng(0)
    seen: set[int] = set()
    for r, c in cells[rng.choice(len(cells), 3, replace=False)]:
        x, y = loaded.nav.frame.xy_of(int(r), int(c))
        for k in range(HEADINGS):
            for tilt in (0.0, -math.pi / 6):
                obs = loaded.render(AgentState(x, y, k * 2 * math.pi / HEADINGS, tilt))
                assert obs.rgb.shape == (480, 640, 3) and obs.depth_m.shape == (480, 640)
                assert (obs.depth_m > 0).all()  # floor, walls and ceiling close every view
                visible = set(np.unique(obs.semantic).tolist()) - {0}
                assert visible <= ids
                seen |= visible
    assert seen  # furniture shows up with its instance ids


def test_episode_runs_with_the_gibson_protocol(world: World) -> None:
    state = world.new_episode("g1", SCENE, "chair", 0)
    assert 1.5 <= state.geodesic_start_m <= 100.0
    assert world.scene(SCENE).scene.task.start_cells[
        world.scene(SCENE).nav.frame.cell_of(state.start.x_m, state.start.y_m)
    ]
    for action in (Action.TURN_LEFT, Action.MOVE_FORWARD, Action.MOVE_FORWARD, Action.STOP):
        state, _ = world.advance(state, action)
    m = world.metrics(state)
    assert m.protocol == GIBSON_PROTOCOL and m.done and m.stopped
    assert m.success == (m.distance_to_goal_m == 0.0)
    info = world.scene_info(SCENE)
    assert info.kind == "gibson" and "chair" in info.goal_categories and "bed" not in info.goal_categories


def test_unknown_house_floor_and_goal_are_typed(world: World) -> None:
    for scene in ("gibson:Atlantis", "gibson:Benevolence/4"):
        with pytest.raises(ObjnavError) as exc:
            world.scene(scene)
        assert exc.value.code == SimError.UNKNOWN_SCENE
    with pytest.raises(ObjnavError) as exc:
        world.scene("gibson:bad name")  # not a scene id at all: the one scene-id check refuses it
    assert (exc.value.code, exc.value.status) == ("VALIDATION_ERROR", 422)
    with pytest.raises(ObjnavError) as exc:
        world.new_episode("g2", SCENE, "toilet", 0)  # Benevolence has no toilet
    assert exc.value.code == SimError.GOAL_NOT_IN_SCENE
