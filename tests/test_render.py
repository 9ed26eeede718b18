"""composer.render: videos of real tiny runs (a composite with weights, a flat policy) and a
picture of every scene from its start, rendered headless (EGL, or MUJOCO_GL's choice)."""

from __future__ import annotations

import argparse
import dataclasses
import math
import types

import numpy as np
import pytest
from PIL import Image, ImageSequence

from composer import config as C
from composer import render, runner
from conftest import TINY_FLAT
from envs_mjx import registry

COMPOSITE = ["policy=composite", "composite.lstm_units=8", "composite.attention_units=8",
             "composite.decoder_layers=16", "train.seeds=1", "train.epochs=1"]
QUIET = dict(progress=False, log=lambda *_: None)


@pytest.fixture(scope="module", autouse=True)
def gl():
    try:
        return render.check_rendering()
    except render.RenderingUnavailable as err:
        pytest.skip(str(err))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return tmp_path_factory.mktemp("runs")


@pytest.fixture(scope="module")
def composite(runs):
    """A composite run's video of three episodes, made from its folder."""
    config = C.apply_overrides(dataclasses.replace(TINY_FLAT, runs_dir=str(runs), run_name="composite"), COMPOSITE)
    runner.run(config, **QUIET)
    video = render.make_video(runs / "composite", runs / "composite.gif", episodes=3, seed=1, log=lambda *_: None)
    return video, _frames(video.path)


@pytest.fixture(scope="module")
def flat(runs):
    """TINY_FLAT as tests/test_runner.py trains it (its programs are in the compile cache)."""
    run_dir = runs / "flat"
    runner.run(dataclasses.replace(TINY_FLAT, runs_dir=str(runs), run_name="flat"), **QUIET)
    return run_dir


def _frames(path):
    """The GIF's frames as RGB arrays and their delays (ms)."""
    frames, delays = [], []
    with Image.open(path) as im:
        assert im.format == "GIF"
        for frame in ImageSequence.Iterator(im):
            frames.append(np.asarray(frame.convert("RGB")).astype(int))
            delays.append(frame.info["duration"])
    return frames, delays


def _snapshot(run_dir):
    return {str(p.relative_to(run_dir)): (p.stat().st_mtime_ns, p.read_bytes())
            for p in sorted(run_dir.rglob("*")) if p.is_file()}


def _is(pixels, colour, other):
    """Pixels nearer ``colour`` than ``other`` (the GIF's palette moves colours a little)."""
    return (np.abs(pixels - colour).sum(-1) < np.abs(pixels - other).sum(-1))


def _green(img):
    return (img[..., 1] > img[..., 0] + 40) & (img[..., 1] > img[..., 2] + 40)


def _orange(img):  # the point mass and its trail
    red = img[..., 0]
    return (red > 120) & (red > img[..., 1] + 60) & (red > img[..., 2] + 60)


def test_composite_video_frames(composite):
    video, (frames, delays) = composite
    rec = video.recording
    assert rec.lengths.shape == (3,) and np.all((rec.lengths >= 1) & (rec.lengths <= TINY_FLAT.train.episode_length))
    # the point mass steps 0.25 s: every state is a frame, each episode's last held a second longer
    assert video.frames == [(e, t) for e, n in enumerate(rec.lengths) for t in range(n + 1)]
    assert len(frames) == len(video.frames) == int(np.sum(rec.lengths + 1))
    assert all(f.shape == (render.DEFAULT_HEIGHT, render.DEFAULT_WIDTH, 3) for f in frames)
    assert delays == [250 + (render.END_HOLD_MS if t == rec.lengths[e] else 0) for e, t in video.frames]
    scene_w = video.scene_size[0]
    assert video.panel.left == scene_w and scene_w + video.panel.width == render.DEFAULT_WIDTH
    for f in frames:  # not blank: the floor, the goals and the mass
        scene = f[:, :scene_w]
        assert len(np.unique(scene.reshape(-1, 3)[::3], axis=0)) > 12 and scene.std() > 10
        assert _green(scene).sum() > 500 and _orange(scene).sum() > 20
    # the scene moves as the recorded states do: frames differ where the mass moved
    for k in range(len(frames) - 1):
        (e0, t0), (e1, t1) = video.frames[k], video.frames[k + 1]
        moved = np.abs(rec.qpos[e1, t1] - rec.qpos[e0, t0]).max()
        differs = np.abs(frames[k + 1][:, :scene_w] - frames[k][:, :scene_w]).sum(-1) > 30
        assert differs.sum() > 0 or moved < 0.01
    assert np.abs(frames[-1] - frames[0]).sum(-1).astype(bool).sum() > 200


