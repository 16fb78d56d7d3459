"""Rendering: identical frames per seed, depth behind every semantic pixel, tilt, many poses,
the time limit of the isolated renderer."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from objnav.contracts.common import AGENT_HEIGHT_M, AGENT_RADIUS_M, Camera
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from services.sim.core.agent import AgentState
from services.sim.core.assets import RenderAssets, export_assets
from services.sim.core.navgrid import NavGrid, build_navgrid
from services.sim.core.procgen import generate_house
from services.sim.core.render import Backend, PybulletRenderer, depth_from_zbuffer
from services.sim.core.render_worker import IsolatedRenderer
from services.sim.core.scene import Scene
from services.sim.settings import SimSettings
from services.sim.world import probe_backend

SEED = 5
BACKEND = probe_backend(SimSettings().renderer)


@pytest.fixture(scope="module")
def house(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Scene, NavGrid, RenderAssets]]:
    scene = generate_house(SEED)
    nav = build_navgrid(scene, AGENT_RADIUS_M, AGENT_HEIGHT_M)
    yield scene, nav, export_assets(scene, tmp_path_factory.mktemp("assets"))


@pytest.fixture(scope="module")
def renderer(house: tuple[Scene, NavGrid, RenderAssets]) -> Iterator[PybulletRenderer]:
    r = PybulletRenderer(house[2], Camera(), BACKEND)
    yield r
    r.close()


def _poses(nav: NavGrid, count: int, seed: int = 0) -> list[AgentState]:
    rng = np.random.default_rng(seed)
    cells = np.argwhere(nav.navigable)
    picks = cells[rng.choice(len(cells), count, replace=False)]
    return [
        AgentState(
            *nav.frame.xy_of(r, c),
            float(rng.uniform(-math.pi, math.pi)),
            float(rng.choice([-math.pi / 6, 0.0, math.pi / 6])),
        )
        for r, c in picks
    ]


def test_depth_conversion_planar_metres_and_zero_outside_range() -> None:
    cam = Camera()
    near, far = 0.05, 50.0
    metres = np.array([[0.3, 0.51, 2.0], [4.99, 5.01, 30.0]])
    zbuf = (far - far * near / metres) / (far - near)
    depth = depth_from_zbuffer(zbuf.astype(np.float32), cam)
    assert depth.dtype == np.float32
    np.testing.assert_allclose(depth, [[0.0, 0.51, 2.0], [4.99, 0.0, 0.0]], atol=2e-3)


def test_frames_have_protocol_shapes_and_are_identical_for_the_same_seed(
    house: tuple[Scene, NavGrid, RenderAssets], renderer: PybulletRenderer, tmp_path: Path
) -> None:
    pose = _poses(house[1], 1, seed=3)[0]
    a = renderer.render(pose)
    assert a.rgb.shape == (480, 640, 3) and a.rgb.dtype == np.uint8
    assert a.depth_m.shape == (480, 640) and a.depth_m.dtype == np.float32
    assert a.semantic.shape == (480, 640) and a.semantic.dtype == np.int32
    again = generate_house(SEED)  # built anew, rendered by another process
    other = IsolatedRenderer(export_assets(again, tmp_path), Camera(), BACKEND, timeout_s=60.0)
    try:
        b = other.render(pose)
    finally:
        other.close()
    np.testing.assert_array_equal(a.rgb, b.rgb)
    np.testing.assert_array_equal(a.depth_m, b.depth_m)
    np.testing.assert_array_equal(a.semantic, b.semantic)


def test_semantic_pixels_carry_depth_of_the_object(
    house: tuple[Scene, NavGrid, RenderAssets], renderer: PybulletRenderer
) -> None:
    scene, nav, _ = house
    checked = 0
    for obj in scene.objects:
        if obj.box.base_z_m > 0.05 or max(obj.box.size_m[:2]) > 1.2:
            continue
        # stand 2 m in front of the object (its local +y), looking at it
        fx, fy = -math.sin(obj.box.yaw_rad), math.cos(obj.box.yaw_rad)
        x, y = obj.box.center_xy[0] + 2.0 * fx, obj.box.center_xy[1] + 2.0 * fy
        if not nav.is_navigable_xy(x, y):
            continue
        obs = renderer.render(AgentState(x, y, math.atan2(-fy, -fx), 0.0))  # level: planar = forward distance
        mask = obs.semantic == obj.instance_id
        if mask.sum() < 500:
            continue  # hidden behind something else
        depths = obs.depth_m[mask]
        assert (depths > 0).mean() > 0.95
        reach = math.hypot(*obj.box.size_m[:2]) / 2 + 0.1
        assert np.all((depths == 0) | ((depths > 2.0 - reach) & (depths < 2.0 + reach)))
        checked += 1
    assert checked >= 3


def test_looking_down_sees_the_floor_nearer(
    house: tuple[Scene, NavGrid, RenderAssets], renderer: PybulletRenderer
) -> None:
    nav = house[1]
    for pose in _poses(nav, 200, seed=5):
        ahead = (pose.x_m + 2.5 * math.cos(pose.yaw_rad), pose.y_m + 2.5 * math.sin(pose.yaw_rad))
        if nav.segment_clear((pose.x_m, pose.y_m), ahead):
            break
    level = renderer.render(AgentState(pose.x_m, pose.y_m, pose.yaw_rad, 0.0))
    down = renderer.render(AgentState(pose.x_m, pose.y_m, pose.yaw_rad, -math.pi / 6))
    # the optical axis meets the floor at 0.88 m / sin(30 deg) = 1.76 m
    assert down.depth_m[240, 320] == pytest.approx(0.88 / math.sin(math.pi / 6), abs=0.03)
    assert (down.depth_m[400:] > 0).mean() > 0.9
    assert level.depth_m[240, 320] == 0 or level.depth_m[240, 320] > 2.4


def test_many_poses_render(house: tuple[Scene, NavGrid, RenderAssets], renderer: PybulletRenderer) -> None:
    ids = set()
    for pose in _poses(house[1], 24, seed=11):
        obs = renderer.render(pose)
        assert obs.rgb.std() > 0
        ids |= set(np.unique(obs.semantic).tolist())
    assert len(ids) > 5


def test_isolated_renderer_matches_and_times_out_as_a_typed_error(
    house: tuple[Scene, NavGrid, RenderAssets], renderer: PybulletRenderer
) -> None:
    pose = _poses(house[1], 1, seed=3)[0]
    iso = IsolatedRenderer(house[2], Camera(), BACKEND, timeout_s=60.0)
    try:
        np.testing.assert_array_equal(iso.render(pose).semantic, renderer.render(pose).semantic)
        iso.timeout_s = 1e-4
        with pytest.raises(ObjnavError) as err:
            iso.render(pose)
        assert err.value.code == SimError.RENDER_TIMEOUT
        iso.timeout_s = 60.0
        assert iso.render(pose).rgb.shape == (480, 640, 3)  # a fresh child took over
        assert iso.restarts == 1
    finally:
        iso.close()


@pytest.mark.skipif(BACKEND != Backend.EGL, reason="EGL plugin not available")
def test_software_renderer_agrees_with_egl_on_instances(
    house: tuple[Scene, NavGrid, RenderAssets], renderer: PybulletRenderer
) -> None:
    pose = _poses(house[1], 1, seed=3)[0]
    tiny = IsolatedRenderer(house[2], Camera(), Backend.TINY, timeout_s=60.0)
    try:
        a, b = renderer.render(pose), tiny.render(pose)
    finally:
        tiny.close()
    assert (a.semantic == b.semantic).mean() > 0.97
    both = (a.depth_m > 0) & (b.depth_m > 0)
    assert np.median(np.abs(a.depth_m[both] - b.depth_m[both])) < 0.02


def test_software_renderer_from_many_poses_of_both_scene_kinds(
    house: tuple[Scene, NavGrid, RenderAssets], tmp_path: Path
) -> None:
    """pybullet's software renderer can stall; under the time limit every pose either renders or
    fails typed, and a generated house and a mesh-file scene both render."""
    from services.sim.core.meshfile import load_scene_file
    from tests.unit.sim.test_meshfile import write_scene

    write_scene(tmp_path, "room")
    own = load_scene_file("file:room", tmp_path)
    own_nav = build_navgrid(own, AGENT_RADIUS_M, AGENT_HEIGHT_M)
    cases = [(house[2], house[1]), (export_assets(own, tmp_path / "own"), own_nav)]
    for assets, nav in cases:
        tiny = IsolatedRenderer(assets, Camera(), Backend.TINY, timeout_s=30.0)
        try:
            rendered = 0
            for pose in _poses(nav, 6, seed=21):
                try:
                    obs = tiny.render(pose)
                except ObjnavError as exc:
                    assert exc.code == SimError.RENDER_TIMEOUT
                    continue
                assert obs.rgb.shape == (480, 640, 3) and (obs.depth_m > 0).any()
                rendered += 1
            assert rendered >= 5
        finally:
            tiny.close()


def test_pixels_follow_the_pinhole_camera_of_the_protocol(
    house: tuple[Scene, NavGrid, RenderAssets], renderer: PybulletRenderer
) -> None:
    """Box-shaped furniture renders exactly where the 79-degree pinhole camera projects its box,
    the intrinsics the mapper uses to turn depth into points."""
    from services.sim.core.dataset import projected_box

    scene, nav, _ = house
    matched = 0
    for obj in scene.objects:
        if obj.category not in ("wardrobe", "bookshelf", "refrigerator", "nightstand"):
            continue
        fx, fy = -math.sin(obj.box.yaw_rad), math.cos(obj.box.yaw_rad)
        x, y = obj.box.center_xy[0] + 2.5 * fx, obj.box.center_xy[1] + 2.5 * fy
        if not nav.is_navigable_xy(x, y):
            continue
        state = AgentState(x, y, math.atan2(-fy, -fx) + 0.2, 0.0)
        rows, cols = np.nonzero(renderer.render(state).semantic == obj.instance_id)
        if rows.size < 1000:
            continue
        u0, v0, u1, v1 = projected_box(obj, state, renderer.camera, scene.floor_z_m)
        # what hides part of the object only shrinks its pixels' box; nothing lies outside the projection
        assert (
            u0 - 4 <= cols.min() and cols.max() + 1 <= u1 + 4 and v0 - 4 <= rows.min() <= rows.max() < v1 + 4
        )
        edges = (cols.min(), rows.min(), cols.max() + 1)
        matched += edges == pytest.approx((u0, v0, u1), abs=3)  # left, top, right when unoccluded
    assert matched >= 1
