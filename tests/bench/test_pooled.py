"""bench.pooled adds up runs of one cell on several seeds, and refuses runs it must not pool, by name."""
from __future__ import annotations

import json

import pytest

from bench.pooled import PoolError, load_summary, main, pool


def _summary(tmp_path, seed: int, cats: dict[str, tuple[int, int]], strategy: str = "depth-optimal",
             perception: str = "oracle") -> str:
    """A run_sim.py summary.json with ``cats`` {category: (successes, attempts)}, all in one bin."""
    won, n = sum(s for s, _ in cats.values()), sum(a for _, a in cats.values())
    summary = {"perception": perception, "attempts": n,
               "config": {"seed": seed, "protocol": {"strategy": strategy, "trials": 15}},
               "per_bin": {"0-40": {"attempts": n, "successes": won}},
               "per_category": {c: {"attempts": a, "successes": s} for c, (s, a) in cats.items()}}
    run = tmp_path / f"run_{seed}_{strategy}_{perception}"
    run.mkdir()
    (run / "summary.json").write_text(json.dumps(summary))
    return str(run)


def test_the_pool_sums_every_seed_and_marks_the_category_under_the_threshold(tmp_path):
    runs = [_summary(tmp_path, 1, {"scarf": (16, 19), "top": (15, 15)}),
            _summary(tmp_path, 2, {"scarf": (18, 18), "top": (14, 15), "sock": (2, 2)})]
    result = pool([load_summary(r) for r in runs])
    p = result["pooled"]
    assert (p["successes"], p["attempts"]) == (65, 69)
    assert p["per_bin"]["0-40"]["attempts"] == 69
    assert (p["per_category"]["scarf"]["successes"], p["per_category"]["scarf"]["attempts"]) == (34, 37)
    assert p["per_category"]["scarf"]["under_threshold"] is False  # 91.9%
    assert p["per_category"]["top"]["success_ci95"][0] < 29 / 30 < p["per_category"]["top"]["success_ci95"][1]
    assert "under_threshold" not in p["per_category"]["sock"]  # 2 attempts: too few to mark
    assert [r["seed"] for r in result["runs"]] == [1, 2] and result["runs"][0]["per_category"]["scarf"] == [16, 19]
    low = pool([load_summary(_summary(tmp_path, 3, {"scarf": (10, 19)}))])["pooled"]["per_category"]["scarf"]
    assert low["under_threshold"] and low["clearly_under_threshold"]


def test_runs_of_another_cell_perception_or_a_repeated_seed_are_refused_naming_the_file(tmp_path):
    a = _summary(tmp_path, 1, {"top": (1, 1)})
    with pytest.raises(PoolError, match="protocol.strategy"):
        pool([load_summary(a), load_summary(_summary(tmp_path, 2, {"top": (1, 1)}, strategy="centre"))])
    with pytest.raises(PoolError, match="perception"):
        pool([load_summary(a), load_summary(_summary(tmp_path, 2, {"top": (1, 1)}, perception="model.pt"))])
    with pytest.raises(PoolError, match="seed 1 is already counted"):
        pool([load_summary(a), load_summary(a)])
    with pytest.raises(PoolError, match="nowhere"):
        load_summary(tmp_path / "nowhere")


def test_the_command_writes_its_json_and_a_bad_run_or_out_is_an_error_with_nothing_written(tmp_path, capsys):
    runs = [_summary(tmp_path, 1, {"top": (1, 1)}), _summary(tmp_path, 2, {"top": (0, 1)})]
    out = tmp_path / "pooled.json"
    assert main(runs + ["--out", str(out)]) == 0
    assert json.loads(out.read_text())["pooled"]["attempts"] == 2
    assert "| top | 1/1 | 0/1 |" in capsys.readouterr().out
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    assert main([runs[0], str(broken), "--out", str(tmp_path / "x.json")]) == 2
    assert "broken.json" in capsys.readouterr().err and not (tmp_path / "x.json").exists()
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(runs + ["--out", str(blocker / "pooled.json")]) == 2
    assert "--out" in capsys.readouterr().err
