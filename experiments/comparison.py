"""What the paper's comparisons share (Table 1's ``experiments/table1.py``, the HIRO
comparison's ``experiments/hiro_comparison.py``): methods trained over the same seeds,
budget and evaluation, each in its own run folder, across as many sittings as it takes.

A method's folder is ``<runs>/<run prefix>-<method>-<config hash>``; its ``log.jsonl`` holds
one record per epoch (``env_steps`` per seed, ``seconds``, and every ``eval_*`` figure as a
per-seed list, as ``composer.runner`` writes it). A method whose log reaches its epochs is
read, not retrained; one that does not is resumed. A sitting with ``time_limit_s`` stops
before an epoch that would end past it (``composer.time_limit``; it trains at least one), and
starts a method only once the one before it finished with time left for a first epoch as long
as that one's (compile included), so running the same command again goes on. Results are
rewritten after every method.

A method is trained by ``composer.runner`` (SAC, TD3, HIRO: ``train_in_runner``) or by its own
``train(config, run_dir, epochs, time_limit_s) -> finished`` that writes the same log (brax's
PPO, TRPO: ``experiments/table1.py``). A run folder does not outlive its GPU host, so a method
trained in pieces that finish on their own (brax PPO's seeds) carries the finished ones in its
incomplete row (``Method.progress``), and a sitting elsewhere puts them back (``restore``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time
from typing import Callable, Sequence

import jax
import numpy as np

from composer import config as C
from composer import runlog, runner


@dataclasses.dataclass(frozen=True)
class Method:
    label: str
    slug: str
    overrides: tuple[str, ...]
    # the label of a second row read from the same run ``extra_epochs`` further on (HIRO's pretrained rows)
    pretrained_label: str | None = None
    # None: composer.runner trains it; else ``train(config, run_dir, epochs, time_limit_s) -> finished``
    train: Callable | None = None
    # what else decides the method's run (its own trainer's settings): hashed into its folder's name
    settings: dict | None = None
    # A method whose run is made of pieces that finish on their own (brax PPO's seeds) can carry
    # the finished ones in its incomplete row, so a sitting on another machine (GPU hosts do not
    # outlive a session) goes on from them: ``progress(run_dir)`` -> {"done", "of", "unit", ...}
    # or None, and ``restore(run_dir, progress)`` puts the pieces back where they are missing.
    progress: Callable | None = None
    restore: Callable | None = None


# Fields added after rows were measured, each with the value that keeps the behaviour from
# before it: left out of the hash while at that value, so the runs of those rows keep their names.
ADDED_LATER = {("hiro", "goal_target_noise"): None, ("hiro", "goal_target_noise_clip"): None,
               ("hiro", "weight_time_constant"): None, ("hiro", "correction_step_seconds"): None}
# Fields removed (composer.config.RETIRED) that the rows measured while they existed hashed, at
# the value all those rows had: put back before hashing, so those runs keep their names too.
# (sac.flat_optimizer, also removed, was in ADDED_LATER: left out of every hash at its False.)
REMOVED_SINCE = {("sac", "fused_policy_pass"): False}


def config_hash(config: C.Config, settings: dict | None = None, *, before_scene: bool = False) -> str:
    """8 hex digits of the config (and ``settings``) without its name and epochs: more epochs
    continue a run. ``before_scene``: the hash as it was before the config had a ``scene``
    section (22c6d1f), for a config that leaves the section unset (the same task then)."""
    described = C.to_dict(dataclasses.replace(config, run_name=None,
                                              train=dataclasses.replace(config.train, epochs=0)))
    for (section, field), off in ADDED_LATER.items():
        if described[section][field] == off and type(described[section][field]) is type(off):
            del described[section][field]
    for (section, field), value in REMOVED_SINCE.items():
        described[section][field] = value
    if before_scene:
        del described["scene"]
    if settings:
        described = {"config": described, "settings": settings}
    return hashlib.sha256(json.dumps(described, sort_keys=True).encode()).hexdigest()[:8]


def history(run_dir: pathlib.Path) -> list[dict]:
    """The method's per-epoch records: the whole lines of its ``log.jsonl`` (composer.runlog)."""
    return runlog.read(run_dir / "log.jsonl")[0]


