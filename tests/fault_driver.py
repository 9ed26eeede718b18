"""Runs ``composer train`` with a kill -9 planted at one moment of a run (the fault tests).

    python tests/fault_driver.py POINT EPOCH -- <composer train arguments>

POINT is where the process kills itself with SIGKILL, so nothing of Python's own clean-up
runs, as with ``kill -9`` or a machine going down:
    in_epoch    while the compiled program of epoch EPOCH runs
    after_log   after epoch EPOCH's line reached log.jsonl, before its checkpoint is saved
    in_save     while epoch EPOCH's checkpoint is being saved: its files are written, the
                folder is not yet renamed into place
    none        never (the uninterrupted reference, built with the same programs)
"""

from __future__ import annotations

import os
import signal
import sys


def _kill():
    os.kill(os.getpid(), signal.SIGKILL)


def install(point: str, epoch: int) -> None:
    import jax
    from orbax.checkpoint._src.path import atomicity

    from composer import checkpoint, runner

    # The runner fetches an epoch's metrics right after dispatching its compiled program,
    # which then still runs (jax dispatches asynchronously): a kill there dies inside the
    # epoch, as far as anything on disk can tell. (A host callback inside the program would
    # be exact, but jax does not cache programs with callbacks, and every resume would
    # compile afresh.)
    device_get, epochs_fetched = jax.device_get, []

    def device_get_or_kill(tree):
        # an epoch's metrics, still on the device (the runner fetches them once more as numpy)
        if isinstance(tree, dict) and isinstance(tree.get("first_nonfinite_step"), jax.Array):
            epochs_fetched.append(1)
            if point == "in_epoch" and runner_epoch[0] + len(epochs_fetched) == epoch:
                _kill()
        return device_get(tree)

    jax.device_get = device_get_or_kill
    runner_epoch = [0]  # the epoch a resumed run starts from, read off its log line
    log_restored = runner._read_log

    def read_log_and_note(path, epochs, log=print):
        runner_epoch[0] = epochs
        return log_restored(path, epochs, log)

    runner._read_log = read_log_and_note

    append_log = runner._append_log

    def append_log_then_maybe_kill(path, record):
        append_log(path, record)
        if point == "after_log" and record["epoch"] == epoch:
            _kill()

    runner._append_log = append_log_then_maybe_kill

    save, saving = checkpoint.Checkpointer.save, []

    def save_marked(self, step, state, meta, **kwargs):
        self.wait()  # (a save in the background is finalized under the step it saves)
        saving.append(step)
        return save(self, step, state, meta, **kwargs)

    checkpoint.Checkpointer.save = save_marked
    finalize = atomicity.AtomicRenameTemporaryPath.finalize

    async def finalize_or_kill(self, *args, **kwargs):
        if point == "in_save" and saving and saving[-1] == epoch:
            _kill()
        return await finalize(self, *args, **kwargs)

    atomicity.AtomicRenameTemporaryPath.finalize = finalize_or_kill


if __name__ == "__main__":
    point, epoch, sep, *argv = sys.argv[1:]
    assert sep == "--" and point in ("in_epoch", "after_log", "in_save", "none"), sys.argv
    install(point, int(epoch))
    from composer import cli

    sys.exit(cli.main(["train", "--no-progress", *argv]))
