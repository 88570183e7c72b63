"""The trial runner behind ``run_sim.py``: a perception walks the trial schedule, the world judges each attempt.

Importable (``run_sim.py`` is a script), so the illumination benchmark's worker processes
and Ray actors run exactly what ``run_sim.py`` runs, one round at a time if asked.
"""
from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from graspall.config import ConfigError
from graspall.loop import Attempt, GraspLoop
from graspall.trials import attempt_row, record_attempt
from sim.config import TrialConfig


def make_perception(spec: str, categories: list[str]):
    """``(robot) -> segmenter`` for 'oracle' or a checkpoint path; checks the checkpoint before any trial."""
    if spec == "oracle":
        from sim.backend import OracleSegmenter
        return OracleSegmenter
    if not Path(spec).is_file():
        raise ConfigError(f"--perception: checkpoint {spec} does not exist "
                          "(use 'oracle' or a checkpoint written by python -m graspall.train)")
    from graspall.model import CheckpointError
    from graspall.segmenter import ModelSegmenter
    try:
        segmenter = ModelSegmenter(spec, class_names=categories)
    except CheckpointError as exc:
        raise ConfigError(f"--perception: {exc}") from exc
    return lambda robot: segmenter


def run_trials(cfg: TrialConfig, record: Path | None = None, gui: bool = False, quiet: bool = False,
               perception=None, rounds: list[int] | None = None) -> list[dict]:
    """All rounds of trials (or only ``rounds``); one row per attempt. ``perception`` is a
    ``(robot) -> segmenter`` (default: oracle)."""
    from sim.backend import OracleSegmenter, SimRobot
    from sim.trials import TrialSchedule, TrialWorld
    perception = perception or OracleSegmenter
    tw = TrialWorld(cfg, gui=gui)
    schedule = TrialSchedule(tw, SimRobot, rounds)
    categories = list(cfg.world.scene.categories)
    rows: list[dict] = []
    progress = tqdm(total=len(schedule.rounds) * len(cfg.bins) * cfg.trials, desc="attempts", unit="attempt",
                    disable=quiet)
    try:
        while (ep := schedule.next_episode()) is not None:
            loop = GraspLoop(ep.robot, perception(ep.robot), categories, cfg.strategy, cfg.k, ep.budget,
                             cfg.arm.approach_height_m)

            def on_attempt(a: Attempt, ep=ep) -> None:
                robot = ep.robot
                outcome = schedule.judge(ep, a.luminance, a.holding, a.placed, a.basket, a.pixel)
                if outcome is None:  # the scene is cleared: nothing was left to miss
                    return
                row = attempt_row(ep.round, len(rows), ep.scene, ep.scene_type, outcome["bin"], a, outcome)
                row["robot_seconds"] = {k: round(v, 3) for k, v in robot.timing.items()}
                for k in robot.timing:
                    robot.timing[k] = 0.0
                rows.append(row)
                progress.update(1)
                if record is not None:
                    record_attempt(record, row, a)

            loop.run(on_attempt)
    finally:
        progress.close()
        tw.close()
    return rows
