"""One self-contained HTML page per run folder: ``composer report RUN``.

The page (``RUN/report.html`` by default) holds the config, the learning curves, the
attention picture and evaluation video when the run has them, and the final evaluation
(mean ± std, min and max over seeds). Images are embedded as base64 data URIs and the
style is inline, so the page fetches nothing and can be mailed or opened anywhere.

A run that has no summary.json yet (still running, or killed), or whose summary.json is
older than its log (resumed, then stopped), is reported from log.jsonl's last line and
marked unfinished; its learning curves are drawn afresh from the log.
"""

from __future__ import annotations

import base64
import html
import json
import math
import pathlib
import tempfile

from composer import runlog

# Per-epoch bookkeeping in log.jsonl that is not a per-seed metric.
_BOOKKEEPING = ("epoch", "env_steps", "seconds", "env_steps_per_s", "first_nonfinite_step")
_CURVE_KEYS = ("eval_success", "eval_normalized_distance", "eval_return")  # as runner.run draws them

_SUMMARY_LABELS = {
    "env": "env",
    "policy": "policy",
    "seeds": "seeds",
    "trials": "trials",
    "epochs": "epochs",
    "env_steps_per_seed": "env steps per seed",
    "eval_episodes_per_seed": "eval episodes per seed",
    "wall_clock_s": "wall-clock",
    "env_steps_per_s_steady": "env steps/s (steady, all seeds)",
    "device": "device",
    "devices": "devices",
    "stopped_by_time_limit": "stopped by time limit",
    "versions": "versions",
}

_CSS = """
body { font-family: -apple-system, "Segoe UI", Roboto, "DejaVu Sans", Arial, sans-serif; color: #1f2328;
       background: #fff; margin: 0; line-height: 1.45; }
main { max-width: 1120px; margin: 0 auto; padding: 24px 28px 48px; }
h1 { font-size: 1.7em; margin: 0 0 4px; }
h2 { font-size: 1.25em; margin: 32px 0 10px; padding-bottom: 4px; border-bottom: 1px solid #d0d7de; }
h3 { font-size: 1em; margin: 0 0 6px; color: #57606a; text-transform: uppercase; letter-spacing: .04em; }
.sub { color: #57606a; margin: 0 0 14px; word-break: break-all; }
.status { display: inline-block; padding: 3px 10px; border-radius: 12px; font-weight: 600; font-size: .9em; }
.finished { background: #dafbe1; color: #1a7f37; }
.unfinished { background: #fff8c5; color: #9a6700; border: 1px solid #d4a72c; }
.note { color: #57606a; font-size: .92em; }
table { border-collapse: collapse; font-size: .92em; margin: 4px 0 8px; }
th, td { border: 1px solid #d0d7de; padding: 4px 10px; text-align: left; vertical-align: top; }
th { background: #f6f8fa; font-weight: 600; }
tbody tr:nth-child(even) td { background: #fafbfc; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.seeds, code, pre { font-family: ui-monospace, "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: .9em; }
td.seeds { color: #57606a; }
.grid { display: flex; flex-wrap: wrap; gap: 18px 28px; align-items: flex-start; }
figure { margin: 8px 0 16px; }
figure img { max-width: 100%; height: auto; border: 1px solid #d0d7de; border-radius: 4px; }
figcaption { color: #57606a; font-size: .88em; margin-top: 4px; }
details { margin: 8px 0; }
summary { cursor: pointer; color: #0969da; }
pre { background: #f6f8fa; border: 1px solid #d0d7de; border-radius: 4px; padding: 10px 12px; overflow-x: auto; }
"""


def _e(value) -> str:
    return html.escape(str(value), quote=True)


def fmt(x) -> str:
    """A number as the page shows it: ints with thousands separators, floats to 4 significant digits."""
    if isinstance(x, bool):
        return "yes" if x else "no"
    if x is None:
        return "none"
    if isinstance(x, int):
        return f"{x:,}"
    if isinstance(x, float):
        if math.isnan(x) or math.isinf(x):
            return str(x)
        return f"{x:.4g}"
    return str(x)


def _duration(seconds) -> str:
    if not isinstance(seconds, (int, float)):
        return str(seconds)
    s = float(seconds)
    if s < 60:
        return f"{s:.1f} s"
    m, sec = divmod(round(s), 60)
    h, m = divmod(m, 60)
    return f"{s:,.0f} s ({f'{h} h ' if h else ''}{m} min {sec} s)"


