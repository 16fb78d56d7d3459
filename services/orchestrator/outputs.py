"""Run one episode and write what a person looks at: result.json, trajectory.json,
topdown.png and animation.gif; and keep the episode's live state in the store."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from objnav import keys
from objnav.contracts.orchestrator import EpisodeResult, EpisodeSpec
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from objnav.layout_map import LayoutMap
from services.orchestrator.episode import EpisodeRunner, LoopState, Trajectory
from services.orchestrator.pictures import Animation, summary_picture
from services.orchestrator.wiring import Wired

log = logging.getLogger("objnav.orchestrator")
LIVE_PART = "live"
Progress = Callable[[int, float, dict[str, Any] | None], None]
"""step, distance travelled (m), current goal."""


def live_state(state: LoopState, trajectory: Trajectory) -> dict[str, Any]:
    return {
        "episode_id": state.episode_id,
        "spec": state.spec.model_dump(mode="json"),
        "step": state.step.step,
        "pose": state.step.pose.model_dump(),
        "current_goal": trajectory.goals[-1] if trajectory.goals else None,
        "distance_travelled_m": round(state.distance_m, 3),
        "done": state.step.done,
    }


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
        try:
            wired.store.put_json(keys.episode(state.episode_id, LIVE_PART), live)
        except ObjnavError as exc:  # live state is best effort; the episode goes on
            log.warning("live state not stored: %s", exc.message)
        if animation is not None:
            rgb = wired.store.get_frame(state.step.frame_key, ["rgb"])["rgb"]
            caption = f"step {state.step.step}  {trajectory.actions[-1] if trajectory.actions else ''}"
            animation.add(
                rgb,
                trajectory.detections.get(state.step.frame_key, []),
                _layout(wired, state.episode_id),
                path_cells,
                caption,
            )
        if progress is not None:
            progress(state.step.step, state.distance_m, live["current_goal"])
        if extra_hook is not None:
            extra_hook(state, trajectory)

    runner = EpisodeRunner(wired.ports, caller=wired.caller, on_step=on_step, geometry=geometry)
    result, trajectory = runner.run(spec)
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
