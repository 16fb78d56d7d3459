"""A robot's side of the step API, fed with frames recorded from the simulator.

Two commands. ``record`` turns an episode written by ``objnav run --out DIR`` into what a robot
would have logged: one RGB-D frame, pose and bump flag per step (``DIR/robot/NNNN.npz``), fetched
from the orchestrator while the episode's frames are still in Redis (24 h), and the camera the
simulator used. ``replay`` opens a session (``POST /v1/agents``) and sends those frames one by one
(``POST /v1/agents/{id}/steps``), as a robot would, printing each answer; since the frames are the
ones ``objnav run`` saw, the actions must be the same, up to the final ``stop`` at the goal.

    objnav up
    objnav run --scene procgen:100000 --goal bed --out runs/demo
    python examples/robot_replay.py record runs/demo
    python examples/robot_replay.py replay runs/demo [--png]

``--png`` sends the frames as PNG files instead (8-bit RGB; depth as 16-bit millimetres, which
rounds it to 1 mm, so the map, and after a while the actions, may differ slightly).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from statistics import median

import cv2
import httpx
import numpy as np

from objnav import keys
from objnav.clients.agents import AgentClient, png_part
from objnav.contracts.agents import AgentRequest
from objnav.contracts.common import Camera, Pose
from objnav.encoding import decode_array

ORCHESTRATOR = "http://127.0.0.1:8100"
SIM = "http://127.0.0.1:8101"


def record(run_dir: Path, orchestrator: str, sim: str) -> int:
    result = json.loads((run_dir / "result.json").read_text())
    trajectory = json.loads((run_dir / "trajectory.json").read_text())
    out = run_dir / "robot"
    out.mkdir(exist_ok=True)
    with httpx.Client(timeout=30.0) as http:
        camera = http.get(f"{sim}/v1/episodes/{result['episode_id']}").raise_for_status().json()["camera"]
        steps = len(trajectory["actions"])
        for i in range(steps):  # the frame after the final action is never observed
            frame_id = keys.frame_id_of(trajectory["frame_keys"][i])
            rgb, depth = (
                decode_array(http.get(f"{orchestrator}/v1/frames/{frame_id}/{c}").raise_for_status().content)
                for c in ("rgb", "depth")
            )
            np.savez_compressed(out / f"{i:04d}.npz", rgb=rgb, depth=depth)
    meta = {
        "goal": result["goal"],
        "policy": result["policy"],
        "camera": camera,
        "success": result["success"],
        "max_steps": result.get("max_steps") or 500,
        "goal_min_frames": result.get("goal_min_frames") or 1,
        "poses": trajectory["poses"][:steps],
        "collided": trajectory["collided"][:steps],
        "actions": trajectory["actions"],
    }
    (out / "steps.json").write_text(json.dumps(meta))
    print(f"recorded {steps} frames of {result['episode_key']} into {out}/")
    return 0


def _png_parts(rgb: np.ndarray, depth_m: np.ndarray) -> tuple[tuple[str, bytes, str], tuple[str, bytes, str]]:
    _, rgb_png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    depth_mm = np.clip(np.round(depth_m * 1000.0), 0, 65535).astype(np.uint16)
    _, depth_png = cv2.imencode(".png", depth_mm)
    return png_part("rgb", rgb_png.tobytes()), png_part("depth", depth_png.tobytes())


def replay(run_dir: Path, orchestrator: str, as_png: bool) -> int:
    recorded = json.loads((run_dir / "robot" / "steps.json").read_text())
    with httpx.Client(base_url=orchestrator, timeout=60.0) as http:
        agents = AgentClient(http)
        request = AgentRequest(
            goal=recorded["goal"],
            camera=Camera(**recorded["camera"]),
            policy=recorded["policy"],
            max_steps=recorded["max_steps"],
            goal_min_frames=recorded["goal_min_frames"],
        )
        agent_id = agents.open(request).agent_id
        print(f"session {agent_id}: looking for a {request.goal} with {request.policy.value}")
        print(f"live page: {orchestrator}/viewer/episodes/{agent_id}")
        step_ms: list[float] = []
        same = True
        try:
            for i, pose in enumerate(recorded["poses"]):
                frame = np.load(run_dir / "robot" / f"{i:04d}.npz")
                rgb, depth = frame["rgb"], frame["depth"]
                parts = _png_parts(rgb, depth) if as_png else (rgb, depth)
                tick = time.perf_counter()
                answer = agents.step(
                    agent_id, i, Pose(**pose), parts[0], parts[1], collided=recorded["collided"][i]
                )
                step_ms.append((time.perf_counter() - tick) * 1000.0)
                expected = recorded["actions"][i]
                mark = "" if answer.action.value == expected else f"   <- objnav run did {expected}"
                goal = answer.current_goal.kind.value if answer.current_goal else "-"
                print(
                    f"step {i:3d}: {answer.action.value:<13} goal {goal:<8} "
                    f"seen {answer.goal_seen!s:<5}{mark}"
                )
                if mark:  # the recording shows what followed objnav run's action, not this one
                    same = False
                    break
                if answer.done:
                    break
        finally:
            agents.close(agent_id)
    print(f"median step {median(step_ms):.1f} ms over {len(step_ms)} steps (upload included)")
    if not same:
        print("the actions differ from objnav run's: the recording cannot be followed further")
        return 1
    reached = recorded["success"] and answer.action.value == "stop"
    print(
        "same actions as objnav run; "
        + (
            "stopped at the goal (the recorded episode succeeded)"
            if reached
            else "the recorded episode failed"
        )
    )
    return 0 if reached else 1


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("command", choices=["record", "replay"])
    parser.add_argument("run_dir", type=Path, help="the --out folder of `objnav run`")
    parser.add_argument("--orchestrator", default=ORCHESTRATOR)
    parser.add_argument("--sim", default=SIM, help="record: the sim that ran the episode (for its camera)")
    parser.add_argument("--png", action="store_true", help="replay: send PNG files instead of arrays")
    args = parser.parse_args()
    if args.command == "record":
        return record(args.run_dir, args.orchestrator, args.sim)
    return replay(args.run_dir, args.orchestrator, args.png)


if __name__ == "__main__":
    sys.exit(main())
