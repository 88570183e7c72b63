"""The client side of the bridge: ``BridgeClient`` (calls with timeouts) and ``BridgeRobot`` (the hal over it).

``BridgeRobot`` implements ``graspall.hal.Robot``, so ``graspall.loop.GraspLoop`` drives a
real arm exactly as it drives the simulated one. Every call has a timeout and fails with
``BridgeTimeout`` naming the request when it expires. While a motion runs the client
sends heartbeats (which keep the server's watchdog from stopping the arm); when they go
unanswered for ``server_lost_s`` the call fails with ``BridgeLost`` well before the motion
timeout. After either, the socket is closed and the next call opens a fresh one and says
hello again, so a restarted server is picked up and no socket is left half-talking.
"""
from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np
import zmq
from zmq.utils.monitor import recv_monitor_message

from graspall.hal import (Observation, PickResult, PlaceResult, Robot, RobotError, StoppedError,
                          UnknownBasketError)
from real import protocol as P
from real.config import ClientConfig
from real.keys import client_keys

_AUTH_FAILURES = zmq.EVENT_HANDSHAKE_FAILED_AUTH | zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL | zmq.EVENT_HANDSHAKE_FAILED_NO_DETAIL


class BridgeError(RobotError):
    """The bridge itself failed (protocol, authentication, or an error reply the robot cannot act on)."""

    def __init__(self, message: str, code: str | None = None):
        super().__init__(message)
        self.code = code


class BridgeTimeout(BridgeError):
    """No reply within the call's timeout."""


class BridgeLost(BridgeError):
    """The server stopped answering heartbeats during a motion."""


class CommandRefused(RobotError):
    """The server's safety limits refused the command; nothing moved."""


class BridgeClient:
    def __init__(self, endpoint: str, keys: str | Path | None = None, insecure: bool = False,
                 cfg: ClientConfig | None = None):
        if keys is None and not insecure:
            raise BridgeError("a key folder is needed for CURVE (--keys DIR), or ask for plain TCP with --insecure")
        self.endpoint, self.insecure, self.cfg = endpoint, insecure, cfg or ClientConfig()
        self._keys = None if insecure else client_keys(keys)
        self.ctx = zmq.Context()
        self.sock: zmq.Socket | None = None
        self.monitor: zmq.Socket | None = None
        self._ids = itertools.count(1)
        self.hello: dict | None = None  # the server's hello body, refreshed on every (re)connection

    # --- connection -------------------------------------------------------------------------------------
    def _open(self) -> None:
        s = self.ctx.socket(zmq.DEALER)
        s.linger = 0
        s.maxmsgsize = P.MAX_ARRAY_BYTES + (1 << 20)
        if self._keys is not None:
            s.curve_publickey, s.curve_secretkey, s.curve_serverkey = self._keys
        self.monitor = s.get_monitor_socket(_AUTH_FAILURES)
        s.connect(self.endpoint)
        self.sock = s
        self.poller = zmq.Poller()
        self.poller.register(s, zmq.POLLIN)
        self.poller.register(self.monitor, zmq.POLLIN)

    def reset(self) -> None:
        """Drop the socket (and anything in flight on it); the next call reconnects."""
        if self.sock is not None:
            self.sock.disable_monitor()
            self.monitor.close(linger=0)
            self.sock.close(linger=0)
        self.sock = self.monitor = None
        self.hello = None

    def close(self) -> None:
        self.reset()
        self.ctx.term()

    def connect(self) -> dict:
        """Open the socket and say hello; returns the server's hello (version, capabilities, baskets...)."""
        if self.sock is None:
            self._open()
        if self.hello is None:
            h = self._call("hello", {"version": P.PROTOCOL_VERSION}, {}, self.cfg.timeout_s)
            if h.body.get("version") != P.PROTOCOL_VERSION:
                self.reset()
                raise BridgeError(f"server speaks protocol {h.body.get('version')}, this client {P.PROTOCOL_VERSION}")
            self.hello = h.body
        return self.hello

    # --- calls ------------------------------------------------------------------------------------------
    def call(self, type_: str, body: dict | None = None, arrays: dict | None = None) -> P.Message:
        """One request; motion requests get the motion timeout and heartbeats while they run, the sim twin's
        next scene its own timeout (it builds the scene before it answers)."""
        self.connect()
        timeout = (self.cfg.motion_timeout_s if type_ in P.MOTION_TYPES else
                   self.cfg.scene_timeout_s if type_ == "scene" else self.cfg.timeout_s)
        return self._call(type_, body or {}, arrays or {}, timeout)

    def _call(self, type_: str, body: dict, arrays: dict, timeout: float) -> P.Message:
        req = P.request(type_, next(self._ids), body, arrays)
        self.sock.send_multipart(P.encode(req), copy=False)
        motion = type_ in P.MOTION_TYPES
        start = time.monotonic()
        deadline, last_alive, next_beat = start + timeout, start, start + self.cfg.heartbeat_s
        beats: set[int] = set()
        while True:
            now = time.monotonic()
            if now >= deadline:
                self.reset()
                raise BridgeTimeout(f"{type_}: no reply from {self.endpoint} within {timeout:g} s (server down, "
                                    f"or this client's key is not on its allow-list)")
            if motion and now - last_alive > self.cfg.server_lost_s:
                self.reset()
                raise BridgeLost(f"{type_}: the server at {self.endpoint} stopped answering heartbeats for "
                                 f"{now - last_alive:.1f} s during the motion")
            if motion and now >= next_beat:
                beat = P.request("heartbeat", next(self._ids))
                beats.add(beat.id)
                self.sock.send_multipart(P.encode(beat))
                next_beat = now + self.cfg.heartbeat_s
            wait = min(deadline, next_beat if motion else deadline) - now
            events = dict(self.poller.poll(max(1, int(1000 * wait))))
            if self.monitor in events:
                event = recv_monitor_message(self.monitor)
                self.reset()
                raise BridgeError(f"the server at {self.endpoint} refused the CURVE handshake (event "
                                  f"{event['event']}): this client's key is not on its allow-list, or "
                                  "the client holds the wrong server.key")
            if self.sock not in events:
                continue
            try:
                msg = P.decode([f.buffer for f in self.sock.recv_multipart(copy=False)], "reply")
            except P.ProtocolError as exc:
                self.reset()
                raise BridgeError(f"{type_}: unreadable reply from the server: {exc}", exc.code) from None
            if msg.id in beats:
                last_alive = time.monotonic()
                continue
            if msg.id != req.id:
                continue  # a late reply to a call that already timed out
            if not msg.ok:
                self._raise(type_, msg.error)
            return msg

    @staticmethod
    def _raise(type_: str, error: dict) -> None:
        code, message = error["code"], error["message"]
        if code == P.REFUSED:
            raise CommandRefused(f"{type_} refused by the server: {message}")
        if code == P.STOPPED:
            raise StoppedError(f"{type_}: {message}")
        if code == P.BAD_REQUEST and "basket" in message:
            raise UnknownBasketError(message)
        raise BridgeError(f"{type_} failed on the server ({code}): {message}", code)


