"""runner.run end to end on a tiny flat-SAC job: the run folder, refusals, resume, NaN guard."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil

import jax
import numpy as np
import pytest

from composer import config as C
from composer import runner
from conftest import TINY_FLAT, run_log

EXPECTED_EVAL = {"eval_return", "eval_success", "eval_distance", "eval_normalized_distance", "eval_invalid_action",
                 "eval_mean_success", "eval_mean_distance", "eval_mean_invalid_action", "eval_episode_length",
                 "eval_episode_fraction", "eval_action_saturation"}
# the point mass has a fixed set of four goals: each one's share of the episodes and figures
EXPECTED_EVAL |= {f"eval_goal{i}_{name}" for i in range(4) for name in ("fraction", "success", "normalized_distance")}


def _run(config, **kwargs):
    logged = []
    summary = runner.run(config, progress=False, log=logged.append, **kwargs)
    return summary, logged


def _snapshot(run_dir):
    return {str(p.relative_to(run_dir)): (p.stat().st_mtime_ns, p.read_bytes())
            for p in sorted(run_dir.rglob("*")) if p.is_file()}


def _copy_run(original, run_dir, **edits):
    """A copy of a finished run whose config.json has ``edits`` ({section: {field: value}})."""
    shutil.copytree(original, run_dir)
    data = json.loads((run_dir / "config.json").read_text())
    for section, fields in edits.items():
        data[section].update(fields)
    (run_dir / "config.json").write_text(json.dumps(data))
    return run_dir


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    config = dataclasses.replace(TINY_FLAT, runs_dir=str(runs), run_name="tiny")
    summary, logged = _run(config)
    return config, runs / "tiny", summary, logged


def test_time_limit_stops_after_an_epoch(first_run, tmp_path):
    # first_run: TINY_FLAT's programs compiled first, in this process, so this run reuses them
    cfg = dataclasses.replace(TINY_FLAT, runs_dir=str(tmp_path), train=dataclasses.replace(TINY_FLAT.train, epochs=3))
    summary = runner.run(cfg, progress=False, log=lambda *_: None, time_limit_s=0.0)
    assert summary["epochs"] == 1 and summary["stopped_by_time_limit"]


def test_the_limit_counts_from_the_call_building_and_restoring_included(first_run, tmp_path, monkeypatch):
    """The caller's limit is what is left of its own slot, so the time the run spends before
    its first epoch (building, compiling the init, restoring) is part of what it bounds."""
    import time

    from composer import time_limit

    asked, next_fits = [], time_limit.next_fits

    def recording(limit, elapsed, seen):
        asked.append((elapsed, time.time() - called, list(seen)))
        return next_fits(limit, elapsed, seen)

    def slow_build(*args, **kwargs):
        time.sleep(1.5)
        return build(*args, **kwargs)

    build = runner.build
    monkeypatch.setattr(time_limit, "next_fits", recording)
    monkeypatch.setattr(runner, "build", slow_build)
    cfg = dataclasses.replace(TINY_FLAT, runs_dir=str(tmp_path), train=dataclasses.replace(TINY_FLAT.train, epochs=2))
    called = time.time()
    runner.run(cfg, progress=False, log=lambda *_: None, time_limit_s=1e6)
    ((elapsed, since_call, (epoch_seconds,)),) = asked
    assert 1.5 + epoch_seconds <= elapsed <= since_call  # the slow build, then the epoch


def test_the_limit_takes_earlier_sittings_epochs_and_the_save_into_account(first_run, tmp_path, monkeypatch):
    """The next epoch is judged by the quickest epoch seen, the run's earlier sittings' (from
    its log) included: a resumed sitting's first epoch carries its compile. To the time spent
    is added what stopping costs: the last checkpoint's save."""
    import time

    from composer import time_limit
    from composer.checkpoint import Checkpointer

    cfg = dataclasses.replace(TINY_FLAT, runs_dir=str(tmp_path), run_name="limited",
                              train=dataclasses.replace(TINY_FLAT.train, epochs=4, checkpoint_every=1))
    assert runner.run(cfg, progress=False, log=lambda *_: None, time_limit_s=0.0)["epochs"] == 1
    log_path = tmp_path / "limited" / "log.jsonl"
    first = json.loads(log_path.read_text())
    log_path.write_text(json.dumps({**first, "seconds": 123.0}) + "\n")
    asked, next_fits, save = [], time_limit.next_fits, Checkpointer.save

    def recording(limit, elapsed, seen):
        asked.append((limit, elapsed, list(seen)))
        return next_fits(limit, elapsed, seen)

    def slow_save(self, *args, **kwargs):
        time.sleep(2.0)
        return save(self, *args, **kwargs)

    monkeypatch.setattr(time_limit, "next_fits", recording)
    monkeypatch.setattr(Checkpointer, "save", slow_save)
    summary = runner.run(cfg, resume=str(tmp_path / "limited"), progress=False, log=lambda *_: None,
                         time_limit_s=1e6)
    assert summary["epochs"] == 4 and not summary["stopped_by_time_limit"]
    # asked after epochs 2 and 3 (after the last there is nothing to decide): epoch 1's 123 s
    # from the log, then this sitting's own
    assert len(asked) == 2 and all(limit == 1e6 for limit, _, _ in asked)
    assert asked[0][2][0] == 123.0 and len(asked[0][2]) == 2 and 0 < asked[0][2][1] < 123.0
    assert asked[1][2][:2] == asked[0][2] and len(asked[1][2]) == 3
    # between the two: epoch 2's save (2 s) and epoch 3, and the second carries that save again
    # as what stopping would cost
    assert asked[1][1] - asked[0][1] >= 4.0 + asked[1][2][2]


