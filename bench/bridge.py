"""RGB-D frame round trip over the bridge against a bare pyzmq echo of the same bytes, on loopback.

``python -m bench.bridge [--frames 200]`` runs, for 256 x 256 and 512 x 512 frames, with and
without CURVE: (a) a bare ROUTER that echoes a request carrying the frame's RGB and depth
bytes, and (b) the bridge's ``observe`` (JSON header, dtype checks, float metres to uint16
millimetres and back) served by ``real.server`` from a driver that hands out one fixed
frame, so that rendering or a camera is not in the figure. Each server runs in its own
process. Prints and saves bench/results/bridge.json with median and p99 milliseconds and
the bridge-to-echo ratio (the aim is at most 1.5).

``--fuzz N`` instead sends N mutated messages (``real.fuzz``) from an allowed key to the sim-twin
server over CURVE and saves bench/results/bridge_fuzz.json: replies by code, the slowest hello
(checked every 1,000 messages), the server's memory and open files, motions accepted.
``--watchdog R`` measures, R times, the time from a client's last heartbeat during a pick to the
arm standing still, on the paced sim twin with the default watchdog (bench/results/bridge_watchdog.json).
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import zmq

from bench.report import report
from graspall.config import count_arg
from graspall.dataset import check_writable
from graspall.hal import Observation, PickResult, PlaceResult
from real.drivers import Driver


class FixedFrameDriver(Driver):
    """Benchmark-only: the same RGB-D frame on every observe, and no arm."""
    name = "fixed-frame"

    def __init__(self, size: int):
        rng = np.random.default_rng(0)
        self.obs = Observation(rng.integers(0, 256, (size, size, 3), dtype=np.uint8),
                               rng.uniform(0.5, 2.5, (size, size)).astype(np.float32),
                               np.eye(3), np.eye(4), time.time())

    baskets = []  # type: ignore[assignment]

    def observe(self) -> Observation:
        return self.obs

    def pick(self, point_base, approach_height_m) -> PickResult:
        return PickResult(False, "no arm")

    def place(self, basket: str) -> PlaceResult:
        return PlaceResult(False, basket, "no arm")

    def set_down(self) -> None:
        pass  # it never holds anything

    def home(self) -> None:
        pass

    def stop(self) -> None:
        pass

    def state(self) -> dict:
        return {}


def _curve(sock: zmq.Socket, keys: Path | None, server: bool) -> None:
    if keys is None:
        return
    if server:
        from real.keys import server_keys
        public, secret, _, _ = server_keys(keys / "server_keys")
        sock.curve_secretkey, sock.curve_publickey, sock.curve_server = secret, public, True
    else:
        from real.keys import client_keys
        sock.curve_publickey, sock.curve_secretkey, sock.curve_serverkey = client_keys(keys / "client")


def serve_echo(endpoint: str, keys: Path | None) -> None:
    ctx = zmq.Context()
    auth = None
    if keys is not None:
        from zmq.auth.thread import ThreadAuthenticator
        auth = ThreadAuthenticator(ctx)
        auth.start()
        auth.configure_curve(domain="*", location=str(keys / "server_keys" / "allowed_clients"))
    s = ctx.socket(zmq.ROUTER)
    _curve(s, keys, server=True)
    s.bind(endpoint)
    while True:
        frames = s.recv_multipart(copy=False)
        if frames[1].bytes == b"quit":
            break
        s.send_multipart(frames, copy=False)
    s.close(0)
    if auth is not None:
        auth.stop()
    ctx.term()


def serve_bridge(endpoint: str, keys: Path | None, size: int) -> None:
    from real.config import BridgeConfig
    from real.server import BridgeServer
    import logging
    log = logging.getLogger("bench.bridge")
    log.addHandler(logging.NullHandler())
    log.propagate = False
    cfg = BridgeConfig()
    cfg.server.bind = endpoint
    if keys is not None:
        cfg.server.keys = str(keys / "server_keys")
    server = BridgeServer(cfg, FixedFrameDriver(size), insecure=keys is None, log=log)
    server.serve_forever()


def _stats(ms: list[float]) -> dict:
    a = np.array(ms)
    return {"median_ms": round(float(np.median(a)), 3), "p99_ms": round(float(np.percentile(a, 99)), 3),
            "mean_ms": round(float(a.mean()), 3)}


def time_echo(endpoint: str, keys: Path | None, size: int, frames: int) -> dict:
    rng = np.random.default_rng(0)
    payload = [rng.integers(0, 256, (size, size, 3), dtype=np.uint8).tobytes(),
               rng.integers(0, 3000, (size, size), dtype=np.uint16).tobytes()]
    ctx = zmq.Context.instance()
    s = ctx.socket(zmq.DEALER)
    s.linger = 0
    _curve(s, keys, server=False)
    s.connect(endpoint)
    ms = []
    for i in range(frames + 10):
        t0 = time.perf_counter()
        s.send_multipart([b"{}", *payload], copy=False)
        s.recv_multipart(copy=False)
        if i >= 10:  # warm-up excluded
            ms.append(1000 * (time.perf_counter() - t0))
    s.send_multipart([b"quit"])
    s.close()
    return _stats(ms)


def time_bridge(endpoint: str, keys: Path | None, frames: int) -> dict:
    from real.client import BridgeClient, BridgeRobot
    c = BridgeClient(endpoint, None if keys is None else keys / "client", insecure=keys is None)
    robot = BridgeRobot(c)
    ms = []
    for i in range(frames + 10):
        t0 = time.perf_counter()
        robot.observe()
        if i >= 10:
            ms.append(1000 * (time.perf_counter() - t0))
    c.close()
    return _stats(ms)


def _free_endpoint() -> str:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp://127.0.0.1:{s.getsockname()[1]}"


class Twin:
    """``python -m real.server --driver sim`` in its own process, over CURVE, with the default watchdog."""

    def __init__(self, folder: Path, realtime: bool):
        import subprocess
        import sys
        import yaml
        from real.keys import allow, make_client, server_keys
        server_keys(folder / "server_keys")
        allow(folder / "server_keys", make_client(folder / "client"))
        (folder / "client" / "server.key").write_bytes((folder / "server_keys" / "server.key").read_bytes())
        self.keys, self.endpoint = folder / "client", _free_endpoint()
        cfg = {"server": {"bind": self.endpoint, "keys": str(folder / "server_keys"), "log": str(folder / "server.log")},
               "driver": {"name": "sim", "sim": {"realtime": realtime}}}
        (folder / "real.yaml").write_text(yaml.safe_dump(cfg))
        root = Path(__file__).resolve().parents[1]
        self.proc = subprocess.Popen([sys.executable, "-m", "real.server", "--config", str(folder / "real.yaml")],
                                     cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def socket(self) -> zmq.Socket:
        s = zmq.Context.instance().socket(zmq.DEALER)
        s.linger = 0
        _curve(s, self.keys.parent, server=False)
        s.connect(self.endpoint)
        return s

    def close(self) -> None:
        self.proc.terminate()
        self.proc.wait(15)


def _call(s: zmq.Socket, type_: str, ident: int, body: dict | None = None, timeout_s: float = 120.0):
    from real import protocol as P
    s.send_multipart(P.encode(P.request(type_, ident, body)))
    deadline = time.monotonic() + timeout_s
    while s.poll(max(1, int(1000 * (deadline - time.monotonic())))):
        msg = P.decode(s.recv_multipart(), "reply")
        if msg.id == ident:
            return msg
    raise TimeoutError(f"{type_} #{ident} not answered in {timeout_s} s")


def bench_fuzz(n: int, out: str) -> int:
    from real.fuzz import fuzz, hello_seconds
    with tempfile.TemporaryDirectory() as tmp:
        twin = Twin(Path(tmp), realtime=False)
        try:
            s = twin.socket()
            deadline = time.monotonic() + 120
            while hello_seconds(s, 1.0) is None:  # the sim world takes a few seconds to load
                if time.monotonic() > deadline or twin.proc.poll() is not None:
                    raise RuntimeError("the sim-twin server did not start")
            s.close()
            res = fuzz(twin.endpoint, twin.keys, n, seed=0, check_every=1000, server_pid=twin.proc.pid)
            res["server_alive"] = twin.proc.poll() is None
        finally:
            twin.close()
    print(f"{res['messages']} messages in {res['seconds']} s; server alive: {res['server_alive']}; "
          f"hello missed {res['hello_missed']} of {res['hello_checks']}, slowest {res['hello_max_s']} s; "
          f"motions accepted: {len(res['accepted_motions'])}; replies {res['replies']}", flush=True)
    report({"benchmark": "bridge_fuzz", **res}, out)
    return 0 if res["server_alive"] and res["hello_missed"] == 0 and not res["accepted_motions"] else 1


def bench_watchdog(reps: int, out: str) -> int:
    """From the last heartbeat of a client that falls silent mid-pick to the arm standing still."""
    from real import protocol as P
    from real.config import BridgeConfig, ClientConfig
    period, timeout = ClientConfig().heartbeat_s, BridgeConfig().server.heartbeat_timeout_s
    latencies = []
    with tempfile.TemporaryDirectory() as tmp:
        twin = Twin(Path(tmp), realtime=True)
        try:
            client, observer = twin.socket(), twin.socket()
            ids = iter(range(1, 10 ** 9))
            deadline = time.monotonic() + 120
            while True:
                try:
                    _call(client, "hello", next(ids), timeout_s=1.0)
                    break
                except TimeoutError:
                    if time.monotonic() > deadline or twin.proc.poll() is not None:
                        raise RuntimeError("the sim-twin server did not start") from None
            _call(client, "scene", next(ids))
            lo, hi = map(np.array, _call(client, "hello", next(ids)).body["workspace"])  # the scene's served region
            point = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), float(lo[2]) + 0.04]
            for _ in range(reps):
                client.send_multipart(P.encode(P.request("pick", next(ids), {"point_base": point,
                                                                              "approach_height_m": 0.12})))
                t_beat = time.monotonic()
                for _ in range(int(0.4 / period)):  # a client alive for 0.4 s of the motion ...
                    time.sleep(period)
                    client.send_multipart(P.encode(P.request("heartbeat", next(ids))))
                    t_beat = time.monotonic()
                while True:  # ... then silent: poll the arm from another connection
                    state = _call(observer, "state", next(ids), timeout_s=5.0).body
                    if state["stopped"]:
                        latencies.append(time.monotonic() - t_beat)
                        break
                    if time.monotonic() - t_beat > 5.0:
                        raise RuntimeError("the watchdog did not stop the arm within 5 s")
                    time.sleep(0.002)
                while client.poll(2000):  # the pick's own (stopped) reply and the heartbeats'
                    client.recv_multipart()
                _call(client, "home", next(ids))
        finally:
            twin.close()
    ms = 1000 * np.array(latencies)
    res = {"benchmark": "bridge_watchdog", "repetitions": reps, "heartbeat_s": period, "heartbeat_timeout_s": timeout,
           "median_ms": round(float(np.median(ms)), 1), "max_ms": round(float(ms.max()), 1),
           "all_ms": [round(float(x), 1) for x in ms]}
    print(f"watchdog: last heartbeat to arm stopped, median {res['median_ms']} ms, max {res['max_ms']} ms "
          f"over {reps} (timeout {timeout} s, heartbeat every {period} s)", flush=True)
    report(res, out)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.bridge", description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=count_arg, default=200)
    ap.add_argument("--fuzz", type=count_arg, metavar="N", help="send N mutated messages to the sim twin instead")
    ap.add_argument("--watchdog", type=count_arg, metavar="R", help="measure the watchdog R times instead")
    ap.add_argument("--out", help="default bench/results/bridge.json (bridge_fuzz.json, bridge_watchdog.json)")
    args = ap.parse_args(argv)
    if args.fuzz is not None and args.watchdog is not None:
        ap.error("--fuzz and --watchdog are two benchmarks: give one")
    args.out = args.out or ("bench/results/bridge_fuzz.json" if args.fuzz is not None else
                            "bench/results/bridge_watchdog.json" if args.watchdog is not None else
                            "bench/results/bridge.json")
    try:
        check_writable(Path(args.out).parent, "--out")  # before the messages are sent
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.fuzz is not None:
        return bench_fuzz(args.fuzz, args.out)
    if args.watchdog is not None:
        return bench_watchdog(args.watchdog, args.out)
    spawn = mp.get_context("spawn")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        keys = Path(tmp)
        from real.keys import allow, make_client, server_keys
        server_keys(keys / "server_keys")
        allow(keys / "server_keys", make_client(keys / "client"))
        (keys / "client" / "server.key").write_bytes((keys / "server_keys" / "server.key").read_bytes())
        for size in (256, 512):
            for secure in (False, True):
                k = keys if secure else None
                row = {"frame": size, "curve": secure, "bytes": size * size * 5}
                ep = _free_endpoint()
                echo = spawn.Process(target=serve_echo, args=(ep, k), daemon=True)
                echo.start()
                row["echo"] = time_echo(ep, k, size, args.frames)
                echo.join(10)
                ep = _free_endpoint()
                bridge = spawn.Process(target=serve_bridge, args=(ep, k, size), daemon=True)
                bridge.start()
                row["bridge"] = time_bridge(ep, k, args.frames)
                bridge.terminate()
                bridge.join(10)
                row["bridge_over_echo_median"] = round(row["bridge"]["median_ms"] / row["echo"]["median_ms"], 2)
                results.append(row)
                print(f"{size} x {size} {'CURVE' if secure else 'plain'}: echo {row['echo']['median_ms']} ms, "
                      f"bridge {row['bridge']['median_ms']} ms ({row['bridge_over_echo_median']} x)", flush=True)
    report({"benchmark": "bridge", "frames": args.frames, "results": results}, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
