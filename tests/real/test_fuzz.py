"""No message ends the server: property tests of the decoder and the request handler, the faults that once
did, a live fuzz of the sim-twin server, and revocation of an open connection's key."""
from __future__ import annotations

import json
import logging
import time

import numpy as np
import pytest
import zmq
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from graspall.hal import Observation, PickResult, PlaceResult
from real import protocol as P
from real.config import BridgeConfig, load_bridge_config
from real.drivers import Driver
from real.fuzz import fuzz, hello_seconds, mutations, templates
from real.server import BridgeServer
from graspall.config import ConfigError

from .test_bridge import raw_socket, reply_to
from .twin_servers import client_folder

JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(),
                    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
                    max_leaves=20)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(max_size=300), max_size=6))
def test_any_bytes_decode_to_a_message_or_a_protocol_error(frames):
    try:
        P.decode(frames, "request")
    except P.ProtocolError:
        pass


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(P.REQUEST_TYPES), st.dictionaries(st.text(max_size=20), JSON, max_size=5), JSON)
def test_any_json_header_decodes_or_is_refused_by_code(type_, body, stray):
    header = {"v": 1, "kind": "request", "type": type_, "id": 1, "t_sent": 0.0, "body": body, "arrays": [],
              "stray": stray}
    try:
        msg = P.decode([json.dumps(header).encode()], "request")
    except P.ProtocolError as exc:
        assert exc.code in (P.BAD_MESSAGE, P.BAD_REQUEST, P.TOO_LARGE)
    else:
        assert msg.type == type_


def test_numbers_past_float_range_are_bad_requests_naming_the_field():
    for body in ({"point_base": [10 ** 400, 0, 0]}, {"approach_height_m": -(10 ** 400)}, {"x": {"y": ["1e400"]}}):
        raw = json.dumps({"v": 1, "kind": "request", "type": "pick", "id": 3, "t_sent": 0.0, "body": body})
        raw = raw.replace('"1e400"', "1e400").encode()  # JSON text that Python reads as inf
        with pytest.raises(P.ProtocolError, match=r"field 'body\.") as err:
            P.decode([raw], "request")
        assert err.value.code == P.BAD_REQUEST
    with pytest.raises(P.ProtocolError, match="point_base") as err:
        P.vector({"point_base": [10 ** 400, 0, 0]}, "point_base", 3)
    assert err.value.code == P.BAD_REQUEST


def test_an_error_reply_quoting_any_value_fits_the_header_limit():
    for bad in ("x" * 34_000, "\\" * 20_000, "é" * 12_000, [[[]]] * 5000, 10 ** 4000):
        reply = P.error_reply("pick", 1, P.BAD_REQUEST, f"field 'point_base': got {P.quote(bad)}")
        assert len(P.encode(reply)[0]) < 2048
        assert len(P.encode(P.error_reply("pick", 1, P.BAD_REQUEST, str(bad)))[0]) < P.MAX_HEADER_BYTES


class RecordingDriver(Driver):
    """No arm: records every motion the server lets through."""
    name = "recording"
    baskets = ["top"]  # type: ignore[assignment]

    def __init__(self):
        self.moves: list[tuple] = []

    def observe(self):
        return Observation(np.zeros((8, 8, 3), np.uint8), np.ones((8, 8), np.float32), np.eye(3), np.eye(4), 0.0)

    def pick(self, point_base, approach_height_m):
        self.moves.append(("pick", tuple(point_base)))
        return PickResult(False, "no arm")

    def place(self, basket):
        self.moves.append(("place", basket))
        return PlaceResult(False, basket, "no arm")

    def set_down(self):
        self.moves.append(("set_down",))

    def home(self):
        self.moves.append(("home",))

    def stop(self):
        pass

    def state(self):
        return {"joints_rad": [0.0] * 6}


class Sent:
    def __init__(self):
        self.frames: list[list] = []

    def send_multipart(self, frames, copy=True):
        self.frames.append([bytes(f) for f in frames])


