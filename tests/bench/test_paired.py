"""bench.paired scores two checkpoints on the same scenes: a model against itself differs by nothing; bad input is an error."""
from __future__ import annotations

import json

import pytest

from bench.paired import compare, main
from graspall.train import train
from tests.conftest import small_experiment


@pytest.fixture(scope="module")
def tiny_checkpoint(arrays, tmp_path_factory):
    return train(small_experiment(5), arrays, tmp_path_factory.mktemp("paired_run"), progress=False)


def test_a_model_against_itself_differs_by_nothing_in_every_bin(tiny_checkpoint, tiny_dataset):
    result = compare(str(tiny_checkpoint), str(tiny_checkpoint), str(tiny_dataset), "all")
    rows = result["by_luminance"]
    assert "all" in rows and len(rows) >= 2  # overall and at least one luminance bin with frames
    for row in rows.values():
        assert row["new"] == row["old"] and row["difference"] == 0 and row["difference_ci95"] == [0.0, 0.0]


def test_the_command_saves_its_table_and_refuses_a_missing_checkpoint_naming_it(tiny_checkpoint, tiny_dataset,
                                                                                tmp_path, capsys):
    out = tmp_path / "paired.json"
    assert main(["--checkpoint", str(tiny_checkpoint), "--against", str(tiny_checkpoint), "--data", str(tiny_dataset),
                 "--out", str(out)]) == 0
    assert json.loads(out.read_text())["by_luminance"]["all"]["scenes"] == 6
    assert "new - old" in capsys.readouterr().out
    missing = tmp_path / "nowhere.pt"
    assert main(["--checkpoint", str(missing), "--against", str(tiny_checkpoint), "--data", str(tiny_dataset),
                 "--out", str(tmp_path / "x.json")]) == 2
    assert "nowhere.pt" in capsys.readouterr().err and not (tmp_path / "x.json").exists()


def test_an_unwritable_out_or_a_bad_stride_is_refused_before_any_scoring(tiny_checkpoint, tiny_dataset, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["--checkpoint", str(tiny_checkpoint), "--against", str(tiny_checkpoint), "--data", str(tiny_dataset),
                 "--out", str(blocker / "paired.json")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["--checkpoint", str(tiny_checkpoint), "--against", str(tiny_checkpoint), "--data", str(tiny_dataset),
                 "--every", "0", "--out", str(tmp_path / "p.json")]) == 2
    assert "every" in capsys.readouterr().err and not (tmp_path / "p.json").exists()
