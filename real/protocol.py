"""The bridge's wire protocol: versioned multipart messages, one JSON header frame plus raw array frames.

A message is ``[header, array_0, array_1, ...]``. The header is UTF-8 JSON; it names the
protocol version, whether this is a request or a reply, the message type, the request id,
the sender's timestamp, a JSON body, and for every following frame its name, dtype and
shape. Arrays travel as their raw C-order bytes, so nothing is ever unpickled: a frame is
only turned back into an array after its dtype is on an allow-list and its length matches
the declared shape. Every frame has a size limit. ``real/PROTOCOL.md`` is the reference.

``encode`` / ``decode`` are the only way messages are built and read, on both sides.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from graspall.imaging import depth_to_mm, mm_to_depth

PROTOCOL_VERSION = 1
REQUEST_TYPES = ("hello", "observe", "pick", "place", "set_down", "home", "stop", "state", "heartbeat", "scene",
                 "outcome")
MOTION_TYPES = ("pick", "place", "set_down", "home")  # run on the server's motion thread; the watchdog guards them
MAX_HEADER_BYTES = 64 * 1024
MAX_ARRAY_BYTES = 64 * 1024 * 1024  # a 4096 x 4096 RGB frame is 48 MiB
MAX_ARRAYS = 8
MAX_NESTING = 32  # JSON depth of a header; ours is 4
ID_RANGE = (-2 ** 63, 2 ** 63 - 1)  # request ids are signed 64-bit integers (-1: a reply to an unreadable message)
MAX_QUOTE = 80  # characters of a bad value quoted back in an error message
MAX_ERROR_MESSAGE = 1024  # characters of an error message: a reply's header stays far under the limit
ARRAY_DTYPES = ("uint8", "uint16", "int32", "float32", "float64")

# Error codes a reply can carry (PROTOCOL.md explains each).
BAD_MESSAGE, TOO_LARGE, WRONG_VERSION, UNKNOWN_TYPE, BAD_REQUEST = (
    "bad_message", "too_large", "wrong_version", "unknown_type", "bad_request")
REFUSED, BUSY, STOPPED, ROBOT_ERROR, UNSUPPORTED, INTERNAL = (
    "refused", "busy", "stopped", "robot_error", "unsupported", "internal")


def quote(value: Any, limit: int = MAX_QUOTE) -> str:
    """``repr(value)`` cut to ``limit`` characters: error messages name a bad value without echoing it whole."""
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # ints too long for repr, structures too deep
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else f"{text[:limit - 20]}... ({len(text)} chars)"


def finite(x: Any) -> bool:
    """A JSON number (not a bool) that is a finite float: no NaN, inf, or integer beyond float range."""
    if not isinstance(x, (int, float)) or isinstance(x, bool):
        return False
    try:
        return math.isfinite(x)
    except OverflowError:  # an int past 1.8e308
        return False


class ProtocolError(ValueError):
    """A message that breaks the protocol; ``code`` is the error code its reply carries."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code


@dataclass
class Message:
    kind: str  # "request" | "reply"
    type: str
    id: int
    body: dict[str, Any] = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    t_sent: float = 0.0
    # Replies only.
    ok: bool = True
    error: dict[str, str] | None = None  # {"code": ..., "message": ...}
    t_received: float | None = None  # when the server read the request (its clock)


def request(type_: str, id_: int, body: dict | None = None, arrays: dict | None = None) -> Message:
    return Message("request", type_, id_, body or {}, arrays or {}, time.time())


def reply(req: Message, body: dict | None = None, arrays: dict | None = None,
          t_received: float | None = None) -> Message:
    return Message("reply", req.type, req.id, body or {}, arrays or {}, time.time(), True, None, t_received)


def error_reply(type_: str, id_: int, code: str, message: str, t_received: float | None = None) -> Message:
    """A failed reply; a message longer than ``MAX_ERROR_MESSAGE`` is cut, so the reply always fits."""
    if len(message) > MAX_ERROR_MESSAGE:
        message = f"{message[:MAX_ERROR_MESSAGE - 30]}... ({len(message)} chars)"
    return Message("reply", type_, id_, {}, {}, time.time(), False, {"code": code, "message": message}, t_received)


