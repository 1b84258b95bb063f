"""Demo episode: the wave-potential pursuer against the harmonic evader in clutter.

Plays ``WavePursuer`` (eq. 3 field, default ODE) against ``HarmonicEvader`` (safe
distance 4 m) on the ``cluttered`` map at equal speeds, prints the outcome (captured or
not, when, minimum and mean distance) and writes ``demo.png`` (the trajectories over the
pursuer's wave potential, and the distance over time), ``demo.gif`` (the episode over
the pursuer's own wave potential) and ``demo_frame.png`` (its middle frame).

Run:  pursuit-env demo [--seed 0] [--out-dir .] [--no-gif] [--evader-speed 1.0]
      [--pursuer WavePursuer] [--evader HarmonicEvader | LearnedPolicy:model=evader_ppo --max-cycles 300]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.commands import checked_policy
from pursuit_env import pursuit_evasion_v0
from pursuit_env.cli import ArgsParser, arg, int_at_least, positive_float, positive_int
from pursuit_env.render import FrameRenderer, plot_potential, save_animation
from pursuit_env.rollout import Episode, run_episode


@dataclass(frozen=True)
class Args:
    seed: int = arg(0, help="episode seed (>= 0)", type=int_at_least(0))
    out_dir: str = arg(".", help="where demo.png and demo.gif go")
    no_gif: bool = arg(False, help="skip the GIF (faster)")
    evader_speed: float = arg(1.0, help="m/s (the pursuer runs 1 m/s)", type=positive_float)
    max_cycles: int = arg(500, help="steps of 0.1 s", type=positive_int)
    pursuer: str = arg("WavePursuer", help="policy spec, e.g. WavePursuer:ode=paper")
    evader: str = arg(
        "HarmonicEvader",
        help="policy spec, e.g. LearnedPolicy:model=evader_ppo with --max-cycles 300 (the first shipped learned evader, in its training's settings)",
    )


def plot(ep: Episode, env, u_final: np.ndarray | None, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ws = env.unwrapped.workspace
    fig, (ax, bx) = plt.subplots(
        1, 2, figsize=(12, 5.2), gridspec_kw={"width_ratios": [1.1, 1]}, constrained_layout=True
    )
    im = plot_potential(ax, ws, u_final)
    for i, (aid, colour) in enumerate(zip(ep.agent_ids, ("tab:red", "tab:blue"), strict=False)):
        xy = ep.positions[:, i]
        ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, lw=1.8, label=aid)
        ax.plot(*xy[0], "o", color=colour, ms=7)
        last = xy[np.isfinite(xy).all(axis=1)][-1]
        ax.plot(*last, "X", color=colour, ms=9, mec="w")
    if im is not None:
        fig.colorbar(im, ax=ax, label="log10 (C - V), the pursuer's field at the end", shrink=0.8)
    ax.set(xlabel="x (m)", ylabel="y (m)", title="Trajectories (o start, X end)")
    ax.legend(loc="upper right", fontsize=8)
    d = ep.min_distance
    bx.plot(ep.times, d, "k-")
    bx.axhline(env.unwrapped.config.capture_radius, color="tab:red", ls=":", label="capture radius")
    bx.axhline(4.0, color="tab:blue", ls="--", label="evader's safe distance (4 m)")
    bx.set(xlabel="time (s)", ylabel="relative distance (m)", title="Pursuer-evader distance")
    bx.legend(fontsize=8)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def make_policies(ap: argparse.ArgumentParser, args: Args, env) -> tuple:
    """The pursuer and evader of ``args``, each checked on ``env`` (``ap.error`` if not)."""
    return tuple(
        checked_policy(ap, option, spec, env, agent_id, seed=args.seed)
        for option, spec, agent_id in (
            ("--pursuer", args.pursuer, "pursuer_0"),
            ("--evader", args.evader, "evader_0"),
        )
    )


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env demo") -> int:
    ap = ArgsParser(Args, prog=prog, description=__doc__)
    args = ap.parse(argv)
    env = pursuit_evasion_v0.parallel_env(
        map="cluttered", evader_speed=args.evader_speed, max_cycles=args.max_cycles
    )
    pursuer, evader = make_policies(ap, args, env)
    out = Path(args.out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        ap.error(f"argument --out-dir: cannot create {str(out)!r}: {e.strerror or e}")
    renderer = FrameRenderer(env.workspace, target_pixels=384, trail=120)
    frames: list[np.ndarray] = []

    def record(e) -> None:
        view = e.unwrapped.view()
        renderer.record(view)
        if not args.no_gif and view.step_count % 2 == 0:
            field = getattr(pursuer, "field", None)
            u = field.u if field is not None and view.step_count else None
            frames.append(renderer.frame(view, u))

    ep = run_episode(
        env, {"pursuer_0": pursuer, "evader_0": evader}, seed=args.seed, on_step=record
    )
    d = ep.min_distance
    caught = ep.capture_time is not None
    print(f"map: {env.workspace}")
    print(
        f"pursuer_0: {pursuer!r}, 1.0 m/s   evader_0: {evader!r}, {args.evader_speed} m/s   seed {args.seed}"
    )
    outcome = (
        f"captured at t = {ep.capture_time:.1f} s"
        if caught
        else f"not captured in {ep.times[-1]:.0f} s"
    )
    print(
        f"result: {outcome}; distance min {np.nanmin(d):.2f} m, mean {np.nanmean(d):.2f} m; "
        f"entered clutter: {ep.entered_clutter}"
    )
    field = getattr(pursuer, "field", None)
    plot(ep, env, field.u if field is not None else None, out / "demo.png")
    print(f"wrote {out / 'demo.png'}")
    if frames:
        save_animation(frames, out / "demo.gif", fps=15)
        from PIL import Image

        Image.fromarray(frames[len(frames) // 2]).save(out / "demo_frame.png")
        print(f"wrote {out / 'demo.gif'} ({len(frames)} frames) and {out / 'demo_frame.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
