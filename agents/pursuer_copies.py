"""The batch form of the field pursuers: one object playing a
:class:`~agents.pursuers.FieldPursuer` in every copy of a batch.

:class:`FieldPursuerCopies` holds one time-stepped field of ``B`` copies (wave,
diffusion) and advances all of them in one call of the substep kernel;
:class:`HarmonicPursuerCopies` re-solves one quasi-stationary harmonic field for each copy
that needs it. Both restate :meth:`FieldPursuer._decide <agents.pursuers.FieldPursuer>`
(reachability, terminal guidance, the probe of eq. 15, the ODE and eq. 39 through the
policy's own :meth:`~agents.pursuers.FieldPursuer.headings`), so copy ``e`` plays exactly
the actions a pursuer bound to copy ``e`` alone would. Built by
:meth:`agents.pursuers.FieldPursuer.batch_player`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pursuit_env import regions
from pursuit_env.batch import harmonic_copies
from pursuit_env.fields import HarmonicField
from pursuit_env.fields.base import FieldSample
from pursuit_env.sim import PursuitSim

from .base import as_action
from .controllers import terminal_heading

if TYPE_CHECKING:
    from .pursuers import FieldPursuer

__all__ = ["FieldPursuerCopies", "HarmonicPursuerCopies"]


class FieldPursuerCopies:
    """A :class:`FieldPursuer` playing one agent in every copy of a batch.

    The steps of ``ScriptedPolicy.act`` on arrays over copies: advance the field of each
    live copy to the env's step (every copy in one call of the substep kernel, grouped by
    how many steps it lags), then :meth:`FieldPursuer._decide` (reachability, the probe,
    :meth:`FieldPursuer.headings`) and :func:`agents.base.as_action`. Copy ``e`` plays
    exactly the actions a :class:`FieldPursuer` bound to copy ``e`` alone would.

    Parameters
    ----------
    policy : FieldPursuer
        Whose parameters, ODE and field play.
    field : TimeSteppedField
        A new field from ``policy.make_field``; it is given ``sim.batch`` copies.
    sim : PursuitSim
    agent_id : str
    threads : int
        Threads of the field's substeps (results do not depend on it).
    """

    def __init__(
        self, policy: FieldPursuer, field, sim: PursuitSim, agent_id: str, threads: int = 1
    ) -> None:
        self.policy = policy
        self.sim, self.agent_id = sim, agent_id
        self.index = sim.agent_ids.index(agent_id)
        self.field = field
        self.field.make_copies(sim.batch, threads=threads)
        B = sim.batch
        self.started = np.zeros(B, dtype=bool)
        self.last_step = np.zeros(B, dtype=np.int64)
        self.last_dt = np.zeros(B)
        self._opp = slice(sim.n_pursuers, len(sim.agent_ids))

    def _targets(self, e: int) -> np.ndarray:
        pos, act = self.sim.batch_positions[e, self._opp], self.sim.batch_active[e, self._opp]
        return pos[act]

    def reset_copy(self, e: int, rng: np.random.Generator) -> None:
        """:meth:`FieldPursuer._setup` of copy ``e`` (``rng``: unused, the policy draws nothing)."""
        targets = self._targets(e)
        self.started[e] = len(targets) > 0
        self.last_step[e] = self.sim.batch_step_count[e]
        self.last_dt[e] = 0.0
        if self.started[e]:
            self.field.start_copy(e, targets)

    def act(self, obs: np.ndarray, live: np.ndarray) -> np.ndarray:
        """The actions of every copy ``(B, 2)`` float32 (zeros where ``live`` is False)."""
        sim = self.sim
        B = sim.batch
        every = sim.batch_active[:, self._opp].all()
        if every:  # every evader on: the targets of all copies in one array
            stacked = sim.batch_positions[:, self._opp].copy()
            counts = np.full(B, stacked.shape[1], dtype=np.int64)
        else:
            targets = [self._targets(e) for e in range(B)]
            counts = np.array([len(t) for t in targets], dtype=np.int64)
        steps = sim.batch_step_count - self.last_step
        advance = live & (steps > 0)
        has = counts > 0
        run = advance & has & self.started
        lags = steps[run]
        # in practice one group: every copy one step on
        groups = lags[:1] if lags.size and (lags == lags[0]).all() else np.unique(lags)
        for n in groups:
            group = run & (steps == n)
            picked = np.where(group, counts, 0)
            if every:
                centres = stacked[group].reshape(-1, 2)
            else:
                centres = _concat([t for t, g in zip(targets, group, strict=True) if g])
            self.field._step_packed(n * sim.config.dt, centres, picked, group)
            self.last_dt[group] = n * sim.config.dt
        self.last_step[advance] = sim.batch_step_count[advance]
        pos = sim.batch_positions[:, self.index]
        flat = stacked.reshape(-1, 2) if every else _concat(targets)
        chase = live & self.started & has & self._reachable(pos, flat, counts)
        if chase.any():
            out = self.policy.headings(self._probe(pos[:, None, :]), chase)
            self._terminal(out, chase, pos, stacked if every else None)
        else:
            out = np.zeros((B, 2))
        return as_action(self.policy, out)

    def _terminal(
        self,
        out: np.ndarray,
        chase: np.ndarray,
        pos: np.ndarray,
        stacked: np.ndarray | None,
        steered: np.ndarray | None = None,
    ) -> None:
        """Terminal guidance (:func:`agents.controllers.terminal_heading`) in ``out``, for
        the copies in ``chase`` with a target within the terminal radius (marked True in
        ``steered``, if given)."""
        ws = self.sim.workspace
        radius = self.policy.terminal_radius(self.sim.config.capture_radius, ws.cell_size)
        if stacked is not None:  # every evader on: the nearest distance of all copies at once
            d = stacked - pos[:, None, :]
            near = chase & (np.hypot(d[..., 0], d[..., 1]).min(axis=1) <= radius)
        else:
            near = chase
        space = regions.free_space(ws)
        for e in np.flatnonzero(near):
            straight = terminal_heading(pos[e], self._targets(e), radius, space)
            if straight is not None:
                out[e] = straight
                if steered is not None:
                    steered[e] = True

    def _reachable(self, pos: np.ndarray, targets: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """``PotentialField.reachable`` of each copy's pursuer, for all copies at once:
        copy ``e``'s targets are the next ``counts[e]`` rows of ``targets``."""
        ok = np.empty(pos.shape[0], dtype=bool)
        regions.batch_reachable(
            np.ascontiguousarray(pos), np.ascontiguousarray(targets, dtype=float), counts,
            regions.free_space(self.sim.workspace), ok,
        )  # fmt: skip
        return ok

    def _probe(self, points: np.ndarray) -> FieldSample:
        """:meth:`PotentialField.probe` of every copy at its ``points[e]`` ``(B, 1, 2)``, each
        copy's time derivative over its own last step (eq. 15 at fixed ``x``; zeros for a
        copy that has not stepped since its reset): the field's
        :meth:`~pursuit_env.fields.stepping.TimeSteppedField.probe_copies`."""
        return self.field.probe_copies(
            points, self.last_dt, self._targets, time_derivative=self.policy.uses_time_derivative
        )


