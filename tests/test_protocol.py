import contextlib
import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fingerdrive.protocol import (
    MAX_MESSAGE_BYTES,
    MAX_SAMPLES,
    Ack,
    AddObstacle,
    Control,
    Hello,
    ProtocolError,
    RemoveObstacle,
    SetParams,
    StrokeMessage,
    decode,
    encode,
)


def test_every_client_message_decodes_to_its_type():
    assert decode('{"type": "hello", "version": 1}') == Hello(1)
    assert decode('{"type": "ack", "tick": 1234}') == Ack(1234)
    s = decode(
        json.dumps({"type": "stroke", "samples": [[1, 2, 0.0], [3, 4, 0.1]], "width": 400, "height": 300})
    )
    assert (
        isinstance(s, StrokeMessage) and s.samples[1] == (3.0, 4.0, 0.1) and s.robots == () and not s.preview
    )
    p = decode(
        json.dumps(
            {
                "type": "stroke",
                "samples": [[1, 2, 0]],
                "width": 4,
                "height": 3,
                "robots": ["a"],
                "preview": True,
                "pointer": "pen",
            }
        )
    )
    assert p.preview and p.robots == ("a",) and p.pointer == "pen"
    assert decode('{"type": "control", "action": "estop"}') == Control("estop", None)
    assert decode('{"type": "control", "action": "undo", "robot": "r1"}') == Control("undo", "r1")
    assert decode('{"type": "set", "tolerance_m": 0.2, "speed_limits_m_s": {"r1": 0.8}}') == SetParams(
        0.2, (("r1", 0.8),)
    )
    assert decode('{"type": "add_obstacle", "center_m": [1, 2], "radius_m": 0.3}') == AddObstacle(
        (1.0, 2.0), 0.3, None
    )
    assert decode('{"type": "remove_obstacle", "kind": "moving", "index": 0}') == RemoveObstacle("moving", 0)


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "JSON object"),
        ('{"type": "dance"}', "unknown message type"),
        ('{"type": "hello", "version": 2}', "not supported"),
        ('{"type": "hello"}', "missing field"),
        ('{"type": "hello", "version": 1, "x": 1}', "unknown field"),
        ('{"type": "ack"}', "missing field"),
        ('{"type": "ack", "tick": -1}', "ack.tick"),
        ('{"type": "ack", "tick": 1.5}', "ack.tick"),
        ('{"type": "ack", "tick": true}', "ack.tick"),
        ('{"type": "ack", "tick": 1e400}', "ack.tick"),
        ('{"type": "stroke", "samples": [], "width": 4, "height": 3}', "non-empty"),
        ('{"type": "stroke", "samples": [[1, 2]], "width": 4, "height": 3}', r"samples\[0\]"),
        ('{"type": "stroke", "samples": [[1, "a", 0]], "width": 4, "height": 3}', "finite number"),
        ('{"type": "stroke", "samples": [[1, 2, 0]], "width": 0, "height": 3}', "stroke.width"),
        ('{"type": "stroke", "samples": [[1, 2, 0]], "width": 4, "height": 3, "robots": "r1"}', "robot ids"),
        ('{"type": "stroke", "samples": [[1, 2, 0]], "width": 4, "height": 3, "pointer": "nose"}', "pointer"),
        ('{"type": "control", "action": "self_destruct"}', "control.action"),
        ('{"type": "set", "tolerance_m": -1}', "tolerance_m"),
        ('{"type": "add_obstacle", "center_m": [1], "radius_m": 0.3}', "center_m"),
        ('{"type": "remove_obstacle", "kind": "static", "index": -1}', "index"),
    ],
)
def test_bad_messages_are_refused_with_the_field_named(raw, match):
    with pytest.raises(ProtocolError, match=match):
        decode(raw)


def test_size_and_sample_limits_and_binary_frames():
    with pytest.raises(ProtocolError, match="larger than"):
        decode(" " * (MAX_MESSAGE_BYTES + 1))
    many = {"type": "stroke", "samples": [[0, 0, 0]] * (MAX_SAMPLES + 1), "width": 4, "height": 3}
    with pytest.raises(ProtocolError, match="at most"):
        decode(json.dumps(many))
    with pytest.raises(ProtocolError, match="binary"):
        decode(b'{"type": "hello", "version": 1}')


@given(st.text(max_size=200))
def test_no_text_makes_decode_fail_other_than_with_a_protocol_error(text):
    with contextlib.suppress(ProtocolError):
        decode(text)


def test_encode_writes_strict_json():
    text = encode("state", tick=3, value=float("inf"), nested={"a": [1.5, float("nan")]})
    assert json.loads(text) == {"type": "state", "tick": 3, "value": None, "nested": {"a": [1.5, None]}}


def test_encode_accepts_a_field_named_kind():
    assert json.loads(encode("event", kind="collision", robot="r1")) == {
        "type": "event",
        "kind": "collision",
        "robot": "r1",
    }
