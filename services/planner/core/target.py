"""Where a fresh distance field is computed towards, and from where: the goal region's traversable
cells or a substitute, and the start cell, decided from connected components before any FMM run.

The agent's own cell is the start unless it stands inside the obstacles grown by its radius; then
the plan starts where it stands if that cell is free around obstacles grown less (through the
narrow cells, at a cost), else from the nearest free cell (the one that reaches the goal, within
:data:`ESCAPE_CELLS`). A goal the window's cells do not reach is planned for on the whole map:
through a narrow passage if one opens it, else to the nearest reachable cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from objnav.grids import BoolGrid, Float32Grid
from services.planner.core.field import component_labels, reached_by
from services.planner.core.grid import Cell, dilate, distance_to_mask_cells, nearest_cell
from services.planner.core.inputs import PlanInputs, WindowView
from services.planner.core.window import argmin_where, traversable_in_window

ESCAPE_CELLS = 20
"""From inside an obstacle, step to a free cell up to this far (1 m) that can reach the goal."""


def start_cell(inputs: PlanInputs, view: WindowView) -> tuple[Cell, list[str]]:
    """The agent's cell, or (the agent inside an obstacle) the nearest free one, with a note."""
    if view.traversable[view.agent]:
        return view.agent, []
    start = nearest_cell(view.traversable, view.agent)
    assert start is not None
    away_m = math.dist(start, view.agent) * inputs.grids.geometry.cell_size_m
    note = f"agent in obstacle: used nearest free cell {list(view.to_map(start))} ({away_m:.2f} m away)"
    return start, [note]


def goal_region(inputs: PlanInputs, view: WindowView) -> BoolGrid:
    """The goal cells dilated (thesis: a disk of 10 cells), in the window."""
    region = np.zeros(view.traversable.shape, bool)
    r0, c0 = view.window[:2]
    region[inputs.goal_cells[:, 0] - r0, inputs.goal_cells[:, 1] - c0] = True
    return dilate(region, inputs.options.goal_dilation_cells)


def single_seed(like: BoolGrid, cell: Cell) -> BoolGrid:
    seeds = np.zeros_like(like)
    seeds[cell] = True
    return seeds


@dataclass(frozen=True)
class Target:
    """What a fresh field is computed towards, decided before any FMM run (see
    :mod:`services.planner.core.field`): the seeds, the start cell, the cells the field will
    reach, and, for a substitute goal, its cell and the note that says why."""

    seeds: BoolGrid
    start: Cell
    reach: BoolGrid
    goal_distance: Float32Grid
    """Euclidean distance (cells) to the goal region: the cache's lower bound."""
    substitute: str | None = None
    cell: Cell | None = None
    """The substitute cell (window cells), or None when the seeds are the goal region's."""
    narrow: BoolGrid | None = None
    """Through a narrow passage: the traversable cells around obstacles grown by
    ``narrow_dilation_cells`` (replacing the view's), or None."""
    slow: BoolGrid | None = None
    """Of ``narrow``, the cells the agent-radius obstacles cover: crossed at a cost."""


def choose_target(inputs: PlanInputs, view: WindowView, start: Cell, notes: list[str]) -> Target | None:
    """The goal region's traversable cells, or a substitute goal (the nearest traversable cell
    to the region, or the nearest cell the agent can reach); None if the goal is cut off in the
    window. From connected components only: no FMM runs here."""
    trav, cell_m = view.traversable, inputs.grids.geometry.cell_size_m
    region = goal_region(inputs, view)
    seeds = region & trav
    goal_distance = distance_to_mask_cells(region)
    substitute: str | None = None
    cell: Cell | None = None
    if not seeds.any():
        cell = argmin_where(goal_distance, trav)
        seeds = single_seed(trav, cell)
        substitute = (
            f"goal region has no traversable cell: planning to the nearest one {list(view.to_map(cell))}, "
            f"{goal_distance[cell] * cell_m:.2f} m from the goal region"
        )
    labels = component_labels(trav)
    reach = reached_by(labels, seeds)
    moved_start = start != view.agent  # :func:`start_cell` noted the nearest free cell
    if moved_start or (not reach[start] and bool(view.walked_only[view.agent])):
        # Inside the obstacles grown by the agent's radius (its nearest free cell may lie behind a
        # wall), or on a walked path that does not lead out: where the agent's own cell is free
        # around obstacles grown less, plan from it through the narrow cells, at a cost.
        from_agent = narrow_target(inputs, view, region, goal_distance, notes, from_agent=True)
        if from_agent is not None:
            return from_agent
    if not reach[start] and (moved_start or bool(view.walked_only[view.agent])):
        # Else: the nearest free cell is cut off (a pocket behind the noise), or the walked path
        # does not lead out: try the nearest free cell that does reach the goal.
        near = nearest_cell(reach, view.agent)
        if near is not None and math.dist(near, view.agent) <= ESCAPE_CELLS:
            start = near
            note = (
                f"agent in obstacle: used nearest free cell that reaches the goal {list(view.to_map(start))} "
                f"({math.dist(near, view.agent) * cell_m:.2f} m away)"
            )
            if moved_start:
                notes[-1] = note
            else:
                notes.append(note)
    if not reach[start]:
        if not view.whole:
            return None
        narrow = narrow_target(inputs, view, region, goal_distance, notes)
        if narrow is not None:
            return narrow
        reach = labels == labels[start]
        cell = argmin_where(goal_distance, reach)
        seeds = single_seed(trav, cell)
        substitute = (
            "goal unreachable from the agent: planning to the nearest reachable cell "
            f"{list(view.to_map(cell))}, "
            f"{goal_distance[cell] * cell_m:.2f} m from the goal region"
        )
    return Target(seeds, start, reach, goal_distance, substitute, cell)


def narrow_target(
    inputs: PlanInputs,
    view: WindowView,
    region: BoolGrid,
    goal_distance: Float32Grid,
    notes: list[str],
    from_agent: bool = False,
) -> Target | None:
    """The goal through a narrow passage: reachable around obstacles grown by
    ``narrow_dilation_cells`` (a door the map draws too narrow), else None. The cells only that
    opens cost :data:`SLOW_COST` each, so the path keeps the agent's margin wherever it can.
    ``from_agent``: only from the agent's own cell (free at that dilation), none nearby."""
    options, grids, state = inputs.options, inputs.grids, inputs.state
    if options.narrow_dilation_cells >= options.obstacle_dilation_cells:
        return None
    trav, _ = traversable_in_window(
        grids.obstacle,
        grids.collision,
        state.collision_cells,
        view.window,
        options.narrow_dilation_cells,
        state.visited_cells,
    )
    if from_agent and not trav[view.agent]:
        return None
    start = view.agent if trav[view.agent] else nearest_cell(trav, view.agent)
    seeds = region & trav
    if start is None or not seeds.any() or math.dist(start, view.agent) > ESCAPE_CELLS:
        return None
    reach = reached_by(component_labels(trav), seeds)
    if not reach[start]:
        return None
    notes[:] = [note for note in notes if not note.startswith("agent in obstacle")]
    margin_m = options.narrow_dilation_cells * inputs.grids.geometry.cell_size_m
    if from_agent:
        notes.append(
            "agent inside the obstacles grown by its radius: planning from where it stands, around "
            f"obstacles grown by {margin_m:.2f} m"
        )
    else:
        notes.append(
            "goal reachable only through a narrow passage: planning around obstacles grown by "
            f"{margin_m:.2f} m"
        )
    return Target(seeds, start, reach, goal_distance, narrow=trav, slow=trav & ~view.traversable)
