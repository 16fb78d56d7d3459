"""Runs of given episodes (an episode file's): one spec per (episode x policy), unique stable keys,
every episode checked before anything is queued, a run id that follows the file's content."""

from __future__ import annotations

from typing import Any

import pytest
from pydantic import ValidationError

from objnav.contracts.gibson import GibsonError
from objnav.contracts.orchestrator import EpisodeSpec, OrchestratorError, Policy, RunRequest
from objnav.contracts.sim import ScenePose
from objnav.errors import ObjnavError
from services.orchestrator.evaluation import GivenEpisode, expand, run_id_of

POLICIES = [Policy.NEAREST_FRONTIER, Policy.RANDOM_WALK]


def _raw(episode_id: object, house: str = "Allensville", goal: str = "bed") -> dict[str, Any]:
    return {
        "episode_id": episode_id,
        "scene_id": f"gibson_semantic/{house}.glb",
        "start_position": [1.0, 0.0, 2.0],
        "start_rotation": [1.0, 0.0, 0.0, 0.0],
        "object_category": goal,
    }


def _reader(raw: Any, where: str) -> GivenEpisode:
    """Stands in for the Habitat conversion (tested in tests/unit/gibson): a fixed affine map."""
    if raw["object_category"] == "giraffe":
        raise ObjnavError(GibsonError.GIBSON_EPISODE_INVALID, f"{where}: unknown object_category")
    x, _, z = raw["start_position"]
    house = raw["scene_id"].split("/")[1].removesuffix(".glb")
    return GivenEpisode(f"gibson:{house}", raw["object_category"], ScenePose(x_m=z, y_m=x, yaw_rad=0.5), 3)


def _no_scenes(scene: str) -> list[str]:
    raise AssertionError(f"a run of given episodes asked the sim about {scene}")


def test_one_spec_per_episode_and_policy_with_the_given_start() -> None:
    request = RunRequest(episodes=[_raw(0), _raw(7, "Benevolence", "chair")], policies=POLICIES, max_steps=5)
    specs, skipped = expand(request, _no_scenes, _reader)
    assert skipped == 0 and len(specs) == 4
    assert [(s.scene, s.goal, s.policy, s.file_episode_id) for s in specs] == [
        ("gibson:Allensville", "bed", Policy.NEAREST_FRONTIER, "0"),
        ("gibson:Allensville", "bed", Policy.RANDOM_WALK, "0"),
        ("gibson:Benevolence", "chair", Policy.NEAREST_FRONTIER, "7"),
        ("gibson:Benevolence", "chair", Policy.RANDOM_WALK, "7"),
    ]
    assert all(s.start_scene == ScenePose(x_m=2.0, y_m=1.0, yaw_rad=0.5) and s.max_steps == 5 for s in specs)
    keys = [s.episode_key for s in specs]
    assert len(set(keys)) == 4 and keys[0] == "gibson:Allensville/bed/file-0/nearest-frontier/yolo"
    # the key survives the queue's JSON round trip, and is not that of a drawn episode of index 3
    assert EpisodeSpec.model_validate(specs[0].model_dump(mode="json")).episode_key == keys[0]
    drawn = EpisodeSpec(
        scene="gibson:Allensville", goal="bed", episode_index=3, policy=Policy.NEAREST_FRONTIER
    )
    assert drawn.episode_key not in keys


def test_episodes_without_ids_are_named_by_position_and_duplicates_refused() -> None:
    no_ids = [{k: v for k, v in _raw(0).items() if k != "episode_id"} for _ in range(2)]
    specs, _ = expand(RunRequest(episodes=no_ids), _no_scenes, _reader)
    assert [s.file_episode_id for s in specs] == ["#0", "#1"]
    same_id_other_house = [_raw(4), _raw(4, "Benevolence")]
    assert len(expand(RunRequest(episodes=same_id_other_house), _no_scenes, _reader)[0]) == 2
    with pytest.raises(ObjnavError) as info:
        expand(RunRequest(episodes=[_raw(4), _raw(5), _raw(4)]), _no_scenes, _reader)
    assert info.value.code == OrchestratorError.DUPLICATE_EPISODE and info.value.status == 422
    assert "episode 2 (episode_id 4)" in info.value.message


def test_an_episode_keeps_its_seed_in_any_part_or_order_of_its_file() -> None:
    """A file run in parts (or filtered, or reordered) gives each episode its whole-file actions.

    Seeds were positions: a run of the 125 Gibson episodes in two parts seeded 50 of them as
    another run of the whole file did not, and their first random-sample goals differed.
    """
    whole = [_raw(0), _raw(1), _raw(2, "Benevolence"), _raw("val-17", "Cosmos"), _raw("val-18", "Cosmos")]
    seeds = {s.file_episode_id: s.seed for s in expand(RunRequest(episodes=whole), _no_scenes, _reader)[0]}
    assert seeds["1"] == 1 and seeds["2"] == 2  # numeric ids: the SemExp files' seeds as before
    part = [whole[4], whole[2]]
    again = {s.file_episode_id: s.seed for s in expand(RunRequest(episodes=part), _no_scenes, _reader)[0]}
    assert again == {"val-18": seeds["val-18"], "2": seeds["2"]}
    assert seeds["val-17"] != seeds["val-18"]


def test_a_bad_episode_fails_the_whole_run_naming_it() -> None:
    request = RunRequest(episodes=[_raw(0), _raw(1, goal="giraffe")], episodes_source="val.json.gz sha256:ab")
    with pytest.raises(ObjnavError) as info:
        expand(request, _no_scenes, _reader)
    assert info.value.code == GibsonError.GIBSON_EPISODE_INVALID
    assert info.value.message.startswith("val.json.gz sha256:ab episode 1 (episode_id 1):")


def test_scenes_and_episodes_together() -> None:
    request = RunRequest(scenes="procgen:1-2", goals="bed,tv", episodes=[_raw(0)])
    specs, skipped = expand(request, lambda scene: ["bed"], _reader)
    assert skipped == 2
    assert [s.scene for s in specs] == ["procgen:1", "procgen:2", "gibson:Allensville"]
    assert [s.start_scene is None for s in specs] == [True, True, False]


def test_the_run_id_follows_the_episodes_and_their_source() -> None:
    base = RunRequest(episodes=[_raw(0)], episodes_source="a.json.gz sha256:01")
    assert run_id_of(base) == run_id_of(RunRequest.model_validate(base.model_dump(mode="json")))
    assert run_id_of(base) != run_id_of(base.model_copy(update={"episodes_source": "a.json.gz sha256:02"}))
    assert run_id_of(base) != run_id_of(base.model_copy(update={"episodes": [_raw(1)]}))
    with pytest.raises(ValidationError):
        RunRequest()
    with pytest.raises(ValidationError):
        RunRequest(episodes=[])
