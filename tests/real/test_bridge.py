"""The bridge against the sim-twin server on loopback, over CURVE: serving, refusing, and surviving faults."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zmq

from graspall.hal import StoppedError
from graspall.protocol import TrialProtocol
from real import protocol as P
from real.client import BridgeClient, BridgeError, BridgeLost, BridgeRobot, BridgeTimeout
from real.config import ClientConfig
from real.keys import client_keys

from .twin_servers import HEARTBEAT_TIMEOUT_S, ROOT, TwinServer, client_folder

APPROACH = TrialProtocol().approach_height_m  # the protocol's pre-grasp hover


def surface_point(robot: BridgeRobot) -> np.ndarray:
    """The middle of the served region at the surface height (the served box starts 0.04 m below it)."""
    lo, hi = robot.workspace
    return np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2] + 0.04])


def raw_socket(server: TwinServer, keys: Path | None = None) -> zmq.Socket:
    s = zmq.Context.instance().socket(zmq.DEALER)
    s.linger = 0
    public, secret, server_public = client_keys(keys or server.keys)
    s.curve_publickey, s.curve_secretkey, s.curve_serverkey = public, secret, server_public
    s.connect(server.endpoint)
    return s


def reply_to(s: zmq.Socket, frames: list[bytes]) -> P.Message:
    s.send_multipart(frames)
    assert s.poll(5000), "the server did not answer"
    return P.decode(s.recv_multipart(), "reply")


def test_hello_scene_and_observe_over_curve(twin):
    c = twin.client()
    try:
        robot = BridgeRobot(c)
        assert c.hello["driver"] == "sim" and "scene" in robot.capabilities
        assert "top" in robot.baskets
        scene = robot.next_scene()
        assert not scene["done"] and scene["budget"] >= 1 and robot.workspace is not None
        obs = robot.observe()
        assert obs.rgb.dtype == np.uint8 and obs.rgb.shape == (256, 256, 3)
        assert obs.depth.dtype == np.float32 and 0.5 < float(obs.depth.max()) < 3.0  # metres, overhead camera
        assert obs.T_base_cam.shape == (4, 4) and obs.intrinsics[2, 2] == 1.0
    finally:
        c.close()


def test_garbage_truncated_oversized_and_wrong_version_are_answered_and_the_server_serves_on(twin):
    s = raw_socket(twin)
    try:
        assert reply_to(s, [b"\x80\x04\x95 a pickle"]).error["code"] == P.BAD_MESSAGE
        frames = P.encode(P.request("observe", 5, arrays={"rgb": np.zeros((16, 16, 3), np.uint8)}))
        bad = reply_to(s, [frames[0], frames[1][:100]])
        assert bad.error["code"] == P.BAD_MESSAGE and bad.id == 5 and "truncated" in bad.error["message"]
        header = json.loads(frames[0])
        header["arrays"] = [{"name": "x", "dtype": "uint8", "shape": [P.MAX_ARRAY_BYTES + 1]}]
        big = reply_to(s, [json.dumps(header).encode(), bytes(P.MAX_ARRAY_BYTES + 1)])
        assert big.error["code"] == P.TOO_LARGE
        header = json.loads(P.encode(P.request("hello", 6))[0])
        assert reply_to(s, [json.dumps({**header, "v": 99}).encode()]).error["code"] == P.WRONG_VERSION
        assert reply_to(s, [json.dumps({**header, "type": "explode"}).encode()]).error["code"] == P.UNKNOWN_TYPE
        pick = P.encode(P.request("pick", 7, {"point_base": ["a", 0, 0]}))
        assert reply_to(s, pick).error["code"] == P.BAD_REQUEST
        outcome = P.encode(P.request("outcome", 9, {"luminance": 50.0, "holding": False, "placed": False,
                                                    "basket": None, "pixel": [-3, 1.5]}))
        refused = reply_to(s, outcome).error
        assert refused["code"] == P.BAD_REQUEST and "pixel" in refused["message"]
        assert reply_to(s, [b"{}"] * 20).error["code"] == P.BAD_MESSAGE
        ok = reply_to(s, P.encode(P.request("hello", 8)))
        assert ok.ok and ok.body["version"] == P.PROTOCOL_VERSION
    finally:
        s.close()
    log = (twin.folder / "server.log").read_text()
    assert "refused a message: bad_message" in log and "too_large" in log


def test_a_client_without_an_allowed_key_gets_nothing(twin, tmp_path):
    stranger = client_folder(twin.server_dir, tmp_path / "stranger", allowed=False)
    c = BridgeClient(twin.endpoint, stranger, cfg=ClientConfig(timeout_s=2.0))
    t0 = time.monotonic()
    with pytest.raises(BridgeError, match="allow-list"):
        c.connect()
    assert time.monotonic() - t0 < 3.0
    c.close()
    plain = zmq.Context.instance().socket(zmq.DEALER)  # no CURVE at all
    plain.linger = 0
    plain.connect(twin.endpoint)
    plain.send_multipart(P.encode(P.request("hello", 1)))
    assert not plain.poll(1000)
    plain.close()
    good = twin.client()
    assert good.connect()["driver"] == "sim"  # and the server still serves the allowed client
    good.close()


def test_the_allow_list_is_reloaded_while_the_server_runs(twin, tmp_path):
    late = client_folder(twin.server_dir, tmp_path / "late", allowed=False)
    from real.keys import allow
    allow(twin.server_dir, late / "client.key", "late")
    time.sleep(1.5)  # the server rereads allowed_clients/ every second
    c = BridgeClient(twin.endpoint, late, cfg=ClientConfig(timeout_s=3.0))
    assert c.connect()["driver"] == "sim"
    c.close()


def test_a_pick_outside_the_workspace_is_refused_and_the_arm_stays_still(twin):
    c = twin.client()
    try:
        robot = BridgeRobot(c)
        if robot.workspace is None:
            robot.next_scene()
        before = robot.state()["joints_rad"]
        far = robot.pick(np.array([2.0, 0.0, 0.0]), APPROACH)
        assert not far.holding and "outside the workspace box" in far.reason
        high = robot.pick(surface_point(robot), approach_height_m=0.9)
        assert not high.holding and "approach height" in high.reason
        assert robot.state()["joints_rad"] == before
    finally:
        c.close()
    assert "refused" in (twin.folder / "server.log").read_text()


def test_set_down_is_a_motion_served_over_the_bridge_and_refused_after_a_stop(twin):
    # What a set-down does to held cloth is tested on the simulated arm (tests/sim/test_cell.py) and the
    # Realman driver (tests/real/test_realman.py); here: the request reaches the driver as a motion.
    c = twin.client()
    try:
        robot = BridgeRobot(c)
        robot.next_scene()
        assert "set_down" in robot.capabilities
        robot.set_down()  # holding nothing: the fingers only open
        assert not robot.state()["holding"]
        robot.stop()
        with pytest.raises(StoppedError):
            robot.set_down()
        robot.home()  # home clears the stop
        robot.set_down()
    finally:
        c.close()


def test_stop_preempts_a_motion(paced_twin):
    a, b = paced_twin.client(), paced_twin.client()
    try:
        robot = BridgeRobot(a)
        robot.next_scene()
        outcome: dict = {}

        def pick():
            t0 = time.monotonic()
            try:
                robot.pick(surface_point(robot), APPROACH)
                outcome["result"] = "finished"
            except StoppedError as exc:
                outcome["result"] = str(exc)
            outcome["t"] = time.monotonic() - t0

        worker = threading.Thread(target=pick)
        worker.start()
        time.sleep(0.6)
        assert b.call("state").body["busy"]
        t_stop = time.monotonic()
        assert b.call("stop").body["was_moving"]
        worker.join(10)
        assert "stopped" in outcome["result"]
        assert time.monotonic() - t_stop < 1.0
        state = b.call("state").body
        assert state["stopped"] and not state["busy"]
        b.call("home")  # home clears the stop
        assert not b.call("state").body["stopped"]
    finally:
        a.close()
        b.close()


CLIENT_THAT_DIES = """
import sys, numpy as np
sys.path.insert(0, {root!r})
from real.client import BridgeClient, BridgeRobot
from real.config import ClientConfig
from graspall.protocol import TrialProtocol

