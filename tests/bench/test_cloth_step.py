"""bench.cloth_step: the solver's products are counted from PyBullet's profile log; contact costs iterations."""
from __future__ import annotations

import pytest

from bench.cloth_step import main, measure
from graspall.config import load_config
from sim.config import TrialConfig, validate_trials


def test_a_resting_garment_takes_more_solver_iterations_a_step_than_the_same_garment_in_free_air(tmp_path):
    cfg = validate_trials(load_config(TrialConfig, "configs/sim_trials.yaml"))
    row = measure(cfg, "sock", seed=40_000, steps=20, log_dir=tmp_path)
    assert row["free_products"] > 0  # the log was read: every implicit step applies the matrix at least once
    assert row["resting_products"] > row["free_products"]
    assert not list(tmp_path.iterdir())  # the profile logs are removed once counted


@pytest.mark.parametrize("argv, message", [(["--steps", "0"], "--steps"),
                                           (["--out", "/proc/nope/cloth_step.json"], "--out")])
def test_bad_options_are_refused_before_any_scene(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err
