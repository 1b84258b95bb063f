"""Speed and memory, side by side with the naive way and with peer envs, as ratios.

Sections (each measured in this one run, so load on the machine hits both sides):

1. The env: ``pursuit_evasion_v0`` on the cluttered 128 x 128 map at the defaults
   (dt 0.1 s, wave speed 10 m/s, damping 12/s), WavePursuer against HarmonicEvader, both
   scripted, every field they read updated every step and observations built; against
   PettingZoo peers with no PDE under random actions: mpe2 ``simple_tag_v4`` (1 adversary,
   1 good agent; ``_v3`` before mpe2 1.2) and SISL ``pursuit_v6`` (defaults; ``_v5`` before
   PettingZoo 1.28), each labelled with its installed version. Peers need
   ``pip install -e '.[bench]'``; one that is missing or whose API changed gets one line.
2. The batched env: ``BatchedPursuitEnv`` (learner evader_0 against WavePursuer) at
   B = 1, 8, 64 against one ``SingleAgentEnv``, in env steps per second; then the
   opponents' batch hooks against the same policies played one object per copy
   (``batch_opponents=False``), 32 copies, the learner closing in on its opponent.
3. Training: stable-baselines3 PPO frames per second on the batched env against
   ``SubprocVecEnv`` over the same number of ``SingleAgentEnv`` processes, for four
   pairings: the evader learning against WavePursuer and the pursuer learning against
   HarmonicEvader, each with ``observe_field`` off and on.
4. Fields: the harmonic step (cached sparse Green's paths) against the naive way
   (assemble the matrix with the target rows, ``spsolve``), one Green's entry by sparse
   path against a dense column solve, and the substep kernel.
5. Memory (peak resident set, the Green's caches) and numba's cost at import and first
   call (cold: compiled into an empty cache; warm: loaded from the on-disk cache).
6. Line of sight (issue 20): what ``visibility="line_of_sight"`` adds to a step with full
   visibility, on the default cluttered map, 1v1 WavePursuer against HarmonicEvader and
   2v2 random actions: the step both ways (the same states), and the sensing kernel alone.

The measurements are :mod:`agents.speed`.

Run:  pursuit-env bench [--quick] [--no-train]
"""

from __future__ import annotations

import functools
import os
import resource
import statistics
import sys
from collections.abc import Sequence
from dataclasses import dataclass

from agents.speed import (
    batched_steps_per_second,
    bench_green_entry,
    bench_harmonic,
    bench_wave_copies,
    bench_wave_step,
    line_of_sight_cost,
    numba_cost,
    one_line,
    opponent_batch_speedup,
    ours_steps_per_second,
    peer_steps_per_second,
    peers,
    ppo_fps,
    single_agent_steps_per_second,
    single_env,
)
from pursuit_env.cli import ArgsParser, arg


