"""Reads an OMPL benchmark log with OMPL's own `ompl_benchmark_statistics` (PyPI `ompl`)
into its SQLite database and prints what the database holds, as one JSON object:
the experiments (name, run count, seed, the experiment properties vrm writes) and per
planner the number of runs, their `solved` column and their `status` values.

Usage: python ompl_log_check.py LOG [LOG ...] DB   (several logs go into one database)
"""

import json
import sqlite3
import sys

from ompl.ompl_benchmark_statistics import main as ompl_benchmark_statistics


def read(db):
    conn = sqlite3.connect(db)
    c = conn.cursor()
    experiments = [
        {"name": name, "runcount": runcount, "seed": seed, "samples": samples, "k": k, "metric": metric}
        for name, runcount, seed, samples, k, metric in c.execute(
            "SELECT name, runcount, seed, samples, k, metric FROM experiments ORDER BY id"
        )
    ]
    planners = {}
    columns = {row[1] for row in c.execute("PRAGMA table_info(runs)")}
    validated = "runs.edges_validated" if "edges_validated" in columns else "NULL"  # only vrm's logs have it
    for name, solved, status, correct, length, states, validated in c.execute(
        f"""SELECT plannerConfigs.name, runs.solved, runs.status, runs.correct_solution,
                  runs.solution_length, runs.graph_states, {validated}
           FROM runs JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id ORDER BY runs.id"""
    ):
        p = planners.setdefault(
            name, {"runs": 0, "solved": [], "status": [], "correct": [], "length": [], "graph_states": [], "edges_validated": []}
        )
        p["runs"] += 1
        p["solved"].append(solved)
        p["status"].append(status)
        p["correct"].append(correct)
        p["length"].append(length)
        p["graph_states"].append(states)
        p["edges_validated"].append(validated)
    enums = {value: description for _, value, description in c.execute("SELECT * FROM enums WHERE name = 'status'")}
    best = [row[0] for row in c.execute("SELECT plannerid FROM bestPlannerConfigs")]
    return {"experiments": experiments, "planners": planners, "status_enum": enums, "best_planner_configs": len(best)}


def main():
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    logs, db = sys.argv[1:-1], sys.argv[-1]
    # OMPL's own command line, exactly as a user runs it: ompl_benchmark_statistics -d DB LOG...
    sys.argv = ["ompl_benchmark_statistics", "-d", db, *logs]
    saved = sys.stdout
    sys.stdout = sys.stderr  # it prints progress; stdout is ours
    try:
        ompl_benchmark_statistics()
    finally:
        sys.stdout = saved
    print(json.dumps(read(db)))


if __name__ == "__main__":
    main()
