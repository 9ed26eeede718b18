"""Puts what a device call brought back into ``results/``: the files of one
``experiments/gpu_comparison.sh`` call (a folder such as ``/work/.device/3``), or the
sittings' archives of an ``experiments/gpu_queue.sh`` call, in the order they ran (a later
sitting's file on the same scene holds the earlier one's rows too: they shared the host's
run folders). The call's own records (card, logs, the per-epoch log of its first method)
stay where they are; ``results/table1.md`` (and, after a HIRO ant scene's file,
``results/hiro.md`` and ``hiro_curves.png``) is gathered again from every scene's file here,
as the call's own copy saw only its scene.

An ``experiments/gpu_bench.sh`` call's ``bench_train.json`` is merged, not copied: each call
of the device tool starts from the committed file, so two calls on one warm host each bring
back the old calls plus only their own. The calls ``results/bench_train.json`` lacks are
added after its own (a call it holds with fewer rows, cut and then resumed, is replaced by
the longer one) and ``bench_train.md`` is written again from the merged file.

    python -m experiments.collect_gpu /work/.device/3 [--results results]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import re
import shutil
import sys
import tarfile
import tempfile

from experiments import hiro_comparison, table1

# what a call brings back about itself rather than results
RECORDS = {"card.txt", "comparison.log", "command.log", "stdout.txt", "queue.log", "table1.md", "hiro.md",
           "hiro_curves.png", "bench_train.md"}
BENCH = "bench_train.json"  # merged into results' file (merge_bench), never copied over it


def _bench_identity(call: dict) -> tuple:
    return (call["device"], call["started"], call.get("commit"))


def merge_bench(brought: pathlib.Path, results: pathlib.Path) -> list[str]:
    """Adds the bench calls in ``brought`` that ``results/bench_train.json`` lacks (or holds
    with fewer rows) and writes the table again; returns the added calls' names."""
    from experiments import bench  # jax-heavy; only a bench call needs it

    try:
        new = json.loads(brought.read_text())["calls"]
        ours = json.loads((results / BENCH).read_text())["calls"] if (results / BENCH).exists() else []
        for call in new + ours:  # each call names its card, start and rows, or nothing is written
            _bench_identity(call), len(call["rows"])
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise ValueError(f"{brought}: not a bench file ({{\"calls\": [...]}}): {err}") from None
    where = {_bench_identity(c): i for i, c in enumerate(ours)}
    added = []
    for call in new:
        i = where.get(_bench_identity(call))
        if i is not None and len(call["rows"]) <= len(ours[i]["rows"]):
            continue
        if i is None:
            where[_bench_identity(call)] = len(ours)
            ours.append(call)
        else:
            ours[i] = call
        added.append(f"{call['device']}, {call['started']}")
    if added:
        results.mkdir(parents=True, exist_ok=True)
        bench.write(ours, results / BENCH)
    return added


def _is_result(path: pathlib.Path) -> bool:
    return (path.is_file() and path.name not in RECORDS | {BENCH}
            and not path.name.endswith(("_log.jsonl", ".tar.gz")))


def _outcome(folder: pathlib.Path) -> str:
    """The comparison's exit status as its log's last ``rc=`` line says, or why there is none."""
    log = folder / "comparison.log"
    if not log.exists():
        return "no comparison.log"
    codes = re.findall(r"^rc=(\d+)$", log.read_text(), flags=re.M)
    return f"rc={codes[-1]}" if codes else "no rc line (cut off?)"


def collect(call: pathlib.Path, results: pathlib.Path, log=print) -> list[str]:
    """Copies the call's result files into ``results``; returns their names, in copy order."""
    archives = list(call.glob("*.tar.gz"))
    strangers = [a.name for a in archives if not re.match(r"^\d+-", a.name)]
    if strangers:  # e.g. gpu_skills.sh's family archives, which hold skill files, not results
        raise ValueError(f"{', '.join(strangers)}: not a queue sitting's archive (<k>-<what>-<scene>.tar.gz)")
    archives.sort(key=lambda p: int(p.name.split("-", 1)[0]))
    copied = []
    bench_calls = merge_bench(call / BENCH, results) if (call / BENCH).exists() else None
    if bench_calls:
        log(f"{results / BENCH}: added {len(bench_calls)} call(s) ({'; '.join(bench_calls)}); bench_train.md written again")
    elif bench_calls is not None:
        log(f"{results / BENCH} already holds every call in {call / BENCH}")
    with tempfile.TemporaryDirectory() as unpacked:
        sittings = [call] if any(_is_result(p) for p in call.iterdir()) else []
        for archive in archives:
            with tarfile.open(archive) as tar:
                tar.extractall(unpacked, filter="data")
            sittings.append(pathlib.Path(unpacked) / archive.name[: -len(".tar.gz")])
        if not sittings and bench_calls is not None:
            return bench_calls
        if not sittings:
            raise FileNotFoundError(f"{call} holds no result files and no sittings' archives")
        results.mkdir(parents=True, exist_ok=True)
        for sitting in sittings:
            names = sorted(p.name for p in sitting.iterdir() if _is_result(p))
            for name in names:
                shutil.copyfile(sitting / name, results / name)
            copied += names
            label = "the call" if sitting == call else sitting.name
            log(f"{label}: {_outcome(sitting)}; {', '.join(names) or 'no result files'}")
    if any(f"{table1.prefix(s, budget)}.json" in copied for s in table1.TABLE1_SCENES for budget in (False, True)):
        (results / "table1.md").write_text(table1.gather(results))
        log(f"{results / 'table1.md'} gathered again")
    if any(name.startswith(tuple(hiro_comparison.prefix(s) for s in hiro_comparison.ANT_SCENES))
           and name.endswith(".json") for name in copied):
        hiro_comparison.write_gathered(results)
        log(f"{results / 'hiro.md'} and hiro_curves.png gathered again")
    return copied


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("call", help="the folder a device call's files came back to")
    parser.add_argument("--results", default=str(table1.RESULTS))
    args = parser.parse_args(argv)
    call = pathlib.Path(args.call)
    if not call.is_dir():
        parser.exit(2, f"error: {call} is not a folder\n")
    try:
        collect(call, pathlib.Path(args.results))
    except (FileNotFoundError, ValueError, tarfile.TarError) as err:
        parser.exit(2, f"error: {err}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