@dataclass(frozen=True)
class Args:
    quick: bool = arg(False, help="a short run (for the tests)")
    no_train: bool = arg(False, help="skip the PPO section")
    only_line_of_sight: bool = arg(False, help="run section 6 (line of sight) alone")


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env bench") -> int:
    args = ArgsParser(Args, prog=prog, description=__doc__).parse(argv)
    q = args.quick
    steps = 300 if q else 3000
    rows: list[str] = []

    def emit(line: str = "") -> None:
        print(line, flush=True)
        rows.append(line)

    emit("# pursuit-env speed (medians; one run, so peers see the same machine load)\n")
    if args.only_line_of_sight:
        line_of_sight_section(emit, steps, 1 if q else 3)
        return 0
    emit("## 1. The env: WavePursuer vs HarmonicEvader, cluttered 128^2, defaults\n")
    from pursuit_env import pursuit_evasion_v0

    found, peer_notes = peers()
    rounds = 1 if q else 3
    emit(f"Medians of {rounds} rounds; each round runs every env once, in turn, so a change in "
         "the machine's load falls on all of them.\n")  # fmt: skip
    runs: dict[str, list[float]] = {}
    info: dict[str, int] = {}
    for _ in range(rounds):
        sps, info = ours_steps_per_second(steps)
        runs.setdefault("ours", []).append(sps)
        runs.setdefault("random", []).append(
            peer_steps_per_second(pursuit_evasion_v0.parallel_env, steps)
        )
        for name, make in list(found.items()):
            n = steps if "tag" in name else max(steps // 10, 50)
            try:
                sps_peer = peer_steps_per_second(make, n)
            except Exception as exc:  # a peer's API changed mid-run: one line, not a traceback
                peer_notes.append(f"{name} failed while stepping: {one_line(exc)}")
                del found[name]
                runs.pop(name, None)
                continue
            runs.setdefault(name, []).append(sps_peer)
    med = {k: statistics.median(v) for k, v in runs.items()}
    ours = med["ours"]

    def spread(k: str) -> str:
        return f"{min(runs[k]):,.0f}-{max(runs[k]):,.0f}"

    emit("| env | steps/s | range | ours / env |")
    emit("|---|---|---|---|")
    emit(
        f"| pursuit_evasion_v0 (2 PDE fields per step, scripted) | {ours:,.0f} | {spread('ours')} | 1.00 |"
    )
    emit(f"| pursuit_evasion_v0, random actions (no planner, no field) | {med['random']:,.0f} | "
         f"{spread('random')} | {ours / med['random']:.2f} |")  # fmt: skip
    for name in found:
        emit(
            f"| {name}, random actions | {med[name]:,.0f} | {spread(name)} | {ours / med[name]:.2f} |"
        )
    for note in peer_notes:
        emit(f"\nPeer not measured: {note}")

    emit("\n## 2. Batched env (learner evader_0 vs WavePursuer), env steps/s\n")
    single = single_agent_steps_per_second(steps)
    emit("| env | threads | env steps/s | / SingleAgentEnv |")
    emit("|---|---|---|---|")
    emit(f"| SingleAgentEnv | 1 | {single:,.0f} | 1.0x |")
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    for B in (1, 8) if q else (1, 8, 64):
        for threads in sorted({1, cpus}):
            if B == 1 and threads > 1:
                continue
            sps = batched_steps_per_second(B, steps * (4 if B > 1 else 1), threads)
            emit(f"| BatchedPursuitEnv B={B} | {threads} | {sps:,.0f} | {sps / single:.1f}x |")
    B = 8 if q else 64
    per_copy = bench_wave_copies(B, 3 if q else 10)
    emit(f"\nThe floor: the wave field alone (6 substeps of the 128^2 grid, compiled kernel, "
         f"1 thread) takes {per_copy:.0f} us per copy per step at B={B}, against "
         f"{1e6 / single:.0f} us for a whole SingleAgentEnv step: a batch cannot exceed "
         f"{1e6 / single / per_copy:.1f}x per thread.")  # fmt: skip

    B = 8 if q else 32
    hooks = (
        (("HarmonicEvader", "pursuer_0"),)
        if q
        else (
            ("HarmonicEvader", "pursuer_0"),
            ("HarmonicEvader:walls=absorbing", "pursuer_0"),
            ("RandomEvader", "pursuer_0"),
            ("HarmonicPursuer", "evader_0"),
            ("SinusoidalTarget", "pursuer_0"),
            ("WavePursuer", "evader_0"),
        )
    )
    emit(f"\nOpponents' batch hooks, B={B}, 1 thread, the learner closing in on its opponent "
         "(env steps/s of all copies; the same episodes both ways, bit for bit):\n")  # fmt: skip
    emit("| opponent (learner) | one object per copy | batch hook | hook / per copy |")
    emit("|---|---|---|---|")
    for opp, learner in hooks:
        per, hook = opponent_batch_speedup(opp, B, steps * (2 if q else 4), learner=learner)
        emit(f"| {opp} ({learner}) | {per:,.0f} | {hook:,.0f} | {hook / per:.2f}x |")

    if not args.no_train:
        from stable_baselines3.common.vec_env import SubprocVecEnv

        from agents.envs import BatchedPursuitEnv

        B = 4 if q else 8
        ts, n_steps = (512, 64) if q else (16384, 256)
        emit(f"\n## 3. Training: SB3 PPO, {B} envs, {ts:,} steps per run\n")
        emit("| learner vs opponent | observe_field | SubprocVecEnv x SingleAgentEnv frames/s | "
             "BatchedPursuitEnv frames/s | batched / subproc |")  # fmt: skip
        emit("|---|---|---|---|---|")
        pairings = (("evader_0", "WavePursuer"), ("pursuer_0", "HarmonicEvader"))
        for learner, opp in pairings:
            for field in (False, True):
                make = functools.partial(single_env, learner, opp, field)
                sub = SubprocVecEnv([make for _ in range(B)])
                sub_fps = ppo_fps(sub, ts, n_steps)
                sub.close()
                bat = BatchedPursuitEnv(B, learner=learner, opponents=opp, observe_field=field)
                bat_fps = ppo_fps(bat, ts, n_steps)
                emit(f"| {learner} vs {opp} | {'on' if field else 'off'} | {sub_fps:,.0f} | "
                     f"{bat_fps:,.0f} | {bat_fps / sub_fps:.1f}x |")  # fmt: skip

    emit("\n## 4. Fields\n")
    emit(
        "| harmonic step, moving target (1 m/s, dt 0.1 s) | naive: assemble + spsolve | ours: sparse Green's paths | speed-up | max abs diff | factor + first solve | new paths / step | cache |"
    )
    emit("|---|---|---|---|---|---|---|---|")
    for s in (64, 128) if q else (64, 128, 256):
        r = bench_harmonic(s, 40 if q else 300)
        emit(
            f"| {s}^2 | {r['naive_ms']:.2f} ms | {r['ours_ms']:.3f} ms (mean {r['ours_mean_ms']:.3f}) | "
            f"{r['naive_ms'] / r['ours_ms']:.0f}x | {r['max_abs_diff']:.1e} | {r['reset_ms']:.0f} ms | "
            f"{r['new_per_step']:.2f} | {r['cache_mb']:.0f} MB |"
        )
    g = bench_green_entry(30 if q else 300)
    emit(f"\nOne Green's-function vector at 128^2 ({g['n']:,} unknowns): sparse root path "
         f"(at most {g['height']} entries) {g['sparse_path_us']:.0f} us against a dense column "
         f"(SuperLU solve) {g['dense_column_us']:.0f} us: "
         f"{g['dense_column_us'] / g['sparse_path_us']:.1f}x.")  # fmt: skip
    w, n = bench_wave_step(30 if q else 300)
    emit(f"Wave field env step at 128^2 ({n} substeps, compiled kernel): {w:.0f} us.")

    emit("\n## 5. Memory and compilation\n")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    emit(f"Peak resident set of this run: {peak:,.0f} MB. Green's caches of section 1's env: "
         f"{info['operators']} factorised operators, {info['column_cache_bytes'] / 2**20:.0f} MB "
         f"(bounded: 32 MB per operator, at most 4 operators per map), "
         f"{info['columns_solved']:,} paths solved, {info['columns_reused']:,} reused.")  # fmt: skip
    if not q:
        c = numba_cost()
        emit(f"numba: import {c['warm_import_s']:.2f} s and first env step "
             f"{c['warm_first_step_s']:.2f} s from the on-disk cache; with an empty cache "
             f"(first use after install) import {c['cold_import_s']:.2f} s and first step "
             f"{c['cold_first_step_s']:.2f} s (compiling every kernel).")  # fmt: skip
    line_of_sight_section(emit, steps, 1 if q else 3)
    return 0


def line_of_sight_section(emit, steps: int, rounds: int) -> None:
    """Section 6: the cost of line of sight per step (:func:`agents.speed.line_of_sight_cost`),
    medians of ``rounds`` rounds."""
    from agents.speed import LOS_SETUPS

    emit("\n## 6. Line of sight (visibility='line_of_sight'), cluttered 128^2\n")
    emit(f"Medians of {rounds} rounds of {steps:,} steps; the same states both ways.\n")
    emit("| set-up | step, full visibility | step, line of sight | added | sensing kernel alone "
         "| kernel / full step |")  # fmt: skip
    emit("|---|---|---|---|---|---|")
    for setup in LOS_SETUPS:
        r = [line_of_sight_cost(setup, steps) for _ in range(rounds)]
        full, los, sense = (statistics.median(x[k] for x in r) for k in ("full_us", "los_us", "sense_us"))  # fmt: skip
        emit(f"| {setup} ({r[0]['pairs']:.0f} pairs) | {full:.0f} us | {los:.0f} us | "
             f"{100 * (los - full) / full:+.1f}% | {sense:.1f} us | {100 * sense / full:.1f}% |")  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
