"""The ids this package registers, by string entry points, on import of :mod:`pursuit_env`.

* PettingZoo: :data:`PETTINGZOO_ID` (parallel and AEC), from
  :mod:`pursuit_env.pursuit_evasion_v0`.
* Gymnasium: :data:`GYM_IDS`, single-agent envs with scripted opponents,
  ``gymnasium.make("pursuit_env:PursuitEnv/Evade-v0")``. Their opponents are named
  (``"WavePursuer"``) and names are resolved by the package :mod:`agents`, so the env class
  lives there (:class:`agents.envs.SingleAgentEnv`).

Entry points are strings, so registering imports neither the env modules nor
:mod:`agents`; ``gymnasium.make`` / ``pettingzoo.make`` import them when an env is made.
Ids already registered are skipped (no "overriding" warning on a second import).
"""

from __future__ import annotations

from typing import Any

__all__ = ["GYM_ENTRY_POINT", "GYM_IDS", "PETTINGZOO_ID", "register"]

#: The PettingZoo id of ``pursuit_evasion_v0``.
PETTINGZOO_ID = "pursuit_env/PursuitEvasion-v0"

#: Where the Gymnasium ids' env class lives.
GYM_ENTRY_POINT = "agents.envs.single:SingleAgentEnv"

#: Gymnasium ids registered on import, with their default keywords.
GYM_IDS: dict[str, dict[str, Any]] = {
    "PursuitEnv/Evade-v0": {"learner": "evader_0", "opponents": "WavePursuer"},
    "PursuitEnv/EvadeHarmonic-v0": {"learner": "evader_0", "opponents": "HarmonicPursuer"},
    "PursuitEnv/Pursue-v0": {"learner": "pursuer_0", "opponents": "HarmonicEvader"},
}


def register() -> None:
    """Register :data:`PETTINGZOO_ID` with PettingZoo (both forms) and :data:`GYM_IDS` with
    Gymnasium, skipping ids already there."""
    import gymnasium
    import pettingzoo

    registries = {"parallel": pettingzoo.parallel_registry, "aec": pettingzoo.aec_registry}
    entry = {
        "parallel": "pursuit_env.pursuit_evasion_v0:parallel_env",
        "aec": "pursuit_env.pursuit_evasion_v0:env",
    }
    for kind, registry in registries.items():
        if PETTINGZOO_ID not in registry:
            pettingzoo.register(kind, PETTINGZOO_ID, entry_point=entry[kind])
    for env_id, kwargs in GYM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=GYM_ENTRY_POINT, kwargs=kwargs)
