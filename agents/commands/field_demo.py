"""Field demo: the harmonic potential of the corridor map and a descent path through it.

Builds the ``corridor`` preset (two halls joined by a 24 m corridor), puts a target in the
right hall, solves the harmonic potential (BVP-1, eq. 36), follows the speed-normalised
descent (eq. 37, 39) from the left hall, prints what happened, and writes a PNG.

Run:  pursuit-env field-demo [--out field_demo.png] [--seed 0]
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pursuit_env.cli import ArgsParser, arg, int_at_least
from pursuit_env.fields import HarmonicField
from pursuit_env.maps import make_map
from pursuit_env.render import plot_potential


@dataclass(frozen=True)
class Args:
    out: str = arg("field_demo.png", help="PNG to write")
    seed: int = arg(0, help="seed of the start and target jitter (>= 0)", type=int_at_least(0))


def descend(field: HarmonicField, start: np.ndarray, speed: float, dt: float, max_steps: int):
    """Positions of a point moving at ``speed`` along -grad V until it reaches the target."""
    ws = field.workspace
    path = [np.asarray(start, float)]
    target = field.targets[0]
    for _ in range(max_steps):
        p = path[-1][None]
        g = -field.gradient(p)[0]
        n = np.linalg.norm(g)
        if n == 0.0 or np.linalg.norm(p[0] - target) < field.target_radius:
            break
        path.append(ws.clip_motion(p, (speed * dt / n) * g[None])[0])
    return np.array(path)


def plot(field: HarmonicField, path: np.ndarray, out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ws = field.workspace
    fig, ax = plt.subplots(figsize=(10, 4), constrained_layout=True)
    im = plot_potential(ax, ws, field.u, vmin=np.floor(np.log10(field.u[ws.free].min())))
    ax.plot(path[:, 0], path[:, 1], "w-", lw=2, label="descent path (eq. 37, 39)")
    ax.plot(*path[0], "wo", ms=7, label="start")
    ax.plot(*field.targets[0], "r*", ms=14, label="target (V = 0)")
    fig.colorbar(im, ax=ax, label="log10 (C - V)")
    ax.set(xlabel="x (m)", ylabel="y (m)", title="Harmonic potential, corridor map (BVP-1, C = 1)")
    ax.legend(loc="upper center", fontsize=8, ncol=3)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env field-demo") -> int:
    ap = ArgsParser(Args, prog=prog, description=__doc__)
    args = ap.parse(argv)
    folder = Path(args.out).expanduser().resolve().parent
    if not folder.is_dir() or not os.access(folder, os.W_OK):
        ap.error(f"argument --out: {str(folder)!r} is not a folder this user can write to")
    rng = np.random.default_rng(args.seed)
    ws = make_map("corridor")
    target = np.array([42.0, 8.0]) + rng.uniform(-2, 2, 2)
    start = np.array([5.0, 8.0]) + rng.uniform(-2, 2, 2)
    field = HarmonicField(ws).reset(target)
    path = descend(field, start, speed=1.0, dt=0.05, max_steps=4000)
    reached = np.linalg.norm(path[-1] - target) < field.target_radius
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    u = field.u[ws.free]
    print(f"map: {ws}")
    print(f"target {np.round(target, 2)}, start {np.round(start, 2)}")
    print(
        f"C - V over free cells: min {u.min():.2e}, max {u.max():.3f} (float64 keeps the far field)"
    )
    print(
        f"descent at 1 m/s: {'reached the target' if reached else 'did NOT reach the target'} "
        f"after {len(path) - 1} steps ({(len(path) - 1) * 0.05:.1f} s, path {length:.1f} m, "
        f"straight line {np.linalg.norm(target - start):.1f} m); "
        f"every point free: {bool(ws.is_free(path).all())}"
    )
    plot(field, path, args.out)
    print(f"wrote {args.out}")
    return 0 if reached else 1


if __name__ == "__main__":
    sys.exit(main())