def test_run_folder_layout(first_run):
    config, run_dir, summary, logged = first_run
    assert summary["run_dir"] == str(run_dir)
    assert C.from_dict(json.loads((run_dir / "config.json").read_text())) == C.resolve(config)  # with its choices made
    log = run_log(run_dir)
    assert [r["epoch"] for r in log] == [1, 2]
    t = config.train
    warmup = -(-t.warmup_steps // t.num_envs) * t.num_envs
    assert [r["env_steps"] for r in log] == [warmup + t.steps_per_epoch, warmup + 2 * t.steps_per_epoch]
    for record in log:
        assert len(record["eval_success"]) == t.seeds and len(record["q_loss"]) == t.seeds
        assert set(record) >= EXPECTED_EVAL | {"q_loss", "policy_loss", "alpha", "first_nonfinite_step"}
        assert record["first_nonfinite_step"] == [-1, -1]
    assert sorted(p.name for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit()) == ["1", "2"]
    assert (run_dir / "learning_curve.png").stat().st_size > 1000
    assert not (run_dir / "attention.png").exists()  # a flat policy has no attention to draw
    assert any("run folder" in line for line in logged)


def test_summary(first_run):
    config, run_dir, summary, _ = first_run
    on_disk = json.loads((run_dir / "summary.json").read_text())
    assert on_disk["epochs"] == 2 and on_disk["seeds"] == 2 and on_disk["policy"] == "flat"
    assert on_disk["env_steps_per_seed"] == run_log(run_dir)[-1]["env_steps"]
    assert set(on_disk["final"]) == EXPECTED_EVAL
    last = run_log(run_dir)[-1]
    for key, fig in on_disk["final"].items():
        per_seed = np.asarray(last[key], dtype=float)
        assert fig["per_seed"] == pytest.approx(per_seed.tolist())
        assert fig["mean"] == pytest.approx(per_seed.mean()) and fig["std"] == pytest.approx(per_seed.std())
        assert fig["min"] <= fig["mean"] <= fig["max"]
    assert set(on_disk["versions"]) >= {"jax", "mujoco", "flax", "python"}
    assert "final_state" not in on_disk
    assert summary["final_state"].env_steps.shape == (2,)


def test_same_run_name_refused_and_files_untouched(first_run):
    config, run_dir, _, _ = first_run
    before = _snapshot(run_dir)
    with pytest.raises(runner.RunExistsError, match="--resume"):
        _run(config)
    assert _snapshot(run_dir) == before


def test_resume_continues_where_it_stopped(first_run, tmp_path):
    _, original, _, _ = first_run
    run_dir = _copy_run(original, tmp_path / "resumed", train={"epochs": 3})
    summary, logged = _run(C.Config(), resume=str(run_dir))  # the config comes from the run folder
    assert any("resumed from epoch 2" in line for line in logged)
    log = run_log(run_dir)
    assert [r["epoch"] for r in log] == [1, 2, 3]
    assert log[:2] == run_log(original)  # the earlier epochs are kept as they were
    assert log[2]["env_steps"] - log[1]["env_steps"] == TINY_FLAT.train.steps_per_epoch
    assert summary["epochs"] == 3
    assert "3" in [p.name for p in (run_dir / "checkpoints").iterdir()]


def test_resume_with_overrides_trains_on_and_records_them(first_run, tmp_path):
    _, original, _, _ = first_run
    run_dir = _copy_run(original, tmp_path / "extended")
    summary, logged = _run(None, resume=str(run_dir), overrides=("train.epochs=3",))
    assert [r["epoch"] for r in run_log(run_dir)] == [1, 2, 3]
    assert summary["epochs"] == 3
    assert C.from_dict(json.loads((run_dir / "config.json").read_text())).train.epochs == 3
    assert any("changed config" in line for line in logged)


def test_resume_refuses_bad_overrides_before_touching_the_run(first_run, tmp_path):
    _, original, _, _ = first_run
    run_dir = _copy_run(original, tmp_path / "refused")
    before = _snapshot(run_dir)
    with pytest.raises(C.ConfigError, match="batch_size"):
        _run(None, resume=str(run_dir), overrides=("sac.batch_size=0",))
    assert _snapshot(run_dir) == before


def test_resume_needs_a_run_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="config.json"):
        _run(C.Config(), resume=str(tmp_path))


