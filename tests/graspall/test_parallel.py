"""graspall.parallel: every job runs once on a worker that ran init, locally or on a (local) Ray cluster,
and a missing Ray is a clear error, not a hang."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from graspall.parallel import ParallelError, run_jobs

_STATE: dict = {}


def _init(tag: str) -> None:
    _STATE["tag"] = tag


def _square(x: int) -> tuple[int, str, int]:
    return x * x, _STATE["tag"], os.getpid()


def test_inline_and_local_processes_run_every_job_once_after_init():
    inline = sorted(run_jobs(_square, range(5), 1, _init, ("a",)))
    local = sorted(run_jobs(_square, range(5), 2, _init, ("a",)))
    assert [r[:2] for r in inline] == [r[:2] for r in local] == [(x * x, "a") for x in range(5)]
    assert all(pid != os.getpid() for *_, pid in local), "local jobs must run in worker processes"


def test_ray_runs_the_same_jobs_on_actors():
    on_ray = sorted(run_jobs(_square, range(5), 2, _init, ("b",), ray_address="local"))
    assert [r[:2] for r in on_ray] == [(x * x, "b") for x in range(5)]


def test_ray_missing_is_named(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ParallelError, match="needs Ray"):
        list(run_jobs(_square, range(2), 2, _init, ("c",), ray_address="local"))


def test_bad_worker_count_is_refused():
    with pytest.raises(ValueError, match="workers must be a positive count"):
        list(run_jobs(_square, range(2), 0))


def test_fresh_jobs_each_get_their_own_process():
    local = list(run_jobs(_square, range(3), 1, _init, ("d",), fresh=True))
    pids = {pid for *_, pid in local}
    assert len(pids) == 3 and os.getpid() not in pids, "fresh: one new process per job, even with one worker"
    on_ray = list(run_jobs(_square, range(3), 2, _init, ("e",), ray_address="local", fresh=True))
    assert sorted(r[:2] for r in on_ray) == [(x * x, "e") for x in range(3)] and len({r[2] for r in on_ray}) == 3


def test_local_workers_exit_when_their_run_is_killed(tmp_path):
    """A killed benchmark or generator must not leave workers running on (and writing) behind it."""
    import signal
    import subprocess
    import time
    script = tmp_path / "parent.py"
    script.write_text(
        "import os, sys, time\n"
        "from graspall.parallel import run_jobs\n"
        "from tests.graspall.test_parallel import _sleep_and_report\n"
        "if __name__ == '__main__':\n"
        f"    for _ in run_jobs(_sleep_and_report, [{str(tmp_path)!r}] * 2, 2): pass\n")
    repo = str(Path(__file__).resolve().parents[2])
    parent = subprocess.Popen([sys.executable, str(script)], cwd=repo, env={**os.environ, "PYTHONPATH": repo})
    try:
        deadline = time.time() + 60
        while len(list(tmp_path.glob("worker_*"))) < 2 and time.time() < deadline and parent.poll() is None:
            time.sleep(0.2)
        pids = [int(p.name.split("_")[1]) for p in tmp_path.glob("worker_*")]
        assert len(pids) == 2, "the workers did not start"
    finally:
        parent.kill()  # SIGKILL: no chance to tidy up, as when a run is killed
        parent.wait()
    deadline = time.time() + 20  # the watch polls every second; a loaded machine may take a few
    while any(_alive(pid) for pid in pids) and time.time() < deadline:
        time.sleep(0.5)
    alive = [pid for pid in pids if _alive(pid)]
    for pid in alive:
        os.kill(pid, signal.SIGKILL)
    assert not alive, f"workers {alive} outlived the killed run"


def _sleep_and_report(folder: str) -> None:
    import time
    (Path(folder) / f"worker_{os.getpid()}").touch()
    time.sleep(120)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False
