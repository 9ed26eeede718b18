"""A TensorBoard log beside ``log.jsonl``: one event folder per trial, so TensorBoard draws
each seed as its own run (``tensorboard --logdir runs/<name>/tensorboard``).

Written between epochs from the record ``log.jsonl`` gets; nothing of it runs inside the
compiled epoch. Scalars are indexed by env steps per trial. A resumed run purges the events
past its checkpoint, so redone epochs are not drawn twice.
"""

from __future__ import annotations

import pathlib

import numpy as np

# Fields of a log record that are bookkeeping, not curves.
_SKIP = ("epoch", "env_steps", "first_nonfinite_step")


class TensorBoard:
    def __init__(self, directory: str | pathlib.Path, labels: list[str], purge_step: int = 0):
        from tensorboardX import SummaryWriter  # comes with brax

        directory = pathlib.Path(directory)
        self._writers = [SummaryWriter(str(directory / label.replace("/", "_")), purge_step=purge_step or None,
                                       flush_secs=30) for label in labels]

    def write(self, record: dict) -> None:
        step = int(record["env_steps"])
        for name, value in record.items():
            if name in _SKIP:
                continue
            values = np.ravel(np.asarray(value, dtype=float))
            if values.size == 1:  # run-wide figures (wall-clock, throughput): on every trial's curve
                values = np.repeat(values, len(self._writers))
            if values.size != len(self._writers):
                continue
            for writer, v in zip(self._writers, values):
                writer.add_scalar(name, float(v), step)

    def close(self) -> None:
        for writer in self._writers:
            writer.close()
