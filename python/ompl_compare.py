"""The model-based baseline: OMPL's PRM and PRM* (PyPI `ompl`) on the same start/goal
pairs as `vrm eval plan --ompl-log FILE`, with the simulator's true geometry as the
validity checker -- what a user with a full robot model would run.

The geometry is read from the scenario TOML (planar arms only: capsule links of the
given widths, disc and convex polygon obstacles, touching counts as collision -- the
same model as vrm_sim's exact collision test). Each joint rotates fully, so the
configuration space is a torus; OMPL 2.0.1's Python bindings crash on compound SO(2)
state spaces here, so the torus is unrolled: a real box [-2pi, 2pi]^d with the
geometry periodic, and every image of the goal (goal + 2pi*k inside the box) a goal
state. A path to any image is a path on the torus.

Writes an OMPL benchmark log (one experiment, one planner per --planners entry,
geometric_<name>, one run per pair) and prints a JSON summary. Each run's path is
checked afterwards by the gold standard (joint interpolation at 1 degree).

Planners: RRTConnect (single query: a new tree per pair, --time seconds each) and PRM /
PRM* (OMPL's PRMstar), which are multi-query roadmap planners like vrm: one roadmap per
planner, grown once by OMPL's own single-threaded `growRoadmap` for --roadmap-time
seconds (or to --roadmap-milestones milestones, whatever the machine's load), then each pair is a query on it (its time: `solve` adding the start and every
goal image as milestones, plus further `growRoadmap` steps of 0.1 s while the query is
not solved, up to --time). `solve` is always given an already expired termination
condition: with ompl 2.0.1 from PyPI, PRM's `solve` runs the roadmap construction or the
solution check in a second thread, which hangs once it calls the Python validity checker
(the binding holds the GIL while solve waits); with an expired condition that thread
returns at once, `solve` adds the query's milestones in the calling thread, and returns
the shortest roadmap path (A*) from the start towards the goal, reported as an
"approximate" solution -- it is a solution exactly when it ends at a goal state, which
is how it is judged here. LazyPRM has no Python binding in ompl 2.0.1.

Usage: python ompl_compare.py PAIRS_JSON SCENARIO_TOML OUT_LOG [--time 1.0] [--seed 1]
       [--planners RRTConnect,PRM,PRMstar] [--roadmap-time 30 | --roadmap-milestones N]
"""

import argparse
import json
import math
import socket
import sys
import time
import tomllib

from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

TAU = 2.0 * math.pi


def seg_seg_dist(a, b, c, d):
    """Distance between segments a-b and c-d in the plane."""

    def point_seg(p, s, e):
        ex, ey = e[0] - s[0], e[1] - s[1]
        l2 = ex * ex + ey * ey
        t = 0.0 if l2 == 0 else max(0.0, min(1.0, ((p[0] - s[0]) * ex + (p[1] - s[1]) * ey) / l2))
        return math.hypot(p[0] - s[0] - t * ex, p[1] - s[1] - t * ey)

    def cross(o, p, q):
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])

    d1, d2, d3, d4 = cross(c, d, a), cross(c, d, b), cross(a, b, c), cross(a, b, d)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 != 0 and d2 != 0 and d3 != 0 and d4 != 0:
        return 0.0
    return min(point_seg(a, c, d), point_seg(b, c, d), point_seg(c, a, b), point_seg(d, a, b))


def point_in_convex(p, poly):
    if len(poly) < 3:
        return False
    sign = 0
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        c = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
        if c != 0:
            s = 1 if c > 0 else -1
            if sign == 0:
                sign = s
            elif s != sign:
                return False
    return True


def core_distance(p, q):
    """Distance between two cores (a point, a segment or a convex polygon)."""
    if point_in_convex(p[0], q) or point_in_convex(q[0], p):
        return 0.0

    def edges(v):
        if len(v) == 1:
            return [(v[0], v[0])]
        if len(v) == 2:
            return [(v[0], v[1])]
        return [(v[i], v[(i + 1) % len(v)]) for i in range(len(v))]

    return min(seg_seg_dist(a, b, c, d) for a, b in edges(p) for c, d in edges(q))