@pytest.fixture()
def handler():
    """A server whose socket only records what it would send; motions run at once, in the test's thread."""
    cfg = BridgeConfig()
    cfg.server.bind = "tcp://127.0.0.1:*"
    log = logging.getLogger("test.fuzz")
    log.disabled = True
    server = BridgeServer(cfg, RecordingDriver(), insecure=True, log=log)
    real_sock, server.sock = server.sock, Sent()

    def feed(frames: list[bytes]) -> list[list[bytes]]:
        before = len(server.sock.frames)
        server._receive([zmq.Frame(b"peer")] + [zmq.Frame(f) for f in frames])
        if server._job is not None:
            job, server._job = server._job, None
            server._jobs.get_nowait()
            server._send(job.peer, server._run(job.request, job.t_received, job.run))
        return server.sock.frames[before:]
    yield server, feed
    server.sock = real_sock
    server._running.clear()
    for s in (real_sock, server._wake_rx):
        s.close(0)
    server.ctx.term()


def _check_replies(sent: list[list[bytes]]) -> None:
    assert len(sent) <= 1, "one message got more than one reply"
    for frames in sent:
        assert frames[0] == b"peer" and len(frames[1]) <= P.MAX_HEADER_BYTES
        P.decode(frames[1:], "reply")  # every reply is itself a valid message


def test_the_faults_that_once_ended_the_server_get_one_bounded_reply_each(handler):
    server, feed = handler
    base = templates(np.random.default_rng(0))
    pick = next(t for t in base if t["type"] == "pick")
    cases = [b"[" * 1000 + b"]" * 1000,
             json.dumps({**pick, "type": "x" * 34_000}).encode(),
             json.dumps({**pick, "body": {"point_base": "\\" * 20_000}}).encode(),
             json.dumps({**pick, "body": {"point_base": "é" * 12_000}}, ensure_ascii=False).encode(),
             json.dumps({**pick, "body": {"point_base": [10 ** 400, 0, 0], "approach_height_m": 0.1}}).encode()]
    for raw in cases:
        sent = feed([raw])
        _check_replies(sent)
        assert len(sent) == 1
    last = P.decode(sent[0][1:], "reply")
    assert last.error["code"] == P.BAD_REQUEST and "point_base" in last.error["message"] and last.id == pick["id"]
    assert server.driver.moves == []


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(0, 2 ** 32 - 1))
def test_mutated_messages_never_escape_the_handler_nor_move_the_arm(handler, seed):
    server, feed = handler
    gen = mutations(np.random.default_rng(seed))
    for _ in range(5):
        _check_replies(feed(next(gen)))
    assert [m for m in server.driver.moves if m[0] == "pick"] == [], "a refused target reached the driver"


def test_the_watchdog_defaults_to_a_quarter_second_and_a_few_heartbeats():
    cfg = load_bridge_config(None)
    assert cfg.server.heartbeat_timeout_s <= 0.3 and cfg.client.heartbeat_s * 3 <= cfg.server.heartbeat_timeout_s
    cfg.client.heartbeat_s = 0.2
    from real.config import validate
    with pytest.raises(ConfigError, match="client.heartbeat_s"):
        validate(cfg)


def test_a_live_fuzz_leaves_the_server_serving(twin):
    out = fuzz(twin.endpoint, twin.keys, 2000, seed=1, check_every=250, server_pid=twin.proc.pid)
    assert twin.proc.poll() is None, "the server died"
    assert out["hello_missed"] == 0 and out["hello_max_s"] < 1.0, out
    assert out["accepted_motions"] == [], out
    assert out["largest_reply_header_bytes"] <= P.MAX_HEADER_BYTES
    assert "internal" not in out["replies"], out["replies"]
    rss, fds = out["server_rss_kb"], out["server_fds"]
    assert rss["end"] - rss["start"] < 100_000 and fds["end"] <= fds["start"] + 8, out


def test_a_revoked_key_loses_its_open_connection_within_a_second(twin, tmp_path):
    keys = client_folder(twin.server_dir, tmp_path / "revoked")
    time.sleep(1.2)  # the server rereads allowed_clients/ every second
    s = raw_socket(twin, keys)
    try:
        assert hello_seconds(s, 5.0) is not None
        (twin.server_dir / "allowed_clients" / "revoked.key").unlink()
        t0 = time.monotonic()
        while hello_seconds(s, 0.2) is not None:
            assert time.monotonic() - t0 < 1.5, "the revoked key is still served"
        assert reply_to(raw_socket(twin), P.encode(P.request("hello", 7))).ok  # others are served on
    finally:
        s.close(0)