class HarmonicPursuerCopies(FieldPursuerCopies):
    """A harmonic-field :class:`FieldPursuer` (Dirichlet walls, no time derivative read)
    playing one agent in every copy of a batch.

    The field is quasi-stationary (eq. 36): at every decision the scalar policy's field is
    the solve for the present targets, whatever came before. So one
    :class:`~pursuit_env.fields.HarmonicField` serves every copy: reachability of all
    copies in one call and terminal guidance as in :class:`FieldPursuerCopies`, then the
    field solved and probed (eq. 15, the present only) for the copies that still need
    it, in one compiled call (:func:`pursuit_env.batch.harmonic_copies`). Copy ``e`` plays exactly the actions a policy bound to copy ``e`` alone would.

    Parameters
    ----------
    policy : FieldPursuer
    field : HarmonicField
        A new field from ``policy.make_field``, re-solved per copy.
    sim : PursuitSim
    agent_id : str
    """

    def __init__(self, policy: FieldPursuer, field: HarmonicField, sim: PursuitSim, agent_id: str):
        self.policy = policy
        self.sim, self.agent_id = sim, agent_id
        self.index = sim.agent_ids.index(agent_id)
        self.field = field
        self.started = np.zeros(sim.batch, dtype=bool)
        self._opp = slice(sim.n_pursuers, len(sim.agent_ids))

    def reset_copy(self, e: int, rng: np.random.Generator) -> None:
        """Copy ``e`` starts if it has targets (``rng``: unused, the policy draws nothing)."""
        self.started[e] = len(self._targets(e)) > 0

    def act(self, obs: np.ndarray, live: np.ndarray) -> np.ndarray:
        """The actions of every copy ``(B, 2)`` float32 (zeros where ``live`` is False)."""
        sim, policy = self.sim, self.policy
        B = sim.batch
        every = sim.batch_active[:, self._opp].all()
        if every:
            stacked = sim.batch_positions[:, self._opp].copy()
            targets = list(stacked)
            counts = np.full(B, stacked.shape[1], dtype=np.int64)
        else:
            stacked = None
            targets = [self._targets(e) for e in range(B)]
            counts = np.array([len(t) for t in targets], dtype=np.int64)
        pos = sim.batch_positions[:, self.index]
        flat = stacked.reshape(-1, 2) if every else _concat(targets)
        chase = live & self.started & (counts > 0) & self._reachable(pos, flat, counts)
        out = np.zeros((B, 2))
        if chase.any():
            straight = np.zeros((B, 2))
            steered = np.zeros(B, dtype=bool)
            self._terminal(straight, chase, pos, stacked, steered)
            out[steered] = straight[steered]
            solve = chase & ~steered
            if solve.any():  # the fields of those copies: one compiled call
                ks = np.flatnonzero(solve)
                value, gradient = harmonic_copies(
                    self.field, _concat([targets[e] for e in ks]), counts[ks], pos[ks],
                    np.ones(ks.size, dtype=np.int64),
                )  # fmt: skip
                zero = np.zeros_like(value)
                sample = FieldSample(value, gradient, zero, np.zeros_like(gradient))
                out[ks] = policy.headings(sample)  # the probe of eq. 15, the present only
        return as_action(policy, out)


def _concat(points: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(points) if points else np.zeros((0, 2))