class PlanarArm:
    def __init__(self, scenario):
        robot = scenario["robot"]
        if robot.get("kind") != "planar":
            raise SystemExit(f"ompl_compare.py: robot kind {robot.get('kind')!r}: only planar arms are modelled")
        self.base = tuple(robot.get("base", [0.0, 0.0]))
        self.links = [(l["length"], 0.5 * l["width"]) for l in robot["links"]]
        self.base_disc = robot.get("base_disc")
        self.obstacles = []
        for o in scenario.get("obstacles", []):
            if o["kind"] == "disc":
                self.obstacles.append(([tuple(o["center"])], o["radius"]))
            elif o["kind"] == "polygon":
                self.obstacles.append(([tuple(v) for v in o["vertices"]], 0.0))
            else:
                raise SystemExit(f"ompl_compare.py: obstacle kind {o['kind']!r} is not modelled")
        self.checks = 0

    def collides(self, q):
        self.checks += 1
        x, y = self.base
        angle = 0.0
        bodies = []
        if self.base_disc:
            bodies.append(([(x, y)], self.base_disc["radius"]))
        for (length, r), a in zip(self.links, q):
            angle += a
            nx, ny = x + length * math.cos(angle), y + length * math.sin(angle)
            bodies.append(([(x, y), (nx, ny)], r))
            x, y = nx, ny
        return any(core_distance(b, o) <= rb + ro for b, rb in bodies for o, ro in self.obstacles)

    def edge_is_safe(self, a, b, step):
        """The gold standard on an unrolled path: the straight joint motion from a to b
        (in the unrolled box that is the motion the robot makes, wrapping included),
        steps of at most `step` per joint."""
        delta = [y - x for x, y in zip(a, b)]
        n = max(1, math.ceil(max(abs(d) for d in delta) / step))
        return all(not self.collides([x + d * i / n for x, d in zip(a, delta)]) for i in range(n + 1))


def goal_images(goal, low, high):
    """Every goal + 2*pi*k inside the box."""
    images = [[]]
    for g in goal:
        options = [g + TAU * k for k in (-1, 0, 1) if low <= g + TAU * k <= high]
        images = [img + [o] for img in images for o in options]
    return images


SINGLE_QUERY = {"RRTConnect"}
ROADMAP = {"PRM", "PRMstar"}


def space_information(arm, dof, low, high, step):
    """The unrolled joint box with the true geometry as validity checker, motions
    checked at about the gold standard's step."""
    space = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    bounds.setLow(low)
    bounds.setHigh(high)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: not arm.collides([s[j] for j in range(dof)]))
    si.setStateValidityCheckingResolution(step / space.getMaximumExtent())
    si.setup()
    return si


def solution_joints(pdef, dof):
    path = pdef.getSolutionPath()
    return [[path.getState(k)[j] for j in range(dof)] for k in range(path.getStateCount())]


def roadmap_query(planner, pdef, images, dof, time_limit):
    """One query on a PRM roadmap (see the module docs): the path's joints when the
    roadmap joins the start to a goal image within `time_limit` seconds, else None."""
    expired = ob.timedPlannerTerminationCondition(0.0)
    started = time.time()
    planner.setProblemDefinition(pdef)  # PRM: also clears the previous query
    # Each solve adds the start once and one more goal image as a milestone.
    for _ in images:
        planner.solve(expired)
    while True:
        if pdef.hasSolution():
            qs = solution_joints(pdef, dof)
            end = qs[-1]
            if any(max(abs(a - b) for a, b in zip(end, img)) < 1e-9 for img in images):
                return qs
        if time.time() - started >= time_limit:
            return None
        planner.growRoadmap(0.1)
        pdef.clearSolutionPaths()
        planner.solve(expired)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("pairs")
    parser.add_argument("scenario")
    parser.add_argument("log")
    parser.add_argument("--time", type=float, default=1.0, help="seconds per run")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--planners", default="RRTConnect,PRM,PRMstar", help="OMPL geometric planners: RRTConnect, PRM, PRMstar")
    parser.add_argument("--roadmap-time", type=float, default=30.0, help="seconds of roadmap growth before PRM's first query")
    parser.add_argument(
        "--roadmap-milestones",
        type=int,
        default=None,
        help="grow PRM's roadmap to this many milestones instead of for --roadmap-time (the same roadmap however loaded the machine is)",
    )
    args = parser.parse_args()
    with open(args.pairs) as f:
        pairs = json.load(f)
    with open(args.scenario, "rb") as f:
        arm = PlanarArm(tomllib.load(f))
    dof = len(arm.links)
    step = pairs.get("gold_step_rad", math.radians(1.0))
    ou.setLogLevel(ou.LOG_WARN) if hasattr(ou, "setLogLevel") else None
    if hasattr(ou, "RNG") and hasattr(ou.RNG, "setSeed"):
        ou.RNG.setSeed(args.seed)

    low, high = -TAU, TAU
    results, roadmaps = {}, {}
    started = time.time()
    for name in args.planners.split(","):
        if name not in SINGLE_QUERY and name not in ROADMAP:
            raise SystemExit(f"ompl_compare.py: planner {name!r}: use RRTConnect, PRM or PRMstar")
        si = space_information(arm, dof, low, high, step)
        planner = None
        if name in ROADMAP:
            planner = getattr(og, name)(si)
            planner.setProblemDefinition(ob.ProblemDefinition(si))
            planner.setup()
            arm.checks = 0
            t = time.time()
            if args.roadmap_milestones is None:
                planner.growRoadmap(args.roadmap_time)
            else:
                enough = args.roadmap_milestones
                planner.growRoadmapPtc(ob.PlannerTerminationCondition(lambda: planner.milestoneCount() >= enough))
            roadmaps[name] = {"time_s": time.time() - t, "milestones": planner.milestoneCount(), "checks": arm.checks}
        runs = []
        for i, pair in enumerate(pairs["pairs"]):
            if name in SINGLE_QUERY:
                si = space_information(arm, dof, low, high, step)
            pdef = ob.ProblemDefinition(si)
            start = si.allocState()
            for j in range(dof):
                start[j] = pair["start"][j]
            pdef.addStartState(start)
            goals = ob.GoalStates(si)
            images = goal_images(pair["goal"], low, high)
            for img in images:
                g = si.allocState()
                for j in range(dof):
                    g[j] = img[j]
                goals.addState(g)
            pdef.setGoal(goals)
            arm.checks = 0
            t = time.time()
            if name in SINGLE_QUERY:
                planner = getattr(og, name)(si)
                planner.setProblemDefinition(pdef)
                planner.setup()
                planner.solve(args.time)
                qs = solution_joints(pdef, dof) if pdef.hasExactSolution() else None
            else:
                qs = roadmap_query(planner, pdef, images, dof, args.time)
            elapsed = time.time() - t
            length, states, correct = float("nan"), 0, False
            if qs is not None:
                length = sum(math.sqrt(sum((y - x) ** 2 for x, y in zip(a, b))) for a, b in zip(qs, qs[1:]))
                states = len(qs)
                correct = all(arm.edge_is_safe(a, b, step) for a, b in zip(qs, qs[1:]))
            pd = ob.PlannerData(si)
            planner.getPlannerData(pd)
            runs.append(
                {
                    "time": elapsed,
                    "solved": qs is not None,
                    "length": length,
                    "graph_states": pd.numVertices(),
                    "correct": bool(correct),
                    "status": 6 if qs is not None else 4,
                    "checks": arm.checks,
                    "path_states": states,
                    "solvable": (pairs.get("solvable") or [None] * len(pairs["pairs"]))[i],
                }
            )
        results[name] = runs
    total = time.time() - started
    write_log(args, pairs, results, roadmaps, total)
    summary = {}
    for name, runs in results.items():
        solvable = [r for r in runs if r["solvable"]]
        found = [r for r in runs if r["solved"]]
        summary[name] = {
            "runs": len(runs),
            "solved": len(found),
            "solved_solvable": sum(1 for r in solvable if r["solved"]),
            "solvable": len(solvable),
            "correct": sum(1 for r in found if r["correct"]),
            "mean_time_s": sum(r["time"] for r in runs) / max(1, len(runs)),
            "mean_length_rad": sum(r["length"] for r in found) / max(1, len(found)) if found else None,
            "mean_collision_checks": sum(r["checks"] for r in runs) / max(1, len(runs)),
            "roadmap": roadmaps.get(name),
        }
    print(json.dumps({"time_limit_s": args.time, "planners": summary}))


