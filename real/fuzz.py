"""Mutated bridge messages against a live server: what the robustness test and ``bench.bridge --fuzz`` send.

``mutations(rng)`` yields multipart messages made from well-formed requests by the faults an
allowed but broken or hostile client could send: flipped, cut or inserted bytes, huge or
deeply nested JSON, numbers past float range, strings of tens of thousands of characters
(ASCII, backslashes, multi-byte UTF-8) in every field the server quotes back, wrong types,
array specs that lie about their frames, and too many frames. Motion requests are only ever
sent with targets the safety box refuses, so any motion they cause is a failure.

``fuzz(endpoint, keys, n, ...)`` sends them from one DEALER with an allowed key, checks after
every ``check_every`` messages (once it has answered those) that the server still answers
``hello`` within 1 s, and reports replies by error code, the slowest hello, the server's
memory and open files, and every motion request that was accepted.
"""
from __future__ import annotations

import json
import os
import time
from collections import Counter
from pathlib import Path
from typing import Iterator

import numpy as np
import zmq

from real import protocol as P

# Bodies of motion requests whose targets no safety box admits: any accepted one is a failure.
# (Chosen so that no single flipped bit brings one inside: mutation must not make a valid motion.)
BAD_POINTS = ([5.0, 0.0, 0.0], [0.3, 0.0, -3.0], [0.3, 9.9, 0.2], [1e300, 0.0, 0.0])
NASTY_VALUES = (
    "x" * 34_000, "\\" * 20_000, "é" * 12_000, "", None, True, [], {}, -1, 10 ** 400, -(10 ** 400), 1e308,
    [[[[[[]]]]]], "\u0000", "\ud800" * 3, {"a": [1] * 5000}, 2 ** 64, -2 ** 63 - 1, "NaN", 0.1,
)
SAFE_TYPES = ("hello", "state", "heartbeat", "observe", "stop", "outcome")  # never start a scene or go home


def templates(rng: np.random.Generator) -> list[dict]:
    """Well-formed request headers: the non-motion requests and motion requests with refused targets."""
    base = [(t, {}) for t in SAFE_TYPES if t != "outcome"]
    base += [("outcome", {"luminance": 50.0, "holding": False, "placed": False}),
             ("pick", {"point_base": list(BAD_POINTS[rng.integers(len(BAD_POINTS))]), "approach_height_m": 0.12}),
             ("place", {"basket": "no such basket"})]
    return [{"v": P.PROTOCOL_VERSION, "kind": "request", "type": t, "id": int(rng.integers(1, 2 ** 31)),
             "t_sent": time.time(), "body": b, "arrays": []} for t, b in base]


def _nested(depth: int) -> bytes:
    return b"[" * depth + b"]" * depth


def mutate(header: dict, rng: np.random.Generator) -> list[bytes]:
    """One faulty message from a well-formed header."""
    h = json.loads(json.dumps(header))
    kind = int(rng.integers(12))
    if kind == 0:  # a field the server quotes back, set to something nasty
        field = ["v", "kind", "type", "id", "t_sent", "body", "arrays"][rng.integers(7)]
        h[field] = NASTY_VALUES[rng.integers(len(NASTY_VALUES))]
    elif kind == 1:  # a body field
        key = ["point_base", "approach_height_m", "basket", "luminance", "pixel", "placed"][rng.integers(6)]
        h["body"][key] = NASTY_VALUES[rng.integers(len(NASTY_VALUES))]
    elif kind == 2:  # a point with one coordinate past float range, NaN-like or huge
        h["type"], h["body"] = "pick", {"point_base": [10 ** 400, 0, 0], "approach_height_m": 0.12}
    elif kind == 3:  # array specs that lie
        n = int(rng.integers(1, 12))
        h["arrays"] = [{"name": NASTY_VALUES[rng.integers(len(NASTY_VALUES))] if rng.random() < 0.3 else f"a{i}",
                        "dtype": ["uint8", "object", "float32", "<U8", 7][rng.integers(5)],
                        "shape": [[2, 2], [-1], [10 ** 30], [1] * 6, "x"][rng.integers(5)]} for i in range(n)]
        return [_dump(h), *[os.urandom(int(rng.integers(0, 64))) for _ in range(int(rng.integers(0, 12)))]]
    elif kind == 4:
        return [_nested(int(rng.integers(100, 20_000)))]
    elif kind == 5:  # deep nesting inside the body
        return [_dump(h)[:-1] + b',"deep":' + _nested(int(rng.integers(30, 900))) + b"}"]
    raw = _dump(h)
    if kind == 6:  # flipped bytes
        b = bytearray(raw)
        for i in rng.integers(len(b), size=int(rng.integers(1, 8))):
            b[i] ^= 1 << int(rng.integers(8))
        return [bytes(b)]
    if kind == 7:  # cut short
        return [raw[: int(rng.integers(len(raw)))]]
    if kind == 8:  # random bytes inserted
        i = int(rng.integers(len(raw)))
        return [raw[:i] + os.urandom(int(rng.integers(1, 32))) + raw[i:]]
    if kind == 9:  # too many frames, or none beyond an empty one
        return [raw] + [b""] * int(rng.integers(1, 40)) if rng.random() < 0.7 else [b""]
    if kind == 10:  # a header at or past the size limit
        return [raw[:-1] + b',"pad":"' + b"p" * int(rng.integers(P.MAX_HEADER_BYTES - 200, P.MAX_HEADER_BYTES + 200)) + b'"}']
    return [raw]  # kind 11 (after a kind-0/1 change): the nasty value as sent


