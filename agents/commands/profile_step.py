"""Where the time of one env step goes: each compiled kernel, and the Python around them.

Plays scripted episodes of ``pursuit_evasion_v0`` (by default WavePursuer against
HarmonicEvader on the default cluttered map, the loop of ``bench_speed.py`` section 1)
with a timer around every call from Python into a compiled (numba) kernel of the
package, and prints the mean microseconds per env step of each kernel and of everything
else ("Python and numpy": the policy interface, the field objects, the PettingZoo dict
API). A kernel called from another kernel counts towards its caller. The timers add about
0.3 us per kernel call, so the total runs a little slower than ``bench_speed.py``'s.

Run:  pursuit-env profile [--steps 3000] [--pursuer SPEC] [--evader SPEC]
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numba
import numpy as np

import agents
import pursuit_env
from agents.commands import checked_policy
from pursuit_env import pursuit_evasion_v0
from pursuit_env.cli import ArgsParser, arg, int_at_least, positive_int


@dataclass(frozen=True)
class Args:
    steps: int = arg(3000, help="timed env steps", type=positive_int)
    warmup: int = arg(
        300,
        help="untimed steps first (at least 1 is played: every kernel compiles before the timers go in)",
        type=int_at_least(0),
    )
    pursuer: str = arg("WavePursuer", help="policy spec")
    evader: str = arg("HarmonicEvader", help="policy spec")


def time_kernels(totals: dict[str, float]) -> list[tuple[object, str, object]]:
    """Wrap every compiled kernel bound in a module of the two packages with a timer
    that adds its seconds to ``totals[name]`` (outermost calls only). Returns the
    ``(module, attribute, kernel)`` bindings replaced, for :func:`restore`."""
    active = [False]

    def wrap(kernel: Callable, name: str) -> Callable:
        def timed(*args, **kwargs):
            if active[0]:
                return kernel(*args, **kwargs)
            active[0] = True
            t0 = time.perf_counter()
            try:
                return kernel(*args, **kwargs)
            finally:
                totals[name] += time.perf_counter() - t0
                active[0] = False

        return timed

    wrapped = []
    for pkg in (pursuit_env, agents):
        for info in list(pkgutil.walk_packages(pkg.__path__, pkg.__name__ + ".")):
            try:
                mod = importlib.import_module(info.name)
            except ImportError:  # an optional extra (ray, torch) is not installed
                continue
            for attr, obj in list(vars(mod).items()):
                if isinstance(obj, numba.core.registry.CPUDispatcher):
                    setattr(mod, attr, wrap(obj, obj.py_func.__name__))
                    wrapped.append((mod, attr, obj))
    return wrapped


def restore(wrapped: list[tuple[object, str, object]]) -> None:
    """Put the kernels back (the timers must not outlive a run in this process)."""
    for mod, attr, kernel in wrapped:
        setattr(mod, attr, kernel)


def play(steps: int, pursuer: str, evader: str, seed: int) -> float:
    """Seconds spent in ``steps`` env steps (policies' actions included, resets not)."""
    env = pursuit_evasion_v0.parallel_env()
    done, elapsed = 0, 0.0
    while done < steps:
        obs, _ = env.reset(seed=seed)
        pols = {"pursuer_0": agents.make_policy(pursuer), "evader_0": agents.make_policy(evader)}
        for k, (aid, p) in enumerate(pols.items()):
            p.reset(env, aid, rng=np.random.default_rng(k))
        t0 = time.perf_counter()
        while env.agents and done < steps:
            obs, *_ = env.step({a: pols[a].act(obs[a]) for a in env.agents})
            done += 1
        elapsed += time.perf_counter() - t0
        seed += 1
    return elapsed


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env profile") -> int:
    ap = ArgsParser(Args, prog=prog, description=__doc__)
    args = ap.parse(argv)
    env = pursuit_evasion_v0.parallel_env()
    checked_policy(ap, "--pursuer", args.pursuer, env, "pursuer_0")
    checked_policy(ap, "--evader", args.evader, env, "evader_0")
    totals: dict[str, float] = defaultdict(float)
    # Compile, factorise and solve the first paths BEFORE the timers go in: a kernel that
    # compiles while its callees are wrapped would find a Python function where it needs a
    # compiled one (and fail to compile). Compiled kernels keep calling each other directly.
    play(max(args.warmup, 1), args.pursuer, args.evader, seed=0)
    wrapped = time_kernels(totals)
    try:
        elapsed = play(args.steps, args.pursuer, args.evader, seed=1000)
    finally:
        restore(wrapped)
    n = len(wrapped)
    per = 1e6 / args.steps
    kernels = sum(totals.values())
    print(f"{args.pursuer} vs {args.evader}: {per * elapsed:.0f} us per env step "
          f"({args.steps / elapsed:,.0f} steps/s with {n} kernel bindings timed)\n")  # fmt: skip
    print("| part | us per step | share |")
    print("|---|---|---|")
    rows = sorted(totals.items(), key=lambda kv: -kv[1])
    for name, sec in rows:
        if per * sec >= 0.5:
            print(f"| kernel `{name}` | {per * sec:.1f} | {sec / elapsed:.0%} |")
    small = sum(sec for _, sec in rows if per * sec < 0.5)
    print(f"| other kernels (each < 0.5 us) | {per * small:.1f} | {small / elapsed:.0%} |")
    rest = elapsed - kernels
    print(f"| Python and numpy | {per * rest:.1f} | {rest / elapsed:.0%} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