def train_in_runner(config: C.Config, run_dir: pathlib.Path, epochs: int, time_limit_s: float | None,
                    log=print) -> bool:
    """Trains (or resumes) ``run_dir`` with ``composer.runner`` up to ``epochs``; True when it got there."""
    done = len(history(run_dir))
    if done >= epochs:
        return True
    if (run_dir / "config.json").exists():
        log(f"{run_dir}: resuming at epoch {done} of {epochs}")
        summary = runner.run(None, resume=str(run_dir), overrides=(f"train.epochs={epochs}",), progress=False,
                             time_limit_s=time_limit_s)
    else:
        log(f"{run_dir}: starting, {epochs} epochs")
        config = dataclasses.replace(config, runs_dir=str(run_dir.parent), run_name=run_dir.name,
                                     train=dataclasses.replace(config.train, epochs=epochs))
        summary = runner.run(config, progress=False, time_limit_s=time_limit_s)
    return not summary["stopped_by_time_limit"]


# Figures a row keeps beside the shown ones where its scene has them (and per goal, where the
# scene has a set of goals): the share of evaluation episodes that end with the ant fallen
# (the ant goal tasks go on after a fall), which says why episodes failed, and the share of
# action components at their bound (how near bang-bang the policy acts).
DIAGNOSTICS = ("eval_fallen", "eval_action_saturation")


def kept_in_final(figure: str, shown: Sequence[str]) -> bool:
    """Whether a row's final figures keep ``figure``: the shown ones, the diagnostics and the
    per-goal ones (a fixed-goal scene's table)."""
    return figure in shown or figure in DIAGNOSTICS or figure.startswith("eval_goal")


def rows_of(method: Method, records: list[dict], budget_epochs: int, extra_epochs: int,
            shown: Sequence[str]) -> list[dict]:
    """The method's row at the budget (and its pretrained row ``extra_epochs`` on), or what is missing."""
    rows = []
    for label, epoch in ((method.label, budget_epochs),
                         (method.pretrained_label, budget_epochs + extra_epochs)):
        if label is None:
            continue
        if len(records) >= epoch:
            record = records[epoch - 1]
            rows.append({"method": label, "slug": method.slug, "env_steps_per_seed": record["env_steps"],
                         "training_s": float(sum(h["seconds"] for h in records[:epoch])),
                         "final": {k: v for k, v in runner.seed_figures(record).items() if kept_in_final(k, shown)},
                         "complete": True})
        else:
            rows.append({"method": label, "slug": method.slug, "complete": False, "epochs_done": len(records),
                         "epochs": epoch})
    return rows


def curves(runs: list[tuple[Method, list[dict], int]], extra_steps: int, path: pathlib.Path, title: str,
           shown: Sequence[str]) -> None:
    """Each shown metric against env steps per seed, mean ± std over seeds, one line per row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(shown), figsize=(6 * len(shown), 4), squeeze=False)
    color = 0
    for method, records, budget_epochs in runs:
        if not records:
            continue
        series = [(method.label, records[:budget_epochs], 0)]
        if method.pretrained_label and len(records) > budget_epochs:
            series.append((method.pretrained_label, records, extra_steps))
        for label, part, shift in series:
            steps = np.array([h["env_steps"] for h in part]) - shift
            for ax, key in zip(axes[0], shown):
                if key not in part[0]:
                    continue
                values = np.array([h[key] for h in part])  # (epochs, seeds)
                mean_band(ax, steps, values, f"C{color % 10}", f"{label} ({values.shape[1]} seeds)")
            color += 1
    for ax, key in zip(axes[0], shown):
        ax.set_xlabel("env steps per seed" + (" (pretrained: less its extra steps)" if extra_steps else ""))
        ax.set_ylabel(key)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"{title}: mean ± std over seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def has_final_distance(row: dict) -> bool:
    """Whether a result row is complete with a normalized final distance."""
    return bool(row["complete"]) and "eval_normalized_distance" in row["final"]


def mean_band(ax, steps, values, color: str, label: str) -> None:
    """One line of the mean over seeds of ``values`` (epochs, seeds) and its ± std band."""
    mean, std = values.mean(axis=1), values.std(axis=1)
    ax.plot(steps, mean, color=color, label=label)
    ax.fill_between(steps, mean - std, mean + std, color=color, alpha=0.2)


def measured_elsewhere(row: dict, device: str | None = None) -> bool:
    """Whether a row was not (only) measured in this sitting, on ``device``: kept from an
    earlier result file, or joined from seeds trained on other cards (its table names them)."""
    return bool(row.get("carried")) or (device is not None and row.get("device", device) != device)


def markdown_rows(rows: list[dict], shown: Sequence[str], device: str | None = None) -> list[str]:
    """A table's header and one line per row: each shown metric as mean ± std over seeds.
    A row ``measured_elsewhere`` than this sitting's ``device`` names its card and commit."""
    names = {"eval_success": "success", "eval_normalized_distance": "normalized final distance",
             "eval_return": "return"}
    lines = ["| method | " + " | ".join(names.get(k, k) for k in shown) + " | env steps per seed | training s |",
             "|---|" + "---|" * (len(shown) + 2)]
    for r in rows:
        if not r["complete"]:
            p = r.get("progress")
            done = f"{p['done']} of {p['of']} {p['unit']}" if p else f"{r['epochs_done']} of {r['epochs']} epochs"
            lines.append(f"| {r['method']} | not yet run ({done}) |" + " |" * (len(shown) + 1))
            continue
        cells = [f"{r['final'][k]['mean']:.3f} ± {r['final'][k]['std']:.3f}" if k in r["final"] else "—" for k in shown]
        where = f" ({r['device']}, commit {r['commit']})" if measured_elsewhere(r, device) else ""
        lines.append(f"| {r['method']}{where} | " + " | ".join(cells) + f" | {r['env_steps_per_seed']:,} | "
                     f"{r['training_s']:.0f} |")
    return lines


