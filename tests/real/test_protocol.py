"""The wire protocol refuses every malformed message with the code its reply will carry."""
import json

import numpy as np
import pytest

from real import protocol as P


def frames_of(msg):
    return P.encode(msg)


def test_arrays_round_trip_with_dtype_and_shape():
    rgb = np.random.default_rng(0).integers(0, 255, (4, 5, 3), dtype=np.uint8)
    depth = np.array([[0.0, 1.234], [np.nan, 2.0]], np.float32)
    msg = P.request("observe", 7, {"a": 1}, {"rgb": rgb, "depth_mm": P.depth_to_wire(depth)})
    out = P.decode(frames_of(msg), "request")
    assert out.type == "observe" and out.id == 7 and out.body == {"a": 1}
    assert out.arrays["rgb"].dtype == np.uint8 and np.array_equal(out.arrays["rgb"], rgb)
    assert out.arrays["depth_mm"].tolist() == [[0, 1234], [0, 2000]]  # NaN = invalid = 0
    assert np.allclose(P.depth_from_wire(out.arrays["depth_mm"]), [[0, 1.234], [0, 2.0]])


def test_depth_beyond_the_uint16_range_is_an_error_not_clipped():
    with pytest.raises(P.ProtocolError, match="exceeds the uint16"):
        P.depth_to_wire(np.array([[70.0]], np.float32))
    with pytest.raises(P.ProtocolError):
        P.depth_to_wire(np.array([[-0.1]], np.float32))


def test_a_truncated_array_frame_is_refused():
    frames = frames_of(P.request("observe", 1, arrays={"rgb": np.zeros((8, 8, 3), np.uint8)}))
    frames[1] = frames[1][:-5]
    with pytest.raises(P.ProtocolError, match="truncated") as exc:
        P.decode(frames, "request")
    assert exc.value.code == P.BAD_MESSAGE


def test_missing_and_extra_frames_are_refused():
    frames = frames_of(P.request("observe", 1, arrays={"rgb": np.zeros((2, 2, 3), np.uint8)}))
    with pytest.raises(P.ProtocolError, match="declares 1 array frames but 0"):
        P.decode(frames[:1], "request")
    with pytest.raises(P.ProtocolError, match="but 2 follow"):
        P.decode(frames + [b"x"], "request")


def test_an_oversized_header_or_frame_is_refused_as_too_large():
    with pytest.raises(P.ProtocolError) as exc:
        P.decode([b"{" + b" " * (P.MAX_HEADER_BYTES + 1) + b"}"], "request")
    assert exc.value.code == P.TOO_LARGE
    header = json.dumps({"v": 1, "kind": "request", "type": "observe", "id": 1, "t_sent": 0.0, "body": {},
                         "arrays": [{"name": "x", "dtype": "uint8", "shape": [P.MAX_ARRAY_BYTES + 1]}]}).encode()
    with pytest.raises(P.ProtocolError) as exc:
        P.decode([header, bytes(P.MAX_ARRAY_BYTES + 1)], "request")
    assert exc.value.code == P.TOO_LARGE


def test_wrong_version_unknown_type_and_garbage_each_get_their_code():
    good = json.loads(frames_of(P.request("hello", 1))[0])
    for change, code in (({"v": 2}, P.WRONG_VERSION), ({"type": "selfdestruct"}, P.UNKNOWN_TYPE),
                         ({"id": "1"}, P.BAD_MESSAGE), ({"body": []}, P.BAD_MESSAGE), ({"kind": "reply"}, P.BAD_MESSAGE)):
        with pytest.raises(P.ProtocolError) as exc:
            P.decode([json.dumps({**good, **change}).encode()], "request")
        assert exc.value.code == code, change
    for garbage in (b"\x80\x04\x95pickle", b"[1, 2]", b"", b"\xff\xfe"):
        with pytest.raises(P.ProtocolError) as exc:
            P.decode([garbage], "request")
        assert exc.value.code == P.BAD_MESSAGE


def test_object_dtypes_are_never_accepted():
    header = json.dumps({"v": 1, "kind": "request", "type": "observe", "id": 1, "t_sent": 0.0, "body": {},
                         "arrays": [{"name": "x", "dtype": "object", "shape": [1]}]}).encode()
    with pytest.raises(P.ProtocolError, match="dtype"):
        P.decode([header, b"12345678"], "request")
    with pytest.raises(P.ProtocolError, match="dtype"):
        P.encode(P.request("observe", 1, arrays={"x": np.array([object()])}))


def test_body_fields_are_checked_by_name():
    with pytest.raises(P.ProtocolError, match="'point_base'"):
        P.vector({"point_base": [0, 0]}, "point_base", 3)
    with pytest.raises(P.ProtocolError, match="'point_base'"):
        P.vector({"point_base": [0, float("nan"), 0]}, "point_base", 3)
    with pytest.raises(P.ProtocolError, match="outside"):
        P.number({"h": 20.0}, "h", 0.0, 10.0)
    assert P.number({}, "h", 0.0, 1.0, default=0.5) == 0.5
