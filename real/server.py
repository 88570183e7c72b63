"""The robot-side server: ``python -m real.server --config configs/real.yaml [--driver sim|realman]``.

One ROUTER socket, CURVE-encrypted with an allow-list of client keys unless ``--insecure``
is asked for. Motion requests (pick, place, home) run on one motion thread so that the
main thread keeps answering heartbeat, state and stop while the arm moves; any other
request during a motion is answered ``busy``. The watchdog stops the arm when the client
that commanded a motion falls silent for ``server.heartbeat_timeout_s``. A malformed,
oversized or wrong-version message is answered with one bounded error reply (or none, when
even that cannot be built) and the server keeps serving: no message can end it. A key
removed from ``allowed_clients/`` loses service on its open connection within a second
(every message's ZAP user id is checked against the allow-list). However the server ends
(a signal, an error), the arm is stopped first. Every command and refusal is logged.
"""
from __future__ import annotations

import argparse
import logging
import queue
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import zmq
import zmq.auth
from zmq.auth.thread import ThreadAuthenticator

from graspall.config import ConfigError, count_arg, seed_arg, to_dict
from graspall.hal import RobotError, StoppedError, UnknownBasketError
from real import protocol as P
from real.config import BridgeConfig, load_bridge_config
from real.drivers import Driver, Unsupported, make_driver
from real.keys import KeyFileError, server_keys
from real.safety import Refused, Safety

CORE_CAPABILITIES = ("hello", "observe", "pick", "place", "set_down", "home", "stop", "state", "heartbeat")
POLL_MS = 20


@dataclass
class _Job:
    peer: bytes
    request: P.Message
    t_received: float
    run: Callable[[], tuple[dict, dict]]
    reply: P.Message | None = None
    watchdog_fired: bool = field(default=False)


def _error_code(exc: BaseException) -> str:
    if isinstance(exc, P.ProtocolError):
        return exc.code
    for kind, code in ((Refused, P.REFUSED), (StoppedError, P.STOPPED), (Unsupported, P.UNSUPPORTED),
                       (UnknownBasketError, P.BAD_REQUEST), (RobotError, P.ROBOT_ERROR)):
        if isinstance(exc, kind):
            return code
    return P.INTERNAL


def forget_silent_peers(last_heard: dict[bytes, float], now: float, keep: bytes | None,
                        max_peers: int = 64, forget_after_s: float = 60.0) -> dict[bytes, float]:
    """The heartbeat books with peers silent for ``forget_after_s`` dropped once they hold more than
    ``max_peers``: every reconnection is a new ZeroMQ identity, so a long-running server would otherwise
    grow them without bound. ``keep`` (the peer owning the running motion) is never dropped."""
    if len(last_heard) <= max_peers:
        return last_heard
    cutoff = now - forget_after_s
    return {p: t for p, t in last_heard.items() if t > cutoff or p == keep}


