"""Sim-twin servers on loopback, each in its own process so that a test can kill it, with CURVE keys."""
from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import yaml

from real.client import BridgeClient, BridgeError
from real.config import ClientConfig
from real.keys import allow, make_client, server_keys

ROOT = Path(__file__).resolve().parents[2]
HEARTBEAT_TIMEOUT_S = 0.5
CLIENT = ClientConfig(timeout_s=5.0, motion_timeout_s=60.0, heartbeat_s=0.1, server_lost_s=1.0)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_configs(folder: Path, port: int, realtime: bool, driver: dict | None = None) -> Path:
    trials = yaml.safe_load((ROOT / "configs/sim_trials.yaml").read_text())
    trials["protocol"].update(trials=1, rounds=1)
    (folder / "trials.yaml").write_text(yaml.safe_dump(trials))
    cfg = {"server": {"bind": f"tcp://127.0.0.1:{port}", "keys": str(folder / "server_keys"),
                      "heartbeat_timeout_s": HEARTBEAT_TIMEOUT_S, "log": str(folder / "server.log")},
           "driver": driver or {"name": "sim", "sim": {"trials": str(folder / "trials.yaml"), "realtime": realtime}},
           "client": {"timeout_s": CLIENT.timeout_s, "motion_timeout_s": CLIENT.motion_timeout_s,
                      "heartbeat_s": CLIENT.heartbeat_s, "server_lost_s": CLIENT.server_lost_s}}
    path = folder / "real.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def client_folder(server_dir: Path, folder: Path, allowed: bool = True) -> Path:
    """A client key folder holding the server's public key; on the allow-list unless ``allowed`` is False."""
    server_keys(server_dir)
    public = make_client(folder)
    shutil.copyfile(server_dir / "server.key", folder / "server.key")
    if allowed:
        allow(server_dir, public, folder.name)
    return folder


class TwinServer:
    """``python -m real.server`` in a process of its own: the sim twin, or any ``driver`` section given."""

    def __init__(self, folder: Path, realtime: bool = False, driver: dict | None = None):
        folder.mkdir(parents=True, exist_ok=True)
        self.folder, self.port = folder, free_port()
        self.endpoint = f"tcp://127.0.0.1:{self.port}"
        self.config = write_configs(folder, self.port, realtime, driver)
        self.server_dir = folder / "server_keys"
        self.keys = client_folder(self.server_dir, folder / "client")
        self.proc: subprocess.Popen | None = None

    def start(self) -> "TwinServer":
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self.stderr = open(self.folder / "stderr.log", "ab")
        self.proc = subprocess.Popen([sys.executable, "-m", "real.server", "--config", str(self.config)],
                                     cwd=ROOT, env=env, stderr=self.stderr, stdout=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited: {(self.folder / 'stderr.log').read_text()[-2000:]}")
            c = BridgeClient(self.endpoint, self.keys, cfg=ClientConfig(timeout_s=0.5))
            try:
                c.connect()
                return self
            except BridgeError:
                time.sleep(0.2)
            finally:
                c.close()
        raise RuntimeError("server did not answer within 60 s")

    def client(self, keys: Path | None = None) -> BridgeClient:
        return BridgeClient(self.endpoint, keys or self.keys, cfg=CLIENT)

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(10)
        self.stderr.close()

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self.stderr.close()
