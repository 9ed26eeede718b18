"""experiments/gpu_plan.py: Table 1's missing rows and their sittings' estimated seconds."""

from __future__ import annotations

import json

import pytest

from experiments import gpu_plan


def _row(slug, method, training_s=None, **incomplete):
    if training_s is not None:
        return {"slug": slug, "method": method, "complete": True, "training_s": training_s}
    return {"slug": slug, "method": method, "complete": False, "epochs_done": 0, "epochs": 20, **incomplete}


def _write(results, scene, rows):
    (results / f"{scene}.json").write_text(json.dumps({"rows": rows}))


def test_missing_rows_are_estimated_from_the_same_method_elsewhere_scaled_by_flat_sac(tmp_path):
    carried = {"done": 1, "of": 3, "unit": "seeds", "logs": {"0": [{"seconds": 10.0}, {"seconds": 20.0}]}}
    _write(tmp_path, "ant_random_goal", [_row("composite", "composite", 300.0), _row("no-brnn", "no BRNN", 50.0),
                                         _row("flat", "flat SAC", 200.0)])
    _write(tmp_path, "pusher", [_row("composite", "composite", 180.0), _row("no-brnn", "no BRNN", epochs_done=7),
                                _row("released", "released"), _row("flat", "flat SAC", 100.0),
                                _row("ppo", "PPO", progress=carried), _row("trpo", "TRPO")])
    lines = gpu_plan.plan(tmp_path).splitlines()
    cells = {line.split(" | ")[1]: line.split(" | ")[2:4] for line in lines[2:] if line.startswith("| pusher")}
    overhead = gpu_plan.SITTING_OVERHEAD_S
    # 50 s on Random Goal, where flat SAC took 200 s against 100 s here
    assert cells["no BRNN"] == ["7 of 20 epochs, on the host that trained them only", f"{25 + overhead:.0f}"]
    assert cells["released"] == ["not run", f"{180 + overhead:.0f}"]  # the composite's here stands in
    assert cells["PPO"] == ["1 of 3 seeds (carried)", f"{2 * 30 + overhead:.0f}"]  # two seeds of 30 s left
    assert cells["TRPO"] == ["not run", "—"]  # measured nowhere: no figure
    # Random Goal's file predates methods Table 1 has now: they are listed, not run, and the
    # released variant is estimated by the composite's 300 s there
    arg = {line.split(" | ")[1]: line.split(" | ")[2:4] for line in lines[2:] if line.startswith("| ant_random_goal")}
    assert set(arg) == {m.label for m in gpu_plan.table1.methods("ant_random_goal")
                        if m.slug not in ("composite", "no-brnn", "flat")}
    assert arg["composite, the authors' released variant"] == ["not run", f"{300 + overhead:.0f}"]
    assert lines[-1] == (f"Estimated in all: {25 + 180 + 60 + 300 + 4 * overhead:.0f} s, rows without an estimate "
                         "aside.")


def test_our_ppo_is_estimated_by_trpo_and_brax_ppo_by_its_finished_seeds_elsewhere(tmp_path):
    carried = {"done": 2, "of": 10, "unit": "seeds", "logs": {"0": [{"seconds": 40.0}], "1": [{"seconds": 50.0}]}}
    (tmp_path / "pusher.json").write_text(json.dumps({"seeds": 10, "rows": [
        _row("flat", "flat SAC", 100.0), _row("ppo", "PPO (brax)", progress=carried), _row("trpo", "TRPO", 90.0)]}))
    (tmp_path / "ant_random_goal.json").write_text(json.dumps({"seeds": 10, "rows": [
        _row("flat", "flat SAC", 300.0), _row("trpo", "TRPO", 120.0)]}))
    lines = gpu_plan.plan(tmp_path).splitlines()
    cells = {tuple(line.split(" | ")[0:2]): line.split(" | ")[3] for line in lines[2:] if line.startswith("| ")}
    overhead = gpu_plan.SITTING_OVERHEAD_S
    assert cells[("| pusher", "PPO (composer.ppo)")] == f"{90 + overhead:.0f}"  # TRPO's 90 s there
    assert cells[("| ant_random_goal", "PPO (composer.ppo)")] == f"{120 + overhead:.0f}"
    # 10 seeds of the faster finished seed's 40 s on Pusher, where flat SAC took a third as long
    assert cells[("| ant_random_goal", "PPO (brax)")] == f"{10 * 40 * 3 + overhead:.0f}"