def encode(msg: Message) -> list:
    """The frames of ``msg``: the header as bytes, each array as a flat byte view of a C-order copy-free buffer."""
    specs, frames = [], []
    for name, a in msg.arrays.items():
        a = np.ascontiguousarray(a)
        if a.dtype.name not in ARRAY_DTYPES:
            raise ProtocolError(BAD_MESSAGE, f"array '{name}': dtype {a.dtype} is not one of {ARRAY_DTYPES}")
        if a.nbytes > MAX_ARRAY_BYTES:
            raise ProtocolError(TOO_LARGE, f"array '{name}' is {a.nbytes} bytes; the limit is {MAX_ARRAY_BYTES}")
        specs.append({"name": name, "dtype": a.dtype.name, "shape": list(a.shape)})
        frames.append(a.reshape(-1).view(np.uint8))  # zero-copy: zmq sends from the array's own memory
    header = {"v": PROTOCOL_VERSION, "kind": msg.kind, "type": msg.type, "id": msg.id, "t_sent": msg.t_sent,
              "body": msg.body, "arrays": specs}
    if msg.kind == "reply":
        header.update(ok=msg.ok, error=msg.error, t_received=msg.t_received)
    raw = json.dumps(header, allow_nan=False, separators=(",", ":")).encode()
    if len(raw) > MAX_HEADER_BYTES:
        raise ProtocolError(TOO_LARGE, f"header is {len(raw)} bytes; the limit is {MAX_HEADER_BYTES}")
    return [raw, *frames]


def peek_header(frames: list[bytes]) -> dict:
    """The parsed header only (for answering a bad message with its own id where it has one)."""
    if not frames:
        raise ProtocolError(BAD_MESSAGE, "empty message")
    if len(frames[0]) > MAX_HEADER_BYTES:
        raise ProtocolError(TOO_LARGE, f"header frame is {len(frames[0])} bytes; the limit is {MAX_HEADER_BYTES}")
    try:
        header = json.loads(bytes(frames[0]).decode("utf-8"), parse_constant=_refuse_constant)
    except (ValueError, RecursionError) as exc:  # not UTF-8, not JSON, NaN / Infinity, or nested past the parser
        raise ProtocolError(BAD_MESSAGE, f"header frame is not UTF-8 JSON ({quote(str(exc))})") from None
    if not isinstance(header, dict):
        raise ProtocolError(BAD_MESSAGE, f"header must be a JSON object, got {type(header).__name__}")
    return header