def stats(values) -> dict:
    """mean, std (population, as numpy's), min and max of one metric's per-seed values."""
    v = [float(x) for x in values]
    mean = sum(v) / len(v)
    std = math.sqrt(sum((x - mean) ** 2 for x in v) / len(v))
    return {"mean": mean, "std": std, "min": min(v), "max": max(v), "per_seed": v}


def read_run(run_dir) -> dict:
    """config, log (one dict per epoch), summary (or None) and whether the run has finished."""
    run_dir = pathlib.Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"{run_dir} is not a run folder: no such folder")
    if not (run_dir / "config.json").is_file():
        raise FileNotFoundError(f"{run_dir} is not a run folder: it has no config.json")
    from composer.config import read_json  # the config module imports no jax

    config = read_json(run_dir / "config.json")
    log, skipped = runlog.read(run_dir / "log.jsonl")  # skipped: a line cut short by a kill, and any after it
    summary, bad_summary = None, False
    if (run_dir / "summary.json").is_file():
        try:
            summary = json.loads((run_dir / "summary.json").read_text())
        except json.JSONDecodeError:  # reported as unfinished, from the log
            bad_summary = True
    # A summary from before a resume describes fewer epochs than the log holds now.
    stale = summary is not None and log and summary.get("epochs", len(log)) < len(log)
    return {"dir": run_dir, "config": config, "log": log, "skipped_lines": skipped,
            "summary": None if stale else summary, "stale_summary": bool(stale), "bad_summary": bad_summary,
            "finished": summary is not None and not stale}


# ---------------------------------------------------------------------------- pieces


def _image(path: pathlib.Path, alt: str, caption: str | None = None) -> str:
    mime = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".jpeg": "image/jpeg",
            ".svg": "image/svg+xml", ".webp": "image/webp"}.get(path.suffix.lower(), "application/octet-stream")
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    cap = f"<figcaption>{_e(caption)}</figcaption>" if caption else ""
    return f'<figure><img src="data:{mime};base64,{data}" alt="{_e(alt)}">{cap}</figure>'


def _kv_table(rows, cls="") -> str:
    body = "".join(f"<tr><th>{_e(k)}</th><td{cls}>{v}</td></tr>" for k, v in rows)
    return f"<table><tbody>{body}</tbody></table>"


def _value(v) -> str:
    """A config value, escaped: JSON for lists and nulls, as written otherwise."""
    if isinstance(v, str):
        return _e(v)
    return _e(json.dumps(v))


def _config_section(config: dict) -> str:
    top = [(k, _value(v)) for k, v in config.items() if not isinstance(v, dict)]
    parts = []
    if top:
        parts.append(f"<div><h3>run</h3>{_kv_table(top)}</div>")
    for section, fields in config.items():
        if isinstance(fields, dict):
            rows = [(k, _value(v)) for k, v in fields.items()]
            parts.append(f"<div><h3>{_e(section)}</h3>{_kv_table(rows)}</div>")
    full = _e(json.dumps(config, indent=2))
    return (f'<div class="grid">{"".join(parts)}</div>'
            f"<details><summary>config.json</summary><pre>{full}</pre></details>")


def _overview(run: dict) -> str:
    summary, log, config = run["summary"], run["log"], run["config"]
    train = config.get("train", {}) if isinstance(config.get("train"), dict) else {}
    rows = []
    if summary is not None:
        for key, label in _SUMMARY_LABELS.items():
            if key not in summary:
                continue
            v = summary[key]
            if key == "wall_clock_s":
                text = _e(_duration(v))
            elif key == "versions" and isinstance(v, dict):
                text = _e(", ".join(f"{k} {ver}" for k, ver in v.items()))
            elif key == "trials" and isinstance(v, list):
                text = _e(", ".join(map(str, v)))
            elif key == "env_steps_per_s_steady" and isinstance(v, (int, float)):
                text = _e(f"{v:,.0f}")
            else:
                text = _e(fmt(v))
            rows.append((label, text))
        for key, v in summary.items():  # anything newer than this page
            if key not in _SUMMARY_LABELS and key != "final" and not isinstance(v, (dict, list)):
                rows.append((key.replace("_", " "), _e(fmt(v))))
    else:
        last = log[-1] if log else {}
        rows += [("env", _e(config.get("env", "?"))), ("policy", _e(config.get("policy", "?"))),
                 ("seeds", _e(fmt(train.get("seeds", "?")))),
                 ("epochs logged", _e(f"{len(log)} of {fmt(train.get('epochs', '?'))}")),
                 ("env steps per seed", _e(fmt(last.get("env_steps", 0))))]
        if log:
            rows.append(("wall-clock (sum of logged epochs)", _e(_duration(sum(h.get("seconds", 0) for h in log)))))
    tb = run["dir"] / "tensorboard"
    if tb.is_dir():
        rows.append(("TensorBoard", f"<code>{_e('tensorboard --logdir ' + str(tb))}</code>"))
    ckpt = run["dir"] / "checkpoints"
    if ckpt.is_dir():
        steps = sorted(int(p.name) for p in ckpt.iterdir() if p.name.isdigit())
        if steps:
            rows.append(("checkpoints (epochs)", _e(", ".join(map(str, steps)))))
    return _kv_table(rows)


