"""The robot interface's message format (upright_cli.runtime.protocol)."""

import math
import struct

import numpy as np
import pytest

from upright_cli.runtime import protocol as P


def test_a_state_round_trips_bit_for_bit():
    q, v = np.linspace(-1, 1, 9), np.arange(9) * 0.1
    msg = P.decode(P.encode(P.Kind.STATE, 7, 1.25, q, v, flags=P.BRAKING), 9)
    assert (msg.kind, msg.seq, msg.flags, msg.stamp) == (P.Kind.STATE, 7, P.BRAKING, 1.25)
    assert np.array_equal(msg.arrays[0], q) and np.array_equal(msg.arrays[1], v)
    assert len(P.encode(P.Kind.STATE, 7, 1.25, q, v)) == P.HEADER.size + 2 * 9 * 8


def _bad(frame, nq=9):
    with pytest.raises(P.BadMessage) as e:
        P.decode(frame, nq)
    return e.value.reason


def test_every_bad_message_is_refused_with_its_reason():
    good = P.encode(P.Kind.COMMAND, 1, 0.5, np.zeros(9))
    assert _bad(good[:10]) == "size"
    assert _bad(good + b"\0" * 8) == "size"
    assert _bad(P.encode(P.Kind.COMMAND, 1, 0.5, np.zeros(6))) == "size"  # another robot's joint count
    other_version = bytearray(good)
    other_version[4] = P.VERSION + 1
    assert _bad(bytes(other_version)) == "version"
    assert _bad(b"XXXX" + good[4:]) == "version"
    unknown = bytearray(good)
    unknown[5] = 99
    assert _bad(bytes(unknown)) == "kind"
    for x in (math.nan, math.inf):
        assert _bad(P.encode(P.Kind.COMMAND, 1, 0.5, np.full(9, x))) == "non_finite"
    stamp = bytearray(good)
    struct.pack_into("<d", stamp, P.HEADER.size - 8, math.nan)
    assert _bad(bytes(stamp)) == "non_finite"


def test_a_goal_has_three_numbers_whatever_the_robot():
    g = np.array([1.0, -0.5, 0.25])
    for nq in (6, 9, None):
        msg = P.decode(P.encode(P.Kind.GOAL, 3, 0.0, g), nq)
        assert msg.kind == P.Kind.GOAL and np.array_equal(msg.arrays[0], g)
    assert _bad(P.encode(P.Kind.GOAL, 3, 0.0, np.zeros(9))) == "size"  # a joint vector is not a goal
    assert _bad(P.encode(P.Kind.GOAL, 3, 0.0, np.array([1.0, math.nan, 0.0]))) == "non_finite"


def test_a_bad_message_survives_pickling():
    import pickle

    e = pickle.loads(pickle.dumps(P.BadMessage("size", "3 bytes")))
    assert e.reason == "size" and "3 bytes" in str(e)


def test_robot_digest_tells_robots_apart():
    assert P.robot_digest(["a", "b"]) != P.robot_digest(["b", "a"])
    assert P.robot_digest(["a", "b"]) == P.robot_digest(("a", "b"))


def test_a_task_carries_its_text_whatever_the_robot():
    text = "kind: waypoints\nwaypoints: [{position: [0.5, 0, 0]}]  # ±, é\n"
    buf = P.encode_text(P.Kind.TASK, 7, 1.25, text)
    assert len(buf) == P.HEADER.size + len(text.encode())
    for nq in (None, 9, 6):
        m = P.decode(buf, nq)
        assert (m.kind, m.seq, m.stamp, m.text, m.arrays, m.flags) == (P.Kind.TASK, 7, 1.25, text, (), len(text.encode()))
    for broken, reason in ((buf[:-1], "size"), (buf + b"x", "size"),
                           (P.HEADER.pack(P.MAGIC, P.VERSION, int(P.Kind.TASK), 0, 1, 2, 0.0) + b"\xff\xfe", "size"),
                           (P.HEADER.pack(P.MAGIC, P.VERSION, int(P.Kind.TASK), 3, 1, 0, 0.0), "size"),
                           (P.HEADER.pack(P.MAGIC, P.VERSION, int(P.Kind.TASK), 0, 1, 0, math.inf), "non_finite")):
        with pytest.raises(P.BadMessage) as e:
            P.decode(broken)
        assert e.value.reason == reason
    with pytest.raises(ValueError, match="at most"):
        P.encode_text(P.Kind.TASK, 1, 0.0, "x" * (P.MAX_TEXT + 1))
    with pytest.raises(ValueError, match="carries no text"):
        P.encode_text(P.Kind.GOAL, 1, 0.0, "x")
