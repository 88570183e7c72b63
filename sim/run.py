"""The trial runner behind ``run_sim.py``: a perception walks the trial schedule, the world judges each attempt.

Importable (``run_sim.py`` is a script), so the illumination benchmark's worker processes
and Ray actors run exactly what ``run_sim.py`` runs, one round at a time if asked.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from graspall.config import ConfigError, project_path
from graspall.dataset import check_writable
from graspall.loop import Attempt, GraspLoop
from graspall.namer import namer_from_spec
from graspall.trials import attempt_row, record_attempt
from sim.config import TrialConfig


def make_perception(spec: str, categories: list[str]):
    """``(robot) -> segmenter`` for 'oracle' or a checkpoint path; checks the checkpoint before any trial."""
    if spec == "oracle":
        from sim.backend import OracleSegmenter
        return OracleSegmenter
    spec = str(project_path(spec))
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
               perception=None, parts: list[tuple[int, int]] | None = None, namer=None) -> list[dict]:
    """The trials of every (round, bin) part in this process (or only ``parts``); one row per attempt.
    ``perception`` is a ``(robot) -> segmenter`` (default: oracle), ``namer`` a ``graspall.loop.Namer``
    or None."""
    from sim.backend import OracleSegmenter, SimRobot
    from sim.trials import TrialSchedule, TrialWorld
    perception = perception or OracleSegmenter
    if record is not None:  # before any attempt: a missing or unwritable folder would fail after the first
        check_writable(record, "record")
    tw = TrialWorld(cfg, gui=gui)
    schedule = TrialSchedule(tw, SimRobot, parts)
    categories = list(cfg.world.scene.categories)
    rows: list[dict] = []
    pr = cfg.protocol
    progress = tqdm(total=len(schedule.parts) * pr.trials, desc="attempts", unit="attempt",
                    disable=quiet)
    try:
        while (ep := schedule.next_episode()) is not None:
            loop = GraspLoop(ep.robot, perception(ep.robot), categories, pr, ep.budget, namer)

            def on_attempt(a: Attempt, ep=ep) -> None:
                robot = ep.robot
                outcome = schedule.judge(ep, a.luminance, a.holding, a.placed, a.basket, a.pixel)
                if outcome is None:  # the scene is cleared: nothing was left to miss
                    return
                row = attempt_row(ep.round, outcome["attempt"], ep.scene, ep.scene_type, outcome["bin"], a, outcome)
                row["robot_seconds"] = {k: round(v, 3) for k, v in robot.timing.items()}
                for k in robot.timing:
                    robot.timing[k] = 0.0
                rows.append(row)
                progress.update(1)
                if record is not None:
                    record_attempt(record, row, a, truth=robot.oracle_mask(), tcp_path=_tcp_path(robot, a))

            loop.run(on_attempt)
    finally:
        progress.close()
        tw.close()
    return rows


def _tcp_path(robot, a: Attempt) -> list[list[float]] | None:
    """The pick's TCP path in the cell frame: the arm's kinematics along its joint path, the carriage where the
    pick drove it (it stays there for the whole pick)."""
    if a.point_base is None or not a.joint_path:
        return None
    from graspall.hal import carriage_for
    from sim.rm65b import forward_kinematics
    s, _ = carriage_for(np.array(a.point_base), robot.tw.arm.rail_travel)
    return [(forward_kinematics(np.array(q), tcp=True)[:3, 3] + [0.0, s, 0.0]).tolist() for q in a.joint_path]


def _part_job(job: dict) -> tuple[list[int], list[dict]]:
    """One (round, bin) part of the trials in its own process (module-level, so a worker can run it)."""
    from graspall.config import from_dict
    cfg = from_dict(TrialConfig, job["cfg"])
    categories = list(cfg.world.scene.categories)
    perception = make_perception(job["perception"], categories)
    record = Path(job["record"]) if job["record"] else None
    return job["part"], run_trials(cfg, record, quiet=True, perception=perception, parts=[tuple(job["part"])],
                                   namer=namer_from_spec(job.get("namer"), categories))


def run_parts(cfg: TrialConfig, perception: str, workers: int, record: Path | None = None,
              quiet: bool = False, namer: str | None = None) -> list[dict]:
    """Every (round, bin) part of the trials, each in a fresh process, ``workers`` at a time; rows in run order.

    PyBullet keeps process-wide state that nudges a later simulation in the same process, so
    a part is only reproducible in a process of its own: with one worker or many, every part
    runs the same way and a run gives the same attempts whatever ``workers`` is.
    """
    from graspall.config import to_dict
    from graspall.parallel import run_jobs
    from sim.trials import schedule_parts
    order = schedule_parts(cfg.protocol)
    jobs = [{"cfg": to_dict(cfg), "perception": perception, "namer": namer, "part": list(p),
             "record": str(record) if record else None} for p in order]
    by_part: dict[tuple[int, int], list[dict]] = {}
    with tqdm(total=len(jobs), desc="parts (round x bin)", unit="part", disable=quiet) as progress:
        for part, rows in run_jobs(_part_job, jobs, workers, fresh=True):
            by_part[tuple(part)] = rows
            progress.update(1)
    return [row for p in order for row in by_part[p]]