def fallen_line(rows: list[dict]) -> list[str]:
    """Where rows carry ``eval_fallen``: one line of each row's share of evaluation episodes
    that ended with the ant fallen, mean ± std over seeds."""
    return _figure_line(rows, "eval_fallen", "Evaluation episodes that ended with the ant fallen (it cannot reach "
                                             "the goal then)")


def saturation_line(rows: list[dict]) -> list[str]:
    """Where rows carry ``eval_action_saturation``: one line of each row's share of evaluation
    action components at their bound, mean ± std over seeds."""
    return _figure_line(rows, "eval_action_saturation", "Evaluation action components at their bound (|a| > 0.99: "
                                                        "how near bang-bang the policy acts)")


def _figure_line(rows: list[dict], figure: str, sentence: str) -> list[str]:
    measured = [r for r in rows if r["complete"] and figure in r["final"]]
    if not measured:
        return []
    parts = [f"{r['method']} {r['final'][figure]['mean']:.2f} ± {r['final'][figure]['std']:.2f}" for r in measured]
    return [f"{sentence}: " + "; ".join(parts) + "."]


def goal_rows(rows: list[dict], goals: Sequence[Sequence[float]]) -> list[str]:
    """Where a scene has a fixed set of goals (``env.goals``) and the rows carry their figures
    (``eval_goal<i>_*``, from runs since they were recorded): a table of each goal's success
    and normalized final distance, mean ± std over seeds, with its share of the episodes."""
    measured = [r for r in rows if r["complete"] and "eval_goal0_fraction" in r["final"]]
    if not goals or not measured:
        return []
    fmt = lambda f: f"{f['mean']:.2f} ± {f['std']:.2f}"  # noqa: E731
    lines = ["| method | " + " | ".join(f"goal ({', '.join(f'{x:g}' for x in g)})" for g in goals) + " |",
             "|---|" + "---|" * len(goals)]
    for r in measured:
        cells = []
        for i in range(len(goals)):
            f = r["final"]
            fallen = f", {fmt(f[f'eval_goal{i}_fallen'])} fallen" if f"eval_goal{i}_fallen" in f else ""
            cells.append(f"{fmt(f[f'eval_goal{i}_success'])} success, {fmt(f[f'eval_goal{i}_normalized_distance'])} "
                         f"distance{fallen} ({f[f'eval_goal{i}_fraction']['mean']:.0%} of episodes)"
                         if f"eval_goal{i}_success" in f else "—")
        lines.append(f"| {r['method']} | " + " | ".join(cells) + " |")
    return lines


