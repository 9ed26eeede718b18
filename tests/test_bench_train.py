"""The training benchmark's table and files, and the profile's kernel labels (no timing here:
that is `make bench` on the GPU host)."""

from __future__ import annotations

import json

import jax
import pytest

from experiments import bench, profile_update


def _row(trainer, n, u, rate, **extra):
    return {"trainer": trainer, "scene": "s", "num_envs": n, "updates_per_vec_step": u, "batch": 256,
            "env_steps_per_s": rate, "updates_per_s": rate / n * u, **extra}


def _call(rows, **extra):
    return {"device": "test card", "started": "today", "commit": "abc", "versions": {"jax": "j", "brax": "b"},
            "rows": rows, **extra}


def test_ratios_are_against_brax_at_the_same_setting_of_the_same_call():
    call = _call([_row("brax SAC (flat)", 128, 32, 20_000.0), _row("brax SAC (flat)", 4096, 1, 1e6),
                  _row("composer SAC (composite)", 128, 32, 10_000.0, compile_s=30.0, peak_memory_bytes=2**30),
                  _row("composer SAC (composite)", 4096, 1, 3e6), _row("composer SAC (flat)", 1024, 1, 5e5),
                  _row("composer HIRO (flat)", 256, 64, 19_000.0, batch=128)],
                 note="a note")
    text = bench.table(call)
    assert "| composer SAC (composite) | s | 128 | 32 | 256 | 10,000 | 0.50× | 2,500 | 30.0 s | 1.00 GiB |" in text
    assert "| composer SAC (composite) | s | 4,096 | 1 | 256 | 3,000,000 | 3.00× |" in text
    assert "| composer SAC (flat) | s | 1,024 | 1 | 256 | 500,000 | — |" in text  # no brax row at that setting
    assert "| composer HIRO (flat) | s | 256 | 64 | 128 | 19,000 | — |" in text  # HIRO's own batch, said
    assert "test card" in text and text.rstrip().endswith("a note")


def test_write_keeps_every_call_newest_first_and_leaves_no_temporary(tmp_path):
    out = tmp_path / "bench_train"
    calls = [_call([_row("brax SAC (flat)", 16, 2, 1.0)], started="first"),
             _call([_row("brax SAC (flat)", 16, 2, 2.0)], started="second")]
    bench.write(calls, out)
    assert json.loads(out.with_suffix(".json").read_text())["calls"] == calls
    md = out.with_suffix(".md").read_text()
    assert md.index("second") < md.index("first")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench_train.json", "bench_train.md"]


@pytest.mark.parametrize("text", ["128", "128x0", "axb", ""])
def test_bad_settings_are_refused_in_one_line(text):
    with pytest.raises(SystemExit, match="--settings must be comma-separated ENVSxUPDATES"):
        bench._parse_settings(text)


def test_row_names_carry_the_variant_and_the_checkout():
    assert bench.our_label("composite") == "composer SAC (composite)"
    assert bench.our_label("composite", "nocache", "eb1ba61") == "composer SAC (composite, nocache) eb1ba61"


def test_settings_parse():
    assert bench._parse_settings("128x32,4096x1") == [(128, 32), (4096, 1)]


def test_kernels_are_labelled_by_where_and_which_network():
    assert profile_update._scope_of("jit(epoch)/while/body/actor/jvp(composite_network)/dot_general") \
        == "actor/composite_network"
    assert profile_update._scope_of("jit(epoch)/while/body/critic/transpose(jvp(skills))/add") == "critic/skills"
    assert profile_update._scope_of("jit(epoch)/while/body/env_step/mul") == "env_step"
    assert profile_update._scope_of("jit(epoch)/while/body/optimizer/sqrt") == "other/optimizer"
    assert profile_update._scope_of("jit(epoch)/while/body/actor_like/add") == "other"  # whole names only
    hlo = ('%fusion.3 = f32[256,512]{1,0} fusion(%p0, %p1), kind=kCustom, calls=%fused.3, '
           'metadata={op_name="jit(run)/while/body/critic/dot_general" source_file="x.py"}\n'
           '  ROOT %add.1 = f32[8]{0} add(%a, %b), metadata={op_name="jit(run)/act/add"}\n'
           '  %copy.2 = f32[8]{0} copy(%a)\n')
    assert profile_update._op_scopes(hlo) == {"fusion.3": "critic", "add.1": "act"}


def test_hiro_rows_train_hiro_at_its_experiment_settings_with_the_row_sizes():
    config = bench.bench_config("hiro-flat", "ant_maze", 64, 4, 10)
    assert (config.learner, config.policy, config.env) == ("hiro", "flat", "ant_maze")
    assert (config.train.num_envs, config.train.updates_per_step, config.train.steps_per_epoch) == (64, 4, 640)
    assert config.td3.batch_size == 128  # HIRO_ANT's, not the SAC rows' 256
    assert bench.our_label("hiro-composite") == "composer HIRO (composite)"
    sac = bench.bench_config("composite", "ant_random_goal", 64, 4, 10)
    assert (sac.learner, sac.sac.batch_size) == ("sac", bench.BATCH)


@pytest.mark.parametrize("argv, message", [
    (["--trainers", "hiro:ant_maze"], "unknown trainer"),
    (["--compile-workers", "0"], "--compile-workers must be at least 1"),
])
def test_bad_bench_arguments_are_refused_before_anything_runs(argv, message, tmp_path):
    with pytest.raises(SystemExit, match=message):
        bench.main(argv + ["--out", str(tmp_path)])
    assert not list(tmp_path.iterdir())