class BridgeServer:
    def __init__(self, cfg: BridgeConfig, driver: Driver, insecure: bool | None = None, log: logging.Logger | None = None):
        self.cfg, self.driver = cfg, driver
        self.safety = Safety(cfg.safety)
        self.log = log or logging.getLogger("real.server")
        self.insecure = cfg.server.insecure if insecure is None else insecure
        self.ctx = zmq.Context()
        self.auth: ThreadAuthenticator | None = None
        self.sock = self.ctx.socket(zmq.ROUTER)
        self.sock.linger = 0
        self.sock.router_mandatory = 1  # a reply to a vanished client raises instead of vanishing silently
        # libzmq drops (and disconnects) anything far beyond the protocol's limit before it is buffered;
        # frames just over the limit still reach decode() and get a too_large reply.
        self.sock.maxmsgsize = P.MAX_ARRAY_BYTES + (1 << 20)
        if self.insecure:
            self.log.warning("plain TCP: no encryption and no client authentication (--insecure)")
        else:
            self._secure()
        self.sock.bind(cfg.server.bind)
        self.endpoint = self.sock.getsockopt_string(zmq.LAST_ENDPOINT)
        self._jobs: queue.Queue[_Job | None] = queue.Queue()
        self._done: queue.Queue[_Job] = queue.Queue()
        self._wake_rx = self.ctx.socket(zmq.PAIR)
        self._wake_rx.bind(f"inproc://wake-{id(self)}")
        self._job: _Job | None = None  # the motion running now
        self._last_heard: dict[bytes, float] = {}
        self._running = threading.Event()
        self._worker = threading.Thread(target=self._motion_thread, name="motion", daemon=True)

    # --- set-up ----------------------------------------------------------------------------------------
    def _secure(self) -> None:
        public, secret, allowed, created = server_keys(self.cfg.server.keys)
        self.allowed_dir = allowed
        if created:
            self.log.warning(f"created the server key pair in {allowed.parent}; no client is allowed yet. "
                             f"Allow one with: python -m real.keys client --out CLIENT_KEYS --server-keys "
                             f"{allowed.parent}  (same machine) or python -m real.keys allow --server-keys "
                             f"{allowed.parent} CLIENT_KEYS/client.key")
        self.auth = ThreadAuthenticator(self.ctx)
        self.auth.start()
        self._allow_list = self._read_allow_list()
        self._allowed_users = self._read_allowed_users()
        self.auth.configure_curve(domain="*", location=str(allowed))
        self.log.info(f"CURVE on; {len(self._allow_list)} allowed client key(s) in {allowed}")
        self.sock.curve_secretkey, self.sock.curve_publickey, self.sock.curve_server = secret, public, True

    def _read_allow_list(self) -> tuple:
        return tuple(sorted((p.name, p.stat().st_mtime_ns) for p in self.allowed_dir.glob("*.key")))

    def _read_allowed_users(self) -> frozenset[str]:
        """The ZAP user ids of the allowed keys: pyzmq names a CURVE client by its z85 public key."""
        try:
            return frozenset(k.decode() for k in zmq.auth.load_certificates(str(self.allowed_dir)))
        except (OSError, ValueError) as exc:  # a key file half-written or removed mid-read: serve no one this round
            self.log.error(f"allow-list unreadable ({exc}); no client is served until it is")
            return frozenset()

    def _reload_allow_list(self) -> None:
        current = self._read_allow_list()
        if current != self._allow_list:
            self._allow_list = current
            self._allowed_users = self._read_allowed_users()
            self.auth.configure_curve(domain="*", location=str(self.allowed_dir))
            self.log.info(f"allow-list reloaded: {len(current)} client key(s)")

    def _revoked(self, frames: list[zmq.Frame]) -> bool:
        """Is the sender's key off the allow-list now? (ZAP checks a key only when it connects.)"""
        if self.auth is None:
            return False
        try:
            user = frames[-1].get("User-Id")
        except zmq.ZMQError:  # no metadata: not a CURVE connection, which a secure server never accepts
            return True
        return user not in self._allowed_users

    # --- serving ---------------------------------------------------------------------------------------
    def serve_forever(self) -> None:
        self._running.set()
        self._worker.start()
        poller = zmq.Poller()
        poller.register(self.sock, zmq.POLLIN)
        poller.register(self._wake_rx, zmq.POLLIN)
        self.log.info(f"serving the {self.driver.name} driver on {self.endpoint}")
        next_reload = time.monotonic() + 1.0
        try:
            while self._running.is_set():
                events = dict(poller.poll(POLL_MS))
                if self._wake_rx in events:
                    while self._wake_rx.poll(0):
                        self._wake_rx.recv()
                self._send_finished()
                if self.sock in events:
                    while self.sock.poll(0):
                        self._receive(self.sock.recv_multipart(copy=False))
                self._watchdog()
                if self.auth is not None and time.monotonic() > next_reload:
                    self._reload_allow_list()
                    next_reload = time.monotonic() + 1.0
        finally:
            self._shutdown()

    def shutdown(self) -> None:
        """Ask ``serve_forever`` to return (safe from another thread or a signal handler)."""
        self._running.clear()

    def _shutdown(self) -> None:
        self.driver.stop()  # first, however the server is ending: a signal, a stop request or an error
        if self._job is not None:
            self.log.warning("shutting down during a motion: arm stopped")
        self._jobs.put(None)
        self._worker.join(timeout=10.0)
        for s in (self.sock, self._wake_rx):
            s.close(linger=0)
        if self.auth is not None:
            self.auth.stop()
        self.ctx.term()
        self.log.info("server stopped")

    def _send(self, peer: bytes, msg: P.Message) -> None:
        try:
            frames = P.encode(msg)
        except P.ProtocolError as exc:  # a reply that cannot travel becomes a short error reply that can
            self.log.error(f"peer {peer.hex()[:8]}: reply to {msg.type} #{msg.id} cannot be encoded: {exc}")
            frames = P.encode(P.error_reply(msg.type, msg.id, P.INTERNAL, f"the reply could not be encoded: {exc}",
                                            msg.t_received))
        try:
            self.sock.send_multipart([peer, *frames], copy=False)
        except zmq.ZMQError as exc:  # the client went away (router_mandatory): nothing to deliver to
            self.log.warning(f"peer {peer.hex()[:8]}: reply to {msg.type} #{msg.id} not delivered ({exc})")

    def _receive(self, message: list[zmq.Frame]) -> None:
        """One message off the socket: a revoked key gets nothing; anything else is handled, and a failure
        handling it costs that message alone (logged, answered ``internal`` where possible)."""
        peer = message[0].bytes
        if self._revoked(message):
            self.log.warning(f"peer {peer.hex()[:8]}: message from a key no longer allowed: ignored")
            return
        try:
            self._handle([peer, *(f.bytes for f in message[1:])])
        except Exception as exc:  # noqa: BLE001 - no message may end the server
            self.log.error(f"peer {peer.hex()[:8]}: handling a message failed:\n{traceback.format_exc()}")
            try:
                self._send(peer, P.error_reply("error", -1, P.INTERNAL, f"{type(exc).__name__}: {P.quote(str(exc))}"))
            except Exception:  # noqa: BLE001
                self.log.error(f"peer {peer.hex()[:8]}: no error reply could be sent")

    def _handle(self, frames: list[bytes]) -> None:
        peer, frames = frames[0], frames[1:]
        t_received = time.time()
        self._last_heard[peer] = time.monotonic()
        try:
            if len(frames) > 1 + P.MAX_ARRAYS:
                raise P.ProtocolError(P.BAD_MESSAGE, f"{len(frames)} frames; at most {1 + P.MAX_ARRAYS} allowed")
            req = P.decode(frames, "request")
        except P.ProtocolError as exc:
            type_, id_ = "error", -1
            try:  # answer with the request's own type and id where they are ones the protocol has
                h = P.peek_header(frames)
                type_ = h["type"] if h.get("type") in P.REQUEST_TYPES else type_
                id_ = h["id"] if P.valid_id(h.get("id")) else id_
            except (P.ProtocolError, TypeError):
                pass
            self.log.warning(f"peer {peer.hex()[:8]}: refused a message: {exc.code}: {exc}")
            self._send(peer, P.error_reply(type_, id_, exc.code, str(exc), t_received))
            return
        if req.type not in ("heartbeat", "state"):
            self.log.info(f"peer {peer.hex()[:8]}: {req.type} #{req.id} {P.quote(req.body, 400) if req.type in ('pick', 'place') else ''}")
        if req.type == "stop":
            return self._stop(peer, req, t_received)
        if req.type in ("heartbeat", "state", "hello"):
            return self._answer(peer, req, t_received, self._immediate(req))
        if self._job is not None:
            msg = f"a {self._job.request.type} is running; only heartbeat, state and stop are served until it ends"
            self.log.info(f"peer {peer.hex()[:8]}: {req.type} #{req.id} busy")
            return self._send(peer, P.error_reply(req.type, req.id, P.BUSY, msg, t_received))
        run = self._command(req)
        if req.type in P.MOTION_TYPES:
            self._job = _Job(peer, req, t_received, run)
            self._jobs.put(self._job)
        else:
            self._answer(peer, req, t_received, run)

    def _answer(self, peer: bytes, req: P.Message, t_received: float, run: Callable[[], tuple[dict, dict]]) -> None:
        self._send(peer, self._run(req, t_received, run))

    def _run(self, req: P.Message, t_received: float, run: Callable[[], tuple[dict, dict]]) -> P.Message:
        try:
            body, arrays = run()
            return P.reply(req, body, arrays, t_received)
        except Exception as exc:  # noqa: BLE001 - every failure becomes an error reply; the server serves on
            code = _error_code(exc)
            if code == P.INTERNAL:
                self.log.error(f"{req.type} #{req.id} failed:\n{traceback.format_exc()}")
                message = f"{type(exc).__name__}: {exc}"
            else:
                self.log.warning(f"{req.type} #{req.id} {code}: {exc}")
                message = str(exc)
            return P.error_reply(req.type, req.id, code, message, t_received)

    def _stop(self, peer: bytes, req: P.Message, t_received: float) -> None:
        self.driver.stop()
        self.log.warning(f"peer {peer.hex()[:8]}: stop" + (f" (preempts {self._job.request.type})" if self._job else ""))
        self._send(peer, P.reply(req, {"was_moving": self._job is not None}, t_received=t_received))

    def _watchdog(self) -> None:
        job = self._job
        self._last_heard = forget_silent_peers(self._last_heard, time.monotonic(), keep=job.peer if job else None)
        if job is None or job.watchdog_fired:
            return
        silent = time.monotonic() - self._last_heard.get(job.peer, 0.0)
        if silent > self.cfg.server.heartbeat_timeout_s:
            job.watchdog_fired = True
            self.driver.stop()
            self.log.error(f"watchdog: peer {job.peer.hex()[:8]} silent for {silent:.2f} s during "
                           f"{job.request.type} #{job.request.id}: arm stopped")

    def _motion_thread(self) -> None:
        wake = self.ctx.socket(zmq.PAIR)
        wake.connect(f"inproc://wake-{id(self)}")
        try:
            while (job := self._jobs.get()) is not None:
                job.reply = self._run(job.request, job.t_received, job.run)
                self._done.put(job)
                wake.send(b"")
        finally:
            wake.close(linger=0)

    def _send_finished(self) -> None:
        while not self._done.empty():
            job = self._done.get()
            self._job = None
            r = job.reply
            self.log.info(f"peer {job.peer.hex()[:8]}: {r.type} #{r.id} " +
                          ("done" if r.ok else f"{r.error['code']}: {r.error['message']}"))
            self._send(job.peer, r)

    # --- requests ---------------------------------------------------------------------------------------
    def _immediate(self, req: P.Message) -> Callable[[], tuple[dict, dict]]:
        busy = {"busy": self._job is not None, "job": None if self._job is None else self._job.request.type}
        if req.type == "heartbeat":
            return lambda: ({**busy, "server_time": time.time()}, {})
        if req.type == "state":
            return lambda: ({**busy, **self.driver.state()}, {})
        return lambda: (self._hello(), {})

    def _hello(self) -> dict:
        ws = self.driver.workspace
        return {"version": P.PROTOCOL_VERSION, "driver": self.driver.name,
                "capabilities": list(CORE_CAPABILITIES + self.driver.capabilities),
                "baskets": self.driver.baskets, "workspace": None if ws is None else [ws[0].tolist(), ws[1].tolist()],
                "heartbeat_timeout_s": self.cfg.server.heartbeat_timeout_s, "safety": to_dict(self.cfg.safety),
                "server_time": time.time()}

    def _command(self, req: P.Message) -> Callable[[], tuple[dict, dict]]:
        d, b = self.driver, req.body
        if req.type == "observe":
            return self._observe
        if req.type == "pick":
            def pick():
                point = P.vector(b, "point_base", 3)
                approach = P.number(b, "approach_height_m", 0.0, 10.0)
                self.safety.check_pick(point, approach, d.tcp_base())
                r = d.pick(point, approach)
                path = np.array(r.joint_path, dtype=np.float64).reshape(-1, 6)
                return {"holding": r.holding, "reason": r.reason}, {"joint_path": path}
            return pick
        if req.type == "place":
            def place():
                r = d.place(P.text(b, "basket"))
                return {"released": r.released, "basket": r.basket, "reason": r.reason}, {}
            return place
        if req.type == "set_down":
            def set_down():
                d.set_down()
                return {}, {}
            return set_down
        if req.type == "home":
            def home():
                d.home()
                return {}, {}
            return home
        if req.type == "scene":
            return lambda: (d.next_scene(), {})
        if req.type == "outcome":
            def outcome():
                report = {"luminance": P.number(b, "luminance", 0.0, 256.0), "holding": bool(b.get("holding")),
                          "placed": bool(b.get("placed")), "basket": b.get("basket")}
                if report["placed"]:
                    P.text(b, "basket")
                if b.get("pixel") is not None:
                    pixel = P.vector(b, "pixel", 2)
                    if (pixel < 0).any() or (pixel != np.round(pixel)).any():
                        raise P.ProtocolError(P.BAD_REQUEST, f"field 'pixel': expected two non-negative integers "
                                              f"(u, v), got {b['pixel']!r}")
                    report["pixel"] = [int(x) for x in pixel]
                return d.outcome(report), {}
            return outcome
        raise AssertionError(f"unhandled request type {req.type}")  # decode() admits only REQUEST_TYPES

    def _observe(self) -> tuple[dict, dict]:
        obs = self.driver.observe()
        return {"timestamp": obs.timestamp}, {"rgb": obs.rgb, "depth_mm": P.depth_to_wire(obs.depth),
                                              "intrinsics": obs.intrinsics.astype(np.float64),
                                              "T_base_cam": obs.T_base_cam.astype(np.float64)}