def commit() -> str:
    """The checkout's short commit, "?" outside a git checkout, with "+changes" when tracked
    files other than results/ differ from it (the figures then come from code no commit holds)
    and then the files' own id, "+changes (tree 1a2b3c4)" (``tree_id``): a device machine's
    copy of the working tree keeps the git of its session's first commit, so there every
    figure says "+changes", and ``python -m experiments.which_commit 1a2b3c4`` names the
    commit that holds the same files."""
    code = pathlib.Path(__file__).resolve().parent.parent  # this code's checkout, wherever it runs from
    out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=code)
    if not out.stdout.strip():
        return "?"
    changed = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!results"],
                             capture_output=True, text=True, cwd=code)
    if not changed.stdout.strip():
        return out.stdout.strip()
    tree = tree_id(code)
    return out.stdout.strip() + "+changes" + (f" (tree {tree})" if tree else "")


def tree_id(repo: pathlib.Path) -> str | None:
    """The short git tree id of the checkout's files as they are, results/ left out: every file
    git does not ignore (untracked ones too: they travel to a device machine as well), hashed
    through an index of its own, so the checkout's index and HEAD stay as they were. None
    where git cannot say."""
    with tempfile.TemporaryDirectory() as scratch:
        env = {**os.environ, "GIT_INDEX_FILE": str(pathlib.Path(scratch) / "index")}
        # Everything, then results/ and the wheels and GL packages a device call carries taken
        # out again (ignored here, but a copy's git may not know it: they are never the
        # project's files). Not excluded by pathspecs: git refuses a pathspec naming an
        # ignored path, so where .whl is ignored, `:!.whl` failed the add.
        added = subprocess.run(["git", "add", "-A", "--", "."], capture_output=True, cwd=repo, env=env)
        removed = subprocess.run(["git", "rm", "-r", "-q", "--cached", "--ignore-unmatch", "--", "results", ".whl", ".gl"],
                                 capture_output=True, cwd=repo, env=env)
        tree = subprocess.run(["git", "write-tree"], capture_output=True, text=True, cwd=repo, env=env)
    ok = added.returncode == 0 and removed.returncode == 0 and tree.returncode == 0
    return tree.stdout.strip()[:7] if ok and tree.stdout.strip() else None


def commit_tree_id(repo: pathlib.Path, rev: str) -> str:
    """``tree_id`` of commit ``rev``'s files: its tree with the top-level results/ left out."""
    listing = subprocess.run(["git", "ls-tree", rev], capture_output=True, text=True, cwd=repo, check=True).stdout
    kept = "".join(line + "\n" for line in listing.splitlines() if line.split("\t", 1)[1] != "results")
    tree = subprocess.run(["git", "mktree"], input=kept, capture_output=True, text=True, cwd=repo, check=True)
    return tree.stdout.strip()[:7]


