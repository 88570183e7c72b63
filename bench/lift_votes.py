"""How well does the look after the lift tell that two garments came up? The choice of ``protocol.set_down_share``.

``python -m bench.lift_votes NAME=RECORD_DIR [NAME=RECORD_DIR ...] [--shares 0.03 0.05 0.1 0.2 0.3]
[--out bench/results/set_down/lift_votes.json]`` reads the attempt records of trial runs made with the
set-down off (``run_sim.py --record DIR``; each record has the look's lifted cloth per class,
``lifted_seen``, and the judge's ``carried_along``) and, for every share, counts the attempts whose
lifted cloth shows a second class of at least that share of it:

- ``missorting``: attempts that carried another garment anywhere but into its own basket (what a
  set-down should catch);
- ``harmless``: attempts that carried only garments of the held one's category (one basket takes both;
  the look cannot see them as two classes);
- ``clean``: attempts that carried nothing (a set-down there is a false alarm, a pick wasted).

The record folders must come from runs on validation seeds: this is where the share is chosen.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bench.report import named_path, report
from graspall.grasp import second_class_share
from graspall.trials import missorted


def kind_of(row: dict) -> str:
    carried = row.get("carried_along") or []
    if not carried:
        return "clean"
    return "missorting" if any(missorted(c) for c in carried) else "harmless"


def sweep(rows: list[dict], shares: list[float]) -> dict:
    looked = [x for x in rows if x.get("lifted_seen")]
    kinds = [kind_of(x) for x in looked]
    out = {"attempts": len(rows), "looked": len(looked), **{k: kinds.count(k) for k in ("missorting", "harmless", "clean")},
           "flagged": {}}
    for s in shares:
        hit = [k for x, k in zip(looked, kinds) if second_class_share(x["lifted_seen"].values()) >= s]
        out["flagged"][f"{s:g}"] = {k: hit.count(k) for k in ("missorting", "harmless", "clean")}
    return out


def read_records(folder: Path) -> list[dict]:
    rows = [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]
    if not rows:
        raise SystemExit(f"{folder}: no attempt records (*.json); make them with run_sim.py --record {folder}")
    if any(x.get("set_down_from") for x in rows):
        raise SystemExit(f"{folder}: this run set garments down (protocol.set_down_share > 0); its carried "
                         "garments belong to the second pick, not to the look it is judged by: use a run with it off")
    if not any("lifted_seen" in x for x in rows):
        raise SystemExit(f"{folder}: the records lack 'lifted_seen' (made before the look's counts were recorded)")
    return rows


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m bench.lift_votes", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=named_path, help="NAME=RECORD_DIR of a run_sim.py --record run")
    ap.add_argument("--shares", nargs="+", type=float, default=[0.03, 0.05, 0.1, 0.15, 0.2, 0.3])
    ap.add_argument("--out", default="bench/results/set_down/lift_votes.json")
    args = ap.parse_args(argv)
    result = {"runs": {name: {"record": path, **sweep(read_records(Path(path)), args.shares)} for name, path in args.runs}}
    return report(result, args.out)


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
