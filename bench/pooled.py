"""Trial runs of one cell on several seeds, pooled: ``python -m bench.pooled RUN [RUN ...] --out JSON``.

One seed gives a category 10-20 attempts, where a category whose true rate is 95% falls under 90%
about one seed in six; the pool of several seeds' runs of the same cell, strategy and perception
is the larger sample. Each RUN is a ``run_sim.py`` output folder (its ``summary.json``) or such a
summary JSON. The runs must agree on everything but the seed (perception and the whole config),
and each seed may appear once: a run of another cell, or a seed counted twice, is refused by name.
Reported: every run's own counts, and the pool's overall, per-bin and per-category counts with
Wilson 95% intervals; a category with ``--min-attempts`` or more pooled attempts is marked against
``--threshold`` (under it; and "clearly" under when the interval's upper end is too).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bench.report import report
from graspall.config import config_differences
from graspall.dataset import check_writable
from graspall.trials import wilson_interval


class PoolError(ValueError):
    """Runs that cannot be pooled (unreadable, of different cells, or one seed twice)."""


def load_summary(path: str | Path) -> dict:
    """A run's summary: ``path`` itself or ``path/summary.json``."""
    path = Path(path)
    file = path / "summary.json" if path.is_dir() else path
    try:
        summary = json.loads(file.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise PoolError(f"{file}: not a readable run summary ({exc})") from None
    for key in ("config", "perception", "per_bin", "per_category", "attempts"):
        if key not in summary:
            raise PoolError(f"{file}: no {key!r}; expected run_sim.py's summary.json")
    return {**summary, "source": str(file)}


def check_poolable(summaries: list[dict]) -> None:
    """Refuse runs that differ in anything but the seed, or that repeat a seed."""
    if not summaries:
        raise PoolError("no runs given")
    first = summaries[0]
    bare = lambda s: {k: v for k, v in s["config"].items() if k != "seed"}  # noqa: E731
    seen: dict[int, str] = {}
    for s in summaries:
        seed = s["config"].get("seed")
        if seed in seen:
            raise PoolError(f"{s['source']}: seed {seed} is already counted from {seen[seed]}")
        seen[seed] = s["source"]
        if s["perception"] != first["perception"]:
            raise PoolError(f"{s['source']}: perception {s['perception']!r}, but {first['source']} has "
                            f"{first['perception']!r}; pool runs of one perception")
        differences = config_differences(bare(first), bare(s))
        if differences:
            raise PoolError(f"{s['source']}: config key {differences[0][0]} differs from {first['source']}'s; "
                            "pool runs of one cell and protocol (only the seed may differ)")


def _counts(tables: list[dict]) -> dict[str, dict]:
    """Attempts and successes per key summed over ``tables`` ({key: {"attempts", "successes"}}), with intervals."""
    out: dict[str, dict] = {}
    for table in tables:
        for key, row in table.items():
            acc = out.setdefault(key, {"attempts": 0, "successes": 0})
            acc["attempts"] += int(row["attempts"])
            acc["successes"] += int(row["successes"])
    for acc in out.values():
        acc["success_rate"] = round(acc["successes"] / acc["attempts"], 4) if acc["attempts"] else None
        acc["success_ci95"] = wilson_interval(acc["successes"], acc["attempts"])
    return dict(sorted(out.items()))


def pool(summaries: list[dict], threshold: float = 0.9, min_attempts: int = 5) -> dict:
    """The pooled counts of runs that ``check_poolable`` accepts, and each run's own."""
    check_poolable(summaries)
    runs = []
    for s in summaries:
        wins = sum(int(b["successes"]) for b in s["per_bin"].values())
        runs.append({"source": s["source"], "seed": s["config"].get("seed"), "attempts": int(s["attempts"]),
                     "successes": wins, "per_category": {c: [int(r["successes"]), int(r["attempts"])]
                                                         for c, r in sorted(s["per_category"].items())}})
    attempts, wins = sum(r["attempts"] for r in runs), sum(r["successes"] for r in runs)
    per_category = _counts([s["per_category"] for s in summaries])
    for row in per_category.values():
        if row["attempts"] >= min_attempts:
            row["under_threshold"] = row["success_rate"] < threshold
            row["clearly_under_threshold"] = row["success_ci95"][1] < threshold
    return {"benchmark": "pooled", "perception": summaries[0]["perception"],
            "strategy": summaries[0]["config"].get("protocol", {}).get("strategy"),
            "threshold": threshold, "min_attempts": min_attempts, "runs": runs,
            "pooled": {"attempts": attempts, "successes": wins,
                       "success_rate": round(wins / attempts, 4) if attempts else None,
                       "success_ci95": wilson_interval(wins, attempts),
                       "per_bin": _counts([s["per_bin"] for s in summaries]), "per_category": per_category}}


def table(result: dict) -> str:
    """The pool as a markdown table: a column per run, then the pool with its interval."""
    seeds = [str(r["seed"]) for r in result["runs"]]
    lines = [f"| | {' | '.join(seeds)} | pooled (95%) |", f"|---|{'---|' * len(seeds)}---|"]

    def cell(row: dict) -> str:
        lo, hi = row["success_ci95"] or (0, 0)
        mark = " **under**" if row.get("under_threshold") else ""
        return f"{row['successes']}/{row['attempts']} ({100 * lo:.0f}-{100 * hi:.0f}%){mark}"

    p = result["pooled"]
    own = [f"{r['successes']}/{r['attempts']}" for r in result["runs"]]
    lines.append(f"| all | {' | '.join(own)} | {cell(p)} |")
    for c, row in p["per_category"].items():
        own = [f"{r['per_category'][c][0]}/{r['per_category'][c][1]}" if c in r["per_category"] else "-"
               for r in result["runs"]]
        lines.append(f"| {c} | {' | '.join(own)} | {cell(row)} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.pooled", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="run_sim.py output folders or their summary.json files")
    ap.add_argument("--threshold", type=float, default=0.9, help="a category's rate to mark against (default 0.9)")
    ap.add_argument("--min-attempts", type=int, default=5, help="pooled attempts a category needs to be marked")
    ap.add_argument("--out", default="bench/results/pooled.json")
    args = ap.parse_args(argv)
    if not 0.0 < args.threshold <= 1.0:
        print(f"error: --threshold {args.threshold}: expected a share in (0, 1]", file=sys.stderr)
        return 2
    try:
        check_writable(Path(args.out).parent, "--out")
        result = pool([load_summary(r) for r in args.runs], args.threshold, args.min_attempts)
    except (PoolError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    report(result, args.out)
    print(table(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