def test_weight_bars_show_the_recorded_weights(composite):
    video, (frames, _) = composite
    rec, panel = video.recording, video.panel
    assert panel.names == ("up", "down", "left", "right") and len(panel.bars) == 4
    assert rec.weights.shape == (3, TINY_FLAT.train.episode_length, 4)
    live = np.concatenate([rec.weights[e, :n] for e, n in enumerate(rec.lengths)])
    np.testing.assert_allclose(live.sum(-1), 1.0, atol=1e-5)
    assert np.ptp(live, axis=0).max() > 1e-3  # the weights change over the episodes
    checked = 0
    for frame, (e, t) in zip(frames, video.frames):
        w = rec.weights[e, min(t, rec.lengths[e] - 1)]
        for i, (x0, y0, x1, y1) in enumerate(panel.bars):
            row = frame[(y0 + y1) // 2, x0:x1]
            filled = _is(row, render.SKILL_COLOURS[i], render.TRACK_COLOUR)
            expected = round(float(w[i]) * (x1 - x0))
            assert abs(int(filled.sum()) - expected) <= 1, (e, t, i, w)
            assert not filled[expected + 1:].any()  # one bar from its left end
            checked += 1
    assert checked == 4 * len(frames)


def test_recording_is_the_episode(composite):
    """The recorded states, goals and metrics agree with each other and with the scene."""
    rec = composite[0].recording
    assert rec.qpos.shape == (3, TINY_FLAT.train.episode_length + 1, 2) and rec.goal.shape == (3, 2)
    env = registry.make("pointmass")
    assert rec.dt == env.dt
    for e, n in enumerate(rec.lengths):
        assert any(np.allclose(rec.goal[e], g) for g in np.asarray(env.goals))
        np.testing.assert_allclose(rec.metrics["distance"][e, : n + 1],
                                   np.linalg.norm(rec.qpos[e, : n + 1] - rec.goal[e], axis=-1), rtol=1e-4, atol=1e-4)
        assert np.all(rec.reward[e, n:] == 0.0)  # nothing past the end
        assert np.all(rec.qpos[e, n:] == rec.qpos[e, n])  # frozen where it ended
        assert np.abs(rec.qpos[e, 0]).max() < 2.0  # started near the origin


def test_flat_video_through_the_command(flat, capsys):
    before = _snapshot(flat)
    parser = argparse.ArgumentParser()
    render.add_arguments(parser)
    args = parser.parse_args([str(flat), "--trial", "1", "--episodes", "2", "--width", "480", "--height", "270"])
    assert render.command(args) == 0
    path = flat / "video.gif"
    assert capsys.readouterr().out.strip().splitlines()[-1] == str(path)
    after = _snapshot(flat)
    assert after.pop("video.gif") and after == before  # only the video was written
    frames, delays = _frames(path)
    assert all(f.shape == (270, 480, 3) for f in frames)
    assert len(frames) == len(delays) >= 4  # two episodes, each at least its start and end
    pw = render.panel_width(480)
    for f in frames:  # a text panel: no skill bars
        panel = f[:, 480 - pw:]
        for colour in render.SKILL_COLOURS[:4]:
            assert not (np.abs(panel - colour).sum(-1) < 40).any()
        assert (np.abs(panel - render.TEXT_COLOUR).sum(-1) < 60).sum() > 100  # but text
        assert _green(f[:, : 480 - pw]).sum() > 200 and _orange(f[:, : 480 - pw]).sum() > 10


def test_frame_plan():
    # the paper's ant: 0.02 s steps, 1000-step episodes: 25 fps would take 1002 frames
    frames, stride, delay = render.frame_plan([1000, 1000], 0.02, fps=30, max_frames=400)
    assert stride == 6 and delay == 120 and len(frames) == 2 * (math.ceil(1000 / 6) + 1) <= 400
    assert (0, 1000) in frames and (1, 1000) in frames and frames[:2] == [(0, 0), (0, 6)]
    frames, stride, delay = render.frame_plan([10, 3], 0.25)
    assert stride == 1 and delay == 250 and len(frames) == 15
    assert render.frame_plan([50], 0.01, fps=200)[1:] == (2, 20)  # at most 50 fps


def _displaced(env, qpos):
    """The start state with the agent taken far out of the picture."""
    from envs_mjx import ant, cheetah, pointmass, pusher

    q = qpos.copy()
    if isinstance(env, ant._Ant):
        q[2] += 500.0  # up behind the camera
    elif isinstance(env, cheetah._Cheetah):
        q[1] += 500.0  # rootz: the camera follows x only
    elif isinstance(env, pointmass._PointMass):
        q[:2] += 500.0
    elif isinstance(env, pusher._Pusher):
        q[0] += math.pi  # the arm the other way, the puck off the table
        q[3:5] += 500.0
    else:
        raise AssertionError(f"no displacement for {env.name}")
    return q


def test_every_scene_from_its_start():
    """Each scene's camera frames its agent (taking the agent away changes the picture where
    it stood) and, but for the cheetah's goal 12 m ahead, its goal."""
    width, height = 200, 150
    for name in registry.known_scenes():
        env = registry.make(name)
        qpos = render.initial_qpos(env)
        with render.SceneRenderer(env, width, height) as r:
            goal = render.default_goal(env)
            img = r.render(qpos, goal=goal).astype(int)
            gone = r.render(_displaced(env, qpos), goal=goal).astype(int)
        assert img.shape == (height, width, 3), name
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 40 and img.std() > 10, name
        diff = np.abs(img - gone).sum(-1) > 30
        assert diff.sum() >= 12, (name, diff.sum())
        ys, xs = np.nonzero(diff)  # the agent is inside the picture, not cut at its edge
        assert 0 < xs.mean() < width - 1 and 0 < ys.mean() < height - 1, name
        if name != "halfcheetah_hurdle":
            assert _green(img).sum() >= 4, (name, "goal not in view")


def test_point_mass_drawn_where_it_is():
    env = registry.make("pointmass")
    with render.SceneRenderer(env, 320, 240) as r:
        view = r.view
        for x, y in ((2.0, -1.0), (-3.0, 2.5)):
            img = r.render(np.array([x, y])).astype(int)
            ys, xs = np.nonzero(_orange(img))
            assert len(xs) > 20
            # straight down (azimuth 90: +x right, +y up), lookat at the centre
            expect_x = 160 + (x - view.lookat[0]) / view.metres_per_pixel
            expect_y = 120 - (y - view.lookat[1]) / view.metres_per_pixel
            assert abs(xs.mean() - expect_x) < 3 and abs(ys.mean() - expect_y) < 3, (xs.mean(), ys.mean())


def test_no_gl_says_what_to_install(monkeypatch, tmp_path):
    from mujoco.rendering.classic import renderer as classic

    class NoDisplay:
        def __init__(self, *args, **kwargs):
            raise RuntimeError("Cannot initialize a EGL device display.\nThis likely means...")

    monkeypatch.setattr(classic, "Renderer", NoDisplay)
    with pytest.raises(render.RenderingUnavailable) as err:
        render.open_renderer(registry.make("pointmass").mj_model, 60, 80)
    message = str(err.value)
    assert "\n" not in message and "MUJOCO_GL=" in message
    assert f"apt-get install {render.EGL_PACKAGES}" in message and render.OSMESA_PACKAGES in message
    assert isinstance(err.value, RuntimeError)
    # write_video finds out before it restores or compiles anything
    render._gl_renderer.cache_clear()
    monkeypatch.setattr(runner, "load_run", lambda *a, **k: pytest.fail("restored a run without GL"))
    try:
        with pytest.raises(render.RenderingUnavailable):
            render.write_video(tmp_path)
    finally:
        render._gl_renderer.cache_clear()


def test_refusals():
    run = types.SimpleNamespace(labels=["seed0", "seed1"], params={}, env=None)
    with pytest.raises(ValueError, match="out of range.*2 trial"):
        render.trial_scene(run, 2)
    with pytest.raises(ValueError, match=r"\.gif"):
        render.write_video("nowhere", out="video.mp4")


def test_command_refuses_in_one_line(flat, capsys):
    parser = argparse.ArgumentParser()
    render.add_arguments(parser)
    assert render.command(parser.parse_args([str(flat), "--out", str(flat / "v.mp4")])) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and ".gif" in err and "\n" not in err
    assert not (flat / "v.mp4").exists()