NAN_OVERRIDE = ["sac.reward_scale=1e38"]  # rewards of about -0.5 give squared TD errors past float32's max


def test_non_finite_loss_before_any_checkpoint(tmp_path):
    config = C.apply_overrides(dataclasses.replace(TINY_FLAT, runs_dir=str(tmp_path), run_name="nan"), NAN_OVERRIDE)
    with pytest.raises(runner.NonFiniteLossError) as err:
        _run(config)
    msg = str(err.value)
    step = int(re.search(r"env step (\d+)", msg).group(1))
    t = config.train
    assert t.warmup_steps <= step <= t.warmup_steps + t.steps_per_epoch
    assert "epoch 1" in msg and "Last good checkpoint: none" in msg
    assert run_log(tmp_path / "nan") == []  # nothing was logged for the broken epoch


def test_non_finite_loss_names_last_good_checkpoint(first_run, tmp_path):
    _, original, _, _ = first_run
    run_dir = _copy_run(original, tmp_path / "goes_bad", train={"epochs": 3}, sac={"reward_scale": 1e38})
    with pytest.raises(runner.NonFiniteLossError) as err:
        _run(C.Config(), resume=str(run_dir))
    msg = str(err.value)
    assert "epoch 3" in msg
    assert f"Last good checkpoint: {(run_dir / 'checkpoints' / '2').absolute()}" in msg
    assert len(run_log(run_dir)) == 2


