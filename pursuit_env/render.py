"""Frames of the environment, drawn from a snapshot; never called from inside ``step``.

``rgb_array`` frames are drawn with numpy alone: the clutter, a heat map of a potential
(``log10 (C - V)``), the agents as discs (pursuers red, evaders blue, captured evaders
grey) and their trails; under partial observability (``visibility``, ``sensing_radius``)
a white line joins every two agents that see each other. ``human`` mode shows the frames with matplotlib where a display
exists and warns once (then does nothing) where none does. :func:`save_animation`
writes frames to GIF (Pillow) or MP4 (imageio with ffmpeg, when installed).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .sim import SimView

__all__ = ["FrameRenderer", "HumanWindow", "plot_potential", "save_animation"]

# A perceptually ordered dark-blue -> green -> yellow ramp (viridis-like anchors).
_RAMP = np.array(
    [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float
)
_WALL = np.array([45, 45, 48], dtype=np.uint8)
_PURSUER = np.array([230, 50, 40], dtype=np.uint8)
_EVADER = np.array([40, 120, 255], dtype=np.uint8)
_CAPTURED = np.array([170, 170, 170], dtype=np.uint8)
_SIGHT = np.array([255, 255, 255], dtype=np.uint8)


def colour_ramp(x: np.ndarray) -> np.ndarray:
    """Map values in [0, 1] to uint8 RGB along the ramp."""
    x = np.clip(np.nan_to_num(x, nan=0.0), 0.0, 1.0) * (len(_RAMP) - 1)
    i = np.minimum(x.astype(int), len(_RAMP) - 2)
    t = (x - i)[..., None]
    return ((1 - t) * _RAMP[i] + t * _RAMP[i + 1]).astype(np.uint8)


class FrameRenderer:
    """Draws frames of one workspace at a fixed scale (pixels per cell).

    Parameters
    ----------
    workspace
        The map.
    target_pixels : int
        The longer side of the frame is about this many pixels.
    trail : int
        Number of past positions drawn per agent.
    """

    def __init__(self, workspace, target_pixels: int = 640, trail: int = 200) -> None:
        self.ws = workspace
        ny, nx = workspace.shape
        self.scale = max(1, int(round(target_pixels / max(nx, ny))))
        self.trail = trail
        self.history: list[np.ndarray] = []

    def reset(self) -> None:
        self.history.clear()

    def record(self, view: SimView) -> None:
        """Add the positions of a snapshot to the trails."""
        self.history.append(np.where(view.active[:, None], view.positions, np.nan))
        if len(self.history) > self.trail:
            del self.history[0]

    def _to_px(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self.scale / self.ws.cell_size
        ny = self.ws.shape[0] * self.scale
        return ny - 1 - xy[..., 1] * s, xy[..., 0] * s

    def _disc(self, img: np.ndarray, xy: np.ndarray, radius_px: float, colour: np.ndarray) -> None:
        r, c = self._to_px(np.asarray(xy, float))
        h, w = img.shape[:2]
        r0, r1 = int(max(r - radius_px, 0)), int(min(r + radius_px + 1, h))
        c0, c1 = int(max(c - radius_px, 0)), int(min(c + radius_px + 1, w))
        if r0 >= r1 or c0 >= c1:
            return
        rr, cc = np.mgrid[r0:r1, c0:c1]
        mask = (rr - r) ** 2 + (cc - c) ** 2 <= radius_px**2
        img[r0:r1, c0:c1][mask] = colour

    def frame(self, view: SimView, u: np.ndarray | None = None) -> np.ndarray:
        """An ``(H, W, 3)`` uint8 frame of the snapshot, over the field ``u = C - V`` if given."""
        ws = self.ws
        if u is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                lg = np.log10(np.where(u > 0, u, np.nan))
            lo = np.nanmin(lg) if np.isfinite(lg).any() else -1.0
            base = colour_ramp((lg - lo) / max(-lo, 1e-9))
        else:
            base = np.full(ws.shape + (3,), 235, dtype=np.uint8)
        base[ws.occupancy] = _WALL
        img = np.repeat(np.repeat(base[::-1], self.scale, axis=0), self.scale, axis=1)
        n_p = view.n_pursuers
        for k, past in enumerate(self.history[:-1]):
            fade = 0.25 + 0.75 * k / max(len(self.history), 1)
            for i in range(len(view.agent_ids)):
                if np.isfinite(past[i]).all():
                    colour = _PURSUER if i < n_p else _EVADER
                    self._disc(
                        img,
                        past[i],
                        0.8 + 0.7 * fade,
                        (255 - fade * (255 - colour.astype(float))).astype(np.uint8),
                    )
        if view.visible is not None:  # who sees whom: a line of sight per pair
            self._sight_lines(img, view)
        radius_px = max(view.capture_radius / ws.cell_size * self.scale, 3.0)
        for i in range(len(view.agent_ids)):
            if i < n_p:
                colour = _PURSUER
            else:
                colour = _CAPTURED if view.captured[i - n_p] else _EVADER
            self._disc(img, view.positions[i], radius_px, colour)
        return img

    def _sight_lines(self, img: np.ndarray, view: SimView) -> None:
        """A line between every two active agents that see each other (``view.visible``)."""
        n = len(view.agent_ids)
        h, w = img.shape[:2]
        for i in range(n):
            for j in range(i + 1, n):
                if not (view.visible[i, j] and view.active[i] and view.active[j]):
                    continue
                r0, c0 = self._to_px(view.positions[i])
                r1, c1 = self._to_px(view.positions[j])
                k = int(max(abs(r1 - r0), abs(c1 - c0))) + 2
                rr = np.clip(np.rint(np.linspace(r0, r1, k)).astype(int), 0, h - 1)
                cc = np.clip(np.rint(np.linspace(c0, c1, k)).astype(int), 0, w - 1)
                img[rr, cc] = _SIGHT


class HumanWindow:
    """A matplotlib window for ``render_mode="human"``; headless machines get one warning."""

    _warned = False

    def __init__(self, fps: int) -> None:
        self.fps = fps
        self._fig = None
        self._im = None
        self.available = bool(
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.name == "nt"
        )
        if not self.available and not HumanWindow._warned:
            warnings.warn(
                "render_mode='human' needs a display; none found, so frames are not shown "
                "(use render_mode='rgb_array' on headless machines)",
                stacklevel=3,
            )
            HumanWindow._warned = True

    def show(self, frame: np.ndarray) -> None:
        if not self.available:
            return
        try:
            import matplotlib.pyplot as plt
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError(
                "render_mode='human' needs matplotlib: pip install 'pursuit-env[viz]'"
            ) from exc
        if self._fig is None:
            plt.ion()
            self._fig, ax = plt.subplots()
            ax.set_axis_off()
            self._im = ax.imshow(frame)
        else:
            self._im.set_data(frame)
        self._fig.canvas.draw_idle()
        plt.pause(1.0 / self.fps)

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None


def save_animation(frames: Sequence[np.ndarray], path: str | Path, fps: int = 20) -> Path:
    """Write frames to ``path``: ``.gif`` with Pillow, ``.mp4`` with imageio-ffmpeg."""
    path = Path(path)
    if not frames:
        raise ValueError("no frames to save")
    if path.suffix.lower() == ".gif":
        try:
            from PIL import Image
        except ImportError as exc:  # pragma: no cover
            raise ImportError("GIFs need Pillow: pip install 'pursuit-env[viz]'") from exc
        images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
        images[0].save(
            path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0
        )
        return path
    if path.suffix.lower() == ".mp4":
        try:
            import imageio.v2 as imageio
        except ImportError as exc:
            raise ImportError(
                "MP4 needs imageio with ffmpeg: pip install imageio imageio-ffmpeg"
            ) from exc
        imageio.mimsave(path, list(frames), fps=fps)
        return path
    raise ValueError(f"unknown animation type {path.suffix!r}; allowed: .gif, .mp4")


def plot_potential(ax, workspace, u: np.ndarray | None, vmin: float | None = None):
    """Draw ``log10 u`` (``u = C - V``) over the free cells and the clutter in grey on a
    matplotlib axis, in metres; returns the image for a colour bar (None without ``u``)."""
    extent = (0, workspace.width, 0, workspace.height)
    if u is None:
        ax.imshow(
            np.where(workspace.occupancy, 0.25, 1.0),
            origin="lower",
            extent=extent,
            cmap="gray",
            vmin=0,
            vmax=1,
        )
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        lg = np.log10(np.where(u > 0, u, np.nan))
    lg = np.ma.masked_where(workspace.occupancy | ~np.isfinite(lg), lg)
    im = ax.imshow(lg, origin="lower", extent=extent, cmap="viridis", vmin=vmin, vmax=0)
    ax.imshow(
        np.where(workspace.occupancy, 1.0, np.nan),
        origin="lower",
        extent=extent,
        cmap="Greys",
        vmin=0,
        vmax=1.2,
    )
    return im
