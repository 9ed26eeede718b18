"""experiments/held_weights.py refuses what it cannot evaluate in one line, before building anything."""

from __future__ import annotations

import dataclasses

import pytest

from composer import config as C
from experiments import held_weights


def _run_folder(tmp_path, **changes):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "config.json").write_text(C.dumps(dataclasses.replace(C.Config(env="pointmass"), **changes)) + "\n")
    return folder


@pytest.mark.parametrize("case, message", [
    ("hold", "--hold takes positive integers"),
    ("zero hold", "--hold takes positive integers"),
    ("no run", "is not a run folder"),
    ("flat", "is not a paper-variant composite with weights"),
    ("released", "is not a paper-variant composite with weights"),
    ("no attention", "is not a paper-variant composite with weights"),
])
def test_bad_input_is_refused_in_one_line(case, message, tmp_path, capsys):
    run = tmp_path / "nowhere"
    if case == "flat":
        run = _run_folder(tmp_path, policy="flat")
    elif case == "released":
        run = _run_folder(tmp_path, composite=dataclasses.replace(C.CompositeConfig(), variant="released"))
    elif case == "no attention":
        run = _run_folder(tmp_path, composite=dataclasses.replace(C.CompositeConfig(), architecture="no_attention"))
    elif case in ("hold", "zero hold"):
        run = _run_folder(tmp_path)
    hold = {"hold": "1,x", "zero hold": "0,5"}.get(case, "1,5")
    assert held_weights.main([str(run), "--hold", hold]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("error: ") and message in err