def _metric_table(figures: dict, labels: list[str] | None) -> str:
    n = max((len(f.get("per_seed", [])) for f in figures.values()), default=0)
    seed_head = ", ".join(labels) if labels and len(labels) == n else f"{n} seeds"
    head = ("<tr><th>metric</th><th>mean ± std</th><th>min</th><th>max</th>"
            f"<th>per seed ({_e(seed_head)})</th></tr>")
    rows = []
    for key, f in figures.items():
        per_seed = ", ".join(fmt(float(x)) for x in f.get("per_seed", []))
        rows.append(f'<tr id="metric-{_e(key)}"><th>{_e(key)}</th>'
                    f'<td class="num">{_e(fmt(f["mean"]))} ± {_e(fmt(f["std"]))}</td>'
                    f'<td class="num">{_e(fmt(f["min"]))}</td><td class="num">{_e(fmt(f["max"]))}</td>'
                    f'<td class="seeds">{_e(per_seed)}</td></tr>')
    return f'<table class="metrics"><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table>'


def _per_seed_metrics(record: dict, evaluation: bool) -> dict:
    out = {}
    for key, v in record.items():
        if key in _BOOKKEEPING or key.startswith("eval_") != evaluation:
            continue
        if isinstance(v, list) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            out[key] = stats(v)
    return out


