"""The paper's ablation study (its Fig. 5) on an experiment: the full composite, its three
ablations, the authors' released variant and flat SAC, each over the same seeds and budget.

    python -m experiments.ablations --env pointmass [section.field=value ...]

Writes results/<env>_ablations.json and a markdown table.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
import time

from composer import config as C
from composer import runner
from experiments.reproduce import experiment_args
VARIANTS = {
    "composite (attention, paper)": {},
    "no attention": {"composite.architecture": "no_attention"},
    "no BRNN (MCP-like gate)": {"composite.architecture": "no_brnn"},
    "no attention, no BRNN": {"composite.architecture": "no_attention_no_brnn"},
    "released variant (softmax, sum of sampled actions)": {"composite.variant": "released"},
    "flat SAC": {"policy": "flat"},
}
SHOWN = ("eval_success", "eval_normalized_distance", "eval_return")


def main(argv=None) -> int:
    args, base = experiment_args(argv, __doc__)
    rows = []
    for label, changes in VARIANTS.items():
        config = C.apply_overrides(base, [f"{k}={v}" for k, v in changes.items()])
        config = dataclasses.replace(config, run_name=f"ablation-{args.env}-{len(rows)}-{time.strftime('%H%M%S')}")
        summary = runner.run(config, progress=False)
        summary.pop("final_state")
        rows.append({"variant": label, "overrides": changes, "wall_clock_s": summary["wall_clock_s"],
                     "env_steps_per_seed": summary["env_steps_per_seed"],
                     "final": {k: summary["final"][k] for k in SHOWN if k in summary["final"]}})
        print(json.dumps(rows[-1]), flush=True)
    result = {"env": args.env, "device": runner.device_name(), "versions": runner._versions(),
              "seeds": base.train.seeds, "eval_episodes_per_seed": base.train.eval_episodes,
              "config": C.to_dict(base), "rows": rows}
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{args.env}_ablations.json").write_text(json.dumps(result, indent=2) + "\n")
    lines = [f"# {args.env}: ablations, {base.train.seeds} seeds each, {rows[0]['env_steps_per_seed']:,} env steps "
             f"per seed, {result['device']}", "",
             "| variant | success | normalised final distance | return | wall-clock s |", "|---|---|---|---|---|"]
    for r in rows:
        f = r["final"]
        cell = lambda k: f"{f[k]['mean']:.3f} ± {f[k]['std']:.3f}" if k in f else "-"  # noqa: E731
        lines.append(f"| {r['variant']} | {cell('eval_success')} | {cell('eval_normalized_distance')} | "
                     f"{cell('eval_return')} | {r['wall_clock_s']:.0f} |")
    (out / f"{args.env}_ablations.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
