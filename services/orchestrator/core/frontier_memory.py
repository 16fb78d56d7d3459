"""What the episode loop remembers of frontiers it went to: places not worth going to again.

Two kinds of place, both kept by the frontier's candidate cell (a chain's id changes as soon as
the chain grows or shrinks by a cell, so an id alone lets the same place come back under a new
name):

- **reached**: the planner reported the frontier reached, yet it was offered again. The agent has
  stood within reach of it looking at it, and what lies beyond could not be mapped from there (a
  frontier along a wall whose obstacle cells are sparse, the edge of the view below the camera).
  Going back cannot resolve it: on Gibson's Stockman a nearest-frontier agent spent 8 steps
  turning in place choosing the same reached frontier three times a step, and later sessions of
  the loop came back to such places again and again. Never offered again in the episode.
- **unreachable**: the planner found no way to it; it is left alone for a cool-down (the map may
  open a way later). Each time the same place is found unreachable again the cool-down doubles:
  on Gibson's Merom a frontier seen through a gap the planner cannot pass came back after every
  20-step cool-down, was chosen (best cost-utility), found unreachable at once, and the agent
  spent steps 56-300 cycling through the same four frontiers, 0.50 of the floor explored.

A frontier is left out when its candidate cell lies within ``radius_cells`` of such a place.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from objnav.contracts.mapper import Frontier

AVOID_RADIUS_CELLS = 10
"""0.5 m at 5 cm cells: twice the planner's reach distance (0.25 m)."""
FOREVER = math.inf
MAX_DOUBLINGS = 8
"""A place found unreachable 9 times waits 256 cool-downs: the rest of any episode."""


@dataclass
class FrontierMemory:
    radius_cells: float = AVOID_RADIUS_CELLS
    places: list[tuple[tuple[int, int], float, str]] = field(default_factory=list)
    """(candidate cell, step from which it may be offered again, why)."""

    def reached(self, cell: tuple[int, int]) -> None:
        self.places.append((cell, FOREVER, "reached"))

    def unreachable(self, cell: tuple[int, int], step: int, cooldown_steps: int) -> int:
        """Leave ``cell`` alone from ``step`` for ``cooldown_steps`` doubled once for every earlier
        time a place within reach of it was found unreachable; returns the step it may come back."""
        times = sum(
            1
            for (r, c), _, why in self.places
            if why == "unreachable" and math.hypot(cell[0] - r, cell[1] - c) <= self.radius_cells
        )
        until = step + cooldown_steps * int(2 ** min(times, MAX_DOUBLINGS))
        self.places.append((cell, until, "unreachable"))
        return until

    def avoided(self, frontier: Frontier, step: int) -> str | None:
        """Why ``frontier`` is left out at ``step`` ('reached', 'unreachable'), or None."""
        row, col = frontier.cell
        for (r, c), until, why in self.places:
            if step < until and math.hypot(row - r, col - c) <= self.radius_cells:
                return why
        return None

    def split(self, offered: Sequence[Frontier], step: int) -> tuple[list[Frontier], dict[str, str]]:
        """The frontiers still worth offering, and the others by id with the reason."""
        kept: list[Frontier] = []
        left_out: dict[str, str] = {}
        for frontier in offered:
            why = self.avoided(frontier, step)
            if why is None:
                kept.append(frontier)
            else:
                left_out[frontier.id] = why
        return kept, left_out
