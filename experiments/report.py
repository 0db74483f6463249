"""The paper-style comparison from one or more runs: a steps-to-goal table and learning curves.

    python experiments/report.py runs/maze_a runs/maze_b --goals 0.95,2 0.95,2.5 --out runs/maze_report

Each argument is a run directory (or its results.json). A run that stopped before writing results.json
(killed, out of time) is read from its log.csv files: the evaluations it made. Methods met in several runs
are merged (their seeds pooled); the reference execution time is the pre-trained No-Accel policy's over all runs that have
it. Path efficiency is the demos' mean path length over the policy's (successful rollouts). Writes
report.md and curves.png under --out and prints the table.
"""

from __future__ import annotations

import csv
import dataclasses
import glob
import json
import os

import numpy as np
import tyro

from sajax import experiment, report
from sajax.io import write_text


def load(path: str) -> dict:
    if os.path.isdir(path) and not os.path.exists(os.path.join(path, "results.json")):
        return load_unfinished(path)
    path = os.path.join(path, "results.json") if os.path.isdir(path) else path
    if not os.path.exists(path):
        raise SystemExit(f"error: {path} does not exist (give run directories or their results.json)")
    with open(path) as f:
        results = json.load(f)
    config_file = os.path.join(os.path.dirname(path), "config.json")
    if "v" not in results and os.path.exists(config_file):  # results.json written before it recorded Accel's tempo
        with open(config_file) as f:
            results["v"] = json.load(f).get("v")
    return results


INT_FIELDS = ("iteration", "env_steps", "failed_episodes", "diverged_chunks")
FLOAT_FIELDS = ("success_rate", "execution_time", "path_length", "subtasks")


def load_unfinished(run_dir: str) -> dict:
    """The results of a run without results.json, rebuilt from its config.json and log*.csv evaluations."""
    logs = sorted(glob.glob(os.path.join(run_dir, "log*.csv")))
    if not logs or not os.path.exists(os.path.join(run_dir, "config.json")):
        raise SystemExit(f"error: {run_dir} has neither results.json nor config.json + log.csv (not a sajax run)")
    with open(os.path.join(run_dir, "config.json")) as f:
        config = json.load(f)
    curves: dict[tuple[str, int], list[dict]] = {}
    for log in logs:
        with open(log, newline="") as f:
            for row in csv.DictReader(f):
                point = {k: int(row[k]) for k in INT_FIELDS if row.get(k)}
                point.update({k: float(row[k]) for k in FLOAT_FIELDS if row.get(k)})
                curves.setdefault((row["method"], int(row["seed"])), []).append(point)
    runs: dict[str, list[dict]] = {}
    for (method, seed), curve in curves.items():
        runs.setdefault(method, []).append(report.seed_record(seed, curve))
    return {"task": config["task"], "runs": runs, "reference_time": float("nan"), "v": config.get("v"),
            "eval_episodes": config["eval_episodes"], "reference_path_length": None}


def merge(results: list[dict]) -> dict:
    runs: dict[str, list[dict]] = {}
    for result in results:
        for method, seeds in result["runs"].items():
            runs.setdefault(method, []).extend(seeds)
    noaccel = [s["pretrained"]["execution_time"] for s in runs.get("noaccel", [])]
    reference = float(np.nanmean(noaccel)) if noaccel else float(results[0]["reference_time"])
    return {"task": results[0]["task"], "runs": runs, "reference_time": reference,
            "eval_episodes": results[0]["eval_episodes"],
            "reference_path_length": results[0].get("reference_path_length"),
            "paper": paper_table(results[0]["task"], results[0].get("v"))}


def paper_table(task: str, v: float | None) -> tuple:
    """The paper's Table 1 entries of a task (its experiment file's ``paper``) for a run whose Accel plays at tempo
    ``v`` (no Accel rows where it is unknown), none for other tasks."""
    if task not in experiment.NAMES:
        return ()
    return experiment.load(task).paper_rows(v)


def table(merged: dict, goals: list[tuple[float, float]]) -> str:
    subtasks = report.counts_subtasks(seed["final"] for seeds in merged["runs"].values() for seed in seeds)

    def finals(seeds: list[dict]) -> list[str]:
        last = [seed["final"] for seed in seeds]
        return [report.fmt([p["success_rate"] for p in last]), report.fmt([p["execution_time"] for p in last], 1),
                report.path_efficiency(last, merged["reference_path_length"])] + (
                    [report.fmt([p["subtasks"] for p in last])] if subtasks else [])

    lines = [f"# {merged['task']}: env steps (failed episodes) to first reach (success rate, speed-up)", "",
             f"Reference: pre-trained No-Accel execution time {merged['reference_time']:.2f} steps. "
             "Mean ± 95 % CI over the seeds that reached the goal; [reached / seeds]; N/A when none did.", "",
             *report.steps_to_goal_table(merged["runs"], goals, merged["reference_time"], finals,
                                         ("final success", "final time", "final path efficiency")
                                         + (("final subtasks",) if subtasks else ()), merged["paper"])]
    return "\n".join(lines) + "\n"


@dataclasses.dataclass(frozen=True)
class Args:
    runs: tyro.conf.Positional[tuple[str, ...]]
    """run directories or results.json files"""
    goals: tuple[str, ...] = ("0.95,2", "0.95,2.5")
    """SUCCESS,SPEEDUP pairs"""
    out: str = "runs/report"
    """where report.md and curves.png go"""


def main(argv: list[str] | None = None) -> str:
    args = tyro.cli(Args, args=argv, description=__doc__.splitlines()[0])
    if not args.runs:
        raise SystemExit("error: give one or more run directories (or their results.json)")
    try:
        goals = [tuple(float(v) for v in g.split(",")) for g in args.goals]
        assert all(len(g) == 2 for g in goals)
    except (ValueError, AssertionError):
        raise SystemExit(f"error: --goals takes SUCCESS,SPEEDUP pairs such as 0.95,2 (got {args.goals})") from None
    merged = merge([load(r) for r in args.runs])
    text = table(merged, goals)
    os.makedirs(args.out, exist_ok=True)
    write_text(os.path.join(args.out, "report.md"), text)
    report.plot_curves(os.path.join(args.out, "curves.png"),
                       {m: [s["curve"] for s in seeds] for m, seeds in merged["runs"].items()}, merged["task"])
    print(text)
    return text


if __name__ == "__main__":
    main()
