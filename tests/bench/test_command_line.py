"""Benchmarks, the model commands and the bridge server refuse a count of nothing, an input that is not there, or an
output they could not write, before any work and with nothing written."""
from __future__ import annotations

import pytest


@pytest.mark.parametrize("module,args", [
    ("bench.model_speed", ["--runs", "0"]), ("bench.model_speed", ["--threads", "-1"]),
    ("bench.bridge", ["--frames", "0"]), ("bench.bridge", ["--fuzz", "-1"]),
    ("bench.bridge", ["--watchdog", "0"]),  # a 0 once ran the frame round trip instead, into bridge.json
    ("bench.sim_speed", ["--scenes", "0"]), ("bench.held_view", ["--workers", "0"]),
    ("real.server", ["--trials", "0"]),  # a 0 once fell back to the config's count and served the trials
])
def test_a_count_of_nothing_is_refused_at_the_command_line(module, args, tmp_path, capsys):
    main = __import__(module, fromlist=["main"]).main
    out = [] if module == "real.server" else ["--out", str(tmp_path / "never.json")]  # the server writes no results
    with pytest.raises(SystemExit) as exit_:
        main(args + out)
    assert exit_.value.code == 2 and "expected a positive whole number" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_the_segmentation_benchmark_names_a_missing_checkpoint_before_scoring_any(tmp_path, capsys):
    from bench.segmentation import main
    out = tmp_path / "segmentation.json"
    assert main(["--checkpoint", f"gone={tmp_path / 'gone.pt'}", "--data", str(tmp_path), "--out", str(out)]) == 2
    assert "gone.pt" in capsys.readouterr().err and not out.exists()


def test_the_bridge_benchmark_runs_one_of_its_benchmarks_not_whichever_comes_first(capsys):
    from bench.bridge import main
    with pytest.raises(SystemExit) as exit_:
        main(["--fuzz", "5", "--watchdog", "5"])
    assert exit_.value.code == 2 and "give one" in capsys.readouterr().err


@pytest.mark.parametrize("module,args", [
    ("graspall.export", ["--checkpoint", "checkpoints/graspall.pt", "--out", "{out}.onnx"]),
    ("graspall.evaluate", ["--checkpoint", "checkpoints/graspall.pt", "--data", "{tmp}", "--out", "{out}"]),
    ("graspall.recalibrate", ["--checkpoint", "checkpoints/graspall.pt", "--data", "{tmp}", "--out", "{out}.pt"]),
    ("graspall.namer", ["--data", "{tmp}", "--val", "{tmp}", "--out", "{out}"]),
    ("bench.model_speed", ["--out", "{out}.json"]), ("bench.model_speed", ["--onnx-parts", "--out", "{out}.json"]),
    ("bench.grasp_speed", ["--out", "{out}.json"]), ("bench.held_view", ["--out", "{out}.json"]),
    ("bench.category_decision", ["--data", "{tmp}", "--out", "{out}.json"]),
    ("bench.domain_shift", ["--data", "{tmp}", "--out", "{out}.json"]),
    ("bench.bridge", ["--fuzz", "10", "--out", "{out}.json"]),
    ("bench.illumination", ["--out", "{out}"]), ("bench.illumination", ["--out", "{tmp}/run", "--img", "{out}"]),
])
def test_an_output_that_cannot_be_written_is_refused_before_any_work(module, args, tmp_path, capsys):
    """Each of these once ran its work (up to an hour of trials) and then died writing the result."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")  # a folder cannot be made under a file
    main = __import__(module, fromlist=["main"]).main
    filled = [a.format(out=blocker / "result", tmp=tmp_path) for a in args]
    assert main(filled) == 2
    assert "cannot write into" in capsys.readouterr().err
    assert [p.name for p in tmp_path.rglob("*") if p.is_file()] == ["a_file"]  # (an output folder may be made)
