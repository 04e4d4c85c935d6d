import contextlib
import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fingerdrive.server.protocol import (
    MAX_MESSAGE_BYTES,
    MAX_OPEN_STROKES,
    MAX_SAMPLES,
    Ack,
    AddObstacle,
    Control,
    Hello,
    ProtocolError,
    RemoveObstacle,
    SetParams,
    StrokeAssembly,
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


def test_encode_writes_strict_json_and_never_a_null_for_a_number():
    assert json.loads(encode("state", tick=3, nested={"a": [1.5, (2, 3)]})) == {
        "type": "state",
        "tick": 3,
        "nested": {"a": [1.5, [2, 3]]},
    }
    for bad in (float("inf"), float("nan"), -float("inf")):
        with pytest.raises(ValueError, match="JSON compliant"):
            encode("state", nested={"a": [1.5, bad]})


def test_encode_accepts_a_field_named_kind():
    assert json.loads(encode("event", kind="collision", robot="r1")) == {
        "type": "event",
        "kind": "collision",
        "robot": "r1",
    }


# ---- hostile input: every case is refused with a ProtocolError, nothing else escapes ----

HOSTILE = [
    ("[" * 1000 + "]" * 1000, "nested 1000 deep"),
    ('{"a":' * 2000 + "1" + "}" * 2000, "nested 2000 deep"),
    ('{"type": "ack", "tick": ' + "9" * 5000 + "}", "5000 digits"),
    ('{"type": "set", "tolerance_m": ' + "9" * 400 + "}", "400 digits"),
    ('{"type": "set", "tolerance_m": 1e400}', "finite number"),
    ('{"type": "set", "tolerance_m": NaN}', "NaN is not a number"),
    ('{"type": "ack", "tick": -Infinity}', "Infinity is not a number"),
    ('{"type": "hello", "version": 1.0}', "not supported"),
    ('{"type": "hello", "version": true}', "not supported"),
    (
        '{"type": "add_obstacle", "center_m": [1, 1], "radius_m": 0.3, "velocity_m_s": [1e308, 1e308]}',
        "velocity",
    ),
    ('{"type": "add_obstacle", "center_m": [1, 1], "radius_m": 0.3, "velocity_m_s": [1e6, 0]}', "velocity"),
    ('{"type": "add_obstacle", "center_m": [1, 1], "radius_m": 0.3, "velocity_m_s": [2.5, 2.5]}', "speed in"),
    ('{"type": "add_obstacle", "center_m": [1, 1], "radius_m": 0.3, "velocity_m_s": [0, 0]}', "speed in"),
    ('{"type": "add_obstacle", "center_m": [1e300, 1], "radius_m": 0.3}', "center_m"),
    (
        '{"type": "stroke", "samples": [[1, 2, 0]], "width": 4, "height": 3, "robots": ["r1", "r1"]}',
        "more than once",
    ),
    (
        '{"type": "stroke", "samples": [[1, 2, 0], [1, 1e999, 0]], "width": 4, "height": 3}',
        r"samples\[1\]\[1\]",
    ),
    ('{"type": "stroke", "samples": [[1, 2, -5]], "width": 4, "height": 3}', r"samples\[0\]\[2\]"),
    ('{"type": "stroke", "samples": [[1, 2, 0]], "width": 4, "height": 3, "offset": 3}', "needs stroke.id"),
    ('{"type": "stroke", "samples": [[1, 2, 0]], "width": 4, "height": 3, "id": -1}', "stroke.id"),
    ('{"type": "control", "action": "undo", "robot": 5}', "control.robot"),
    ('{"type": "set", "speed_limits_m_s": {"": 1}}', "robot id"),
    ('{"type": "remove_obstacle", "kind": "static", "index": 1e3}', "index"),
    ('{"type": "remove_obstacle", "kind": "static", "index": 10000000}', "index"),
]


@pytest.mark.parametrize(("raw", "match"), HOSTILE)
def test_hostile_messages_are_refused_with_a_protocol_error(raw, match):
    with pytest.raises(ProtocolError, match=match):
        decode(raw)


def test_error_messages_never_echo_a_whole_message():
    big = json.dumps({"type": "stroke", "samples": [["x" * 100_000, 0, 0]], "width": 4, "height": 3})
    with pytest.raises(ProtocolError) as err:
        decode(big)
    assert len(str(err.value)) < 200
    many = json.dumps({"type": "hello", "version": 1, **{f"k{i}" * 50: 0 for i in range(500)}})
    with pytest.raises(ProtocolError, match="and 495 more") as err:
        decode(many)
    assert len(str(err.value)) < 400


def test_brackets_inside_strings_do_not_count_as_nesting():
    assert decode('{"type": "control", "action": "undo", "robot": "[[[[[[{{{{"}') == Control(
        "undo", "[[[[[[{{{{"
    )
    assert decode('{"type": "control", "action": "undo", "robot": "a\\"[[[[[["}') == Control(
        "undo", 'a"[[[[[['
    )


def test_a_long_stroke_in_one_message_decodes_to_floats():
    samples = [[75 + i // 40, 400 - i // 100, round(i / 240, 3)] for i in range(MAX_SAMPLES)]
    text = json.dumps(
        {"type": "stroke", "samples": samples, "width": 750, "height": 500}, separators=(",", ":")
    )
    assert len(text) <= MAX_MESSAGE_BYTES
    msg = decode(text)
    assert isinstance(msg, StrokeMessage) and len(msg.samples) == MAX_SAMPLES
    assert msg.samples[-1] == (float(samples[-1][0]), float(samples[-1][1]), samples[-1][2])


json_trees = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
    lambda children: (
        st.lists(children, max_size=6) | st.dictionaries(st.text(max_size=8), children, max_size=6)
    ),
    max_leaves=40,
)
message_like = st.fixed_dictionaries(
    {
        "type": st.sampled_from(
            ["hello", "ack", "stroke", "control", "set", "add_obstacle", "remove_obstacle"]
        )
    },
    optional={
        "version": json_trees,
        "tick": json_trees,
        "samples": st.lists(st.lists(st.integers() | st.floats(), max_size=4), max_size=5) | json_trees,
        "width": json_trees,
        "height": json_trees,
        "robots": st.lists(st.text(max_size=3), max_size=4) | json_trees,
        "preview": json_trees,
        "id": json_trees,
        "offset": json_trees,
        "action": st.sampled_from(["estop", "undo", "dance"]) | json_trees,
        "robot": json_trees,
        "center_m": json_trees,
        "radius_m": json_trees,
        "velocity_m_s": json_trees,
        "kind": json_trees,
        "index": json_trees,
        "tolerance_m": json_trees,
        "speed_limits_m_s": json_trees,
    },
)


@given(json_trees | message_like)
def test_no_json_tree_makes_decode_fail_other_than_with_a_protocol_error(doc):
    with contextlib.suppress(ProtocolError):
        decode(json.dumps(doc))


@given(st.binary(max_size=300))
def test_no_bytes_make_decode_fail_other_than_with_a_protocol_error(data):
    with contextlib.suppress(ProtocolError):
        decode(data)
    with contextlib.suppress(ProtocolError):
        decode(data.decode("utf-8", "surrogateescape"))


# ---- a stroke sent in pieces ----


def piece(samples, *, sid=7, offset=0, preview=True, robots=("r1",)):
    return StrokeMessage(
        samples=tuple(samples),
        width=750,
        height=500,
        robots=robots,
        pointer="pen",
        preview=preview,
        stroke_id=sid,
        offset=offset,
    )


def test_pieces_of_a_stroke_are_joined_in_order_and_forgotten_when_it_ends():
    parts = StrokeAssembly()
    rows = [(float(i), 1.0, i / 240) for i in range(30)]
    assert parts.add(piece(rows[:10])).samples == tuple(rows[:10])
    assert parts.add(piece(rows[10:25], offset=10)).samples == tuple(rows[:25])
    whole = parts.add(piece(rows[25:], offset=25, preview=False))
    assert whole.samples == tuple(rows) and not whole.preview and len(parts) == 0
    # A whole stroke (no id) passes through as it is.
    alone = StrokeMessage(samples=((1.0, 2.0, 0.0),), width=4, height=3, robots=(), pointer="mouse")
    assert parts.add(alone) is alone


def test_a_piece_that_does_not_continue_its_stroke_is_refused_and_the_stroke_dropped():
    parts = StrokeAssembly()
    parts.add(piece([(0.0, 0.0, 0.0)] * 5))
    with pytest.raises(ProtocolError, match="from sample 7, but the server has 5"):
        parts.add(piece([(0.0, 0.0, 0.0)], offset=7))
    assert len(parts) == 0
    with pytest.raises(ProtocolError, match="from sample 5, but the server has 0"):
        parts.add(piece([(0.0, 0.0, 0.0)], offset=5))
    assert parts.add(piece([(1.0, 1.0, 0.0)], offset=0)).samples == ((1.0, 1.0, 0.0),)


def test_a_stroke_in_pieces_is_held_to_the_sample_limit_and_open_strokes_are_bounded():
    parts = StrokeAssembly()
    chunk = [(0.0, 0.0, 0.0)] * 5_000
    for k in range(3):
        parts.add(piece(chunk, offset=5_000 * k))
    with pytest.raises(ProtocolError, match=f"15001 samples; at most {MAX_SAMPLES}"):
        parts.add(piece([(0.0, 0.0, 0.0)], offset=15_000))
    for sid in range(MAX_OPEN_STROKES + 3):
        parts.add(piece([(0.0, 0.0, 0.0)], sid=sid))
    assert len(parts) == MAX_OPEN_STROKES
    with pytest.raises(ProtocolError, match="server has 0"):  # the oldest went first
        parts.add(piece([(0.0, 0.0, 0.0)], sid=0, offset=1))
