"""Every pursuer reaches a stationary target wherever a free path exists (issue 17 item 8).

The maps are the planners' hard cases of :mod:`pursuit_env.maps`: spirals and serpentines
of 1 m corridors (geodesics of 60-250 m, where the harmonic ``U`` falls to 1e-200 and
below) and dead-end pockets with the target against their walls, at several cell sizes.
The bound is 1.3 times the geodesic time: the 8-connected grid shortest path (the one
``ShortestPathPursuer`` plans) over the pursuer's speed.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csgraph

import agents
from agents.baselines import grid_graph
from pursuit_env import maps, pursuit_evasion_v0
from pursuit_env.rollout import run_episode

PURSUERS = {
    "WavePursuer": agents.WavePursuer,
    "HarmonicPursuer": agents.HarmonicPursuer,
    "DiffusionPursuer": agents.DiffusionPursuer,
    "ShortestPathPursuer": agents.ShortestPathPursuer,
}

#: (map, its options, lattice builder and its arguments, target offset in corridor widths)
CASES = {
    "spiral-1m-cells": ("spiral", {"size": 21, "cell_size": 1.0}, (0.0, 0.0)),
    "spiral-0.5m-cells": ("spiral", {"size": 21, "cell_size": 0.5}, (0.0, 0.0)),
    "spiral-0.25m-cells": ("spiral", {"size": 21, "cell_size": 0.25}, (0.3, 0.0)),
    "serpentine-1m-cells": ("serpentine", {"legs": 6, "leg": 12, "cell_size": 1.0}, (0.0, 0.0)),
    "serpentine-0.25m-cells": ("serpentine", {"legs": 8, "leg": 10, "cell_size": 0.25}, (0.0, 0.3)),
    "dead-end-1m-cells": ("comb", {"teeth": 4, "depth": 3, "cell_size": 1.0}, (0.0, -0.4)),
    "dead-end-wall-1m-cells": ("comb", {"teeth": 4, "depth": 3, "cell_size": 1.0}, (0.4, 0.0)),
    "dead-end-0.5m-cells": ("comb", {"teeth": 4, "depth": 2, "cell_size": 0.5}, (-0.4, -0.4)),
    "dead-end-0.25m-cells": ("comb", {"teeth": 3, "depth": 3, "cell_size": 0.25}, (0.0, -0.4)),
}
LATTICES = {
    "spiral": lambda o: maps.lattice_spiral(o["size"]),
    "serpentine": lambda o: maps.lattice_serpentine(o["legs"], o["leg"]),
    "comb": lambda o: maps.lattice_comb(o["teeth"], o["depth"]),
}


def setting(case: str):
    """The map, the pursuer's start and the target (metres), and the geodesic in metres."""
    name, options, offset = CASES[case]
    ws = maps.make_map(name, **options)
    _, start_sq, end_sq = LATTICES[name](options)
    start = np.array(maps.lattice_point(ws, start_sq))
    target = np.array(maps.lattice_point(ws, end_sq)) + offset
    graph, index = grid_graph(ws)
    iy, ix = ws.cell_of(np.array([start, target]))
    geodesic = csgraph.dijkstra(graph, indices=[index[iy[0], ix[0]]])[0][index[iy[1], ix[1]]]
    return ws, start, target, float(geodesic)


def chase(ws, start, target, pursuer, seconds: float):
    env = pursuit_evasion_v0.parallel_env(
        map=ws, max_cycles=int(np.ceil(seconds / 0.1)), min_start_distance=0.0,
        starts={"pursuer_0": tuple(start), "evader_0": tuple(target)},
    )  # fmt: skip
    return run_episode(env, {"pursuer_0": pursuer, "evader_0": agents.StationaryTarget()}, seed=0)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("pursuer", PURSUERS)
def test_every_pursuer_captures_a_stationary_target_within_1_3_geodesic_times(case, pursuer):
    ws, start, target, geodesic = setting(case)
    assert ws.is_free(target) and np.isfinite(geodesic)
    bound = 1.3 * geodesic / 1.0  # the pursuer's speed is 1 m/s
    ep = chase(ws, start, target, PURSUERS[pursuer](), bound + 1.0)
    assert not ep.no_path and not ep.entered_clutter
    assert ep.capture_time is not None, (
        f"not captured in {bound:.0f} s; closest {np.nanmin(ep.distances):.2f} m"
    )
    assert ep.capture_time <= bound, f"{ep.capture_time:.1f} s > 1.3 x {geodesic:.0f} m"


def test_the_family_reaches_the_geodesics_the_issue_names():
    """A 270 m spiral at 0.25 m cells: the harmonic U at its far end is about 1e-291, near
    float64's underflow (a 318 m spiral underflows to 0 there)."""
    ws, start, target, geodesic = setting("spiral-0.25m-cells")
    assert 180 < geodesic < 220
    big = maps.make_map("spiral", size=25, cell_size=0.25)
    _, s, e = maps.lattice_spiral(25)
    graph, index = grid_graph(big)
    iy, ix = big.cell_of(np.array([maps.lattice_point(big, s), maps.lattice_point(big, e)]))
    long = csgraph.dijkstra(graph, indices=[index[iy[0], ix[0]]])[0][index[iy[1], ix[1]]]
    assert 250 < long < 290
    f = agents.HarmonicPursuer().make_field(big, 0.5).reset(maps.lattice_point(big, e))
    u = f.u[big.cell_of(np.array(maps.lattice_point(big, s)))]
    assert 0.0 < u < 1e-280


@pytest.mark.slow
@pytest.mark.parametrize("pursuer", PURSUERS)
def test_a_270_m_spiral_at_quarter_metre_cells(pursuer):
    big = maps.make_map("spiral", size=25, cell_size=0.25)
    _, s, e = maps.lattice_spiral(25)
    start, target = np.array(maps.lattice_point(big, s)), np.array(maps.lattice_point(big, e))
    graph, index = grid_graph(big)
    iy, ix = big.cell_of(np.array([start, target]))
    geodesic = csgraph.dijkstra(graph, indices=[index[iy[0], ix[0]]])[0][index[iy[1], ix[1]]]
    ep = chase(big, start, target, PURSUERS[pursuer](), 1.3 * geodesic + 1.0)
    assert ep.capture_time is not None and ep.capture_time <= 1.3 * geodesic