@dataclasses.dataclass
class Comparison:
    """One comparison: ``methods[i]`` trains ``configs[i]`` for ``epochs_of(method)`` epochs."""

    prefix: str  # the result files': <out>/<prefix>.json, .md and _curves.png
    run_prefix: str  # the run folders': <runs>/<run_prefix>-<method slug>-<config hash>
    title: str
    methods: list[Method]
    configs: list[C.Config]
    budget_epochs: int
    extra_epochs: int
    shown: Sequence[str]
    describe: Callable[[dict], str]  # the result's markdown
    runs_dir: pathlib.Path
    out: pathlib.Path
    result_fields: dict  # written into the result beside its rows
    # the slugs this sitting trains (``--methods``; None: all). The result files list every
    # method all the same, so a sitting for some methods keeps the others' rows.
    train_only: frozenset[str] | None = None

    @property
    def result_path(self) -> pathlib.Path:
        """The result file's JSON, ``<out>/<prefix>.json`` (its .md and _curves.png beside it)."""
        return self.out / f"{self.prefix}.json"

    def epochs_of(self, method: Method) -> int:
        return self.budget_epochs + (self.extra_epochs if method.pretrained_label else 0)

    def run_name(self, method: Method, config: C.Config, before_scene: bool = False) -> str:
        """``<run prefix>-<method slug>-<config hash>`` (``before_scene``: config_hash's)."""
        return f"{self.run_prefix}-{method.slug}-{config_hash(config, method.settings, before_scene=before_scene)}"

    def run_dir(self, method: Method, config: C.Config) -> pathlib.Path:
        return self.runs_dir / self.run_name(method, config)

    def kept_name(self, method: Method, config: C.Config, kept: dict) -> str:
        """The name under which an earlier result file keeps this method's run: its folder's, or,
        for a task the ``scene`` section leaves as it was, the folder's name from before the section
        existed (rows measured then are the same runs); the folder's name when none is kept."""
        name = self.run_name(method, config)
        if name not in kept and not C.scene_params(config):
            before = self.run_name(method, config, before_scene=True)
            if before in kept:
                return before
        return name

    def rows_left_out(self) -> list[dict]:
        """The rows of the result file already in ``out`` that ``write`` would not keep: the
        complete ones, and the unfinished ones carrying finished seeds (``progress``), of a run
        none of this comparison's methods names."""
        result = _read_result(self.result_path)
        return self._left_out(result, _index_previous(result)[0])

    def _left_out(self, result: dict | None, previous: dict) -> list[dict]:
        """``rows_left_out`` of a result file's content, read and indexed (``_index_previous``) once."""
        named = {self.kept_name(m, c, previous) for m, c in zip(self.methods, self.configs)}
        return [r for r in (result or {}).get("rows", [])
                if (r.get("complete") or r.get("progress")) and r.get("run") not in named]

    def run(self, time_limit_s: float | None) -> tuple[dict, bool]:
        """Trains what is left, within ``time_limit_s``; returns the result and whether all finished."""
        started = time.time()
        self.out.mkdir(parents=True, exist_ok=True)
        finished, trained_any = True, False
        result = {}
        # methods measured in an earlier sitting elsewhere: their rows are kept (write), not retrained
        kept, partial = _previous(self.result_path)
        # the first epoch (compile included) of the method this sitting trained last: a method is
        # started only with that much time left, as its own first epoch always runs
        first_epoch_s = 0.0
        for method, config in zip(self.methods, self.configs):
            if self.train_only is not None and method.slug not in self.train_only:
                continue
            run_dir, name = self.run_dir(method, config), self.kept_name(method, config, kept)
            if name in kept and not run_dir.exists() and _covers(kept[name], self.epochs_of(method), config):
                continue
            if method.restore and name in partial:
                method.restore(run_dir, partial[name])
            epochs = self.epochs_of(method)
            left = None if time_limit_s is None else max(time_limit_s - (time.time() - started), 0.0)
            # as the runner's limit: a sitting trains at least one epoch, then stops before the limit
            if finished and (left is None or not trained_any or (left > 0 and left >= first_epoch_s)):
                before = len(history(run_dir))
                trained_any |= before < epochs
                train = method.train or train_in_runner
                finished = train(config, run_dir, epochs, left)
                runner.release_compiled_programs()
                after = history(run_dir)
                if len(after) > before:
                    first_epoch_s = float(after[before].get("seconds", 0.0))
            else:
                finished = False
            result = self.write()
        return result or self.write(), finished

    def write(self) -> dict:
        """The result files from every method's run folder as it stands (a method not yet
        trained, or partly, is a row saying how far it got). A complete row of the result file
        already in ``out`` whose run folder is not here with as many epochs (it was trained on
        another machine: GPU hosts do not outlive a session) is kept, with its own device and
        commit, from the per-epoch figures every complete row carries (a row written before rows
        carried them is kept as it stands, without its curve)."""
        path = self.result_path
        before = _read_result(path)
        previous, partial = _index_previous(before)
        device, code = runner.device_name(), commit()
        done, rows = [], []
        finals = {self.budget_epochs, self.budget_epochs + self.extra_epochs}  # (the rows' final epochs)
        for m, c in zip(self.methods, self.configs):
            name = self.kept_name(m, c, previous)
            records, origin = history(self.run_dir(m, c)), None
            if (name in previous and not previous[name]["history"] and len(records) < self.epochs_of(m)
                    and _covers(previous[name], self.epochs_of(m), c)):
                done.append((m, [], self.budget_epochs))
                rows += [{**row, "carried": True} for row in previous[name]["rows"]]
                continue
            if name in previous and len(previous[name]["history"]) > len(records):
                origin = previous[name]
                records = origin["history"]
            done.append((m, records, self.budget_epochs))
            for row in rows_of(m, records, self.budget_epochs, self.extra_epochs, self.shown):
                if row["complete"]:
                    # (a run joined from pieces trained on several machines, at several commits,
                    # names their cards and commits where its log does)
                    measured_on, measured_at = records[-1].get("device") or device, records[-1].get("commit") or code
                    row.update(run=name, device=origin["device"] if origin else measured_on,
                               commit=origin["commit"] if origin else measured_at, carried=origin is not None,
                               history=[_figures_of(r, self.shown, final=i + 1 in finals)
                                        for i, r in enumerate(records[:self.epochs_of(m)])])
                elif m.progress:
                    here, before = m.progress(self.run_dir(m, c)), partial.get(name)
                    best = max((p for p in (here, before) if p), key=lambda p: p["done"], default=None)
                    if best:
                        row.update(run=name, progress=best)
                rows.append(row)
        result = {"device": device, "versions": runner._versions(), "commit": code,
                  **self.result_fields, "rows": rows}
        # a measured row must not vanish unnoticed (the comparisons' mains refuse a sitting that
        # would drop one before it trains; tests/test_table1.py holds the committed files' rows to
        # the current names, which a field added to the config changes)
        for row in self._left_out(before, previous):
            why = (f"no method here has its run's config ({row['run']})" if row.get("run")
                   else "it predates rows naming their run")
            print(f"warning: {path}: the measured row {row['method']!r} is not kept: {why}", file=sys.stderr)
        path.write_text(json.dumps(result, indent=2) + "\n")
        (self.out / f"{self.prefix}.md").write_text(self.describe(result))
        curves(done, self.extra_epochs * self.configs[0].train.steps_per_epoch,
               self.out / f"{self.prefix}_curves.png", self.title, self.shown)
        return result

    def render(self) -> dict:
        """The result's markdown and curves again from its JSON as it stands (no run folder read,
        its card and commit untouched): after its rows were edited, or how they are shown changed."""
        result = json.loads(self.result_path.read_text())
        (self.out / f"{self.prefix}.md").write_text(self.describe(result))
        done = []
        for m in self.methods:
            row = next((r for r in result["rows"] if r["slug"] == m.slug and r.get("history")), None)
            done.append((m, row["history"] if row else [], self.budget_epochs))
        curves(done, self.extra_epochs * self.configs[0].train.steps_per_epoch,
               self.out / f"{self.prefix}_curves.png", self.title, self.shown)
        return result

    def run_and_print(self, time_limit_s: float | None) -> dict:
        """``run``, then the result's table on stdout and, when the time limit stopped it, how to go on."""
        result, finished = self.run(time_limit_s)
        print(self.describe(result))
        if not finished:
            print("stopped by the time limit: run the same command again to go on")
        return result


