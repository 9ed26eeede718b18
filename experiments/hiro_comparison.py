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
"""

from __future__ import annotations

import math
import pathlib
import sys

from composer import config as C
from envs_mjx import registry
from experiments.comparison import (Comparison, Method, add_tag_argument, argument_parser, choose_methods,  # noqa: F401
                                    fallen_line, markdown_rows, refuse_bad_tag, refuse_dropping_rows, rows_of,
                                    saturation_line, use_persistent_compile_cache)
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


def prefix(scene: str, tag: str | None = None) -> str:
    """The stem of the scene's result files (``results/<stem>.json`` ...); a ``--tag``'s
    variant (a shorter budget, other overrides) has its own, ``<stem>_<tag>``."""
    return f"hiro_{scene}" + (f"_{tag}" if tag else "")


def run_prefix(scene: str) -> str:
    """The start of its methods' run folders' names: ``<runs>/<run prefix>-<method>-<hash>``."""
    return f"hiro-{scene}"


def main(argv=None) -> int:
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


if __name__ == "__main__":
    sys.exit(main())