def test_resume_after_kill_between_log_and_checkpoint(first_run, tmp_path):
    """A kill after epoch 2's log line but before its checkpoint landed: resume redoes epoch 2
    and the log keeps one line per epoch."""
    _, original, _, _ = first_run
    run_dir = _copy_run(original, tmp_path / "killed")
    shutil.rmtree(run_dir / "checkpoints" / "2")
    summary, logged = _run(C.Config(), resume=str(run_dir))
    assert any("resumed from epoch 1" in line for line in logged)
    log = run_log(run_dir)
    assert [r["epoch"] for r in log] == [1, 2]
    assert summary["epochs"] == 2
    # the redone epoch is the same epoch: the run is deterministic given its checkpoint
    assert log[1]["eval_return"] == run_log(original)[1]["eval_return"]


def test_direct_architecture_composite_run(tmp_path):
    """A composite that acts directly (no weights) trains through the runner; there are no
    attention weights to draw, so no attention.png."""
    config = C.apply_overrides(
        dataclasses.replace(TINY_FLAT, runs_dir=str(tmp_path), run_name="direct"),
        ["policy=composite", "composite.architecture=no_attention", "composite.lstm_units=8",
         "composite.attention_units=8", "composite.decoder_layers=16", "train.seeds=1", "train.epochs=1"],
    )
    summary, _ = _run(config)
    assert summary["policy"] == "composite" and summary["epochs"] == 1
    assert set(summary["final"]) == EXPECTED_EVAL
    assert (tmp_path / "direct" / "summary.json").exists() and (tmp_path / "direct" / "learning_curve.png").exists()
    assert not (tmp_path / "direct" / "attention.png").exists()


def test_a_weighted_composite_stopped_by_its_limit_draws_its_attention_only_at_the_end(tmp_path):
    """Drawing compiles a rollout, which a sitting stopped by its limit has no time left for;
    the picture comes when the run finishes."""
    config = C.apply_overrides(
        dataclasses.replace(TINY_FLAT, runs_dir=str(tmp_path), run_name="weighted"),
        ["policy=composite", "composite.lstm_units=8", "composite.attention_units=8", "composite.decoder_layers=16",
         "train.seeds=1", "train.epochs=2"],
    )
    summary, logged = _run(config, time_limit_s=0.0)
    assert summary["stopped_by_time_limit"] and summary["epochs"] == 1
    assert not (tmp_path / "weighted" / "attention.png").exists()
    assert any("stopping after epoch 1 of 2" in line for line in logged)
    summary, _ = _run(config, resume=str(tmp_path / "weighted"))
    assert summary["epochs"] == 2 and not summary["stopped_by_time_limit"]
    assert (tmp_path / "weighted" / "attention.png").stat().st_size > 1000


def _tensorboard_scalars(folder) -> dict:
    """{tag: {step: value}} from a folder's tfevents files (TFRecord framing around Event protos)."""
    import struct

    from tensorboardX.proto.event_pb2 import Event

    scalars = {}
    for path in sorted(folder.glob("events.out.tfevents.*")):
        data, at = path.read_bytes(), 0
        while at < len(data):
            (length,) = struct.unpack("<Q", data[at:at + 8])
            event = Event.FromString(data[at + 12:at + 12 + length])
            at += 12 + length + 4
            for value in event.summary.value:
                scalars.setdefault(value.tag, {})[event.step] = value.simple_value
    return scalars


def test_tensorboard_log_holds_every_seeds_curves(first_run):
    config, run_dir, _, _ = first_run
    log = run_log(run_dir)
    for seed in range(config.train.seeds):
        scalars = _tensorboard_scalars(run_dir / "tensorboard" / f"seed{seed}")
        for record in log:
            step = record["env_steps"]
            for key in ("eval_return", "q_loss", "alpha", "eval_success"):
                assert scalars[key][step] == pytest.approx(record[key][seed], rel=1e-6)
            assert scalars["seconds"][step] == pytest.approx(record["seconds"])
        assert "epoch" not in scalars and "first_nonfinite_step" not in scalars