def write_log(args, pairs, results, roadmaps, total):
    props = [
        "time REAL",
        "solved BOOLEAN",
        "solution length REAL",
        "graph states INTEGER",
        "correct solution BOOLEAN",
        "status ENUM",
        "collision checks INTEGER",
        "solvable BOOLEAN",
    ]
    status = "Unknown status|Invalid start|Invalid goal|Unrecognized goal type|Timeout|Approximate solution|Exact solution|Crashed|Abort|Infeasible"
    runs_n = len(pairs["pairs"])
    lines = [
        "OMPL version 2.0.1",
        f"Experiment ompl_model_based_{pairs.get('scenario_name', 'scenario')}",
        "0 experiment properties",
        f"Running on {socket.gethostname()}",
        f"Starting at {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}",
        "<<<|",
        f"python/ompl_compare.py: OMPL planners with the true geometry on the pairs of {args.pairs}; "
        "solution length in joint space (radians), correct = gold standard at 1 degree.",
        "|>>>",
        f"{args.seed} is the random seed",
        f"{args.time} seconds per run",
        "0 MB per run",
        f"{runs_n} runs per planner",
        f"{total} seconds spent to collect the data",
        "1 enum types",
        f"status|{status}",
        f"{len(results)} planners",
    ]
    for name, runs in results.items():
        common = []
        if name in roadmaps:
            r = roadmaps[name]
            common = [f"roadmap_time REAL = {r['time_s']}", f"roadmap_milestones INTEGER = {r['milestones']}"]
        lines += [f"geometric_{name}", f"{len(common)} common properties", *common, f"{len(props)} properties for each run", *props]
        lines.append(f"{len(runs)} runs")
        for r in runs:
            vals = [
                r["time"],
                int(r["solved"]),
                "nan" if math.isnan(r["length"]) else r["length"],
                r["graph_states"],
                int(r["correct"]),
                r["status"],
                r["checks"],
                "" if r["solvable"] is None else int(r["solvable"]),
            ]
            lines.append("".join(f"{v}; " for v in vals))
        lines.append(".")
    with open(args.log, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
