"""RGB-D frame round trip over the bridge against a bare pyzmq echo of the same bytes, on loopback.

``python -m bench.bridge [--frames 200]`` runs, for 256 x 256 and 512 x 512 frames, with and
without CURVE: (a) a bare ROUTER that echoes a request carrying the frame's RGB and depth
bytes, and (b) the bridge's ``observe`` (JSON header, dtype checks, float metres to uint16
millimetres and back) served by ``real.server`` from a driver that hands out one fixed
frame, so that rendering or a camera is not in the figure. Each server runs in its own
process. Prints and saves bench/results/bridge.json with median and p99 milliseconds and
the bridge-to-echo ratio (the aim is at most 1.5).
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import tempfile
import time
from pathlib import Path

import numpy as np
import zmq

from bench.report import report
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.bridge", description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--out", default="bench/results/bridge.json")
    args = ap.parse_args(argv)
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