def _epochs_table(log: list[dict]) -> str:
    keys = [k for k in _CURVE_KEYS if k in log[-1]]
    head = "".join(f"<th>{_e(h)}</th>" for h in ["epoch", "env steps", "seconds", "env steps/s"] + keys)
    rows = []
    for h in log:
        cells = [fmt(h.get("epoch")), fmt(h.get("env_steps")), f"{h.get('seconds', float('nan')):.1f}",
                 f"{h.get('env_steps_per_s', float('nan')):,.0f}"]
        cells += [fmt(stats(h[k])["mean"]) if isinstance(h.get(k), list) and h[k] else "" for k in keys]
        rows.append("<tr>" + "".join(f'<td class="num">{_e(c)}</td>' for c in cells) + "</tr>")
    return (f"<details><summary>every epoch ({len(log)}; metrics are means over seeds)</summary>"
            f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table></details>")


def _curves(run: dict) -> str:
    run_dir, log = run["dir"], run["log"]
    png = run_dir / "learning_curve.png"
    if run["finished"] and png.is_file():
        return _image(png, "learning curves", "learning_curve.png: mean ± std over seeds after each epoch")
    if not log:
        return '<p class="note">No epoch has been logged yet, so there is no curve to draw.</p>'
    from composer import plots  # matplotlib only when a curve must be drawn

    with tempfile.TemporaryDirectory() as tmp:
        path = plots.learning_curve(log, pathlib.Path(tmp) / "curve.png", keys=[k for k in _CURVE_KEYS if k in log[-1]])
        return _image(path, "learning curves", f"drawn from log.jsonl ({len(log)} epochs): mean ± std over seeds")


# ---------------------------------------------------------------------------- page


def render(run_dir) -> str:
    """The report page of ``run_dir`` as an HTML string."""
    run = read_run(run_dir)
    config, log, summary = run["config"], run["log"], run["summary"]
    run_dir = run["dir"]
    env = (summary or {}).get("env", config.get("env", "?"))
    policy = (summary or {}).get("policy", config.get("policy", "?"))
    name = run_dir.resolve().name
    title = f"{env} · {policy} · {name}"
    train = config.get("train", {}) if isinstance(config.get("train"), dict) else {}

    if run["finished"]:
        status = '<span class="status finished">finished</span>'
        notes = []
        if summary.get("stopped_by_time_limit"):
            notes.append(f"stopped by its time limit after {fmt(summary.get('epochs'))} of "
                         f"{fmt(train.get('epochs', '?'))} epochs")
    else:
        status = '<span class="status unfinished">unfinished</span>'
        if run["stale_summary"]:
            why = "summary.json is older than log.jsonl (the run was resumed and has not finished since)"
        elif run["bad_summary"]:
            why = "summary.json is not valid JSON"
        else:
            why = "no summary.json yet: the run is still going, or was stopped"
        done = f"{len(log)} of {fmt(train.get('epochs', '?'))} epochs logged"
        notes = [f"{why}; {done}; figures below are from log.jsonl's last line"]
    if run["skipped_lines"]:
        notes.append(f"{run['skipped_lines']} unreadable line(s) of log.jsonl skipped")
    note = f' <span class="note">{_e("; ".join(notes))}</span>' if notes else ""

    parts = [f"<h1>{_e(title)}</h1>", f'<p class="sub">{_e(run_dir.resolve())}</p>', f"<p>{status}{note}</p>"]

    # Final evaluation first: it is what a reader opens the page for.
    if summary is not None:
        figures = summary.get("final", {})
        when = f"after epoch {fmt(summary.get('epochs'))}, {fmt(summary.get('env_steps_per_seed'))} env steps per seed"
        heading = "Final evaluation"
    else:
        figures = _per_seed_metrics(log[-1], evaluation=True) if log else {}
        when = (f"last logged epoch {fmt(log[-1].get('epoch'))}, {fmt(log[-1].get('env_steps'))} env steps per seed"
                if log else "")
        heading = "Evaluation at the last logged epoch"
    labels = (summary or {}).get("trials")
    # a scene with a fixed set of goals has each goal's figures too: below the curves, not
    # between the headline figures and them
    per_goal = {k: v for k, v in figures.items() if k.startswith("eval_goal")}
    figures = {k: v for k, v in figures.items() if k not in per_goal}
    parts.append(f"<h2>{_e(heading)}</h2>")
    if figures:
        parts.append(f'<p class="note">{_e(when)}; mean ± std (population) over seeds</p>')
        parts.append(_metric_table(figures, labels))
    else:
        parts.append('<p class="note">No evaluation yet.</p>')
    parts.append("<h2>Run</h2>")
    parts.append(_overview(run))

    parts.append("<h2>Learning curves</h2>")
    parts.append(_curves(run))
    if per_goal:
        parts.append("<h3>evaluation per goal (eval_goal&lt;i&gt;: the scene's goal i; fraction: its share "
                     "of the episodes)</h3>")
        parts.append(_metric_table(per_goal, labels))
    if log:
        training = _per_seed_metrics(log[-1], evaluation=False)
        if training:
            parts.append(f"<h3>training metrics at epoch {_e(fmt(log[-1].get('epoch')))}</h3>")
            parts.append(_metric_table(training, labels))
        parts.append(_epochs_table(log))

    if (run_dir / "attention.png").is_file():
        parts.append("<h2>Attention weights</h2>")
        parts.append(_image(run_dir / "attention.png", "attention weights",
                            "one deterministic path per goal from the first seed's policy, and its skill weights"))
    if (run_dir / "video.gif").is_file():
        parts.append("<h2>Evaluation episode</h2>")
        parts.append(_image(run_dir / "video.gif", "evaluation episode", "video.gif"))

    parts.append("<h2>Config</h2>")
    parts.append(_config_section(config))

    body = "\n".join(parts)
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            f"<title>{_e(title)}</title>\n<style>{_CSS}</style>\n</head>\n"
            f"<body><main>\n{body}\n</main></body>\n</html>\n")


def write_report(run_dir, out=None) -> pathlib.Path:
    """Writes the report page of ``run_dir`` (default ``<run_dir>/report.html``); returns its path."""
    page = render(run_dir)
    path = pathlib.Path(out) if out is not None else pathlib.Path(run_dir) / "report.html"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return path


# ---------------------------------------------------------------------------- command line


def add_arguments(parser) -> None:
    """``composer report RUN [--out PAGE]``."""
    parser.add_argument("run", help="a run folder (with config.json)")
    parser.add_argument("--out", help="where to write the page (default: RUN/report.html)")


def command(args) -> int:
    print(write_report(args.run, args.out))
    return 0
