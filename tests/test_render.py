"""Tests of rendering: rgb_array frames, human mode on headless machines, animations."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from pursuit_env import pursuit_evasion_v0
from pursuit_env.maps import make_map
from pursuit_env.render import FrameRenderer, HumanWindow, save_animation
from pursuit_env.workspace import Rectangle, Workspace

pytestmark = pytest.mark.filterwarnings("ignore:reset\\(\\) ignores unknown option")

STARTS = {"pursuer_0": (3.0, 2.0), "evader_0": (9.0, 6.0)}


def block_map() -> Workspace:
    """12 x 8 m (non-square) with a 1 x 2 m block in the middle."""
    return Workspace(12.0, 8.0, 0.25, obstacles=(Rectangle(5.5, 3.0, 6.5, 5.0),), name="block")


def make_env(**kw):
    cfg = dict(
        map=block_map(),
        starts=STARTS,
        min_start_distance=0.0,
        max_cycles=30,
        render_mode="rgb_array",
    )
    cfg.update(kw)
    return pursuit_evasion_v0.parallel_env(**cfg)


def pixel(frame: np.ndarray, ws: Workspace, xy) -> tuple[int, int]:
    """(row, col) of a point in metres: y up in the world, rows down in the image."""
    h, w = frame.shape[:2]
    r = int((1.0 - xy[1] / ws.height) * h)
    c = int(xy[0] / ws.width * w)
    return min(max(r, 0), h - 1), min(max(c, 0), w - 1)


def patch(frame, ws, xy, half=2):
    r, c = pixel(frame, ws, xy)
    return frame[max(r - half, 0) : r + half + 1, max(c - half, 0) : c + half + 1].reshape(-1, 3)


def is_red(px):
    px = px.astype(int)
    return (px[..., 0] > 180) & (px[..., 1] < 100) & (px[..., 2] < 100)


def is_blue(px):
    px = px.astype(int)
    return (px[..., 2] > 180) & (px[..., 0] < 100) & (px[..., 1] < 160)


def is_dark_grey(px):
    px = px.astype(int)
    return (px.max(axis=-1) < 60) & (np.ptp(px, axis=-1) < 10)


def test_rgb_array_frames():
    env = make_env()
    ws = env.workspace
    env.reset(seed=0)
    frames = [env.render()]
    rng = np.random.default_rng(0)
    while env.agents:
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        frames.append(env.render())
    assert len(frames) == 31
    shape = frames[0].shape
    assert len(shape) == 3 and shape[2] == 3
    h, w = shape[:2]
    assert w / h == pytest.approx(ws.width / ws.height, rel=0.02)  # non-square kept
    assert max(h, w) >= 400
    for f in frames:
        assert isinstance(f, np.ndarray) and f.dtype == np.uint8 and f.shape == shape


def test_agents_and_walls_drawn_where_they_are():
    env = make_env()
    ws = env.workspace
    _, infos = env.reset(seed=0)
    frame = env.render()
    p = infos["pursuer_0"]["position"]
    e = infos["evader_0"]["position"]
    assert is_red(patch(frame, ws, p)).any()
    assert not is_blue(patch(frame, ws, p)).any()
    assert is_blue(patch(frame, ws, e)).any()
    assert not is_red(patch(frame, ws, e)).any()
    # far from the agents nothing is red or blue
    assert not is_red(patch(frame, ws, (1.0, 7.0), half=4)).any()
    assert not is_blue(patch(frame, ws, (1.0, 7.0), half=4)).any()
    # walls: the outer ring and the block are dark grey
    assert is_dark_grey(frame[0, 0]) and is_dark_grey(frame[-1, -1])
    assert is_dark_grey(frame[0, -1]) and is_dark_grey(frame[-1, 0])
    assert is_dark_grey(patch(frame, ws, (6.0, 4.0), half=3)).all()
    # free space is not
    assert not is_dark_grey(patch(frame, ws, (1.0, 7.0), half=3)).any()
    # after moving, the discs follow
    for _ in range(10):
        _, _, _, _, infos = env.step({"pursuer_0": [1.0, 0.0], "evader_0": [0.0, -1.0]})
    frame = env.render()
    p2, e2 = infos["pursuer_0"]["position"], infos["evader_0"]["position"]
    np.testing.assert_allclose(p2, [4.0, 2.0])
    assert is_red(patch(frame, ws, p2)).any()
    assert is_blue(patch(frame, ws, e2)).any()


def test_captured_evader_drawn_grey_and_frames_continue():
    env = make_env(
        n_evaders=2,
        starts={"pursuer_0": (3.0, 2.0), "evader_0": (3.3, 2.0), "evader_1": (9.0, 6.0)},
    )
    ws = env.workspace
    env.reset(seed=0)
    shape = env.render().shape
    env.step({a: np.zeros(2) for a in env.agents})
    assert env.agents == ["pursuer_0", "evader_1"]
    frame = env.render()
    assert frame.shape == shape
    assert is_blue(patch(frame, ws, (9.0, 6.0))).any()
    # evader_0's disc (centre 3.3, radius 0.5 m) reaches beyond the pursuer's (to 3.5)
    grey = patch(frame, ws, (3.7, 2.0), half=1).astype(int)
    assert ((np.ptp(grey, axis=-1) < 10) & (grey.min(axis=-1) > 150)).any()
    assert not is_blue(grey).any()
    # a new episode renders too
    env.reset(seed=1)
    assert env.render().shape == shape


def test_frame_renderer_without_field():
    ws = make_map("open", width=12.0, height=8.0)
    env = pursuit_evasion_v0.parallel_env(map=ws, starts=STARTS, min_start_distance=0.0)
    env.reset(seed=0)
    fr = FrameRenderer(ws, target_pixels=240)
    fr.record(env.view())
    img = fr.frame(env.view())
    assert img.dtype == np.uint8 and img.shape == (32 * 5, 48 * 5, 3)
    assert is_red(patch(img, ws, STARTS["pursuer_0"], half=1)).any()
    assert is_blue(patch(img, ws, STARTS["evader_0"], half=1)).any()
    assert is_dark_grey(img[0, 0]) and not is_dark_grey(img[80, 120])


def test_render_without_render_mode_returns_none_and_warns():
    env = pursuit_evasion_v0.parallel_env(map=make_map("open", width=12.0, height=8.0))
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        out = env.render()
    assert out is None


def test_human_mode_headless_warns_once_and_does_not_raise(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(HumanWindow, "_warned", False)
    env = make_env(render_mode="human", max_cycles=5)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        env.reset(seed=0)
        while env.agents:
            env.step({a: np.zeros(2) for a in env.agents})  # step() renders in human mode
        assert env.render() is None
        env.close()
        # a second human env in the same process does not warn again
        env2 = make_env(render_mode="human", max_cycles=2)
        env2.reset(seed=0)
        assert env2.render() is None
        env2.step({a: np.zeros(2) for a in env2.agents})
        env2.close()
    display = [w for w in rec if "needs a display" in str(w.message)]
    assert len(display) == 1
    assert issubclass(display[0].category, UserWarning)


def test_save_animation_gif(tmp_path):
    from PIL import Image

    env = make_env(max_cycles=6)
    env.reset(seed=0)
    frames = [env.render()]
    while env.agents:
        env.step({"pursuer_0": [1.0, 0.0], "evader_0": [-1.0, 0.0]})
        frames.append(env.render())
    assert len(frames) == 7
    out = save_animation(frames, tmp_path / "episode.gif", fps=10)
    assert out == tmp_path / "episode.gif"
    data = out.read_bytes()
    assert data[:6] == b"GIF89a"
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.size == (frames[0].shape[1], frames[0].shape[0])
        assert im.n_frames == len(frames)
    # upper-case suffix works as well
    assert save_animation(frames[:2], tmp_path / "two.GIF").read_bytes()[:6] == b"GIF89a"


def test_save_animation_rejects_unknown_suffix_and_no_frames(tmp_path):
    frame = np.zeros((8, 8, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match=r"\.avi"):
        save_animation([frame], tmp_path / "episode.avi")
    with pytest.raises(ValueError):
        save_animation([frame], tmp_path / "episode")
    with pytest.raises(ValueError, match="no frames"):
        save_animation([], tmp_path / "episode.gif")
    assert list(tmp_path.iterdir()) == []
