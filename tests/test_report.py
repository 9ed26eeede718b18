"""composer report: the HTML page of a real tiny run folder, checked as text and in a headless chromium."""

from __future__ import annotations

import argparse
import base64
import dataclasses
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from composer import config as C
from composer import report, runner
from conftest import TINY_FLAT

WINDOW = (1200, 1600)
CURVE_BLUE = (31, 119, 180)  # matplotlib's C0, the colour of the learning curves' lines and bands


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    runner.run(dataclasses.replace(TINY_FLAT, runs_dir=str(runs), run_name="tiny"), progress=False,
               log=lambda *_: None)
    return runs / "tiny"


@pytest.fixture(scope="module")
def page(run_dir):
    path = report.write_report(run_dir)
    assert path == run_dir / "report.html"
    return path.read_text(encoding="utf-8")


def _copy(run_dir, dest):
    shutil.copytree(run_dir, dest, ignore=shutil.ignore_patterns("report.html"))
    return dest


def _mean_std(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{v.mean():.4g} ± {v.std():.4g}"


def test_finished_run_page(run_dir, page):
    summary = json.loads((run_dir / "summary.json").read_text())
    assert "<title>pointmass · flat · tiny</title>" in page and "<h1>pointmass · flat · tiny</h1>" in page
    assert 'class="status finished"' in page and 'class="status unfinished"' not in page
    assert set(summary["final"]) and all(key.startswith("eval_") for key in summary["final"])
    for key, fig in summary["final"].items():
        row = re.search(rf'<tr id="metric-{key}">(.*?)</tr>', page).group(1)
        assert f"{fig['mean']:.4g} ± {fig['std']:.4g}" in row
        assert f"{fig['min']:.4g}" in row and f"{fig['max']:.4g}" in row
        assert ", ".join(f"{x:.4g}" for x in fig["per_seed"]) in row
    assert "per seed (seed0, seed1)" in page
    # the run's facts
    assert f"<th>env steps per seed</th><td>{summary['env_steps_per_seed']}</td>" in page
    assert "<th>seeds</th><td>2</td>" in page and "wall-clock" in page
    assert report._e(summary["device"]) in page
    assert f"jax {summary['versions']['jax']}, mujoco {summary['versions']['mujoco']}" in page
    # the config, a table per section and the whole file
    assert "<h3>sac</h3>" in page and "<h3>train</h3>" in page
    assert "<th>batch_size</th><td>16</td>" in page and "<th>hidden</th><td>[16, 16]</td>" in page
    assert "<th>steps_per_epoch</th><td>16</td>" in page and "<th>seeds</th><td>2</td>" in page
    assert "<summary>config.json</summary>" in page
    # the learning curve, embedded byte for byte; a flat run has no attention picture
    curve = base64.b64encode((run_dir / "learning_curve.png").read_bytes()).decode()
    assert f'src="data:image/png;base64,{curve}"' in page
    assert "Attention weights" not in page and "video.gif" not in page
    # self-contained: nothing to fetch, no script
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//)|url\(|<script|<link|@import""", page)
    assert page.count('src="data:') == page.count("src=")


def test_cli_entry(run_dir, tmp_path, capsys):
    parser = argparse.ArgumentParser()
    report.add_arguments(parser)
    out = tmp_path / "pages" / "tiny.html"
    args = parser.parse_args([str(run_dir), "--out", str(out)])
    assert report.command(args) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert "<h1>pointmass · flat · tiny</h1>" in out.read_text(encoding="utf-8")


def test_unfinished_run_is_reported_from_the_log(run_dir, tmp_path):
    killed = _copy(run_dir, tmp_path / "killed")
    (killed / "summary.json").unlink()
    (killed / "learning_curve.png").unlink()  # only written at the end of a run
    with open(killed / "log.jsonl", "a") as f:
        f.write('{"epoch": 3, "env_st')  # cut short by the kill
    page = report.write_report(killed).read_text(encoding="utf-8")
    last = [json.loads(line) for line in (run_dir / "log.jsonl").read_text().splitlines()][-1]
    assert 'class="status unfinished"' in page and "no summary.json yet" in page
    assert "2 of 2 epochs logged" in page and "1 unreadable line(s) of log.jsonl skipped" in page
    assert "Evaluation at the last logged epoch" in page
    for key in ("eval_success", "eval_return", "eval_distance"):
        row = re.search(rf'<tr id="metric-{key}">(.*?)</tr>', page).group(1)
        assert _mean_std(last[key]) in row
    assert _mean_std(last["q_loss"]) in re.search(r'<tr id="metric-q_loss">(.*?)</tr>', page).group(1)
    assert "drawn from log.jsonl (2 epochs)" in page and 'src="data:image/png;base64,' in page

    # resumed for more epochs and stopped again: the old summary.json no longer describes the run
    resumed = _copy(run_dir, tmp_path / "resumed")
    summary = json.loads((resumed / "summary.json").read_text())
    (resumed / "summary.json").write_text(json.dumps(dict(summary, epochs=1)))
    page = report.write_report(resumed).read_text(encoding="utf-8")
    assert 'class="status unfinished"' in page and "summary.json is older than log.jsonl" in page
    (resumed / "summary.json").write_text('{"env": ')  # cut short
    assert "summary.json is not valid JSON" in report.write_report(resumed).read_text(encoding="utf-8")

    # nothing logged yet: still a page
    fresh = _copy(run_dir, tmp_path / "fresh")
    for name in ("summary.json", "learning_curve.png"):
        (fresh / name).unlink()
    (fresh / "log.jsonl").write_text("")
    page = report.write_report(fresh).read_text(encoding="utf-8")
    assert "unfinished" in page and "No evaluation yet" in page and "0 of 2 epochs logged" in page


def test_attention_video_and_tensorboard_when_present(run_dir, tmp_path):
    extra = _copy(run_dir, tmp_path / "extra")
    shutil.copy(extra / "learning_curve.png", extra / "attention.png")
    frames = [Image.new("RGB", (32, 24), c) for c in ("red", "green", "blue")]
    frames[0].save(extra / "video.gif", save_all=True, append_images=frames[1:], duration=100, loop=0)
    (extra / "tensorboard").mkdir(exist_ok=True)  # runs may write one already
    page = report.write_report(extra).read_text(encoding="utf-8")
    assert "<h2>Attention weights</h2>" in page and "<h2>Evaluation episode</h2>" in page
    gif = base64.b64encode((extra / "video.gif").read_bytes()).decode()
    assert f'src="data:image/gif;base64,{gif}"' in page
    assert page.count('src="data:image/png;base64,') == 2
    assert f"tensorboard --logdir {extra / 'tensorboard'}" in page


def _odd_copy(run_dir, tmp_path):
    odd = _copy(run_dir, tmp_path / 'a<b>&"c"')
    config = json.loads((odd / "config.json").read_text())
    (odd / "config.json").write_text(json.dumps(dict(config, skill_dir="<script>alert(1)</script>")))
    return odd


def test_text_is_escaped(run_dir, tmp_path):
    page = report.write_report(_odd_copy(run_dir, tmp_path)).read_text(encoding="utf-8")
    assert "<script" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "<h1>pointmass · flat · a&lt;b&gt;&amp;&quot;c&quot;</h1>" in page


def test_not_a_run_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="config.json") as err:
        report.write_report(tmp_path)
    assert str(tmp_path) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(FileNotFoundError, match="no such folder"):
        report.write_report(tmp_path / "missing")
    assert not (tmp_path / "report.html").exists()
    (tmp_path / "config.json").write_text('{"env": "pointm')
    with pytest.raises(C.ConfigError, match="not valid JSON"):
        report.write_report(tmp_path)


