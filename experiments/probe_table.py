"""One table from the run summaries of a probe: a few variants of one experiment, each trained
by ``composer train --results <dir>/<variant>.json`` (``experiments/gpu_probe.sh`` on the GPU,
or the same command on a CPU). Each row is a variant's final evaluation, mean ± std over its
seeds with the per-seed values, and its env steps, seconds and device; the overrides that
tell the variants apart are read from their configs.

    python -m experiments.probe_table results/cpu/ant_random_goal_probe --commit 9fe28e0 \
        --run paper=runs/table1-ant_random_goal-composite-5f7851f9

writes ``results/cpu/ant_random_goal_probe.md`` beside the folder.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

SHOWN = ("eval_normalized_distance", "eval_success")


def _flat(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def differences(configs: dict[str, dict]) -> dict[str, str]:
    """Per variant, the config fields (section.field=value) in which the variants differ (a
    variant whose config is not here says so; the others are compared among themselves)."""
    flat = {name: _flat(config) for name, config in configs.items() if config}
    keys = sorted({k for f in flat.values() for k in f} - {"run_name", "runs_dir"})
    varying = [k for k in keys if len({json.dumps(f.get(k)) for f in flat.values()}) > 1]
    return {name: ", ".join(f"{k}={json.dumps(flat[name].get(k))}" for k in varying) or "—"
            if name in flat else "(its config is not here)" for name in configs}


def _config(summary: dict) -> dict:
    """The variant's config from its run folder (absent for a GPU probe's: its folder stayed there)."""
    path = pathlib.Path(summary.get("run_dir", "")) / "config.json"
    return json.loads(path.read_text()) if summary.get("run_dir") and path.exists() else {}


def table(folder: pathlib.Path, commit: str | None, runs: dict[str, pathlib.Path] | None = None) -> str:
    """The folder's summaries, and ``runs`` (name: a run folder, its summary.json and config.json)."""
    summaries = {p.stem: json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))}
    for name, run_dir in (runs or {}).items():
        summaries[name] = {**json.loads((run_dir / "summary.json").read_text()), "run_dir": str(run_dir)}
    changed = differences({name: _config(s) for name, s in summaries.items()})
    first = next(iter(summaries.values()))
    lines = [f"# {first['env']}: probe `{folder.name}`", "",
             f"Made from the run summaries in `{folder.name}/` (one per variant)"
             + (f" and the run folders {', '.join(f'`{p.name}` ({n})' for n, p in runs.items())}" if runs else "")
             + " by `python -m experiments.probe_table`"
             + (f"; the code at commit {commit}" if commit else "") + ". Final deterministic evaluation, mean ± std "
             f"over seeds (per seed in brackets).", "",
             "| variant | differs in | " + " | ".join(SHOWN) + " | env steps per seed | seconds | device |",
             "|---|---|" + "---|" * len(SHOWN) + "---|---|---|"]
    for name, s in summaries.items():
        cells = []
        for key in SHOWN:
            f = s["final"].get(key)
            cells.append("—" if f is None else f"{f['mean']:.3f} ± {f['std']:.3f} "
                         f"[{', '.join(f'{v:.2f}' for v in f['per_seed'])}]")
        stopped = " (stopped by its time limit)" if s.get("stopped_by_time_limit") else ""
        lines.append(f"| {name} | {changed[name]} | " + " | ".join(cells)
                     + f" | {s['env_steps_per_seed']:,}{stopped} | {s['wall_clock_s']:.0f} | {s['device']} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder")
    parser.add_argument("--commit", default=None, help="the commit whose code trained the variants")
    parser.add_argument("--run", action="append", default=[], metavar="NAME=RUN_DIR",
                        help="one more variant: a run folder (its summary.json), e.g. a Table 1 run; repeatable")
    args = parser.parse_args(argv)
    folder = pathlib.Path(args.folder)
    if not folder.is_dir() or not any(folder.glob("*.json")):
        parser.exit(2, f"error: {folder} is not a folder of run summaries (<variant>.json from composer train "
                       f"--results)\n")
    runs = {}
    for pair in args.run:
        name, _, path = pair.partition("=")
        if not name or not (pathlib.Path(path) / "summary.json").exists():
            parser.exit(2, f"error: --run {pair!r}: expected NAME=RUN_DIR with RUN_DIR a finished run folder "
                           f"(holding summary.json)\n")
        runs[name] = pathlib.Path(path)
    text = table(folder, args.commit, runs)
    folder.with_suffix(".md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
