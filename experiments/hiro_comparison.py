"""The paper's HIRO comparison (its Fig. 4) on one of HIRO's scenes: composite HIRO against
the standard HIRO variants, each over the same seeds, budget and evaluation.

Methods, on Ant Maze / Push / Fall (the experiment's config, ``experiments.configs``, is the
composite's; the others change only what the method changes):

* composite HIRO on the paper's 150-torque ant: the low level is the composite over the
  frozen ant skills (the paper's Algorithm 2);
* HIRO on the 150-torque ant: a flat TD3 low level;
* HIRO on the low-torque ant (HIRO's own, gear 30, 0.1 s per action): flat, and the high
  level still acts every ``hiro.high_level_seconds`` (10 of its steps);
* the same, pretrained: given as many extra env steps as the composite's skills took to
  train (the paper's Appendix C.1: the four ant skills' total, about 1M; its Fig. 4 caption
  says 4M). HIRO has no other task to pretrain on, so this is the low-torque run trained on
  for those extra steps: one run gives both rows (the low-torque row at the budget, the
  pretrained one at budget + extra), and the pretrained curve is drawn shifted left by the
  extra steps;
* not the paper's method, an extra row: composite HIRO whose executed skill weights follow
  the composite's by an exponential average over 1 s (``hiro.weight_time_constant``).

On the point-mass maze (the CPU stand-in) the methods are composite and flat HIRO, and flat
HIRO pretrained by the point-mass skills' steps.

Each method trains in its own run folder, ``runs/hiro-<scene>-<method>-<config hash>``; a
method whose folder is complete is read, not retrained, and an incomplete one is resumed, so
the comparison spans several sittings (``--time-limit``: stop before an epoch that would end past
it, and run the same command again to go on; ``experiments/comparison.py``). The results are rewritten after every method:
``results/hiro_<scene>.json``, ``.md`` and ``_curves.png`` (success and normalized final
distance against env steps, mean and spread over seeds).

    python -m experiments.hiro_comparison --env antpush [--time-limit 540] [section.field=value ...]

``--gather`` trains nothing: it writes ``results/hiro.md`` and ``results/hiro_curves.png``, the
paper's Fig. 4 gathered from the three ant scenes' files (one table and one row of panels per
tag, e.g. ``hiro_<scene>_1m.json``), with each figure's env steps and GPU minutes, and the
issue's targets checked: composite HIRO ahead of every standard HIRO variant, and its success
at or above what HIRO's own paper reports on its low-torque ant after 10M steps.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys

from composer import config as C
from envs_mjx import registry
from experiments.comparison import (Comparison, Method, add_tag_argument, argument_parser, choose_methods,  # noqa: F401
                                    fallen_line, has_final_distance, markdown_rows, mean_band, refuse_bad_tag,
                                    refuse_dropping_rows, rows_of, saturation_line, use_persistent_compile_cache)
from experiments.configs import EXPERIMENTS, SKILLS

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"
RUNS = pathlib.Path("runs")
SHOWN = ("eval_success", "eval_normalized_distance")
HIRO_SCENES = ("ant_maze", "ant_push", "ant_fall", "pointmass_maze")


def methods(scene: str) -> list[Method]:
    if scene == "pointmass_maze":
        return [Method("composite HIRO", "composite", ()),
                Method("HIRO (flat low level)", "flat", ("policy=flat",),
                       pretrained_label="HIRO (flat), pretrained")]
    return [Method("composite HIRO, 150-torque ant", "composite", ()),
            Method("HIRO, 150-torque ant", "flat", ("policy=flat",)),
            Method("HIRO, low-torque ant", "flat-low-torque", ("policy=flat", f"env={scene}_low_torque"),
                   pretrained_label="HIRO, low-torque ant, pretrained"),
            # not the paper's method, an extra row: the composite's weights averaged over ~1 s
            # (results/oracle_weights.md: abrupt skill switches throw the ant)
            Method("composite HIRO, weights smoothed over 1 s", "composite-smoothed",
                   ("hiro.weight_time_constant=1.0",))]


def skill_training_steps(scene: str) -> int:
    """Env steps (per seed) that the composite's skills took to train: every skill of the
    scene's family, each ``epochs * steps_per_epoch`` of its family's skills config."""
    family = registry.skill_family(scene)
    train = SKILLS[family].train
    return len(registry.skill_names(family)) * train.epochs * train.steps_per_epoch


def table(result: dict) -> str:
    lines = [f"# {result['env']}: composite HIRO against standard HIRO", "",
             f"Card: {result['device']}; jax {result['versions']['jax']}, mujoco {result['versions']['mujoco']}; "
             f"{result['seeds']} seed(s) per method in one vmapped program, {result['eval_episodes_per_seed']} "
             f"evaluation episodes per seed at the test goal; budget {result['budget_env_steps']:,} env steps per "
             f"seed after the warm-up; pretrained rows {result['pretrain_env_steps']:,} more "
             f"({result['pretrain_source']}). "
             + (f"Overrides of the experiment's config: `{' '.join(result['overrides'])}`. " if result.get("overrides") else "")
             + f"Commit {result['commit']}. Training s: the epochs' own seconds (the first epoch's include its "
             f"compile; evaluation not included).", ""]
    lines += markdown_rows(result["rows"], SHOWN, result.get("device"))
    # (an ant that has fallen cannot reach the goal: why success is low; and how near bang-bang it acts)
    notes = fallen_line(result["rows"]) + saturation_line(result["rows"])
    return "\n".join(lines + ([""] + notes if notes else [])) + "\n"


ANT_SCENES = tuple(s for s in HIRO_SCENES if s != "pointmass_maze")
# HIRO's own paper, its low-torque ant after 10M env steps (FACTS.md): the success composite
# HIRO on the 150-torque ant is to reach (issue 17's second target)
HIRO_PAPER_SUCCESS = {"ant_maze": 0.99, "ant_push": 0.92, "ant_fall": 0.66}
PAPER_METHODS = ("composite", "flat", "flat-low-torque")  # slugs of the paper's Fig. 4 (with the pretrained row)


def _tagged_files(out: pathlib.Path) -> dict[str, dict[str, dict]]:
    """{tag: {scene: result}} for every ``hiro_<ant scene>[_<tag>].json`` under ``out`` ('' for no tag)."""
    found: dict[str, dict[str, dict]] = {}
    for scene in ANT_SCENES:
        for path in sorted(out.glob(f"{prefix(scene)}*.json")):
            rest = path.stem[len(prefix(scene)):]
            if rest and not rest.startswith("_"):
                continue  # another scene's name that starts with this one's
            found.setdefault(rest[1:], {})[scene] = json.loads(path.read_text())
    return found


def _complete(result: dict) -> list[dict]:
    return [r for r in result["rows"] if has_final_distance(r)]


def _cell(row: dict | None, result: dict) -> str:
    if row is None:
        return "—"
    f = row["final"]
    return (f"{f['eval_normalized_distance']['mean']:.3f} ± {f['eval_normalized_distance']['std']:.3f}; "
            f"success {f['eval_success']['mean']:.3f} ± {f['eval_success']['std']:.3f} "
            f"({row['env_steps_per_seed'] / 1e6:.2f}M steps, {row['training_s'] / 60:.1f} min, "
            f"{row.get('device', result['device'])})")


def _verdicts(scene: str, result: dict) -> str | None:
    """The issue's two targets on one scene, where the composite and every paper baseline are in:
    where the composite stands against each baseline in distance and in success, each said
    apart (a lead "clear" when it exceeds the sum of the two seed spreads)."""
    rows = _complete(result)
    composite = next((r for r in rows if r["slug"] == "composite"), None)
    others = [r for r in rows if r["slug"] in PAPER_METHODS[1:]]
    if composite is None or len(others) < 3:
        return None

    def standing(figure: str, better) -> str:
        mine = composite["final"][figure]
        parts = []
        for r in others:
            theirs = r["final"][figure]
            lead = better(mine["mean"], theirs["mean"])
            word = ("clear" if abs(mine["mean"] - theirs["mean"]) > mine["std"] + theirs["std"] else "within spread")
            if mine["mean"] == theirs["mean"]:
                parts.append(f"level with «{r['method']}» ({theirs['mean']:.3f})")
            else:
                parts.append(f"{'ahead of' if lead else 'behind'} «{r['method']}» ({theirs['mean']:.3f}, {word})")
        return "; ".join(parts)

    d, s = composite["final"]["eval_normalized_distance"], composite["final"]["eval_success"]
    ahead_all = all(d["mean"] < r["final"]["eval_normalized_distance"]["mean"]
                    and s["mean"] > r["final"]["eval_success"]["mean"] for r in others)
    target = HIRO_PAPER_SUCCESS[scene]
    return (f"- {scene} ({composite['env_steps_per_seed']:,} env steps per seed, "
            f"{composite.get('device', result['device'])}): first target {'met' if ahead_all else 'not met'}. "
            f"Distance {d['mean']:.3f}: {standing('eval_normalized_distance', lambda a, b: a < b)}. "
            f"Success {s['mean']:.3f}: {standing('eval_success', lambda a, b: a > b)}. Second target "
            + ("met" if s["mean"] >= target else f"not met: {s['mean']:.3f} against HIRO's paper's {target:.2f}")
            + ".")


def gather(out: pathlib.Path) -> str:
    """``results/hiro.md``: the paper's Fig. 4 on the three ant scenes, one table per tag."""
    lines = ["# HIRO's scenes: composite HIRO against standard HIRO (the paper's Fig. 4)", "",
             "Gathered from `results/hiro_<scene>[_<tag>].json` by `python -m experiments.hiro_comparison "
             "--gather`. Each cell: normalized final distance (lower is better) and success, mean ± std over "
             "seeds, the env steps per seed the figure took (warm-up and a pretrained row's extra steps "
             "included), the GPU minutes its seeds trained for together (the epochs' own seconds, first "
             "compile included, evaluation not) and the card. The paper reports Fig. 4 after 10M steps; HIRO's "
             "own paper success of about 0.99 (Maze), 0.92 (Push) and 0.66 (Fall) on its low-torque ant. "
             "Curves: `results/hiro_curves.png`.", ""]
    for tag, results in sorted(_tagged_files(out).items()):
        overrides = sorted({" ".join(r.get("overrides", [])) for r in results.values()})
        lines += [f"## {'tag ' + tag if tag else 'untagged'} (overrides: {'; '.join(f'`{o}`' for o in overrides if o) or 'none'})",
                  "", "| method | " + " | ".join(ANT_SCENES) + " |", "|---|" + "---|" * len(ANT_SCENES)]
        labels = []
        for scene in ANT_SCENES:
            labels += [r["method"] for r in results.get(scene, {"rows": []})["rows"] if r["method"] not in labels]
        for label in labels:
            cells = []
            for scene in ANT_SCENES:
                result = results.get(scene)
                row = next((r for r in _complete(result) if r["method"] == label), None) if result else None
                cells.append(_cell(row, result) if result else "—")
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        verdicts = [v for scene in ANT_SCENES if scene in results for v in [_verdicts(scene, results[scene])] if v]
        if verdicts:
            lines += ["", "Against the targets (issue 17): first, composite HIRO ahead of every standard HIRO variant "
                      "in both success and normalized final distance; second, its success at or above what HIRO's "
                      "own paper reports on its low-torque ant. A lead is clear when it exceeds the sum of the two "
                      "seed spreads:", ""] + verdicts
        lines.append("")
    return "\n".join(lines)