def use_persistent_compile_cache() -> None:
    """A sitting's programs go into jax's persistent cache (unless the caller set one), every
    one however quick to compile. brax builds PPO's programs afresh for each seed: of the 110
    a brax PPO seed compiled (Pusher, CPU probe), all but 5 compiled under jax's default
    threshold of 1 s and were compiled again for every seed (at threshold 0 a second seed
    found all 109 it missed in the cache). A run continued in a later sitting on the same
    host compiles the same programs again: HIRO's composite on Ant Push spent 95 s on its
    first epoch against 27 s on each later one, and 118 s on the first epoch of the sitting
    that went on (H200, 4cd10c8)."""
    if jax.config.jax_compilation_cache_dir is None:
        jax.config.update("jax_compilation_cache_dir", str(pathlib.Path.home() / ".cache" / "composer" / "jax"))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def _figures_of(record: dict, shown: Sequence[str], final: bool = False) -> dict:
    """What a result keeps of an epoch record: enough to redraw its curves and, at a row's
    ``final`` epoch, to rebuild its row whole (its diagnostics and per-goal figures too), so a
    row carried into a later sitting's file keeps every figure it was measured with."""
    return {"env_steps": record["env_steps"], "seconds": record["seconds"],
            **{k: v for k, v in record.items() if (kept_in_final(k, shown) if final else k in shown)}}


def _covers(kept: dict, epochs: int, config: C.Config) -> bool:
    """Whether a kept run reached ``epochs`` (a sitting may ask for more epochs of the same run:
    those train here, from the start, as its checkpoint stayed on the other machine)."""
    if kept["history"]:
        return len(kept["history"]) >= epochs
    return all(row["env_steps_per_seed"] >= epochs * config.train.steps_per_epoch for row in kept["rows"])


def _read_result(path: pathlib.Path) -> dict | None:
    """An existing result file's JSON; None where there is none or it is not a JSON object
    (not a result file: nothing measured in it to keep)."""
    try:
        result = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return result if isinstance(result, dict) else None