def test_resume_falls_back_past_a_damaged_checkpoint(first_run, tmp_path):
    """The newest checkpoint has truncated data files: the resume names it in one line, sets
    it aside (kept, not deleted) and continues from the one before, redoing the same epoch."""
    _, original, _, _ = first_run
    run_dir = _copy_run(original, tmp_path / "damaged", train={"epochs": 3})
    # Every file of its state is cut in half: which of orbax's files a restore reads varies
    # between machines (one CI run truncated only the largest, an unread one, and it restored).
    for data in (p for p in (run_dir / "checkpoints" / "2" / "state").rglob("*") if p.is_file()):
        data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    summary, logged = _run(None, resume=str(run_dir))
    complaint = [line for line in logged if "does not restore" in line]
    assert len(complaint) == 1 and "checkpoints/2" in complaint[0] and "\n" not in complaint[0]
    assert any("resumed from epoch 1" in line for line in logged)
    assert (run_dir / "damaged_checkpoints" / "2" / "state").is_dir()
    assert sorted(p.name for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit()) == ["2", "3"]
    log = run_log(run_dir)
    assert [r["epoch"] for r in log] == [1, 2, 3] and summary["epochs"] == 3
    untimed = lambda r: {k: v for k, v in r.items() if k not in ("seconds", "env_steps_per_s")}  # noqa: E731
    assert untimed(log[1]) == untimed(run_log(original)[1])  # the redone epoch is the same epoch


