"""Hull messages over ZeroMQ on localhost: codec, order, slow subscribers, recording."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

from kinect2hull.errors import ConfigError, DataError
from kinect2hull.hulls import hull_from_points
from kinect2hull.stream import (
    HEADER,
    Publisher,
    Subscriber,
    check_address,
    decode,
    encode,
)


def _hulls(n: int = 30, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [
        hull_from_points(
            rng.normal(size=(40, 3)) * 0.03 + [0.4, 0.0, 0.1], f"obj{i}-p0", i
        )
        for i in range(n)
    ]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _connect(pub: Publisher, sub: Subscriber, timeout_s: float = 10.0) -> int:
    """Publish until the subscriber sees a message (ZeroMQ's slow joiner); the seq the
    subscriber saw last."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        pub.publish([], 0.0)
        msg = sub.recv(0.05)
        if msg is not None:
            while (m := sub.recv(0.3)) is not None:  # drain the warm-up messages
                msg = m
            return msg.seq
    raise AssertionError("subscriber never connected")


def test_codec_round_trip():
    hulls = _hulls(5)
    plane = np.array([0.0, 0.0, 1.0, -0.01])
    parts = encode(hulls, 7, 100.5, publish_stamp=100.6, source_stamp=3.25,
                   support_plane=plane, dropped=2)  # fmt: skip
    msg = decode(parts)
    assert (msg.seq, msg.frame_stamp, msg.publish_stamp, msg.source_stamp) == (
        7, 100.5, 100.6, 3.25)  # fmt: skip
    assert msg.dropped == 2 and msg.ids == tuple(h.id for h in hulls)
    np.testing.assert_array_equal(msg.support_plane, plane)
    for a, b in zip(msg.hulls(), hulls, strict=True):
        assert a.id == b.id and a.object == b.object
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.faces, b.faces)
        np.testing.assert_array_equal(a.planes, b.planes)
    empty = decode(encode([], 0, 1.0))
    assert empty.n_hulls == 0 and empty.support_plane is None
    assert len(parts[1]) == HEADER.size == 80


def test_codec_rejects_bad_messages():
    parts = encode(_hulls(2), 0, 1.0)
    with pytest.raises(DataError, match="parts"):
        decode(parts[:5])
    bad = list(parts)
    bad[1] = b"XXXX" + parts[1][4:]
    with pytest.raises(DataError, match="magic"):
        decode(bad)
    bad = list(parts)
    bad[3] = parts[3][:-24]
    with pytest.raises(DataError, match="sizes"):
        decode(bad)


def test_addresses_are_loopback_only():
    assert check_address("tcp://127.0.0.1:5556") == "tcp://127.0.0.1:5556"
    with pytest.raises(ConfigError, match="loopback"):
        check_address("tcp://0.0.0.0:5556")
    with pytest.raises(ConfigError, match="expected"):
        check_address("127.0.0.1:5556")


def test_subscriber_receives_every_sequence_number_in_order():
    addr = f"tcp://127.0.0.1:{_port()}"
    hulls = _hulls(30)
    with Publisher(addr, hwm=1000) as pub, Subscriber(addr, hwm=1000) as sub:
        first = _connect(pub, sub) + 1
        got: list[int] = []

        def read() -> None:
            deadline = time.monotonic() + 30.0
            while len(got) < 200 and time.monotonic() < deadline:
                m = sub.recv(0.5)
                if m is not None:
                    got.append(m.seq)
                    assert m.n_hulls == 30

        t = threading.Thread(target=read)
        t.start()
        for _ in range(200):
            pub.publish(hulls, time.time())
        t.join(40.0)
        assert got == list(range(first, first + 200))
        assert sub.missed == 0


def test_slow_subscriber_does_not_stall_the_publisher():
    addr = f"tcp://127.0.0.1:{_port()}"
    hulls = _hulls(30)
    with Publisher(addr, hwm=4) as pub, Subscriber(addr, hwm=4) as sub:
        _connect(pub, sub)
        start = pub.seq
        for _ in range(3000):  # nobody reads: the publisher must not block
            pub.publish(hulls, time.time())
        assert pub.seq == start + 3000
        time.sleep(0.2)
        msg = sub.latest()  # the subscriber got a few of them, the rest were dropped
        assert msg is not None and msg.seq > start
        assert sub.received < 3000
        # once it reads again it catches up with new messages, and sees the gap
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            pub.publish(hulls[:3], time.time())
            time.sleep(0.01)
            m = sub.latest()
            if m is not None and m.n_hulls == 3:
                break
        assert sub.latest().n_hulls == 3
        assert sub.missed > 0 and sub.missed + sub.received <= pub.seq + 50


def test_latest_never_blocks_without_messages():
    addr = f"tcp://127.0.0.1:{_port()}"
    with Subscriber(addr) as sub:
        t0 = time.monotonic()
        assert sub.latest() is None
        assert time.monotonic() - t0 < 5.0  # no publisher at all: returns at once


def test_recording_round_trip(tmp_path):
    from kinect2hull.live.record import read_stream

    path = tmp_path / "stream.k2hs"
    msgs = [encode(_hulls(k + 1, k), k, float(k)) for k in range(3)]
    with open(path, "wb") as f:
        import struct

        for parts in msgs:
            f.write(struct.pack("<I", len(parts)))
            for p in parts:
                f.write(struct.pack("<Q", len(p)) + p)
    back = [decode(p) for p in read_stream(path)]
    assert [m.seq for m in back] == [0, 1, 2]
    assert [m.n_hulls for m in back] == [1, 2, 3]
    path.write_bytes(path.read_bytes()[:-5])
    with pytest.raises(DataError, match="truncated"):
        list(read_stream(path))