def _dump(h: dict) -> bytes:
    # Raw UTF-8 (not \u escapes): multi-byte text and lone surrogates reach the server as bytes.
    return json.dumps(h, separators=(",", ":"), ensure_ascii=False).encode("utf-8", "surrogatepass")


def mutations(rng: np.random.Generator) -> Iterator[list[bytes]]:
    while True:
        ts = templates(rng)
        yield mutate(ts[int(rng.integers(len(ts)))], rng)


def _proc_figures(pid: int | None) -> tuple[int | None, int | None]:
    """(resident kB, open file descriptors) of a local process, from /proc; (None, None) elsewhere."""
    if pid is None or not Path(f"/proc/{pid}").exists():
        return None, None
    rss = next((int(line.split()[1]) for line in Path(f"/proc/{pid}/status").read_text().splitlines()
                if line.startswith("VmRSS:")), None)
    return rss, len(os.listdir(f"/proc/{pid}/fd"))


def _socket(ctx: zmq.Context, endpoint: str, keys: Path | None) -> zmq.Socket:
    s = ctx.socket(zmq.DEALER)
    s.linger = 0
    if keys is not None:
        from real.keys import client_keys
        s.curve_publickey, s.curve_secretkey, s.curve_serverkey = client_keys(keys)
    s.connect(endpoint)
    return s


def _drain(s: zmq.Socket, replies: Counter, accepted: list, sizes: list[int], quiet_s: float = 0.0) -> None:
    """Read the replies waiting; with ``quiet_s``, until none has come for that long (the server caught up)."""
    while s.poll(int(quiet_s * 1000)):
        frames = s.recv_multipart()
        sizes.append(len(frames[0]))
        try:
            msg = P.decode(frames, "reply")
        except P.ProtocolError as exc:
            replies[f"undecodable reply ({exc.code})"] += 1
            continue
        replies["ok" if msg.ok else msg.error["code"]] += 1
        if msg.ok and (msg.type == "pick" or (msg.type == "place" and msg.body.get("released"))):
            accepted.append(msg.type)  # every pick sent had a refused target: answering one means it ran


def hello_seconds(s: zmq.Socket, timeout_s: float = 1.0) -> float | None:
    """Seconds until a hello is answered on ``s`` (other replies are skipped), or None after ``timeout_s``."""
    t0 = time.perf_counter()
    ident = int(t0 * 1e6) % (2 ** 62)
    s.send_multipart(P.encode(P.request("hello", ident)))
    while (left := timeout_s - (time.perf_counter() - t0)) > 0:
        if not s.poll(int(left * 1000) + 1):
            break
        frames = s.recv_multipart()
        try:
            msg = P.decode(frames, "reply")
        except P.ProtocolError:
            continue
        if msg.type == "hello" and msg.id == ident:
            return time.perf_counter() - t0
    return None


def fuzz(endpoint: str, keys: Path | None, n: int, seed: int = 0, check_every: int = 500,
         server_pid: int | None = None, pace_s: float = 0.0) -> dict:
    """Send ``n`` mutated messages; the figures a robustness run reports (see the module docstring)."""
    rng = np.random.default_rng(seed)
    ctx = zmq.Context()
    s = _socket(ctx, endpoint, keys)
    replies: Counter = Counter()
    accepted: list[str] = []
    sizes: list[int] = []
    hellos: list[float | None] = []
    rss0, fds0 = _proc_figures(server_pid)
    rss_max, fds_max = rss0, fds0
    first = hello_seconds(s, 5.0)  # the connection's CURVE handshake is not the server's fault
    t0 = time.perf_counter()
    try:
        for i, frames in enumerate(mutations(rng)):
            if i >= n:
                break
            s.send_multipart(frames)
            if pace_s:
                time.sleep(pace_s)
            _drain(s, replies, accepted, sizes)
            if (i + 1) % check_every == 0 or i + 1 == n:
                # Messages sent faster than they are served queue up; the hello is timed once the
                # server has answered the backlog, so it measures the server, not the queue.
                _drain(s, replies, accepted, sizes, quiet_s=0.3)
                hellos.append(hello_seconds(s))
                rss, fds = _proc_figures(server_pid)
                if rss is not None:
                    rss_max, fds_max = max(rss_max, rss), max(fds_max, fds)
                if hellos[-1] is None:
                    break
        _drain(s, replies, accepted, sizes, quiet_s=0.3)
    finally:
        s.close(0)
        ctx.term()
    rss1, fds1 = _proc_figures(server_pid)
    answered = [h for h in hellos if h is not None]
    return {"messages": min(n, i + 1) if n else 0, "seconds": round(time.perf_counter() - t0, 2),
            "first_hello_s": None if first is None else round(first, 4),
            "hello_checks": len(hellos), "hello_missed": sum(h is None for h in hellos),
            "hello_max_s": round(max(answered), 4) if answered else None,
            "replies": dict(replies), "largest_reply_header_bytes": max(sizes, default=0),
            "accepted_motions": accepted,
            "server_rss_kb": {"start": rss0, "max": rss_max, "end": rss1},
            "server_fds": {"start": fds0, "max": fds_max, "end": fds1}}