def test_no_result_file_is_refused_in_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        gpu_plan.main(["--results", str(tmp_path)])
    assert exit_.value.code == 2
    assert capsys.readouterr().err == f"error: no Table 1 result file in {tmp_path}\n"


def test_an_unrun_ppo_row_is_estimated_from_the_benches_at_ppos_settings(tmp_path):
    from experiments import brax_ppo

    settings = brax_ppo.run_settings(brax_ppo.PPOConfig())

    def bench(name, epochs, seeds, one_at_a_time_s, ppo=settings):
        (tmp_path / f"bench_ppo_seeds{name}.json").write_text(json.dumps(
            {"ppo": ppo, "epochs": epochs, "seeds": seeds, "one_at_a_time_s": one_at_a_time_s}))

    def cell():
        # (the file says its rows' seeds)
        (tmp_path / "pusher.json").write_text(json.dumps(
            {"seeds": 10, "rows": [_row("flat", "flat SAC", 100.0), _row("ppo", "PPO")]}))
        line = next(x for x in gpu_plan.plan(tmp_path).splitlines() if x.startswith("| pusher | PPO"))
        return line.split(" | ")[3:5]

    overhead = gpu_plan.SITTING_OVERHEAD_S
    # a bench at other settings says nothing of these
    bench("_old", 2, 4, 80.0, ppo={**settings, "unroll_length": 8})
    assert cell() == ["—", "not measured on any scene; no bench_ppo_seeds at PPO's settings |"]
    # one bench: 2 epochs at 22 s a seed, scaled to the row's 20
    bench("", 2, 4, 88.0)
    assert cell()[0] == f"{10 * 220 + overhead:.0f}"
    # two lengths: 22 s at 2 epochs, 26 s at 6 -> 20 s + 1 s per epoch, 40 s a seed of 20
    bench("_6epochs", 6, 2, 52.0)
    assert cell() == [f"{10 * 40 + overhead:.0f}", "10 seeds; benches: 20 s + 1.0 s per epoch a seed, one at a time |"]


def test_the_papers_budget_is_planned_from_table1s_rows_scaled_by_epochs(tmp_path):
    """At the paper's budget a row whose method Table 1 measured on the scene is its seconds
    times the epochs' ratio; a scene without a 3M file yet has every method not run."""
    config = gpu_plan.EXPERIMENTS["pusher"]
    epochs = gpu_plan.table1.paper_budget_epochs(config)
    (tmp_path / "pusher.json").write_text(json.dumps({"seeds": 10, "config": {"train": {"epochs": 20}}, "rows": [
        _row("composite", "composite SAC (ours)", 200.0), _row("flat", "flat SAC", 100.0)]}))
    (tmp_path / "ant_cross_maze.json").write_text(json.dumps({"seeds": 10, "config": {"train": {"epochs": 20}},
                                                              "rows": [_row("trpo", "TRPO", 60.0)]}))
    (tmp_path / "ant_cross_maze_3M.json").write_text(json.dumps({"seeds": 10, "config": {"train": {"epochs": epochs}},
        "rows": [_row("composite", "composite SAC (ours)", 700.0), _row("trpo", "TRPO", epochs_done=20, epochs=epochs)]}))
    lines = gpu_plan.plan(tmp_path, paper_budget=True).splitlines()
    cells = {tuple(line.split(" | ")[0:2]): line.split(" | ")[2:5] for line in lines[2:] if line.startswith("| ")}
    overhead = gpu_plan.SITTING_OVERHEAD_S
    assert cells[("| pusher", "composite SAC (ours)")] == [
        "not run", f"{200 * epochs / 20 + overhead:.0f}", f"its 20-epoch row's 200 s x {epochs}/20 epochs |"]
    assert cells[("| pusher", "flat SAC")][1] == f"{100 * epochs / 20 + overhead:.0f}"
    assert {label for scene, label in cells if scene == "| pusher"} == {
        m.label for m in gpu_plan.table1.methods("pusher")}  # every method: Pusher has no 3M file
    assert cells[("| ant_cross_maze", "TRPO")][:2] == [
        "20 of 58 epochs, on the host that trained them only", f"{60 * epochs / 20 + overhead:.0f}"]
    assert ("| ant_cross_maze", "composite SAC (ours)") not in cells  # measured at 3M
    assert not any(scene in ("| ant_random_goal", "| halfcheetah_hurdle") for scene, _ in cells)  # no file at all