def _previous(path: pathlib.Path) -> tuple[dict, dict]:
    """From an existing result file, read once: ``_index_previous`` of it."""
    return _index_previous(_read_result(path))


def _index_previous(result: dict | None) -> tuple[dict, dict]:
    """Of a result file's content: run folder name -> {history, device, commit, rows} of its
    complete rows, and run folder name -> the ``progress`` its incomplete rows carry."""
    runs, progress = {}, {}
    if result is None:
        return runs, progress
    for row in result.get("rows", []):
        if row.get("complete") and row.get("run"):
            row = {"device": result.get("device"), "commit": result.get("commit"), **row}
            kept = runs.setdefault(row["run"], {"history": row.get("history", []), "device": row["device"],
                                                "commit": row["commit"], "rows": []})
            kept["rows"].append(row)
        elif row.get("run") and row.get("progress"):
            progress[row["run"]] = row["progress"]
    return runs, progress


def argument_parser(description: str, default_env: str, results: pathlib.Path, runs: pathlib.Path):
    """The options every comparison takes (``--env``, ``--out``, ``--runs``, ``--time-limit``,
    ``--methods``); the caller adds its own, then the positional overrides."""
    import argparse

    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default=default_env)
    parser.add_argument("--out", default=str(results))
    parser.add_argument("--runs", default=str(runs), help="where the methods' run folders live")
    parser.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                        help="stop before an epoch that would end past this many seconds; run again to go on")
    parser.add_argument("--methods", default=None,
                        help="comma-separated slugs of the methods to run (default: all of the scene's)")
    parser.add_argument("--check", action="store_true",
                        help="check the arguments (scene, methods, settings, overrides, against the result file's) "
                             "and exit: train and write nothing")
    return parser


# A --tag names a variant's result files (<stem>_<tag>.*): lower-case letters, digits and '-'.
TAG_PATTERN = re.compile(r"[a-z0-9][a-z0-9-]*")


def add_tag_argument(parser, files: str) -> None:
    """``--tag NAME``: a variant's own result files, ``files`` with NAME in them, so that its
    overrides (a shorter budget, other settings) do not replace the main result file's rows."""
    parser.add_argument("--tag", default=None, metavar="NAME",
                        help=f"a variant's own result files, {files} (lower-case letters, digits, '-'), so that "
                             f"its overrides (e.g. train.epochs=10) do not replace the main result file's rows")


def refuse_bad_tag(parser, tag: str | None) -> None:
    """Exits 2, before anything is written, where ``--tag`` is not a name for result files."""
    if tag is not None and not TAG_PATTERN.fullmatch(tag):
        parser.exit(2, f"error: --tag {tag!r} must be lower-case letters, digits and '-', starting with "
                       f"a letter or digit\n")


def refuse_dropping_rows(parser, comparison: "Comparison", remedy: str) -> None:
    """Exits 2, before anything is written, where the result file ``comparison`` would rewrite
    holds measured rows it would not keep: complete rows, or the finished seeds an unfinished
    row carries, of a run none of its methods names (their config differs: other overrides,
    another grid, settings the code no longer gives). ``remedy`` says how to keep both
    (another ``--out``, a ``--tag``)."""
    path = comparison.result_path
    lost = comparison.rows_left_out()
    if lost:
        shown = "; ".join(f"{r['method']!r} ({r.get('run') or 'no run named'})" for r in lost[:3])
        shown += f"; and {len(lost) - 3} more" if len(lost) > 3 else ""
        parser.exit(2, f"error: {path} holds {len(lost)} measured row(s) of runs no method of this sitting names "
                       f"({shown}), and this sitting would drop them; {remedy}\n")


def choose_methods(parser, all_methods: list[Method], chosen: str | None, scene: str) -> frozenset[str] | None:
    """The slugs ``--methods`` names (comma-separated), checked against ``all_methods``, for
    ``Comparison.train_only``; None for all; exits 2 on an unknown one."""
    if chosen is None:
        return None
    slugs = [m.slug for m in all_methods]
    unknown = [s for s in chosen.split(",") if s not in slugs]
    if unknown:
        parser.exit(2, f"error: unknown method(s) {', '.join(unknown)} for {scene}; known: {', '.join(slugs)}\n")
    return frozenset(chosen.split(","))
