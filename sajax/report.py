"""Results on disk: per-seed JSON, a CSV log, learning curves with 95 % confidence bands, a markdown table.

A curve is a list of evaluation points {iteration, env_steps, failed_episodes, success_rate, execution_time}.
"""

from __future__ import annotations

import csv
import math
from typing import Callable, Iterable, Sequence

import numpy as np

from sajax import evaluate
from sajax.io import atomic_path, write_text


def seed_record(seed: int, curve: list[dict], **extra) -> dict:
    """One seed's entry under ``results["runs"][method]``: its curve, the pre-trained (first) and final points."""
    return {"seed": seed, "curve": curve, **extra, "final": curve[-1], "pretrained": curve[0]}


def mean_ci(values: Sequence[float]) -> tuple[float, float]:
    """Mean and half-width of the 95 % Student-t confidence interval (0 for a single seed); NaNs dropped."""
    x = np.asarray([v for v in values if v == v], np.float64)
    if len(x) == 0:
        return math.nan, math.nan
    if len(x) == 1:
        return float(x[0]), 0.0
    from scipy import stats

    return float(x.mean()), float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))


def fmt(values: Sequence[float], digits: int = 2) -> str:
    mean, half = mean_ci(values)
    return "n/a" if mean != mean else f"{mean:.{digits}f} ± {half:.{digits}f}"


def write_csv(path: str, rows: Sequence[dict], fields: Sequence[str]) -> None:
    """Rewrites the whole log atomically: a crash leaves the previous complete file."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(fields), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def counts_subtasks(points: Iterable[dict]) -> bool:
    """Whether evaluation ``points`` carry the subtasks completed per episode (an env that counts them: the
    kitchen), so that tables and curves show them."""
    return all("subtasks" in p for p in points)


def plot_curves(path: str, runs: dict[str, list[list[dict]]], title: str) -> None:
    """Success rate and execution time (and subtasks completed per episode, where the env counts them) vs env
    steps: one line per method, 95 % CI band across seeds."""
    keys = ["success_rate", "execution_time"]
    if counts_subtasks(p for seeds in runs.values() for curve in seeds for p in curve):
        keys.append("subtasks")
    fig, axes = subplots(1, len(keys), figsize=(5.5 * len(keys), 4))
    for method, seeds in runs.items():
        steps = np.asarray([p["env_steps"] for p in seeds[0]], np.float64)
        for ax, key in zip(axes, keys):
            values = [[p[key] for p in curve] for curve in seeds]
            stats = [mean_ci(column) for column in zip(*values)]
            mean = np.asarray([s[0] for s in stats])
            half = np.asarray([s[1] for s in stats])
            (line,) = ax.plot(steps, mean, label=method)
            ax.fill_between(steps, mean - half, mean + half, color=line.get_color(), alpha=0.2)
    axes[0].set_ylabel("success rate")
    axes[0].set_ylim(-0.02, 1.02)
    axes[1].set_ylabel("execution time (env steps)")
    if len(keys) == 3:
        axes[2].set_ylabel("subtasks completed per episode")
    for ax in axes:
        ax.set_xlabel("fine-tuning env steps")
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle(f"{title} (mean and 95 % CI over seeds)")
    save_figure(fig, path)


def subplots(rows: int, cols: int, figsize: tuple[float, float] | None = None, **kwargs):
    """A figure of its own and its axes, drawn to files only: no pyplot, so matplotlib's global backend (and a
    notebook's inline plots) stay as they are; headless hosts need nothing more."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(rows, cols, **kwargs)


def save_figure(fig, path: str) -> None:
    """Writes ``fig`` as a PNG atomically (a crash leaves the previous plot)."""
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)


def summary_table(results: dict, goals: Sequence[tuple[float, float]]) -> str:
    """The markdown summary: pre-trained and final success / execution time (and subtasks completed per episode,
    where the env counts them), then steps to each goal."""
    subtasks = counts_subtasks(s["curve"][-1] for m in results["methods"] for s in results["runs"][m])
    lines = [f"# {results['task']}: " + ", ".join(results["methods"]), "",
             f"Seeds: {results['seeds']}. Evaluation: {results['eval_episodes']} rollouts per point. "
             f"Reference execution time (pre-trained No-Accel): {results['reference_time']:.2f} steps. "
             "Path efficiency: the demos' mean path length over the policy's (successful rollouts; > 1 is shorter).",
             "", *_wall_clock(results),
             "| method | pre-trained success | pre-trained time | final success | final time | env steps |"
             " final path efficiency |" + (" pre-trained subtasks | final subtasks |" if subtasks else ""),
             "|---|---|---|---|---|---|---|" + ("---|---|" if subtasks else "")]
    for method in results["methods"]:
        seeds = results["runs"][method]
        first = [s["curve"][0] for s in seeds]
        last = [s["curve"][-1] for s in seeds]
        lines.append(f"| {method} | {fmt([p['success_rate'] for p in first])} | "
                     f"{fmt([p['execution_time'] for p in first], 1)} | {fmt([p['success_rate'] for p in last])} | "
                     f"{fmt([p['execution_time'] for p in last], 1)} | {int(np.mean([p['env_steps'] for p in last]))} |"
                     f" {path_efficiency(last, results.get('reference_path_length'))} |"
                     + (f" {fmt([p['subtasks'] for p in first])} | {fmt([p['subtasks'] for p in last])} |"
                        if subtasks else ""))
    lines += subtask_times_table(results)
    if goals:
        lines += ["", "Env steps (failed episodes) to first reach (success, speed-up), mean ± 95 % CI over the "
                  "seeds that reached it; [reached / seeds]:", "",
                  *steps_to_goal_table({m: results["runs"][m] for m in results["methods"]}, goals,
                                       results["reference_time"], paper=results.get("paper", ()))]
    return "\n".join(lines) + "\n"