def test_brax_ppo_seeds_left_are_estimated_in_batches_as_their_finished_seeds_trained():
    """Seeds that trained five at once each took a batch's time: five left are one batch, not
    five seeds' worth (Cross Maze, 2026-12-23: 214 s a seed five at a time). Records from before
    seeds_at_once was logged count as one at a time."""
    batch = [{"seconds": 200.0, "seeds_at_once": 5}, {"seconds": 14.0, "seeds_at_once": 5}]
    rows = {"ant_cross_maze": {"ppo": {"slug": "ppo", "complete": False, "progress": {
        "done": 5, "of": 10, "unit": "seeds", "logs": {str(s): batch for s in range(5)}}}}}
    assert gpu_plan.estimate(rows, "ant_cross_maze", "ppo") == (214.0, "5 seeds left, 5 at a time at 214 s a batch")
    rows["ant_cross_maze"]["ppo"]["progress"]["done"] = 4  # six left: two batches
    assert gpu_plan.estimate(rows, "ant_cross_maze", "ppo")[0] == 428.0
    alone = [{k: v for k, v in r.items() if k != "seeds_at_once"} for r in batch]
    rows["ant_cross_maze"]["ppo"]["progress"]["logs"] = {"0": alone}
    assert gpu_plan.estimate(rows, "ant_cross_maze", "ppo") == (6 * 214.0, "6 seeds left at 214 s each, one at a time")


def _write_hiro(results, scene, rows, tag="1m"):
    (results / f"hiro_{scene}_{tag}.json").write_text(json.dumps({"rows": rows, "overrides": ["train.epochs=10"]}))


def test_hiros_sittings_are_planned_from_the_same_method_on_the_other_scenes(tmp_path, capsys):
    labels = {m.slug: m.label for m in gpu_plan.hiro_comparison.methods("ant_push")}
    _write_hiro(tmp_path, "ant_maze", [_row("composite", labels["composite"], 300.0), _row("flat", labels["flat"], 200.0),
                                       _row("flat-low-torque", labels["flat-low-torque"], 150.0),
                                       _row("flat-low-torque", "HIRO, low-torque ant, pretrained", 290.0)])
    # Push: the composite measured (100 s), flat begun, the low-torque sitting's first row done but
    # its pretrained row not: that sitting is not done
    _write_hiro(tmp_path, "ant_push", [_row("composite", labels["composite"], 100.0),
                                       _row("flat", labels["flat"], epochs_done=3, epochs=10),
                                       _row("flat-low-torque", labels["flat-low-torque"], 160.0),
                                       _row("flat-low-torque", "HIRO, low-torque ant, pretrained", epochs_done=12)])
    lines = gpu_plan.hiro_plan(tmp_path, "1m").splitlines()
    table = [line.strip("| ").split(" | ") for line in lines[2:] if line.startswith("| ant_")]
    cells = {(scene, method): rest for scene, method, *rest in table}
    overhead = gpu_plan.SITTING_OVERHEAD_S
    low = f"{labels['flat-low-torque']} (and HIRO, low-torque ant, pretrained)"
    smoothed = labels["composite-smoothed"]
    assert set(cells) == {("ant_push", labels["flat"]), ("ant_push", low),
                          ("ant_fall", labels["composite"]), ("ant_fall", labels["flat"]), ("ant_fall", low),
                          ("ant_maze", smoothed), ("ant_push", smoothed), ("ant_fall", smoothed)}
    # the smoothed composite, measured nowhere yet, costs what the composite does on every scene
    # (Maze's 300 s and Push's 100 s: 200)
    assert {cells[(scene, smoothed)][1] for scene in ("ant_maze", "ant_push", "ant_fall")} == {f"{200 + overhead:.0f}"}
    assert cells[("ant_push", labels["flat"])] == ["3 of 10 epochs, on the host that trained them only",
                                                   f"{200 + overhead:.0f}",
                                                   f"`hiro ant_push flat {200 + overhead:.0f} --tag 1m train.epochs=10`"]
    assert cells[("ant_push", low)][1] == f"{290 + overhead:.0f}"  # Maze's whole run, the pretrained row's seconds
    # Fall (no file yet): the median of Maze's 300 s and Push's 100 s
    assert cells[("ant_fall", labels["composite"])][:2] == ["not run", f"{200 + overhead:.0f}"]
    assert lines[-1].startswith(f"Estimated in all: {200 + 290 + 200 + 200 + 290 + 3 * 200 + 8 * overhead:.0f} s")
    # no file at the tag: one line, exit 2
    with pytest.raises(SystemExit) as exit_info:
        gpu_plan.main(["--results", str(tmp_path), "--hiro", "3m"])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.strip() == f"error: no hiro_<scene>_3m.json in {tmp_path}"