APPROACH = TrialProtocol().approach_height_m  # the protocol's pre-grasp hover
c = BridgeClient({endpoint!r}, {keys!r}, cfg=ClientConfig(heartbeat_s=0.1, motion_timeout_s=60))
robot = BridgeRobot(c)
robot.next_scene()
lo, hi = robot.workspace
print("picking", flush=True)
robot.pick(np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2] + 0.04]), APPROACH)
"""


def test_the_watchdog_stops_the_arm_when_its_client_dies_mid_motion(paced_twin):
    script = CLIENT_THAT_DIES.format(root=str(ROOT), endpoint=paced_twin.endpoint, keys=str(paced_twin.keys))
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, cwd=ROOT)
    observer = paced_twin.client()
    try:
        assert child.stdout.readline().strip() == b"picking"
        deadline = time.monotonic() + 10
        while not observer.call("state").body["busy"]:
            assert time.monotonic() < deadline, "the pick never started"
            time.sleep(0.05)
        time.sleep(0.3)
        child.send_signal(signal.SIGKILL)
        t_kill = time.monotonic()
        while not observer.call("state").body["stopped"]:
            assert time.monotonic() - t_kill < HEARTBEAT_TIMEOUT_S + 1.0, "the watchdog did not stop the arm"
            time.sleep(0.05)
        q0 = observer.call("state").body["joints_rad"]
        time.sleep(0.4)
        state = observer.call("state").body
        assert state["joints_rad"] == q0 and not state["busy"]  # stopped means still
        observer.call("home")
    finally:
        child.kill()
        child.wait()
        observer.close()
    assert "watchdog" in (paced_twin.folder / "server.log").read_text()


def test_a_killed_server_fails_the_call_within_its_timeout_and_a_restart_is_picked_up(tmp_path):
    server = TwinServer(tmp_path / "doomed", realtime=True).start()
    c = server.client()
    try:
        robot = BridgeRobot(c)
        robot.next_scene()
        killer = threading.Timer(0.5, server.kill)
        killer.start()
        t0 = time.monotonic()
        with pytest.raises(BridgeLost, match="stopped answering heartbeats"):
            robot.pick(surface_point(robot), APPROACH)
        assert time.monotonic() - t0 < 0.5 + c.cfg.server_lost_s + 1.0  # far inside the 60 s motion timeout
        with pytest.raises(BridgeTimeout, match="no reply"):
            c.call("state")  # nobody there: a clear timeout, not a hang
        server.start()  # same port, same keys
        assert c.call("state").body["busy"] is False  # the client reconnected and said hello again
    finally:
        c.close()
        server.stop()


def test_a_terminated_server_stops_the_arm_before_it_exits(tmp_path):
    server = TwinServer(tmp_path / "terminated", realtime=True).start()
    c = server.client()
    try:
        robot = BridgeRobot(c)
        robot.next_scene()
        threading.Timer(0.5, server.proc.send_signal, [signal.SIGTERM]).start()
        with pytest.raises(BridgeError):
            robot.pick(surface_point(robot), APPROACH)
        assert server.proc.wait(15) == 0
    finally:
        c.close()
        server.stop()
    log = (server.folder / "server.log").read_text()
    assert "shutting down during a motion: arm stopped" in log and log.rstrip().endswith("server stopped")


def _open_fds(pid: int) -> int:
    return len(os.listdir(f"/proc/{pid}/fd"))


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def test_a_long_run_of_cycles_leaks_no_sockets_or_memory(twin):
    c = twin.client()
    pid = twin.proc.pid
    try:
        robot = BridgeRobot(c)
        if robot.workspace is None:
            robot.next_scene()

        def cycle():
            robot.observe()
            if robot.pick(surface_point(robot), APPROACH).holding:
                robot.place("top")
            robot.home()

        for _ in range(5):
            cycle()
        fds, rss, own = _open_fds(pid), _rss_mb(pid), _open_fds(os.getpid())
        for i in range(40):
            cycle()
            if i % 10 == 0:
                c.reset()  # reconnecting must not leak either
        assert _open_fds(pid) <= fds
        assert _rss_mb(pid) - rss < 40.0
        assert _open_fds(os.getpid()) <= own
    finally:
        c.close()