def subtask_times_table(results: dict) -> list[str]:
    """Markdown rows, where the points carry ``time_to_subtasks`` (the kitchen): per method, the final policies'
    mean step at which an episode completed its k-th subtask, for each k some episode reached; [] otherwise."""
    finals = {m: [s["curve"][-1] for s in results["runs"][m]] for m in results["methods"]}
    if not all("time_to_subtasks" in p for points in finals.values() for p in points):
        return []
    per_k = {m: np.asarray([p["time_to_subtasks"] for p in points], np.float64) for m, points in finals.items()}
    reached = np.flatnonzero(~np.isnan(np.concatenate(list(per_k.values()))).all(axis=0))  # counts some seed got to
    if not len(reached):
        return []
    return ["", "Final policies: env steps into an episode at which it completed its k-th subtask (episodes that did):", "",
            "| method | " + " | ".join(f"k = {k + 1}" for k in reached) + " |", "|---|" + "---|" * len(reached),
            *(f"| {m} | " + " | ".join(fmt(t[:, k], 1) for k in reached) + " |" for m, t in per_k.items())]


def path_efficiency(points: Sequence[dict], reference_path: float | None) -> str:
    """The demos' mean path length over each point's (mean ± 95 % CI), or n/a where a length is missing."""
    if not reference_path or not all("path_length" in p for p in points):
        return "n/a"
    return fmt([reference_path / p["path_length"] for p in points])


def steps_to_goal_table(runs: dict[str, list[dict]], goals: Sequence[tuple[float, float]], reference_time: float,
                        extra: Callable[[list[dict]], list[str]] | None = None, extra_names: Sequence[str] = (),
                        paper: Sequence[Sequence] = ()) -> list[str]:
    """Markdown rows: per method (its seed records), env steps (failed episodes) to first reach each (success,
    speed-up) goal, mean ± 95 % CI over the seeds that reached it, [reached / seeds], N/A where none did; beside each
    goal the ``paper``'s (method, success, speed-up, env steps, failed episodes) where it has the goal;
    ``extra`` columns (``extra_names``) from the seed records."""
    papers = {(m, s, x): (steps, failed) for m, s, x, steps, failed in paper}
    in_paper = [(s, x) in {(ps, px) for _, ps, px in papers} for s, x in goals]
    names = [name for (s, x), shown in zip(goals, in_paper)
             for name in [f"({s:g}, ×{x:g})"] + (["the paper"] if shown else [])]
    lines = ["| method | " + " | ".join(names + list(extra_names)) + " |", "|---|" + "---|" * (len(names) + len(extra_names))]
    for method, seeds in runs.items():
        cells = []
        for (s, x), shown in zip(goals, in_paper):
            hits = [evaluate.steps_to_goal(seed["curve"], s, x, reference_time) for seed in seeds]
            reached = [h for h in hits if h is not None]
            if reached:
                steps, half = mean_ci([h["env_steps"] for h in reached])
                failed = np.mean([h["failed_episodes"] for h in reached])
                spread = f" ± {half / 1e3:.1f}K" if len(reached) > 1 else ""
                cells.append(f"{steps / 1e3:.1f}K{spread} ({failed:.0f}) [{len(reached)}/{len(hits)}]")
            else:
                cells.append(f"N/A [0/{len(hits)}]")
            if shown:
                cells.append(_paper_cell(papers.get((method, s, x))))
        lines.append(f"| {method} | " + " | ".join(cells + (extra(seeds) if extra else [])) + " |")
    return lines


def _paper_cell(entry: tuple[float | None, float | None] | None) -> str:
    """'9.3M (16K)', 'N/A' where the paper's runs never reached the goal, '' where the paper has no such row."""
    if entry is None:
        return ""
    steps, failed = entry
    if steps is None:
        return "N/A"
    return f"{steps / 1e6:.1f}M ({failed / 1e3:.1f}K)" if failed is not None else f"{steps / 1e6:.1f}M"


def _wall_clock(results: dict) -> list[str]:
    """'Wall clock on <device>: dppo/pretrain 12 s, ...' and a blank line, or nothing for a run without timings."""
    timings = results.get("timings") or {}
    if not timings:
        return []
    parts = ", ".join(f"{name.removesuffix('_s')} {seconds:.0f} s" for name, seconds in timings.items())
    return [f"Wall clock on {results.get('device', 'the device')}: {parts}.", ""]


def write_summary(path: str, results: dict, goals: Sequence[tuple[float, float]]) -> None:
    write_text(path, summary_table(results, goals))
