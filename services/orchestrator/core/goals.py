"""Which detected goal instance the agent goes to.

The mapper turns every goal detection into object cells and groups them into instances, each with
the frames it was seen in. A false detection of the goal is most often a single frame: the agent
walks to it and stops in the wrong place. A real object stays in view for several frames as the
agent moves or turns. So an instance becomes the goal only once it was seen in ``min_frames``
frames (1: at first sight, as in the thesis).
"""

from __future__ import annotations

from objnav.contracts.mapper import ObjectInstance, ObjectsResponse


def confirmed_goal(objects: ObjectsResponse, category: str, min_frames: int) -> ObjectInstance | None:
    """The nearest instance of ``category`` seen in at least ``min_frames`` frames, if any."""
    for instance in objects.instances.get(category) or []:  # nearest first
        if len(instance.frame_keys) >= min_frames:
            return instance
    return None
