"""Bad configs fail before any work, with an error naming the key and the allowed values."""
from __future__ import annotations

import pytest

from graspall.config import ConfigError
from sim.config import load_sim_config, sim_config_from_dict
from sim.generate import main as generate_main


def test_defaults_are_valid():
    cfg = load_sim_config(None)
    assert cfg.camera.size == 256 and cfg.lighting.levels == 8 and len(cfg.scene.categories) == 9


def test_unknown_key_is_named_with_allowed_keys():
    with pytest.raises(ConfigError, match=r"scene\.colour.*allowed keys here:.*categories"):
        sim_config_from_dict({"scene": {"colour": "red"}})


def test_unknown_top_level_section():
    with pytest.raises(ConfigError, match=r"unknown config key 'robot'"):
        sim_config_from_dict({"robot": {}})


def test_unknown_category_lists_allowed_values():
    with pytest.raises(ConfigError, match=r"scene\.categories\[1\].*'jacket'.*allowed:.*'trousers'"):
        sim_config_from_dict({"scene": {"categories": ["top", "jacket"]}})


def test_unknown_scene_type():
    with pytest.raises(ConfigError, match=r"scene\.types\[0\].*'kitchen'"):
        sim_config_from_dict({"scene": {"types": ["kitchen"]}})


@pytest.mark.parametrize("section,key,value", [
    ("dataset", "scenes", 0), ("dataset", "scenes", -3), ("scene", "garments_min", 0),
    ("lighting", "levels", 0), ("camera", "size", 0),
])
def test_non_positive_counts_are_refused(section, key, value):
    with pytest.raises(ConfigError, match=rf"{section}\.{key}"):
        sim_config_from_dict({section: {key: value}})


@pytest.mark.parametrize("key,value,allowed", [
    ("stacked_fall_substeps", 0, r"integer in \[1, 32\]"), ("stacked_fall_substeps", 64, r"integer in \[1, 32\]"),
    ("stacked_fall_s", -0.1, r"in \[0, scene\.settle_max_s"), ("stacked_fall_s", 5.0, r"in \[0, scene\.settle_max_s"),
    ("mesh_spacing_scale", {"top": 0.2}, r"\.top.*in \[0\.5, 2\]"), ("mesh_spacing_scale", {"tie": 3.0}, r"\.tie.*in \[0\.5, 2\]"),
    ("mesh_spacing_scale", {"cape": 1.5}, r"\.cape.*unknown category"),
])
def test_a_scene_setting_out_of_range_is_refused_naming_the_key(key, value, allowed):
    with pytest.raises(ConfigError, match=rf"scene\.{key}.*{allowed}"):
        sim_config_from_dict({"scene": {key: value}})


def test_garments_max_below_min():
    with pytest.raises(ConfigError, match=r"scene\.garments_max"):
        sim_config_from_dict({"scene": {"garments_min": 3, "garments_max": 2}})


@pytest.mark.parametrize("camera,key", [
    ({"fov_deg": 0.0}, "camera.fov_deg"),
    ({"near_m": 0.0}, "camera.near_m"),
    ({"near_m": 2.0, "far_m": 1.0}, "camera.far_m"),
    ({"height_m": 0.3}, "camera.height_m"),
    ({"up": [0.0, 0.0, 1.0]}, "camera.up"),  # parallel to looking straight down
])
def test_impossible_camera(camera, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        sim_config_from_dict({"camera": camera})


def test_wrong_type_is_named():
    with pytest.raises(ConfigError, match=r"camera\.size: expected an integer"):
        sim_config_from_dict({"camera": {"size": "big"}})


def test_yaml_file_error_names_the_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("lighting:\n  levles: 8\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml.*lighting\.levles"):
        load_sim_config(path)


def test_cli_refuses_bad_config_before_any_work(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("scene:\n  categories: [top, cape]\n")
    out = tmp_path / "never"
    assert generate_main(["--config", str(path), "--out", str(out), "--workers", "1"]) == 2
    assert "scene.categories[1]" in capsys.readouterr().err
    assert not out.exists()


def test_cli_refuses_unwritable_output(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    assert generate_main(["--out", str(blocker / "ds"), "--scenes", "1", "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "not writable" in err and str(blocker / "ds") in err


def test_cli_refuses_non_positive_scene_count(tmp_path, capsys):
    assert generate_main(["--out", str(tmp_path / "ds"), "--scenes", "0"]) == 2
    assert "dataset.scenes" in capsys.readouterr().err


def test_a_set_override_changes_one_key_of_the_file_and_leaves_the_rest():
    from graspall.config import load_config
    from sim.config import TrialConfig
    base = load_config(TrialConfig, "configs/sim_trials.yaml")
    cfg = load_config(TrialConfig, "configs/sim_trials.yaml", ["arm.carry_height_m=0.65", "protocol.bins=[[0, 60]]"])
    assert cfg.arm.carry_height_m == 0.65 and cfg.protocol.bins == [[0, 60]]
    assert cfg.arm.carry_radius_m == base.arm.carry_radius_m and cfg.baskets == base.baskets


@pytest.mark.parametrize("text, message", [
    ("arm.carry_hieght_m=0.65", r"carry_hieght_m.*allowed keys"),  # refused as in the file itself
    ("arm.carry_height_m", r"SECTION\.KEY=VALUE"),
    ("arm..x=1", r"SECTION\.KEY=VALUE"),
    ("arm.carry_height_m=[0.6", r"not valid YAML"),
])
def test_a_bad_set_override_is_refused_naming_it(text, message):
    from graspall.config import load_config
    from sim.config import TrialConfig
    with pytest.raises(ConfigError, match=message):
        load_config(TrialConfig, "configs/sim_trials.yaml", [text])


def test_a_negative_seed_is_refused_by_name_in_every_config_and_at_every_command_line(capsys):
    """numpy's generators refuse a negative seed only where a stream is made, inside a worker: every seed is checked
    before any work instead."""
    from graspall.config import load_config
    from graspall.model.config import ExperimentConfig
    from run_sim import main as run_sim_main
    from sim.config import TrialConfig, validate_trials
    with pytest.raises(ConfigError, match=r"^seed: must be a non-negative integer"):
        validate_trials(load_config(TrialConfig, "configs/sim_trials.yaml", ["seed=-5"]))
    with pytest.raises(ConfigError, match=r"dataset\.seed"):
        sim_config_from_dict({"dataset": {"seed": -1}})
    with pytest.raises(ConfigError, match=r"train\.seed"):
        load_config(ExperimentConfig, "configs/graspall.yaml", ["train.seed=-2"]).validate()
    for main in (run_sim_main, generate_main):
        with pytest.raises(SystemExit) as exit_:
            main(["--seed", "-5", "--out", "/nonexistent/never"])
        assert exit_.value.code == 2 and "'-5': a seed must be a non-negative integer" in capsys.readouterr().err
