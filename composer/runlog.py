"""A run's per-epoch log, ``log.jsonl``: one JSON record per line, appended as each epoch ends.

Its writers are the runner, TRPO's and brax PPO's comparison methods; its readers the runner on
resume, the comparisons and the run's HTML report. A kill can cut the last line short, so every
reader takes the whole records before the first line that does not parse: a log always reads
as a prefix of what was written. No jax here (the report reads logs without it).
"""

from __future__ import annotations

import json
import os
import pathlib


def read(path: str | pathlib.Path) -> tuple[list[dict], int]:
    """The log's whole records, up to the first line that is not one, and how many non-empty
    lines that leaves unread (0 for a log written out whole). A missing log is empty."""
    path = pathlib.Path(path)
    lines = [line for line in path.read_text().splitlines() if line.strip()] if path.exists() else []
    records = []
    for line in lines:
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            break
        if not isinstance(record, dict):  # a cut can leave a line that parses as a number
            break
        records.append(record)
    return records, len(lines) - len(records)


def append(path: str | pathlib.Path, record: dict) -> None:
    """Appends one record as one line."""
    with open(path, "a") as f:
        f.write(json.dumps(record) + "\n")


def rewrite(path: str | pathlib.Path, records: list[dict]) -> None:
    """Replaces the log with ``records`` in one rename: a kill leaves the old log or the new."""
    path = pathlib.Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(json.dumps(r) + "\n" for r in records))
    os.replace(tmp, path)
