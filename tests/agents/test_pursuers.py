"""Pursuers: capture passive targets, stay out of clutter, report unreachable targets."""

from __future__ import annotations

import numpy as np
import pytest

import agents as A
from pursuit_env import pursuit_evasion_v0
from pursuit_env.maps import make_map
from pursuit_env.rollout import run_episode
from pursuit_env.workspace import Workspace

PDE_AND_PATH = ["HarmonicPursuer", "DiffusionPursuer", "WavePursuer", "ShortestPathPursuer"]


def play(pursuer, target, map="cluttered", seed=0, max_cycles=700, target_kw=None, **cfg):
    env = pursuit_evasion_v0.parallel_env(map=map, max_cycles=max_cycles, **cfg)
    policies = {
        "pursuer_0": A.make_policy(pursuer),
        "evader_0": A.make_policy(target, **(target_kw or {})),
    }
    return run_episode(env, policies, seed=seed)


@pytest.mark.parametrize("pursuer", PDE_AND_PATH)
@pytest.mark.parametrize("map_name", ["corridor", "cluttered"])
@pytest.mark.parametrize(
    ("target", "kw"), [("StationaryTarget", {}), ("LinearTarget", {"speed": 0.4, "heading": 2.0})]
)
def test_pursuers_capture_passive_targets(pursuer, map_name, target, kw):
    """Section VII.A: every technique converges on stationary and linear targets."""
    for seed in (0, 1):
        ep = play(pursuer, target, map=map_name, seed=seed, target_kw=kw)
        assert ep.capture_time is not None, f"{pursuer} missed {target} on {map_name}, seed {seed}"
        assert not ep.entered_clutter


@pytest.mark.parametrize("target", ["StationaryTarget", "LinearTarget"])
def test_pure_pursuit_captures_in_the_open(target):
    """Pure pursuit needs a clear line; the open room allows it."""
    for seed in (0, 1, 2):
        assert (
            play("PurePursuit", target, map="open", seed=seed, target_kw={}).capture_time
            is not None
        )


@pytest.mark.parametrize("map_name", ["open", "corridor", "cluttered", "rooms", "maze"])
def test_no_agent_enters_clutter_on_any_preset(map_name):
    """Section VI.D (avoidance), checked at every step with the geometric is_free."""
    for pursuer, evader in [("WavePursuer", "RandomEvader"), ("HarmonicPursuer", "HarmonicEvader")]:
        ep = play(pursuer, evader, map=map_name, seed=3, max_cycles=150)
        assert not ep.entered_clutter
        pos = ep.positions[np.isfinite(ep.positions).all(-1)]
        ws = make_map(map_name)
        assert ws.is_free(pos).all()


def test_unreachable_target_is_reported_and_not_chased():
    """Pursuer and target in different free components: no_path, and the pursuer stays put."""
    ws = Workspace.from_ascii(
        """
        ####################
        #........#.........#
        #........#.........#
        #........#.........#
        #........#.........#
        ####################
        """,
        cell_size=1.0,
    )
    for pursuer in PDE_AND_PATH:
        env = pursuit_evasion_v0.parallel_env(
            map=ws,
            max_cycles=30,
            min_start_distance=0.0,
            starts={"pursuer_0": (3.5, 3.0), "evader_0": (15.5, 3.0)},
        )
        pol = {"pursuer_0": A.make_policy(pursuer), "evader_0": A.StationaryTarget()}
        ep = run_episode(env, pol, seed=0)
        assert ep.no_path
        assert ep.capture_time is None
        assert len(ep.times) == 31  # ran to truncation
        np.testing.assert_allclose(ep.positions[-1, 0], [3.5, 3.0])


def test_act_is_idempotent_within_a_step():
    env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=50)
    env.reset(seed=0)
    p = A.WavePursuer()
    p.reset(env, "pursuer_0", rng=np.random.default_rng(0))
    e = A.LinearTarget(speed=0.8)
    e.reset(env, "evader_0")
    for _ in range(5):
        a1 = p.act(None)
        t_field = p.field.time
        a2 = p.act(None)
        np.testing.assert_array_equal(a1, a2)
        assert p.field.time == t_field
        env.step({"pursuer_0": a1, "evader_0": e.act(None)})
    assert p.act(None).dtype == np.float32
    assert p.field.time == pytest.approx(5 * env.config.dt)


def test_every_live_evader_is_a_sink():
    env = pursuit_evasion_v0.parallel_env(map="open", n_evaders=2, max_cycles=10)
    env.reset(seed=1)
    p = A.HarmonicPursuer()
    p.reset(env, "pursuer_0")
    p.act(None)
    assert len(p.field.targets) == 2


