"""Command line: ``composer train|skills|scenes``; overrides are ``section.field=value`` words.

    composer train --env pointmass train.seeds=5 sac.learning_rate=1e-3
    composer train --resume runs/pointmass-composite-20261212-101500
    composer skills --env pointmass
    composer skills --env pointmass --evaluate-only    # re-measure the shipped skills
    composer video runs/pointmass-composite-20261212-101500    # its video.gif
    composer report runs/pointmass-composite-20261212-101500   # its report.html
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys

from composer import config as C
from composer.checkpoint import CheckpointError, CheckpointMismatchError
from composer.skills import SkillError
from envs_mjx.registry import UnknownSceneError, canonical, known_scenes, known_skill_families, skill_family


def _experiment(env: str, table: dict, known: list[str], **defaults) -> C.Config:
    """The tuned config for ``env`` (or the scene it is another name for: ``antpush`` is
    ``ant_push``), or the paper's defaults for a scene that has none yet."""
    env = canonical(env)
    if env in table:
        return table[env]
    if env in known:
        return C.Config(env=env, **defaults)
    raise UnknownSceneError(f"unknown ENV {env!r}; known: {', '.join(sorted(known))}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="composer", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    train = sub.add_parser("train", help="train a policy on a scene (composite SAC by default)")
    train.add_argument("--env", default="pointmass")
    train.add_argument("--resume", help="a run folder to continue from its last checkpoint")
    train.add_argument("--overwrite", action="store_true", help="replace an existing run folder of the same name")
    train.add_argument("--no-progress", action="store_true")
    train.add_argument("--results", help="also write the summary (without the state) to this JSON file")
    train.add_argument("--time-limit", type=float, metavar="SECONDS",
                       help="checkpoint and stop before an epoch that would end past this many seconds of "
                            "training (one as long as the quickest so far); continue later with --resume "
                            "(for runs longer than one sitting)")
    train.add_argument("overrides", nargs="*", help="section.field=value")
    skills = sub.add_parser("skills", help="train and save a scene's skills")
    skills.add_argument("--env", default="pointmass")
    skills.add_argument("--out", help="root folder for skill files (default: the shipped ones)")
    skills.add_argument("--only", nargs="*", help="train only these skills")
    skills.add_argument("--results", default="results", help="folder of skills.json and skills.md")
    skills.add_argument("--time-limit", type=float, help="stop training before an epoch that would end past this many s")
    skills.add_argument("--evaluate-only", action="store_true",
                        help="evaluate the shipped skills afresh and record them in skills.json, without training")
    skills.add_argument("overrides", nargs="*")
    sub.add_parser("scenes", help="list the scenes")
    from composer import render, report

    report.add_arguments(sub.add_parser("report", help="write a run folder's HTML page (report.html)"))
    render.add_arguments(sub.add_parser("video", help="write a run's evaluation video (RUN/video.gif)"))
    attention = sub.add_parser("attention", help="draw a composite run's attention picture from its newest checkpoint")
    attention.add_argument("run", help="a run folder (with config.json and checkpoints)")
    attention.add_argument("--out", help="where to write the picture (default: RUN/attention.png)")
    args = parser.parse_args(argv)

    try:
        limit = getattr(args, "time_limit", None)
        if limit is not None and not (math.isfinite(limit) and limit > 0):
            raise C.ConfigError(f"--time-limit must be a positive number of seconds, got {limit}")
        if args.command == "report":
            return report.command(args)
        if args.command == "video":
            return render.command(args)
        if args.command == "attention":
            from composer import runner

            print(runner.draw_attention(args.run, args.out))
            return 0
        if args.command == "scenes":
            for name in known_scenes():
                print(f"{name:28s} skills: {skill_family(name)}")
            return 0
        from experiments import configs  # the paper's experiments; imported late, it is data

        if args.command == "train":
            from composer import runner

            if args.resume:  # the run folder's own config, with the overrides applied
                summary = runner.run(None, resume=args.resume, overrides=tuple(args.overrides),
                                     progress=not args.no_progress, time_limit_s=args.time_limit)
            else:
                base = _experiment(args.env, configs.EXPERIMENTS, known_scenes())
                config = C.validate(C.apply_overrides(base, args.overrides))
                summary = runner.run(config, overwrite=args.overwrite, progress=not args.no_progress,
                                     time_limit_s=args.time_limit)
            summary.pop("final_state")
            print(json.dumps({k: v for k, v in summary.items() if k != "versions"}, indent=2))
            if args.results:
                with open(args.results, "w") as f:
                    json.dump(summary, f, indent=2)
            return 0
        if args.command == "skills":
            base = _experiment(args.env, configs.SKILLS, known_skill_families(), policy="flat")
            config = C.validate(C.apply_overrides(base, args.overrides))
            from composer import skill_training

            if args.evaluate_only:
                for m in skill_training.record_shipped(skill_family(args.env), args.results):
                    print(m["name"], json.dumps(m["evaluation"]["checks"]))
                return 0
            skill_training.train_skills(args.env, dataclasses.replace(config, env=args.env), names=args.only,
                                        out_dir=args.out, results=args.results, time_limit_s=args.time_limit)
            return 0
    except (C.ConfigError, UnknownSceneError, SkillError, FileExistsError, FileNotFoundError, CheckpointError,
            CheckpointMismatchError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except RuntimeError as err:  # non-finite losses
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