# ---------------------------------------------------------------------------- a real browser


def _chromium(tmp_path, *args, timeout=120):
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.fail("chromium is not installed: apt-get install chromium", pytrace=False)
    profile = tmp_path / "chromium-profile"
    profile.mkdir(exist_ok=True)
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={profile}", *args]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_page_renders_in_chromium(run_dir, page, tmp_path):
    shot = tmp_path / "report.png"
    _chromium(tmp_path, f"--screenshot={shot}", f"--window-size={WINDOW[0]},{WINDOW[1]}",
              (run_dir / "report.html").as_uri())
    assert shot.is_file()
    image = Image.open(shot).convert("RGB")
    assert image.size == WINDOW
    pixels = np.asarray(image).astype(int)
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 500  # text, tables and a plot, not a blank page
    # the learning curves: matplotlib's blue lines, spread over a plot-sized region of the page
    # (a tolerance of 60: the scaled image's thin lines blend with white by how the page's rows
    # above it fall on the pixel grid; at 40 one more table row took the count from 776 to 500)
    blue = np.abs(pixels - CURVE_BLUE).sum(axis=-1) < 60
    assert blue.sum() > 500
    ys, xs = np.nonzero(blue)
    assert xs.max() - xs.min() > 600 and ys.max() - ys.min() > 100
    region = pixels[ys.min():ys.max() + 1, xs.min():xs.max() + 1]
    assert (region < 250).any(axis=-1).mean() > 0.05  # not all white


def test_browser_parses_the_tables(run_dir, page, tmp_path):
    dom = _chromium(tmp_path, "--dump-dom", (run_dir / "report.html").as_uri())
    summary = json.loads((run_dir / "summary.json").read_text())
    table = re.search(r'<table class="metrics">.*?</table>', dom, re.S).group(0)
    rows = re.findall(r'<tr id="metric-(\w+)">', table)
    # the headline table, then (the point mass has four fixed goals) each goal's figures in their own
    assert rows == [k for k in summary["final"] if not k.startswith("eval_goal")]
    every = re.findall(r'<tr id="metric-(\w+)">', dom)
    assert [k for k in every if k.startswith("eval_goal")] == [k for k in summary["final"] if k.startswith("eval_goal")]
    assert len([k for k in every if k.startswith("eval_goal")]) == 12
    fig = summary["final"]["eval_return"]
    assert f"{fig['mean']:.4g} ± {fig['std']:.4g}" in table
    assert "<h2>Config</h2>" in dom and "<th>batch_size</th><td>16</td>" in dom

    odd = _odd_copy(run_dir, tmp_path)
    dom = _chromium(tmp_path, "--dump-dom", report.write_report(odd).as_uri())
    assert "<script" not in dom and "&lt;script&gt;alert(1)&lt;/script&gt;" in dom
