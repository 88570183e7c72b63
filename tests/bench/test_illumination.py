"""bench.illumination end to end at a tiny size: every method gets the same scenes and the full budget,
the report has every table, an interrupted benchmark resumes with nothing lost, a foreign result is
refused, a round on Ray equals the same round run locally, and test seeds equal to training seeds are refused."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from bench import illumination
from graspall.config import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def _write_configs(tmp: Path, data: Path, **over) -> Path:
    trials = tmp / "trials.yaml"
    trials.write_text(yaml.safe_dump({"world": {"camera": {"size": 128},
                                                "scene": {"settle_max_s": 1.0, "garments_max": 2}}}))
    dataset = tmp / "dataset.yaml"
    dataset.write_text(yaml.safe_dump({"dataset": {"seed": 3}}))  # the tiny dataset's seed
    cfg = {"trials_config": str(trials), "seed": 20000, "trials": 1, "rounds": 2,
           "methods": [{"name": "graspall", "checkpoint": str(ROOT / "checkpoints/graspall.pt")},
                       {"name": "rgb", "checkpoint": str(ROOT / "checkpoints/baselines/rgb.pt")}],
           "dataset_config": str(dataset), "data": str(data), "speed_runs": 3, "threads": 1,
           "figure_luminance": [10, 60], **over}
    path = tmp / "benchmark.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _outcomes(rows: list[dict]) -> list[dict]:
    """Rows without their wall-clock timings (which no two runs share)."""
    return [{k: v for k, v in r.items() if k not in ("seconds", "robot_seconds")} for r in rows]


def _run(cfg: Path, out: Path, *extra: str) -> int:
    return illumination.main(["--config", str(cfg), "--out", str(out), "--json", str(out / "copy.json"),
                              "--img", str(out / "img"), *extra])


@pytest.fixture(scope="module")
def bench_run(tmp_path_factory, tiny_dataset):
    tmp = tmp_path_factory.mktemp("bench")
    cfg = _write_configs(tmp, tiny_dataset)
    assert _run(cfg, tmp / "out", "--workers", "2") == 0
    return cfg, tmp / "out"


def test_every_method_gets_the_same_scenes_and_the_whole_budget(bench_run):
    cfg, out = bench_run
    report = json.loads((out / "report.json").read_text())
    rows = {m: [json.loads((out / "trials" / m / f"round_{r}.json").read_text())["rows"] for r in range(2)]
            for m in ("graspall", "rgb")}
    for m, t in report["methods"].items():
        assert t["trials"]["attempts"] == 2 * 3, f"{m}: every attempt, failed or not, is in the denominator"
        assert all(b["attempts"] == 2 for b in t["trials"]["per_bin"].values())
        assert set(t["segmentation"]["miou_by_luminance"]) == {"0-40", "40-80", "80-120"}
        assert t["cost"]["parameters"] > 0 and t["cost"]["cpu_ms"] > 0
    for r in range(2):  # the first scene of each round: same seed, same scene, same light for both methods
        a, b = rows["graspall"][r][0], rows["rgb"][r][0]
        assert (a["scene"], a["scene_type"], a["luminance"]) == (b["scene"], b["scene_type"], b["luminance"])


def test_the_report_has_every_table_and_figure(bench_run):
    _, out = bench_run
    md = (out / "report.md").read_text()
    for heading in ("Closed-loop grasp success", "Success by garment category", "Why attempts failed",
                    "Segmentation mIoU", "Where GraspALL wins"):
        assert heading in md
    assert "| graspall | depth-optimal |" in md and "| rgb | depth-optimal |" in md
    for name in ("benchmark_success.png", "benchmark_miou.png", "benchmark_scene.png"):
        assert (out / "img" / name).stat().st_size > 1000
    assert json.loads((out / "copy.json").read_text())["methods"].keys() == {"graspall", "rgb"}


def test_an_interrupted_benchmark_resumes_with_nothing_lost(bench_run, capsys):
    cfg, out = bench_run
    lost = out / "trials" / "rgb" / "round_1.json"
    before = json.loads(lost.read_text())["rows"]
    kept = (out / "trials" / "graspall" / "round_0.json").stat().st_mtime_ns
    lost.unlink()  # as if the run had been killed before this round finished
    capsys.readouterr()
    assert _run(cfg, out, "--workers", "1") == 0
    assert "3 of 4 (method, round) jobs already done; running 1" in capsys.readouterr().out
    assert _outcomes(json.loads(lost.read_text())["rows"]) == _outcomes(before), "the rerun round must be the lost one"
    assert (out / "trials" / "graspall" / "round_0.json").stat().st_mtime_ns == kept, "finished rounds are not rerun"


def test_a_round_on_ray_is_the_round_run_locally(bench_run, tmp_path):
    cfg, out = bench_run
    job = next(j for j in illumination.trial_jobs(illumination.load_benchmark(str(cfg)), tmp_path)
               if j["method"] == "rgb" and j["round"] == 0)
    list(illumination.run_jobs(illumination.run_trial_job, [job], 1, ray_address="local", fresh=True))
    ray_rows = json.loads(Path(job["path"]).read_text())["rows"]
    local_rows = json.loads((out / "trials" / "rgb" / "round_0.json").read_text())["rows"]
    assert _outcomes(ray_rows) == _outcomes(local_rows)


def test_a_result_from_another_config_is_refused(bench_run, tmp_path, capsys):
    cfg, out = bench_run
    other = tmp_path / "other.yaml"
    data = yaml.safe_load(cfg.read_text())
    other.write_text(yaml.safe_dump({**data, "seed": 20001}))
    assert _run(other, out, "--workers", "1") == 2
    assert "was made with another trial config or checkpoint" in capsys.readouterr().err


def test_test_seeds_equal_to_the_training_seed_are_refused(tmp_path, tiny_dataset):
    cfg = _write_configs(tmp_path, tiny_dataset, seed=3)
    with pytest.raises(ConfigError, match="training dataset's seed"):
        illumination.load_benchmark(str(cfg))


def test_a_missing_checkpoint_is_named(tmp_path, tiny_dataset):
    cfg = _write_configs(tmp_path, tiny_dataset, methods=[{"name": "x", "checkpoint": "nope.pt"}])
    with pytest.raises(ConfigError, match=r"methods\[0\].checkpoint: nope.pt does not exist"):
        illumination.load_benchmark(str(cfg))


def test_a_test_set_of_its_own_seed_must_not_be_the_training_seed_nor_another_folder(tmp_path, tiny_dataset):
    """With test_seed the data folder is a whole test set: the training seed is refused, and so is a folder
    made from another seed (it could be the training data)."""
    with pytest.raises(ConfigError, match="test_seed: 3 is the training dataset's seed"):
        illumination.load_benchmark(str(_write_configs(tmp_path, tiny_dataset, test_seed=3, test_scenes=2,
                                                       split="all")))
    with pytest.raises(ConfigError, match="split: 'test': a test set of its own seed is scored whole"):
        illumination.load_benchmark(str(_write_configs(tmp_path, tiny_dataset, test_seed=7, test_scenes=2)))
    cfg = illumination.load_benchmark(str(_write_configs(tmp_path, tiny_dataset, test_seed=7, test_scenes=2,
                                                         split="all")))
    seed = json.loads((tiny_dataset / "dataset.json").read_text())["seed"]
    with pytest.raises(illumination.DatasetError, match=f"seed {seed}, but the benchmark's test_seed is 7"):
        illumination.ensure_test_split(cfg)