def gather_curves(out: pathlib.Path, path: pathlib.Path) -> None:
    """``results/hiro_curves.png``: normalized distance against env steps per seed, a panel per
    ant scene and a row of panels per tag, mean ± std over seeds (pretrained rows shifted left
    by their extra steps, as the paper draws them)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    tagged = sorted(_tagged_files(out).items())
    fig, axes = plt.subplots(max(len(tagged), 1), len(ANT_SCENES), figsize=(6 * len(ANT_SCENES), 4 * max(len(tagged), 1)),
                             squeeze=False)
    for (tag, results), panels in zip(tagged, axes):
        for ax, scene in zip(panels, ANT_SCENES):
            result = results.get(scene)
            pretrained = {m.pretrained_label for m in methods(scene) if m.pretrained_label}
            for k, row in enumerate(_complete(result) if result else []):
                shift = result["pretrain_env_steps"] if row["method"] in pretrained else 0
                part = [h for h in row.get("history", []) if h["env_steps"] <= row["env_steps_per_seed"]]
                if not part:
                    continue
                steps = np.array([h["env_steps"] for h in part]) - shift
                mean_band(ax, steps, np.array([h["eval_normalized_distance"] for h in part]), f"C{k % 10}",
                          row["method"])
            if not ax.lines:
                ax.text(0.5, 0.5, "not run", ha="center", va="center", transform=ax.transAxes, color="grey")
            ax.set_title(f"{scene}{', ' + tag if tag else ''}")
            ax.set_xlabel("env steps per seed (pretrained: less its extra steps)")
            ax.set_ylabel("normalized final distance")
            ax.grid(alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
    fig.suptitle("composite HIRO against standard HIRO: mean ± std over seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def prefix(scene: str, tag: str | None = None) -> str:
    """The stem of the scene's result files (``results/<stem>.json`` ...); a ``--tag``'s
    variant (a shorter budget, other overrides) has its own, ``<stem>_<tag>``."""
    return f"hiro_{scene}" + (f"_{tag}" if tag else "")


def run_prefix(scene: str) -> str:
    """The start of its methods' run folders' names: ``<runs>/<run prefix>-<method>-<hash>``."""
    return f"hiro-{scene}"


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if "--gather" in argv:
        return _gather_main([a for a in argv if a != "--gather"])
    parser = argument_parser(__doc__, "ant_push", RESULTS, RUNS)
    parser.add_argument("--pretrain-steps", type=int, default=None,
                        help="extra env steps per seed of the pretrained row (default: the skills' training steps)")
    add_tag_argument(parser, "hiro_<scene>_<NAME>.*")
    parser.add_argument("overrides", nargs="*", help="section.field=value, for every method")
    args = parser.parse_args(argv)
    scene = registry.canonical(args.env)
    refuse_bad_tag(parser, args.tag)
    if scene not in HIRO_SCENES:
        parser.exit(2, f"error: {args.env!r} is not one of HIRO's scenes; known: {', '.join(HIRO_SCENES)} "
                       f"(and antmaze, antpush, antfall)\n")
    every = methods(scene)
    chosen = choose_methods(parser, every, args.methods, scene)
    if args.pretrain_steps is not None and args.pretrain_steps < 0:
        parser.exit(2, f"error: --pretrain-steps must be at least 0, got {args.pretrain_steps}\n")
    try:
        base = C.apply_overrides(EXPERIMENTS[scene], args.overrides)
        configs = [C.validate(C.apply_overrides(base, list(m.overrides))) for m in every]
    except C.ConfigError as err:
        parser.exit(2, f"error: {err}\n")
    stem = prefix(scene, args.tag)
    steps_per_epoch = base.train.steps_per_epoch
    pretrain_steps = skill_training_steps(scene) if args.pretrain_steps is None else args.pretrain_steps
    extra_epochs = math.ceil(pretrain_steps / steps_per_epoch)
    fields = {"env": scene, "seeds": base.train.seeds, "eval_episodes_per_seed": base.train.eval_episodes,
              "budget_env_steps": base.train.epochs * steps_per_epoch,
              "pretrain_env_steps": extra_epochs * steps_per_epoch,
              "pretrain_source": "the skills' training steps" if args.pretrain_steps is None else "--pretrain-steps",
              "overrides": args.overrides, "config": C.to_dict(base)}
    title = scene + (f", {args.tag}: {' '.join(args.overrides) or 'no overrides'}" if args.tag else "")
    comparison = Comparison(prefix=stem, run_prefix=run_prefix(scene), title=title, methods=every,
                            configs=configs, budget_epochs=base.train.epochs, extra_epochs=extra_epochs, shown=SHOWN,
                            describe=table, runs_dir=pathlib.Path(args.runs), out=pathlib.Path(args.out),
                            result_fields=fields, train_only=chosen)
    refuse_dropping_rows(parser, comparison, "give --tag NAME (results to hiro_<scene>_<NAME>.*) or another --out")
    if args.check:
        return 0
    use_persistent_compile_cache()  # a sitting that goes on compiles its run's programs again
    comparison.run_and_print(args.time_limit)
    return 0


def _gather_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="hiro_comparison --gather",
                                     description="writes OUT/hiro.md and OUT/hiro_curves.png from OUT's HIRO files")
    parser.add_argument("--out", default=str(RESULTS))
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    if not _tagged_files(out):
        parser.exit(2, f"error: no HIRO result files (hiro_ant_maze*.json, hiro_ant_push*.json, hiro_ant_fall*.json) in {out}\n")
    write_gathered(out)
    print(f"{out / 'hiro.md'}, {out / 'hiro_curves.png'}")
    return 0


def write_gathered(out: pathlib.Path) -> None:
    """Writes ``hiro.md`` and ``hiro_curves.png`` under ``out``, each whole or not at all."""
    text, picture = gather(out), out / "hiro_curves.tmp.png"
    try:
        gather_curves(out, picture)
    except BaseException:
        picture.unlink(missing_ok=True)  # no half-drawn picture left behind
        raise
    picture.replace(out / "hiro_curves.png")
    tmp = out / "hiro.md.tmp"
    tmp.write_text(text)
    tmp.replace(out / "hiro.md")


if __name__ == "__main__":
    sys.exit(main())
