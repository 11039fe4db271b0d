"""Reads a Rerun .rrd file with Rerun's own tools (rerun-sdk, pinned in requirements.txt) and
prints what it holds as JSON, for crates/vrm_rerun/tests/rrd_python.rs to assert on.

    python rrd_check.py FILE.rrd

- `verify`: `rerun rrd verify FILE.rrd` (the CLI of the same wheel; checks the footer too):
  its exit status and output.
- `recordings`, `blueprints`: the stores in the file.
- `entities`: per entity path of the recording store: archetypes, whether it is static,
  timelines, number of chunks and of rows, per component the instance count in the last row (by row id),
  and for some components the values of the last row (class-id histogram, points per line
  strip, text, bar-chart length, image size) and the range of each timeline.
- `series`: per entity with Scalars, every value in row order (the live service's time series).
- `preservation`: when `/roadmap/edges` holds every edge (not thinned), the mean fraction of a
  node's graph neighbours (from the edges' end points) among its nearest nodes in the logged
  `/roadmap/nodes` positions, over at most 500 nodes: how well the drawn embedding keeps the
  roadmap's neighbourhoods, computed here independently of vrm.
- `views`: the blueprint's views: class and origin.
"""

import json
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

from rerun.experimental import RrdReader


def rerun_cli() -> str:
    # The `rerun` executable of this interpreter's environment.
    exe = Path(sys.executable).parent / "rerun"
    return str(exe) if exe.exists() else "rerun"


def verify(path: str) -> dict:
    env = dict(os.environ, CI="1")  # rerun's CLI sends no usage data on CI
    p = subprocess.run([rerun_cli(), "rrd", "verify", path], capture_output=True, text=True, env=env)
    return {"ok": p.returncode == 0, "status": p.returncode, "output": (p.stdout + p.stderr)[-4000:]}


def summarise_value(component: str, value):
    """What to report of the last row's value of a component."""
    if value is None:
        return None
    if component.endswith(":class_ids"):
        return {str(k): v for k, v in sorted(Counter(value).items())}
    if component.endswith(":strips"):
        return [len(s) for s in value]
    if component.endswith(":text"):
        return value[0] if value else None
    if component.endswith(":values") and component.startswith("BarChart"):
        # A tensor: {"shape": [n], "buffer": <union of typed lists>}.
        v = value[0] if value else None
        shape = v.get("shape") if isinstance(v, dict) else None
        return {"len": int(shape[0]) if shape else None}
    if component.endswith(":format"):
        f = value[0] if value else None
        return {"width": f["width"], "height": f["height"]} if f else None
    if component.endswith(":class_identifier") or component.endswith(":space_origin"):
        return value[0] if value else None
    return None


def read_store(reader: RrdReader, store) -> dict:
    entities: dict = {}
    last_row: dict = {}  # (entity, component) -> (row id, value)
    series: dict = {}  # entity -> [(row id, value)]
    for chunk in reader.stream(store=store):
        e = chunk.entity_path
        info = entities.setdefault(
            e, {"archetypes": set(), "static": chunk.is_static, "timelines": set(), "chunks": 0, "rows": 0, "last": {}, "values": {}, "time_range": {}}
        )
        info["chunks"] += 1
        info["static"] = info["static"] and chunk.is_static
        info["rows"] += chunk.num_rows
        rb = chunk.to_record_batch()
        row_ids = rb.column("rerun.controls.RowId").to_pylist()
        for i, field in enumerate(rb.schema):
            meta = {k.decode(): v.decode() for k, v in (field.metadata or {}).items()}
            kind = meta.get("rerun:kind")
            if kind == "index":
                name = meta.get("rerun:index_name", field.name)
                info["timelines"].add(name)
                if name != "log_time":
                    col = rb.column(i).cast("int64").to_pylist()
                    vals = [v for v in col if v is not None]
                    if vals:
                        lo, hi = info["time_range"].get(name, (min(vals), max(vals)))
                        info["time_range"][name] = (min(lo, min(vals)), max(hi, max(vals)))
            elif kind == "data":
                arch = meta.get("rerun:archetype")
                if arch:
                    info["archetypes"].add(arch.rsplit(".", 1)[-1])
                comp = meta.get("rerun:component", field.name)
                col = rb.column(i)
                for r in range(rb.num_rows):
                    v = col[r].as_py()
                    if v is None:
                        continue
                    key = (e, comp)
                    if key not in last_row or row_ids[r] > last_row[key][0]:
                        last_row[key] = (row_ids[r], v)
                    if comp == "Scalars:scalars":
                        series.setdefault(e, []).append((row_ids[r], v[0] if isinstance(v, list) else v))
                    if e in ("/roadmap/nodes", "/roadmap/edges") and comp in ("Points3D:positions", "LineStrips3D:strips"):
                        key = (e, "full")
                        if key not in last_row or row_ids[r] > last_row[key][0]:
                            last_row[key] = (row_ids[r], v)
    full = {e: v for (e, comp), (_, v) in last_row.items() if comp == "full"}
    for (e, comp), (_, v) in list(last_row.items()):
        if comp == "full":
            continue
        entities[e]["last"][comp] = len(v) if isinstance(v, list) else 1
        s = summarise_value(comp, v)
        if s is not None:
            entities[e]["values"][comp] = s
    for e, values in series.items():
        entities[e]["series"] = [v for _, v in sorted(values, key=lambda rv: rv[0])]
    if "/roadmap/nodes" in full and "/roadmap/edges" in full:
        entities["/roadmap/nodes"]["preservation"] = preservation(full["/roadmap/nodes"], full["/roadmap/edges"])
    for info in entities.values():
        info["archetypes"] = sorted(info["archetypes"])
        info["timelines"] = sorted(info["timelines"])
        info["time_range"] = {k: list(v) for k, v in info["time_range"].items()}
    return entities


def preservation(positions, strips):
    """Mean share of each node's graph neighbours among its nearest points (see the docs)."""
    import numpy as np

    pos = np.asarray(positions, dtype=np.float64)
    index = {tuple(p): i for i, p in enumerate(positions)}
    neighbours = [set() for _ in positions]
    for s in strips:
        a, b = index.get(tuple(s[0])), index.get(tuple(s[-1]))
        if a is None or b is None or a == b:
            continue
        neighbours[a].add(b)
        neighbours[b].add(a)
    n = len(positions)
    m = min(500, n)
    shares = []
    for t in range(m):
        i = t * n // m
        nb = neighbours[i]
        if not nb:
            continue
        d = ((pos - pos[i]) ** 2).sum(axis=1)
        d[i] = np.inf
        near = set(np.argsort(d, kind="stable")[: len(nb)].tolist())
        shares.append(len(nb & near) / len(nb))
    return sum(shares) / len(shares) if shares else None


def main() -> None:
    path = sys.argv[1]
    reader = RrdReader(path)
    recordings = reader.recordings()
    blueprints = reader.blueprints()
    out = {
        "verify": verify(path),
        "recordings": len(recordings),
        "blueprints": len(blueprints),
        "application_ids": sorted({s.application_id for s in recordings}),
        "entities": read_store(reader, recordings[0]) if recordings else {},
        "views": [],
    }
    if blueprints:
        bp = read_store(reader, blueprints[0])
        for e, info in sorted(bp.items()):
            v = info["values"]
            if "ViewBlueprint:class_identifier" in v:
                out["views"].append({"class": v["ViewBlueprint:class_identifier"], "origin": v.get("ViewBlueprint:space_origin")})
    json.dump(out, sys.stdout, indent=1, sort_keys=True, default=str)


if __name__ == "__main__":
    main()