class BridgeRobot(Robot):
    """``graspall.hal.Robot`` over the bridge."""

    def __init__(self, client: BridgeClient):
        self.client = client
        self._workspace: tuple[np.ndarray, np.ndarray] | None = None
        hello = client.connect()
        if hello.get("workspace"):
            self._set_workspace(hello["workspace"])

    def _set_workspace(self, corners: list) -> None:
        self._workspace = (np.array(corners[0], float), np.array(corners[1], float))

    @property
    def capabilities(self) -> list[str]:
        return self.client.connect()["capabilities"]

    @property
    def baskets(self) -> list[str]:
        return list(self.client.connect()["baskets"])

    @property
    def workspace(self) -> tuple[np.ndarray, np.ndarray] | None:
        return self._workspace

    def observe(self) -> Observation:
        m = self.client.call("observe")
        a = m.arrays
        missing = {"rgb", "depth_mm", "intrinsics", "T_base_cam"} - set(a)
        if missing:
            raise BridgeError(f"observe reply lacks arrays {sorted(missing)}")
        return Observation(a["rgb"].copy(), P.depth_from_wire(a["depth_mm"]), a["intrinsics"].copy(),
                           a["T_base_cam"].copy(), float(m.body.get("timestamp", m.t_sent)))

    def pick(self, point_base: np.ndarray, approach_height_m: float) -> PickResult:
        body = {"point_base": [float(x) for x in point_base], "approach_height_m": float(approach_height_m)}
        try:
            m = self.client.call("pick", body)
        except CommandRefused as exc:
            return PickResult(False, str(exc))  # like an unreachable point: nothing moved, the loop goes on
        path = m.arrays.get("joint_path", np.zeros((0, 6)))
        return PickResult(bool(m.body["holding"]), m.body.get("reason", ""), path.tolist())

    def place(self, basket: str) -> PlaceResult:
        m = self.client.call("place", {"basket": basket})
        return PlaceResult(bool(m.body["released"]), m.body.get("basket", basket), m.body.get("reason", ""))

    def set_down(self) -> None:
        self.client.call("set_down")

    def home(self) -> None:
        self.client.call("home")

    def stop(self) -> None:
        self.client.call("stop")

    def state(self) -> dict:
        return self.client.call("state").body

    def next_scene(self) -> dict:
        """The sim twin's next scene (``{"done": True}`` when its schedule is complete)."""
        body = self.client.call("scene").body
        if body.get("workspace"):
            self._set_workspace(body["workspace"])
        return body

    def outcome(self, luminance: float, holding: bool, placed: bool, basket: str | None,
                pixel: tuple[int, int] | None = None) -> dict:
        """The sim twin's verdict on an attempt; ``counted`` is false when a cleared scene's last look is no attempt."""
        return self.client.call("outcome", {"luminance": float(luminance), "holding": bool(holding),
                                            "placed": bool(placed), "basket": basket,
                                            "pixel": None if pixel is None else [int(x) for x in pixel]}).body


class DryRunRobot(Robot):
    """Observes through a real robot but never moves it: picks report what they would have done."""

    def __init__(self, robot: Robot):
        self.robot = robot

    @property
    def baskets(self) -> list[str]:
        return self.robot.baskets

    @property
    def workspace(self):
        return self.robot.workspace

    def observe(self) -> Observation:
        return self.robot.observe()

    def pick(self, point_base: np.ndarray, approach_height_m: float) -> PickResult:
        return PickResult(False, f"dry run: would pick at {np.round(point_base, 3).tolist()} m (base frame)")

    def place(self, basket: str) -> PlaceResult:
        return PlaceResult(False, basket, "dry run")

    def set_down(self) -> None:
        pass  # a dry run never holds anything

    def home(self) -> None:
        pass

    def stop(self) -> None:
        self.robot.stop()
