"""bench.learning_curves reads graspall.train's log.csv: the validation curve, the step time across a resume, bad logs refused."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from bench.learning_curves import main, read_curve
from bench.report import figure_path

HEADER = "step,lr,ce,total,seconds,val_miou\n"


def _log(tmp_path, rows: str, header: str = HEADER):
    run = tmp_path / "run"
    run.mkdir(exist_ok=True)
    (run / "log.csv").write_text(header + rows)
    return run


def test_the_curve_keeps_the_checkpoint_rows_and_the_step_time_survives_a_resume(tmp_path):
    # 0.5 s a step, a checkpoint every 50 steps; resumed after step 100, so the clock restarts
    run = _log(tmp_path, "25,0.1,2.0,2.5,12.5,\n50,0.1,1.8,2.2,25.0,10.5\n75,0.1,1.5,2.0,37.5,\n"
                         "100,0.1,1.4,1.9,50.0,20.25\n125,0.1,1.3,1.8,12.5,\n150,0.1,1.2,1.7,25.0,30.0\n")
    curve = read_curve(run)
    assert curve["steps"] == [50, 100, 150]
    assert curve["val_miou"] == [10.5, 20.25, 30.0]
    assert curve["last_step"] == 150
    assert curve["seconds_per_step"] == 0.5  # the reset between 100 and 125 is not a negative step time


@pytest.mark.parametrize("header, rows, named", [
    ("step,lr,ce,total,seconds\n", "25,0.1,2.0,2.5,12.5\n", "'val_miou' column"),  # trained without --val
    (HEADER, "25,0.1,2.0,2.5,12.5,\n", "no row has a val_miou"),
    (HEADER, "25,0.1,2.0,2.5,12.5,12.0\nfifty,0.1,2.0,2.5,25.0,\n", "line 3: step 'fifty'"),
    (HEADER, "25,0.1,2.0,2.5,12.5,120.0\n", "line 2: val_miou 120.0"),
    (HEADER, "50,0.1,2.0,2.5,12.5,12.0\n25,0.1,2.0,2.5,25.0,\n", "step 25 does not follow step 50"),
])
def test_a_log_that_is_not_a_validated_training_log_is_refused_naming_file_line_and_field(tmp_path, header, rows, named):
    run = _log(tmp_path, rows, header)
    with pytest.raises(ValueError, match=named) as caught:
        read_curve(run)
    assert "log.csv" in str(caught.value)


def test_the_command_writes_the_curves_and_their_plot_and_a_missing_run_is_an_error_not_a_traceback(tmp_path, capsys):
    run = _log(tmp_path, "25,0.1,2.0,2.5,12.5,11.0\n50,0.1,1.8,2.2,25.0,22.0\n")
    out, png = tmp_path / "curves.json", tmp_path / "curves.png"
    assert main([f"short={run}", f"again={run / 'log.csv'}", "--out", str(out), "--plot", str(png)]) == 0
    saved = json.loads(out.read_text())
    assert saved["runs"]["short"]["val_miou"] == [11.0, 22.0] == saved["runs"]["again"]["val_miou"]
    assert png.stat().st_size > 0
    with pytest.raises(SystemExit) as stopped:
        main([f"gone={tmp_path / 'nowhere'}", "--out", str(out), "--plot", str(png)])
    assert stopped.value.code == 2 and "nowhere" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stopped:  # an unwritable plot: an error, not a traceback
        main([f"short={run}", "--out", str(out), "--plot", str(out / "curves.png")])
    assert stopped.value.code == 2 and "curves.json" in capsys.readouterr().err


def test_a_run_with_its_own_out_draws_its_figure_beside_it_and_leaves_the_readme_picture_alone(tmp_path, monkeypatch):
    run = _log(tmp_path, "25,0.1,2.0,2.5,12.5,11.0\n50,0.1,1.8,2.2,25.0,22.0\n")
    monkeypatch.chdir(tmp_path)  # the default picture's path is relative: it would be made here
    assert main([f"short={run}", "--out", "check/curves.json"]) == 0
    assert (tmp_path / "check" / "curves.png").stat().st_size > 0
    assert not (tmp_path / "docs").exists()


def test_a_figure_never_takes_the_name_its_json_was_given():
    assert figure_path(None, "check/curves.png", "bench/results/x.json", "docs/img/x.png") == Path("check/curves_figure.png")
    assert figure_path(None, "check/curves.json", "bench/results/x.json", "docs/img/x.png") == Path("check/curves.png")