def _check_values(header: dict) -> None:
    """Refuse nesting past ``MAX_NESTING`` and numbers that are not finite floats, naming the field.

    JSON reads 1e400 as inf and 10**400 as an int no float holds; either would reach arithmetic
    and fail there, so they are stopped here: a bad_request for a body field, bad_message elsewhere.
    """
    stack: list[tuple[str, Any, int]] = [(k, v, 1) for k, v in header.items()]
    while stack:
        path, value, depth = stack.pop()
        if depth > MAX_NESTING:
            raise ProtocolError(BAD_MESSAGE, f"field '{quote(path)[1:-1]}': nested deeper than {MAX_NESTING}")
        if isinstance(value, dict):
            stack.extend((f"{path}.{k}", v, depth + 1) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((f"{path}[{i}]", v, depth + 1) for i, v in enumerate(value))
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and not finite(value):
            code = BAD_REQUEST if path.startswith("body") else BAD_MESSAGE
            raise ProtocolError(code, f"field '{quote(path)[1:-1]}': {quote(value)} is not a finite number")


def valid_id(id_: Any) -> bool:
    return isinstance(id_, int) and not isinstance(id_, bool) and ID_RANGE[0] <= id_ <= ID_RANGE[1]


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def decode(frames: list[bytes], expect_kind: str) -> Message:
    """Check and read one message; any violation raises ``ProtocolError`` naming the field."""
    header = peek_header(frames)
    _check_values(header)
    if header.get("v") != PROTOCOL_VERSION:
        raise ProtocolError(WRONG_VERSION, f"protocol version {quote(header.get('v'))}; this side speaks {PROTOCOL_VERSION}")
    kind, type_, id_ = header.get("kind"), header.get("type"), header.get("id")
    if kind != expect_kind:
        raise ProtocolError(BAD_MESSAGE, f"field 'kind': expected '{expect_kind}', got {quote(kind)}")
    if not isinstance(type_, str) or (kind == "request" and type_ not in REQUEST_TYPES):
        raise ProtocolError(UNKNOWN_TYPE, f"field 'type': {quote(type_)} is not one of {list(REQUEST_TYPES)}")
    if not valid_id(id_):
        raise ProtocolError(BAD_MESSAGE, f"field 'id': expected a signed 64-bit integer, got {quote(id_)}")
    t_sent, body, specs = header.get("t_sent"), header.get("body", {}), header.get("arrays", [])
    if not isinstance(t_sent, (int, float)) or isinstance(t_sent, bool):
        raise ProtocolError(BAD_MESSAGE, f"field 't_sent': expected seconds, got {quote(t_sent)}")
    if not isinstance(body, dict):
        raise ProtocolError(BAD_MESSAGE, f"field 'body': expected an object, got {type(body).__name__}")
    arrays = _read_arrays(specs, frames[1:])
    msg = Message(kind, type_, id_, body, arrays, float(t_sent))
    if kind == "reply":
        msg.ok, msg.error, msg.t_received = bool(header.get("ok")), header.get("error"), header.get("t_received")
        if not msg.ok and not (isinstance(msg.error, dict) and "code" in msg.error and "message" in msg.error):
            raise ProtocolError(BAD_MESSAGE, "a failed reply must carry error {code, message}")
    return msg


def _read_arrays(specs: Any, frames: list[bytes]) -> dict[str, np.ndarray]:
    if not isinstance(specs, list) or len(specs) > MAX_ARRAYS:
        raise ProtocolError(BAD_MESSAGE, f"field 'arrays': expected a list of at most {MAX_ARRAYS} specs")
    if len(specs) != len(frames):
        raise ProtocolError(BAD_MESSAGE, f"header declares {len(specs)} array frames but {len(frames)} follow")
    out = {}
    for i, (spec, raw) in enumerate(zip(specs, frames)):
        if not isinstance(spec, dict) or not isinstance(spec.get("name"), str):
            raise ProtocolError(BAD_MESSAGE, f"arrays[{i}]: expected {{name, dtype, shape}}")
        name, dtype, shape = spec["name"], spec.get("dtype"), spec.get("shape")
        if len(name) > 64:
            raise ProtocolError(BAD_MESSAGE, f"arrays[{i}]: name {quote(name)} is longer than 64 characters")
        if not isinstance(dtype, str) or dtype not in ARRAY_DTYPES:
            raise ProtocolError(BAD_MESSAGE, f"array '{name}': dtype {quote(dtype)} is not one of {list(ARRAY_DTYPES)}")
        if (not isinstance(shape, list) or len(shape) > 4
                or not all(isinstance(d, int) and not isinstance(d, bool) and 0 <= d for d in shape)):
            raise ProtocolError(BAD_MESSAGE, f"array '{name}': shape must be a list of at most 4 sizes, got {quote(shape)}")
        if len(raw) > MAX_ARRAY_BYTES:
            raise ProtocolError(TOO_LARGE, f"array '{name}' frame is {len(raw)} bytes; the limit is {MAX_ARRAY_BYTES}")
        if any(d > MAX_ARRAY_BYTES for d in shape):
            raise ProtocolError(TOO_LARGE, f"array '{name}': a size in {quote(shape)} is past the frame limit")
        expected = math.prod(shape) * np.dtype(dtype).itemsize
        if len(raw) != expected:
            raise ProtocolError(BAD_MESSAGE, f"array '{name}': {dtype} {shape} needs {expected} bytes, "
                                             f"the frame has {len(raw)} (truncated or wrong header)")
        out[name] = np.frombuffer(raw, dtype=dtype).reshape(shape)
    return out


# --- body fields ---------------------------------------------------------------------------------
def number(body: dict, name: str, low: float = -math.inf, high: float = math.inf, default: float | None = None) -> float:
    """A finite number field in [low, high]; ``ProtocolError(BAD_REQUEST)`` names it otherwise."""
    v = body.get(name, default)
    if not finite(v):
        raise ProtocolError(BAD_REQUEST, f"field '{name}': expected a finite number, got {quote(v)}")
    if not low <= v <= high:
        raise ProtocolError(BAD_REQUEST, f"field '{name}': {v} is outside [{low}, {high}]")
    return float(v)


def vector(body: dict, name: str, size: int) -> np.ndarray:
    v = body.get(name)
    if not isinstance(v, list) or len(v) != size or not all(finite(x) for x in v):
        raise ProtocolError(BAD_REQUEST, f"field '{name}': expected a list of {size} finite numbers, got {quote(v)}")
    return np.array(v, dtype=float)


def text(body: dict, name: str) -> str:
    v = body.get(name)
    if not isinstance(v, str) or not v or len(v) > 256:
        raise ProtocolError(BAD_REQUEST, f"field '{name}': expected a non-empty string of at most 256 characters, "
                                         f"got {quote(v)}")
    return v


def depth_to_wire(depth_m: np.ndarray) -> np.ndarray:
    """float32 metres -> uint16 millimetres, exactly as the dataset stores depth; out of range is an error."""
    try:
        return depth_to_mm(depth_m)
    except ValueError as exc:
        raise ProtocolError(BAD_MESSAGE, f"depth cannot travel as uint16 millimetres: {exc}") from None


def depth_from_wire(depth_mm: np.ndarray) -> np.ndarray:
    return mm_to_depth(depth_mm)
