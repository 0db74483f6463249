"""experiments/report.py: the steps-to-goal table from several runs, N/A when a goal is never reached, and from
the log of a run that stopped before writing results.json."""

import json
import os

from experiments import report as report_script
from sajax import experiment, report
from sajax.pipeline import LOG_FIELDS


def point(steps, failed, success, time, path=5.0):
    return {"iteration": steps // 100, "env_steps": steps, "failed_episodes": failed, "success_rate": success,
            "execution_time": time, "path_length": path}


def fake_run(path, method, curves):
    seeds = [{"seed": i, "curve": c, "final": c[-1], "pretrained": c[0], "goals": []} for i, c in enumerate(curves)]
    os.makedirs(path)
    json.dump({"task": "maze", "runs": {method: seeds}, "reference_time": 20.0, "eval_episodes": 400,
               "reference_path_length": 6.0}, open(os.path.join(path, "results.json"), "w"))


def test_table_from_two_runs(tmp_path):
    fake_run(tmp_path / "a", "noaccel", [[point(0, 0, 1.0, 20.0), point(1000, 3, 1.0, 12.0)],
                                          [point(0, 0, 1.0, 20.0), point(1000, 5, 0.9, 9.0)]])
    fake_run(tmp_path / "b", "speedaug", [[point(0, 0, 0.96, 10.0, 4.0), point(1000, 1, 1.0, 8.0, 4.0)]])
    text = report_script.main([str(tmp_path / "a"), str(tmp_path / "b" / "results.json"),
                                 "--goals", "0.95,1.5", "0.95,2", "0.99,3", "--out", str(tmp_path / "out")])
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]] for line in text.splitlines()
            if line.startswith("| ") and "method" not in line}
    assert rows["noaccel"][0] == "1.0K (3) [1/2]"  # seed 1 is fast enough but fails the success bar
    assert rows["noaccel"][1] == "N/A [0/2]"
    assert rows["speedaug"][1] == "0.0K (0) [1/1]"  # x2 at the pre-trained point already
    assert rows["speedaug"][2] == "N/A [0/1]"
    assert rows["speedaug"][5] == "1.50 ± 0.00"  # path efficiency 6 / 4
    assert os.path.getsize(tmp_path / "out" / "curves.png") > 0 and (tmp_path / "out" / "report.md").exists()


def test_steps_to_a_goal_carry_their_interval_over_the_seeds_that_reached_it():
    seeds = [{"curve": [point(0, 0, 0.5, 20.0), point(t, 2 * i, 1.0, 9.0)]} for i, t in enumerate((1000, 3000))]
    rows = report.steps_to_goal_table({"speedaug": seeds}, [(0.95, 2)], 20.0)
    assert rows[-1] == "| speedaug | 2.0K ± 12.7K (1) [2/2] |"  # t(0.975, 1) x std 1414 / sqrt 2


def test_table_from_an_unfinished_run(tmp_path):
    """A run killed mid fine-tuning has config.json and log.csv but no results.json: its evaluations still count."""
    run = tmp_path / "killed"
    os.makedirs(run)
    json.dump({"task": "lift", "eval_episodes": 200}, open(run / "config.json", "w"))
    rows = [{"method": m, "seed": 0, **point(steps, failed, success, time)} | {"losses/pg": 0.1}
            for m, curve in {"noaccel": [(0, 0, 1.0, 50.0), (3200, 9, 1.0, 40.0)],
                             "speedaug": [(0, 0, 0.99, 34.0), (3200, 4, 1.0, 24.0)]}.items()
            for steps, failed, success, time in curve]
    report.write_csv(str(run / "log.csv"), rows, LOG_FIELDS)
    text = report_script.main([str(run), "--goals", "0.99,2", "--out", str(tmp_path / "out")])
    assert "pre-trained No-Accel execution time 50.00" in text
    cells = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:4]] for line in text.splitlines()
             if line.startswith("| ") and "method" not in line}
    # beside each goal, the paper's Table 1 (experiments/lift_dppo.py's paper)
    assert "| (0.99, ×2) | the paper |" in text
    assert cells == {"noaccel": ["N/A [0/1]", "3.6M (5.5K)"], "speedaug": ["3.2K (4) [1/1]", "0.7M (1.4K)"]}


