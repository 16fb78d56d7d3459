"""Run one episode and write what a person looks at: result.json, trajectory.json,
topdown.png and animation.gif; and keep the episode's live state in the store."""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from objnav import keys
from objnav.contracts.orchestrator import EpisodeResult, EpisodeSpec
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from objnav.layout_map import LayoutMap
from objnav.memory_store import MemoryStore
from objnav.store import Store
from services.orchestrator.episode import EpisodeRunner, LoopState, Trajectory
from services.orchestrator.pictures import Animation, summary_picture
from services.orchestrator.wiring import Wired

log = logging.getLogger("objnav.orchestrator")
LIVE_PART = "live"
"""The live state of an episode (JSON, rewritten after every step): what the viewer shows."""
TRAJECTORY_PART = "trajectory"
"""The trajectory of a finished episode (JSON, written once): what the viewer replays."""
Progress = Callable[[int, float, dict[str, Any] | None], None]
"""step, distance travelled (m), current goal."""


def live_state(state: LoopState, trajectory: Trajectory, done: bool | None = None) -> dict[str, Any]:
    """One small JSON per step (its size grows only with the path, 500 points at most)."""
    frame_key = state.step.frame_key
    return {
        "episode_id": state.episode_id,
        "spec": state.spec.model_dump(mode="json"),
        "step": state.step.step,
        "pose": state.step.pose.model_dump(),
        "current_goal": trajectory.goals[-1] if trajectory.goals else None,
        "distance_travelled_m": round(state.distance_m, 3),
        "done": state.step.done if done is None else done,
        "frame_key": frame_key,
        "detections": trajectory.detections.get(frame_key, []),
        "decision": trajectory.decisions[-1] if trajectory.decisions else None,
        "decisions": len(trajectory.decisions),
        "path_xy_m": [(round(p["x_m"], 3), round(p["y_m"], 3)) for p in trajectory.poses],
        "collisions": sum(trajectory.collided),
        "goal_seen_at_step": state.goal_seen_at,
        "last_action": trajectory.actions[-1] if trajectory.actions else None,
        "updated_at_s": round(time.time(), 3),
    }


def publish_live(store: Store | MemoryStore, live: dict[str, Any]) -> None:
    """Best effort: a lost live state costs the viewer a frame, never the episode a step."""
    try:
        store.put_json(keys.episode(str(live["episode_id"]), LIVE_PART), live)
    except ObjnavError as exc:
        log.warning("live state not stored: %s", exc.message)


def run_episode(
    wired: Wired,
    spec: EpisodeSpec,
    out_dir: Path | None = None,
    animate: bool = True,
    progress: Progress | None = None,
    extra_hook: Callable[[LoopState, Trajectory], None] | None = None,
) -> EpisodeResult:
    geometry = MapGeometry()
    animation = Animation() if (animate and out_dir is not None) else None
    path_cells: list[tuple[int, int]] = []

    def on_step(state: LoopState, trajectory: Trajectory) -> None:
        pose = state.step.pose
        path_cells.append(geometry.cell_of(pose.x_m, pose.y_m))
        live = live_state(state, trajectory)
        publish_live(wired.store, live)
        last[:] = [state]
        if animation is not None:
            rgb = wired.store.get_frame(state.step.frame_key, ["rgb"])["rgb"]
            caption = f"step {state.step.step}  {trajectory.actions[-1] if trajectory.actions else ''}"
            animation.add(
                np.asarray(rgb, np.uint8),
                trajectory.detections.get(state.step.frame_key, []),
                _layout(wired, state.episode_id),
                path_cells,
                caption,
            )
        if progress is not None:
            progress(state.step.step, state.distance_m, live["current_goal"])
        if extra_hook is not None:
            extra_hook(state, trajectory)

    last: list[LoopState] = []
    runner = EpisodeRunner(wired.ports, caller=wired.caller, on_step=on_step, geometry=geometry)
    result, trajectory = runner.run(spec)
    if last:
        final = live_state(last[0], trajectory, done=True)
        final["result"] = {"success": result.success, "spl": result.spl, "dtg_m": result.dtg_m}
        publish_live(wired.store, final)
    try:
        wired.store.put_json(keys.episode(result.episode_id, TRAJECTORY_PART), trajectory.to_json())
    except ObjnavError as exc:
        log.warning("trajectory not stored for the viewer: %s", exc.message)
    if out_dir is not None:
        write_outputs(wired, out_dir, result, trajectory, path_cells, animation)
    return result


def _layout(wired: Wired, episode_id: str) -> LayoutMap | None:
    try:
        return wired.ports.mapper.layout_map(episode_id)
    except ObjnavError as exc:
        log.warning("no map for the pictures: %s", exc.message)
        return None


def write_outputs(
    wired: Wired,
    out_dir: Path,
    result: EpisodeResult,
    trajectory: Trajectory,
    path_cells: list[tuple[int, int]],
    animation: Animation | None,
) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "result.json").write_text(result.model_dump_json(indent=2))
    (out_dir / "trajectory.json").write_text(json.dumps(trajectory.to_json()))
    try:
        house = wired.ports.sim.topdown_png(result.episode_id)
    except ObjnavError as exc:
        log.warning("no top-down picture from the sim: %s", exc.message)
        house = None
    layout = _layout(wired, result.episode_id)
    picture = summary_picture(house, layout, path_cells, trajectory.decisions, MapGeometry())
    (out_dir / "topdown.png").write_bytes(picture)
    if animation is not None:
        animation.save(out_dir / "animation.gif")
