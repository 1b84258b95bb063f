"""The compiled kernels of one env step under their old module name, during the move.

They live by concern now: :mod:`~pursuit_env.motion` (moves, capture, actions onto the unit
disc), :mod:`~pursuit_env.regions` (free space, components, reachability),
:mod:`~pursuit_env.observations` (rays, observations) and :mod:`~pursuit_env.rewards`.
Import from those; this module only re-exports what code outside them still imports from
here, and goes once none does.
"""

from __future__ import annotations

from .motion import (
    clip_moves,
    closest_approach,
    finish_action,
    finish_actions,
    limit_actions,
    min_hypot,
    move_and_capture,
    unit_vectors,
)
from .regions import agent_summaries, all_free, batch_reachable, components_of, reachable

__all__ = [
    "agent_summaries",
    "all_free",
    "batch_reachable",
    "clip_moves",
    "closest_approach",
    "components_of",
    "finish_action",
    "finish_actions",
    "limit_actions",
    "min_hypot",
    "move_and_capture",
    "reachable",
    "unit_vectors",
]