def test_the_papers_accel_row_is_the_runs_tempo(tmp_path):
    """The paper ran Accel at tempos 2 and 3: a run's Accel is set beside the paper's Accel at its own --v (from
    config.json where results.json predates recording it), and beside no paper row at a tempo the paper did not run."""
    can = experiment.load("can")
    assert ("accel", 0.99, 2.0, 2.1e6, 5.6e3) in can.paper_rows(3.0)
    assert ("accel", 0.99, 2.0, 3.7e6, 5.0e3) in can.paper_rows(2.0)
    assert not any(row[0].startswith("accel") for row in can.paper_rows(2.5))
    assert len(can.paper_rows(3.0)) == len(can.paper_rows(2.5)) + 2  # the other methods' rows kept as they are
    for v, paper in ((3.0, "2.1M (5.6K)"), (2.0, "3.7M (5.0K)")):
        run = tmp_path / f"v{v:g}"
        os.makedirs(run)
        seeds = [report.seed_record(0, [point(0, 0, 0.5, 60.0), point(1000, 2, 1.0, 55.0)])]
        json.dump({"task": "can", "runs": {"accel": seeds}, "reference_time": 130.0, "eval_episodes": 400},
                  open(run / "results.json", "w"))
        json.dump({"task": "can", "v": v}, open(run / "config.json", "w"))
        text = report_script.main([str(run), "--goals", "0.99,2", "--out", str(tmp_path / "out")])
        row = next(line for line in text.splitlines() if line.startswith("| accel"))
        assert [c.strip() for c in row.split("|")[2:4]] == ["1.0K (2) [1/1]", paper]


def test_subtasks_counted_by_the_env_are_reported(tmp_path):
    """The kitchen's evaluation points carry subtasks completed per episode: the summary, the report's table and
    the curves show them; other tasks' tables stay as they were."""
    curves = [[point(0, 0, 0.5, 300.0) | {"subtasks": 3.0}, point(1000, 2, 0.75, 250.0) | {"subtasks": 3.5}]]
    results = {"task": "kitchen", "methods": ["speedaug"], "seeds": 1, "eval_episodes": 4, "reference_time": 300.0,
               "runs": {"speedaug": [report.seed_record(0, c) for c in curves]}}
    summary = report.summary_table(results, [(0.99, 1.5)])
    header, _, row = [line for line in summary.splitlines() if line.startswith("|")][:3]
    assert header.endswith("| pre-trained subtasks | final subtasks |")
    assert row.endswith("| 3.00 ± 0.00 | 3.50 ± 0.00 |")
    report.plot_curves(str(tmp_path / "curves.png"), {"speedaug": curves}, "kitchen")
    assert os.path.getsize(tmp_path / "curves.png") > 0
    fake_run(tmp_path / "run", "speedaug", curves)
    text = report_script.main([str(tmp_path / "run"), "--goals", "0.99,1.5", "--out", str(tmp_path / "out")])
    assert "| final subtasks |" in text and "| 3.50 ± 0.00 |" in text
    del results["runs"]["speedaug"][0]["curve"][-1]["subtasks"]
    assert "subtasks" not in report.summary_table(results, [])


def test_time_to_each_subtask_count_is_tabled_for_the_counts_reached():
    """Two seeds' final points: the k-th subtask's mean completion step over the seeds that have one, the counts
    no episode reached left out; no table where the points carry no such times."""
    nan = float("nan")
    finals = [[100.0, 180.0, nan, nan], [120.0, nan, nan, nan]]
    runs = {"speedaug": [report.seed_record(s, [point(0, 0, 0.5, 300.0) | {"time_to_subtasks": t}])
                         for s, t in enumerate(finals)]}
    results = {"methods": ["speedaug"], "runs": runs}
    rows = report.subtask_times_table(results)
    assert rows[3] == "| method | k = 1 | k = 2 |" and rows[-1].startswith("| speedaug | 110.0 ± ")
    assert rows[-1].endswith("| 180.0 ± 0.0 |")
    del runs["speedaug"][1]["curve"][-1]["time_to_subtasks"]
    assert report.subtask_times_table(results) == []
