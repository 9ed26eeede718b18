"""The scene benchmark's tables: ratios against the brax scene of the same robot, and the
simulated-time ratio where the control steps differ (no timing here: that is `make bench`)."""

from __future__ import annotations

import json

from composer import bench


def _run(n, rate, dt):
    return {"num_envs": n, "env_steps_per_s": rate, "control_dt_s": dt, "first_call_s": 1.0}


def _result():
    facts = {"baseline": bench.BRAX_ANT}
    return {"device": "test card", "num_envs": [1024], "steps": 10, "repeats": 3,
            "versions": {"jax": "j", "mujoco": "m", "brax": "b"},
            "scenes": {bench.BRAX_ANT: {"facts": {}, "runs": [_run(1024, 1e5, 0.05)]},
                       "ant_up (skill, free space)": {"facts": facts, "runs": [_run(1024, 4e5, 0.02)]},
                       "ant_maze_low_torque": {"facts": facts, "runs": [_run(1024, 5e4, 0.05)]}}}


def test_table_gives_both_ratios_only_where_control_steps_differ():
    table = bench._table(_result(), None)
    assert "| ant_up (skill, free space) | 400.0k (4.00×; 1.60× sim time) |" in table
    assert "| ant_maze_low_torque | 50.0k (0.50×) |" in table  # same control step: one ratio
    assert "on test card" in table


def test_write_document_keeps_every_call(tmp_path):
    out = tmp_path / "bench_envs"
    bench.write_document([_result(), _result()], out)
    assert len(bench.calls_of(json.loads(out.with_suffix(".json").read_text()))) == 2
    text = out.with_suffix(".md").read_text()
    assert "# Call 1:" in text and "# Call 2:" in text
    assert not list(tmp_path.glob("*.tmp"))