def test_wave_pursuer_variants_and_validation():
    for ode in ("lead", "paper", "gradient"):
        assert A.WavePursuer(ode=ode).ode == ode
    with pytest.raises(ValueError, match="ode"):
        A.WavePursuer(ode="magic")
    with pytest.raises(ValueError, match="2 rho / 3"):
        A.WavePursuer(ode="paper", rho=1e-3, epsilon=9e-4)
    with pytest.raises(ValueError, match="boundary"):
        A.HarmonicPursuer(boundary="periodic")
    with pytest.raises(ValueError, match="diffusivity"):
        A.DiffusionPursuer(diffusivity=-1.0)


def test_neumann_pursuer_captures():
    """BVP-2 (dV/dn = 0 on Gamma, V = C at the start) is selectable and works."""
    env = pursuit_evasion_v0.parallel_env(map="cluttered", max_cycles=700)
    ep = run_episode(
        env,
        {"pursuer_0": A.HarmonicPursuer(boundary="neumann"), "evader_0": A.StationaryTarget()},
        seed=0,
    )
    assert ep.capture_time is not None


def test_team_is_checked():
    env = pursuit_evasion_v0.parallel_env(map="open")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="pursuer team"):
        A.WavePursuer().reset(env, "evader_0")
    with pytest.raises(ValueError, match="evader team"):
        A.HarmonicEvader().reset(env, "pursuer_0")
    with pytest.raises(RuntimeError, match="reset"):
        A.PurePursuit().act(None)


def test_make_policy():
    assert isinstance(A.make_policy("WavePursuer", ode="paper"), A.WavePursuer)
    inst = A.RandomEvader()
    assert A.make_policy(inst) is inst
    with pytest.raises(ValueError, match="unknown policy"):
        A.make_policy("Nope")
    with pytest.raises(TypeError):
        A.make_policy(inst, risk_level=0.5)


def test_batch_hook_is_asked_not_the_type():
    from agents.envs import BatchedPursuitVectorEnv
    from pursuit_env.batch import BatchedCopies

    sim = BatchedCopies(2, map="open").sim
    assert A.WavePursuer().batch_player(sim, "pursuer_0") is not None
    assert A.DiffusionPursuer().batch_player(sim, "pursuer_0") is not None
    assert A.WavePursuer(boundary="neumann").batch_player(sim, "pursuer_0") is None  # BVP-2
    # quasi-stationary: its own copies (one field re-solved per copy), Dirichlet walls only
    assert (
        type(A.HarmonicPursuer().batch_player(sim, "pursuer_0")).__name__ == "HarmonicPursuerCopies"
    )
    assert A.HarmonicPursuer(boundary="neumann").batch_player(sim, "pursuer_0") is None
    assert A.PurePursuit().batch_player(sim, "pursuer_0") is None  # no hook
    with pytest.raises(ValueError, match="plays the pursuer team"):
        A.WavePursuer().batch_player(sim, "evader_0")
    with pytest.raises(ValueError, match="plays the pursuer team"):
        BatchedPursuitVectorEnv(2, learner="pursuer_0", opponents="WavePursuer", map="open")


# --- eq. 12's scale C ---------------------------------------------------------------------


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), float("nan")])
def test_wave_pursuer_refuses_a_scale_that_is_not_positive_and_finite(bad):
    with pytest.raises(ValueError, match="C must be (finite and > 0|a finite number)"):
        A.WavePursuer(ode="paper", C=bad)


def test_eq_12_turns_with_c_and_gradient_is_its_large_c_limit():
    """Where the target approaches, dV/dt / beta scales as 1 / C: eq. 12 runs uphill at
    C = 1 and descends like ``ode="gradient"`` once C is large."""
    from pursuit_env.fields.base import FieldSample

    grad = np.array([[0.02, 0.0]])
    for C, uphill in ((1.0, True), (1e6, False)):
        p = A.WavePursuer(ode="paper", C=C)
        # the field of scale C: V, grad V and dV/dt all scale with C
        sample = FieldSample(np.array([0.5 * C]), C * grad, np.array([-0.05 * C]), 0 * grad)
        heading = p.headings(sample)[0]
        assert (heading[0] > 0) == uphill
        plain = A.WavePursuer(ode="gradient", C=C).headings(sample)[0]
        assert plain[0] < 0  # descent: against grad V
    assert A.WavePursuer(ode="paper", C=2.0).params["C"] == 2.0
    assert "C" not in A.WavePursuer().params  # the default is not spelt out