def _logger(path: str | None) -> logging.Logger:
    log = logging.getLogger("real.server")
    log.setLevel(logging.INFO)
    log.handlers.clear()
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(message)s")
    err = logging.StreamHandler(sys.stderr)
    err.setFormatter(fmt)
    log.addHandler(err)
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        f = logging.FileHandler(path)
        f.setFormatter(fmt)
        log.addHandler(f)
    return log


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m real.server", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/real.yaml")
    ap.add_argument("--driver", choices=["sim", "realman"], help="override driver.name")
    ap.add_argument("--bind", help="override server.bind (e.g. tcp://0.0.0.0:5555)")
    ap.add_argument("--keys", help="override server.keys (the server's key folder)")
    ap.add_argument("--insecure", action="store_true", help="plain TCP without CURVE (a warning is printed)")
    ap.add_argument("--realtime", action="store_true", help="sim driver: move at the real arm's pace")
    ap.add_argument("--trials", type=count_arg, help="sim driver: attempts per luminance bin and round (as run_sim.py)")
    ap.add_argument("--rounds", type=count_arg, help="sim driver: rounds (as run_sim.py)")
    ap.add_argument("--seed", type=seed_arg, help="sim driver: trial seed (as run_sim.py)")
    ap.add_argument("--log", help="override server.log")
    args = ap.parse_args(argv)
    try:
        cfg = load_bridge_config(args.config)
        cfg.driver.name = args.driver or cfg.driver.name
        cfg.server.bind = args.bind or cfg.server.bind
        cfg.server.keys = args.keys or cfg.server.keys
        cfg.server.log = args.log or cfg.server.log
        cfg.driver.sim.realtime = cfg.driver.sim.realtime or args.realtime
        sim = cfg.driver.sim
        sim.trials_per_bin, sim.rounds, sim.seed = (args.trials or sim.trials_per_bin, args.rounds or sim.rounds,
                                                    sim.seed if args.seed is None else args.seed)
        log = _logger(cfg.server.log)
        driver = make_driver(cfg, Safety(cfg.safety))
    except (ConfigError, RobotError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        server = BridgeServer(cfg, driver, insecure=cfg.server.insecure or args.insecure, log=log)
    except (zmq.ZMQError, KeyFileError) as exc:
        driver.close()
        print(f"error: cannot serve on {cfg.server.bind}: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGINT, lambda *_: server.shutdown())
    signal.signal(signal.SIGTERM, lambda *_: server.shutdown())
    try:
        server.serve_forever()
    finally:
        driver.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
