"""Pictures of a run: the learning curve and the paper's attention-weight depiction."""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def learning_curve(history: list[dict], path: pathlib.Path, keys=("eval_success", "eval_return")) -> pathlib.Path:
    """``history``: one dict per epoch with ``env_steps`` and per-seed lists of metrics."""
    keys = [k for k in keys if history and k in history[0]]
    fig, axes = plt.subplots(1, max(len(keys), 1), figsize=(5 * max(len(keys), 1), 3.5), squeeze=False)
    steps = np.array([h["env_steps"] for h in history])
    for ax, key in zip(axes[0], keys):
        values = np.array([h[key] for h in history])  # (epochs, seeds)
        mean, std = values.mean(axis=1), values.std(axis=1)
        ax.plot(steps, mean, color="C0")
        ax.fill_between(steps, mean - std, mean + std, color="C0", alpha=0.25)
        ax.set_xlabel("env steps (per seed)")
        ax.set_ylabel(key)
        ax.set_title(f"{key}: mean ± std over {values.shape[1]} seeds")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def attention_paths(paths: list[dict], skill_names: list[str], path: pathlib.Path, goals=None,
                    position_cost=None, axes=("x", "y"), marks_x=None, walls=None,
                    blocks=None) -> pathlib.Path:
    """Each path: ``xy`` (T, 2) and ``weights`` (T, N) up to the end of its episode, and
    optionally ``goal`` (2,), its own goal, and ``blocks_xy`` (T, blocks, 2), where the
    scene's movable blocks went (drawn dashed in the path's colour, a square at the end).

    Left: the paths over the position-cost contours with the goals; right: one weight map
    per path, a row per skill and a column per step (as the paper's Fig. 6). ``axes``
    names the path's two coordinates; ``axes != ("x", "y")`` is a side view (no equal
    aspect, limits from the data), where ``marks_x`` draws vertical bars (the hurdles).
    ``walls``: (x_low, y_low, x_high, y_high) rectangles drawn in the plane (a maze's walls);
    ``blocks`` likewise, in brown (movable blocks where they start).
    """
    n = len(paths)
    fig = plt.figure(figsize=(12, 2.2 * max(n, 2)))
    grid = fig.add_gridspec(n, 2, width_ratios=[1.0, 1.6])
    ax = fig.add_subplot(grid[:, 0])
    plane = tuple(axes) == ("x", "y")
    # the plane's view: a square around everything drawn (paths, goals, walls, blocks), a tenth wider
    points = [p["xy"] for p in paths] + ([np.asarray(goals).reshape(-1, 2)] if goals is not None else [])
    points += [np.asarray(p["blocks_xy"]).reshape(-1, 2) for p in paths if "blocks_xy" in p]
    points += [np.asarray(p["goal"]).reshape(1, 2) for p in paths if "goal" in p]
    points += [np.asarray(r, dtype=float).reshape(2, 2) for r in [*(walls or ()), *(blocks or ())]]
    points = np.concatenate(points)
    center = (points.min(axis=0) + points.max(axis=0)) / 2
    half = 0.55 * max(np.ptp(points, axis=0).max(), 2.0)
    (x_lo, y_lo), (x_hi, y_hi) = center - half, center + half
    if position_cost is not None and plane:
        X, Y = np.meshgrid(np.linspace(x_lo, x_hi, 120), np.linspace(y_lo, y_hi, 120))
        ax.contourf(X, Y, position_cost(X, Y), levels=20, cmap="Greys", alpha=0.5)
    for x0, y0, x1, y1 in walls if walls is not None and plane else ():
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, color="0.35", alpha=0.8, lw=0))
    for i, (x0, y0, x1, y1) in enumerate(blocks if blocks is not None and plane else ()):
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, color="saddlebrown", alpha=0.8, lw=0,
                                   label="block (start)" if i == 0 else None))
    for x in marks_x if marks_x is not None else ():
        ax.axvline(x, color="red", lw=3, alpha=0.6)
    if goals is not None:  # beneath each path's own star
        goals = np.asarray(goals)
        ax.plot(goals[:, 0], goals[:, 1], "o", color="red", ms=9, label="goals")
    for i, p in enumerate(paths):
        ax.plot(p["xy"][:, 0], p["xy"][:, 1], color=f"C{i}", lw=2, label=f"path {i + 1}")
        ax.plot(*p["xy"][0], "o", color=f"C{i}")
        if "goal" in p:
            ax.plot(*np.asarray(p["goal"]), "*", color=f"C{i}", ms=14, mec="black")
        blocks_xy = p.get("blocks_xy")
        for b in range(0 if blocks_xy is None else blocks_xy.shape[1]):
            ax.plot(blocks_xy[:, b, 0], blocks_xy[:, b, 1], "--", color=f"C{i}", lw=1.5)
            ax.plot(*blocks_xy[-1, b], "s", color=f"C{i}", ms=7, mec="saddlebrown")
    if plane:
        ax.set_xlim(x_lo, x_hi)
        ax.set_ylim(y_lo, y_hi)
        ax.set_aspect("equal")
    ax.set_xlabel(axes[0])
    ax.set_ylabel(axes[1])
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("paths (dot: start" + (", star: its goal)" if any("goal" in p for p in paths) else ")")
                 + (", bars: hurdles" if marks_x is not None else ""))
    for i, p in enumerate(paths):
        wax = fig.add_subplot(grid[i, 1])
        im = wax.imshow(p["weights"].T, aspect="auto", cmap="viridis", vmin=0.0, vmax=1.0, interpolation="nearest")
        wax.set_yticks(range(len(skill_names)))
        wax.set_yticklabels([s[0].upper() if s else s for s in skill_names])
        wax.set_ylabel(f"path {i + 1}", color=f"C{i}")
        if i == n - 1:
            wax.set_xlabel("step")
        fig.colorbar(im, ax=wax, fraction=0.03)
    fig.suptitle("attention weights per step")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