def test_scene_profile_refuses_an_unknown_scene(tmp_path, capsys):
    from experiments import profile_scene

    with pytest.raises(SystemExit) as exit_info:
        profile_scene.main(["--scenes", "ant_maze,no_such_scene", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "unknown scene(s) no_such_scene; known:" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_scene_profile_box_walls_variant_is_push_as_it_was():
    """``ant_push-box_walls`` times the change to corner spheres against the scene before it:
    the block's box paired with the three inner walls, and the ant's pairs pruned to 15."""
    from envs_mjx import registry
    from experiments import profile_scene

    def block_wall_pairs(model):
        # (MuJoCo may store either geom of a pair first)
        pairs = [sorted((model.geom(int(a)).name, model.geom(int(b)).name)) for a, b in zip(model.pair_geom1, model.pair_geom2)]
        return sorted(tuple(p) for p in pairs if p[0].startswith("block") and p[1].startswith("wall_"))

    now, before = registry.make("ant_push"), profile_scene._with_box_walls("ant_push")
    corners, boxes = block_wall_pairs(now.mj_model), block_wall_pairs(before.mj_model)
    assert len(boxes) == 3 and {g for g, _ in boxes} == {"block"}
    assert len(corners) == 12 and {g for g, _ in corners} == {f"block_corner_{k}" for k in range(4)}
    assert {w for _, w in corners} == {w for _, w in boxes}  # the same three inner walls
    assert now.layout.max_geom_pairs == before.layout.max_geom_pairs + 12 == 27


def test_a_seeds_variant_trains_its_seeds_in_one_program_and_sums_their_rates():
    # tiny flat point-mass rows on the CPU: the program's state carries one row per seed, and the
    # reported env steps/s count every seed's env steps over the same epoch time
    three = bench.prepare_ours("flat", "pointmass", 4, 1, 2, ("train.seeds=3",)).compile()
    assert {x.shape[0] for x in jax.tree.leaves(three.state) if x.ndim} == {3}
    row = bench.time_ours("flat", "pointmass", 4, 1, 2, 1, "seeds3", ("train.seeds=3",), prepared=three)
    assert row["seeds"] == 3
    assert row["env_steps_per_s"] == pytest.approx(3 * 4 * 2 / row["median_epoch_s"])
    assert row["updates_per_s"] == pytest.approx(3 * 2 * 1 / row["median_epoch_s"])


def test_the_time_limit_times_every_row_of_a_compiled_group_and_starts_no_later_group(tmp_path, monkeypatch):
    # the limit passes while the first group of two compiles: both of its rows are still timed
    # (their compile is paid), the third row, which would start a new group, is not
    import time

    class FakePrepared:
        def compile(self):
            time.sleep(0.2)
            return self

    timed = []
    monkeypatch.setattr(bench, "prepare_ours", lambda *a, **k: FakePrepared())
    monkeypatch.setattr(bench, "Prepared", FakePrepared)

    def fake_time_ours(policy, scene, num_envs, updates, *rest, compiled_alongside=1, **kw):
        timed.append((policy, num_envs, compiled_alongside))
        return _row(bench.our_label(policy), num_envs, updates, 1000.0)

    monkeypatch.setattr(bench, "time_ours", fake_time_ours)
    bench.main(["--settings", "16x1,32x1", "--trainers", "composite:ant_random_goal,flat:ant_random_goal",
                "--compile-workers", "2", "--time-limit", "0.1", "--out", str(tmp_path)])
    assert timed == [("composite", 16, 2), ("flat", 16, 2)]
    rows = json.loads((tmp_path / "bench_train.json").read_text())["calls"][-1]["rows"]
    assert [(r["trainer"], r["num_envs"]) for r in rows] == [("composer SAC (composite)", 16),
                                                          ("composer SAC (flat)", 16)]


def test_variants_time_composite_sac_and_both_hiro_rows_but_not_flat_sac(tmp_path, monkeypatch):
    class FakePrepared:
        def compile(self):
            return self

    timed = []
    monkeypatch.setattr(bench, "prepare_ours", lambda *a, **k: FakePrepared())
    monkeypatch.setattr(bench, "Prepared", FakePrepared)

    def fake_time_ours(policy, scene, num_envs, updates, vec_steps, repeats, variant="", overrides=(), *rest, **kw):
        timed.append((policy, variant, tuple(overrides)))
        return _row(bench.our_label(policy, variant), num_envs, updates, 1000.0)

    monkeypatch.setattr(bench, "time_ours", fake_time_ours)
    bench.main(["--settings", "16x1", "--trainers", "composite:ant_random_goal,flat:ant_random_goal,"
                "hiro-composite:ant_maze,hiro-flat:ant_maze", "--variant", "c01=hiro.correction_step_seconds=0.1",
                "--out", str(tmp_path)])
    c01 = ("hiro.correction_step_seconds=0.1",)
    assert timed == [("composite", "", ()), ("composite", "c01", c01), ("flat", "", ()),
                     ("hiro-composite", "", ()), ("hiro-composite", "c01", c01),
                     ("hiro-flat", "", ()), ("hiro-flat", "c01", c01)]