def test_load_run_restores_the_newest_good_checkpoint_without_writing(first_run):
    config, run_dir, summary, _ = first_run
    before = _snapshot(run_dir)
    restored = runner.load_run(run_dir, log=lambda *_: None)
    assert restored.config == C.resolve(config) and restored.epoch == 2 and restored.labels == ["seed0", "seed1"]
    final = summary["final_state"]
    for a, b in zip(jax.tree.leaves(restored.train_state.learner), jax.tree.leaves(final.learner)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert _snapshot(run_dir) == before


@pytest.mark.parametrize("override,pattern", [
    ("sac.hidden=64,64", r"cannot resume with sac.hidden=64,64: the run was trained with sac.hidden=16,16"),
    ("scene.distance_reward=progress", r"cannot resume with scene.distance_reward=progress: the run was trained "
                                       r"with scene.distance_reward=None, which sets the task's reward"),
])
def test_resume_refuses_a_changed_shape_or_task_naming_the_saved_value(first_run, tmp_path, override, pattern):
    _, original, _, _ = first_run
    run_dir = _copy_run(original, tmp_path / "changed")
    before = _snapshot(run_dir)
    with pytest.raises(C.ConfigError, match=pattern):
        _run(None, resume=str(run_dir), overrides=(override,))
    assert _snapshot(run_dir) == before


def test_checkpoint_of_other_shapes_is_named_before_reading(first_run, tmp_path):
    """A config.json edited by hand to another width gets past the override check; the
    checkpoint's own shapes then refuse it, naming the leaf, and nothing is written."""
    from composer.checkpoint import CheckpointMismatchError

    _, original, _, _ = first_run
    run_dir = _copy_run(original, tmp_path / "edited", sac={"hidden": [8, 8]})
    before = _snapshot(run_dir)
    with pytest.raises(CheckpointMismatchError, match=r"policy_params.*kernel.. is stored as \(2, 16, 4\) float32, "
                                                      r"the config makes \(2, 8, 4\) float32"):
        _run(None, resume=str(run_dir))
    assert _snapshot(run_dir) == before


def test_a_composite_on_a_scene_without_a_goal_set_has_its_attention_drawn(tmp_path):
    """The Pusher has no fixed goals (each episode draws one): the picture shows a few
    episodes' puck paths, each with its own goal, and their weights (an untrained composite:
    the drawing, not the learning, is under test)."""
    import types

    config = C.apply_overrides(TINY_FLAT, ["env=pusher", "policy=composite", "composite.lstm_units=8",
                                           "composite.attention_units=8", "composite.decoder_layers=16"])
    env, skill_set, learner, trainer = runner.build(config)
    assert runner.draws_paths(env)
    state = types.SimpleNamespace(learner=jax.tree.map(lambda x: x[None], learner.init(jax.random.key(0))))
    out = runner.depict_attention(env, trainer, state, skill_set.names, tmp_path / "attention.png", episodes=3)
    assert out.stat().st_size > 10_000


def test_a_side_view_picture_marks_its_bars(tmp_path):
    from composer import plots

    paths = [{"xy": np.stack([np.linspace(0, 12, 40), 0.6 + 0.1 * np.sin(np.arange(40))], axis=1),
              "weights": np.full((39, 2), 0.5)}]
    out = plots.attention_paths(paths, ["run", "jump"], tmp_path / "side.png", axes=("back foot x", "torso height"),
                                marks_x=(3.0, 7.0, 11.0))
    import matplotlib.image

    picture = matplotlib.image.imread(out)
    reddish = (picture[..., 0] > 0.8) & (picture[..., 1] < 0.6) & (picture[..., 2] < 0.6)
    assert reddish.sum() > 500  # the bars are drawn (a plane picture of the same path has none)
    plots.attention_paths(paths, ["run", "jump"], tmp_path / "plane.png")
    plane = matplotlib.image.imread(tmp_path / "plane.png")
    assert ((plane[..., 0] > 0.8) & (plane[..., 1] < 0.6) & (plane[..., 2] < 0.6)).sum() < reddish.sum() / 10


def test_a_maze_picture_draws_its_walls(tmp_path):
    from composer import plots
    import matplotlib.image

    paths = [{"xy": np.stack([np.linspace(0, 8, 40), np.zeros(40)], axis=1), "weights": np.full((39, 4), 0.25),
              "goal": np.array([12.0, 0.0])}]
    names = ["up", "down", "left", "right"]
    walls = [(-12.0, -12.0, -6.0, 12.0), (-2.0, 2.0, 4.0, 3.0)]  # (x_low, y_low, x_high, y_high)
    dark = []
    for name, drawn in (("walls", walls), ("open", None)):
        plots.attention_paths(paths, names, tmp_path / f"{name}.png", goals=np.array([[12.0, 0.0]]), walls=drawn)
        picture = matplotlib.image.imread(tmp_path / f"{name}.png")
        grey = (np.abs(picture[..., 0] - picture[..., 2]) < 0.05) & (picture[..., 0] < 0.5)
        dark.append(int(grey.sum()))
    assert dark[0] > 2 * dark[1]  # the walls' dark grey, absent from the open picture


@pytest.mark.parametrize("scene, blocks", [("ant_cross_maze", 0), ("ant_maze", 0), ("ant_push", 1), ("ant_fall", 1),
                                           ("pointmass_maze", 0), ("ant_random_goal", None)])
def test_each_scene_gives_the_picture_its_walls_and_blocks(scene, blocks):
    """The picture's rectangles are the scene's own boxes, in the plane: walls from the ant
    scenes' layout or the point-mass maze's ``walls``, blocks where they start; open scenes
    have none."""
    from envs_mjx import registry

    env = registry.make(scene)
    walls, moving = runner.scene_rectangles(env)
    if blocks is None:
        assert walls is None and moving is None
        return
    boxes = getattr(getattr(env, "layout", None), "walls", None) or env.walls
    assert len(walls) == len(boxes) > 0
    for (x0, y0, x1, y1), box in zip(walls, boxes):
        np.testing.assert_allclose([x0, y0, x1, y1], [*box.lower()[:2], *box.upper()[:2]])
    assert (moving is None) == (blocks == 0) and len(moving or ()) == blocks
    for (x0, y0, x1, y1), block in zip(moving or (), env.layout.blocks if blocks else ()):
        np.testing.assert_allclose([x0, y0, x1, y1], [*block.box.lower()[:2], *block.box.upper()[:2]])


def test_a_block_is_drawn_in_brown(tmp_path):
    from composer import plots
    import matplotlib.image

    paths = [{"xy": np.stack([np.linspace(0, 8, 40), np.zeros(40)], axis=1), "weights": np.full((39, 4), 0.25)}]
    brown = []
    for name, drawn in (("block", [(-2.0, 4.0, 2.0, 8.0)]), ("none", None)):
        plots.attention_paths(paths, ["up", "down", "left", "right"], tmp_path / f"{name}.png", blocks=drawn)
        picture = matplotlib.image.imread(tmp_path / f"{name}.png")
        # saddlebrown at alpha 0.8 on white: about (0.64, 0.42, 0.26)
        brown.append(int((np.all(np.abs(picture[..., :3] - [0.64, 0.42, 0.26]) < 0.06, axis=-1)).sum()))
    assert brown[0] > 1000 and brown[1] < 50


def test_a_pushed_block_has_its_path_drawn(tmp_path):
    """A path's ``blocks_xy`` is drawn in the path's colour: the picture of a path whose
    block moved has more of that colour than the same path without it (a thin wall from
    y = 0 to 13 frames both pictures alike)."""
    from composer import plots
    import matplotlib.image

    xy = np.stack([np.linspace(0, 4, 40), np.zeros(40)], axis=1)
    moved = np.stack([np.linspace(4, 4, 40), np.linspace(0, 12, 40)], axis=1)[:, None, :]  # (T, 1 block, 2)
    blue = []
    for name, extra in (("moved", {"blocks_xy": moved}), ("none", {})):
        paths = [{"xy": xy, "weights": np.full((39, 4), 0.25), **extra}]
        plots.attention_paths(paths, ["up", "down", "left", "right"], tmp_path / f"{name}.png",
                              walls=[(-1.0, 0.0, -0.9, 13.0)])
        picture = matplotlib.image.imread(tmp_path / f"{name}.png")
        left = picture[:, : picture.shape[1] // 3, :3]  # the paths' panel, not the weight maps
        blue.append(int(np.all(np.abs(left - [0.12, 0.47, 0.71]) < 0.08, axis=-1).sum()))  # C0
    assert blue[0] > 1.3 * blue[1], blue


def test_drawing_the_attention_of_a_flat_run_is_refused_in_one_line(first_run, capsys):
    from composer import cli

    run_dir = first_run[1]
    before = _snapshot(run_dir)
    assert cli.main(["attention", str(run_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "has no skill weights to draw" in err[0]
    assert _snapshot(run_dir) == before


def test_episodes_ended_on_a_diverged_physics_state_are_counted_and_said(tmp_path):
    # a point mass whose every step "diverges" (as envs_mjx.base.MjxScene.advance flags it): every
    # episode ends there, and the log counts them apart from the rest and says so each epoch
    from brax.envs.base import Wrapper

    from envs_mjx import registry

    class Diverging(Wrapper):
        def reset(self, rng):
            state = self.env.reset(rng)
            return state.replace(metrics={**state.metrics, "unstable": jax.numpy.zeros(())})

        def step(self, state, action):
            state = self.env.step(state, action)
            one = jax.numpy.ones(())
            return state.replace(done=one, metrics={**state.metrics, "unstable": one})

    said = []
    config = dataclasses.replace(TINY_FLAT, runs_dir=str(tmp_path), run_name="diverging", tensorboard=False)
    runner.run(config, scene=Diverging(registry.make("pointmass")), progress=False, log=said.append)
    log = [json.loads(line) for line in (tmp_path / "diverging" / "log.jsonl").read_text().splitlines()]
    for record in log:
        assert record["unstable_episodes"] == record["episodes"] and min(record["episodes"]) > 0
    assert [line for line in said if "diverged physics state" in line] == [
        f"epoch {e}: {int(sum(r['episodes']))} episode(s) ended on a diverged physics state (trial(s) seed0, seed1)"
        for e, r in enumerate(log, 1)]