def _bench_row(trainer, scene, setting, rate, overrides=()):
    return {"trainer": trainer, "scene": scene, "num_envs": setting[0], "updates_per_vec_step": setting[1],
            "env_steps_per_s": rate, "overrides": list(overrides)}


def test_the_bench_plan_marks_each_sweep_cell_and_option_and_gives_the_calls_left(tmp_path, monkeypatch):
    (tmp_path / "bench_train.json").write_text(json.dumps({"calls": []}))
    assert "- none waits for a GPU timing" in gpu_plan.bench_plan(tmp_path)  # the options now (none)
    # two options as they waited once (since timed and removed: composer.config.RETIRED)
    monkeypatch.setattr(gpu_plan, "SPEED_OPTIONS", {"fused": "sac.fused_policy_pass=true",
                                                    "flatopt": "sac.flat_optimizer=true"})
    brax, composite, flat = "brax SAC (flat)", "composer SAC (composite)", "composer SAC (flat)"
    calls = [
        # a GPU call with brax at 128 x 1: both of Ant Random Goal's rows count there; the
        # Hurdle's composite at 128 x 32 has no brax row in its call, so it does not count
        {"device": "card A", "started": "day 1", "rows": [
            _bench_row(brax, "brax ant (mjx)", (128, 1), 1000.0),
            _bench_row(composite, "ant_random_goal", (128, 1), 2000.0),
            _bench_row(flat, "ant_random_goal", (128, 1), 3000.0),
            _bench_row(composite, "halfcheetah_hurdle", (128, 32), 500.0)]},
        # a CPU call counts for nothing, its fused row included
        {"device": "CPU: 2 cores", "started": "day 2", "rows": [
            _bench_row(brax, "brax ant (mjx)", (128, 8), 10.0),
            _bench_row("composer SAC (composite, fused)", "ant_random_goal", (128, 8), 20.0,
                       ["sac.fused_policy_pass=true"])]},
        # a later GPU call: the flat optimizer timed (the fused pass only on the CPU above)
        {"device": "card B", "started": "day 3", "rows": [
            _bench_row("composer SAC (composite, flatopt)", "ant_random_goal", (128, 8), 900.0,
                       ["sac.flat_optimizer=true"])]},
    ]
    (tmp_path / "bench_train.json").write_text(json.dumps({"calls": calls}))
    text = gpu_plan.bench_plan(tmp_path)
    lines = text.splitlines()
    first = next(x for x in lines if x.startswith("| 128 × 1 |")).split(" | ")
    assert first[1:3] == ["2.00× (card A, day 1)", "3.00× (card A, day 1)"]
    assert first[3].startswith("— (not asked for)")  # the Hurdle only at Table 1's 128 x 32
    hurdle = next(x for x in lines if x.startswith("| 128 × 32 |")).split(" | ")
    assert hurdle[3] == "**not measured**"  # measured, but with no brax row beside it
    assert "- `sac.fused_policy_pass=true`: **not timed on a GPU**" in lines
    assert "- `sac.flat_optimizer=true`: timed (composer SAC (composite, flatopt), ant_random_goal, 128 × 8, card B, day 3)" in lines
    commands = [x for x in lines if x.startswith("- `experiments/gpu_bench.sh")]
    # one call per setting with a cell left; the untimed option at 128 x 8 beside the plain composite
    assert ("- `experiments/gpu_bench.sh bench --append --trainers brax:ant,composite:ant_random_goal,"
            "flat:ant_random_goal --settings 128x8 --variant fused=sac.fused_policy_pass=true --compile-workers 2 "
            "--time-limit 400`") in commands
    assert ("- `experiments/gpu_bench.sh bench --append --trainers brax:ant,composite:ant_random_goal,"
            "flat:ant_random_goal,composite:halfcheetah_hurdle,flat:halfcheetah_hurdle --settings 128x32 "
            "--compile-workers 2 --time-limit 400`") in commands
    assert not any("--settings 128x1 " in c for c in commands) and len(commands) == 7  # every setting but 128 x 1


def test_the_bench_plan_without_a_bench_file_is_refused_in_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        gpu_plan.main(["--bench", "--results", str(tmp_path)])
    assert exit_.value.code == 2
    assert capsys.readouterr().err == f"error: {tmp_path / 'bench_train.json'} does not exist (make bench writes it)\n"
