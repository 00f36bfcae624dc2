"""Hull sets over ZeroMQ PUB/SUB: a versioned binary message, a publisher, a subscriber.

Message (schema `kinect2hull.stream/1`): one ZeroMQ multipart message of 7 frames,
all little-endian, arrays C-contiguous, so a C++ or ROS node reads it with
`zmq::recv_multipart` and plain casts:

====  ==========  ========================================================================
part  type        content
====  ==========  ========================================================================
0     bytes       topic `b"k2h.hulls"` (SUB filters on it)
1     header      struct `<4sHHIQddd4dI` (80 bytes): magic `b"K2HS"`, version u16 (=1),
                  flags u16 (bit 0: support plane valid), n_hulls u32, seq u64 (0, 1,
                  2, ... per publisher), frame_stamp f64 (s, when the frame was taken),
                  publish_stamp f64 (s, when it was sent), source_stamp f64 (s, the
                  frame's own timestamp, e.g. the recording's), support plane 4 x f64
                  [a, b, c, d] (world, a x + b y + c z + d = 0, normal up), dropped u32
                  (frames the sender dropped so far). Stamps are `time.time()` of the
                  sender's clock.
2     int32       (n_hulls, 5) per hull: object, n_vertices, n_faces, n_planes, id bytes
3     float64     (sum n_vertices, 3) vertices, world frame, metres, hull after hull
4     uint32      (sum n_faces, 3) triangles, indices local to their hull
5     float64     (sum n_planes, 4) planes [a, b, c, d], unit outward normal, inside <= 0
6     utf-8       hull ids concatenated (lengths in part 2)
====  ==========  ========================================================================

Hull ids are stable across messages (tracked objects keep their id while unchanged),
so a controller can update by id. The publisher never blocks: each subscriber's queue
holds `hwm` messages, and what is sent while it is full is dropped for that subscriber
(ZeroMQ PUB semantics); it sees the gap in `seq`, and `Subscriber.latest()` drains
what was queued and returns the newest. Bind
and connect addresses are restricted to loopback unless `allow_remote=True`.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError, DataError
from .hulls import Hull

TOPIC = b"k2h.hulls"
MAGIC = b"K2HS"
VERSION = 1
SCHEMA = "kinect2hull.stream/1"
HEADER = struct.Struct("<4sHHIQddd4dI")
FLAG_PLANE = 1
N_PARTS = 7
_LOOPBACK = ("127.", "localhost", "[::1]", "ipc://", "inproc://")


@dataclass(frozen=True)
class HullMessage:
    """One decoded message: header fields and the hulls as flat arrays.

    table : (n, 5) int32 (object, n_vertices, n_faces, n_planes, id bytes).
    vertices (V, 3) float64, faces (F, 3) uint32 (local), planes (P, 4) float64.
    """

    seq: int
    frame_stamp: float
    publish_stamp: float
    source_stamp: float
    support_plane: np.ndarray | None
    dropped: int
    ids: tuple[str, ...]
    table: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    planes: np.ndarray

    @property
    def n_hulls(self) -> int:
        return len(self.ids)

    def hulls(self) -> list[Hull]:
        """The hull set as `Hull` objects (centroid = vertex mean, volume not sent)."""
        out = []
        cv = np.concatenate([[0], np.cumsum(self.table[:, 1])])
        cf = np.concatenate([[0], np.cumsum(self.table[:, 2])])
        cp = np.concatenate([[0], np.cumsum(self.table[:, 3])])
        for i, hid in enumerate(self.ids):
            v = self.vertices[cv[i] : cv[i + 1]]
            out.append(
                Hull(
                    id=hid,
                    object=int(self.table[i, 0]),
                    vertices=v,
                    faces=self.faces[cf[i] : cf[i + 1]].astype(np.int64),
                    planes=self.planes[cp[i] : cp[i + 1]],
                    centroid=v.mean(axis=0) if len(v) else np.zeros(3),
                    volume_m3=float("nan"),
                    n_points=0,
                    meta={"stream_seq": self.seq},
                )
            )
        return out


def encode(
    hulls: list[Hull],
    seq: int,
    frame_stamp: float,
    publish_stamp: float | None = None,
    source_stamp: float | None = None,
    support_plane: np.ndarray | None = None,
    dropped: int = 0,
) -> list[bytes]:
    """The 7 parts of a message (see the module doc) for `hulls`."""
    ids = [h.id.encode("utf-8") for h in hulls]
    table = np.array(
        [
            [h.object, len(h.vertices), len(h.faces), len(h.planes), len(b)]
            for h, b in zip(hulls, ids, strict=True)
        ],
        dtype=np.int32,
    ).reshape(-1, 5)
    verts = (
        np.concatenate([h.vertices for h in hulls]) if hulls else np.zeros((0, 3))
    ).astype("<f8", copy=False)
    faces = (
        np.concatenate([h.faces for h in hulls]) if hulls else np.zeros((0, 3))
    ).astype("<u4")
    planes = (
        np.concatenate([h.planes for h in hulls]) if hulls else np.zeros((0, 4))
    ).astype("<f8", copy=False)
    plane = np.zeros(4) if support_plane is None else np.asarray(support_plane, float)
    header = HEADER.pack(
        MAGIC,
        VERSION,
        FLAG_PLANE if support_plane is not None else 0,
        len(hulls),
        int(seq),
        float(frame_stamp),
        time.time() if publish_stamp is None else float(publish_stamp),
        float(frame_stamp if source_stamp is None else source_stamp),
        *plane.tolist(),
        int(dropped),
    )
    return [
        TOPIC,
        header,
        table.astype("<i4").tobytes(),
        np.ascontiguousarray(verts).tobytes(),
        np.ascontiguousarray(faces).tobytes(),
        np.ascontiguousarray(planes).tobytes(),
        b"".join(ids),
    ]


def decode(parts: list[bytes]) -> HullMessage:
    """A HullMessage from the parts of one message; DataError naming what is wrong."""
    if len(parts) != N_PARTS:
        raise DataError(f"stream message: expected {N_PARTS} parts, got {len(parts)}")
    if bytes(parts[0]) != TOPIC:
        raise DataError(f"stream message: unknown topic {bytes(parts[0])[:32]!r}")
    if len(parts[1]) != HEADER.size:
        raise DataError(f"stream message: header of {len(parts[1])} bytes")
    f = HEADER.unpack(bytes(parts[1]))
    magic, version, flags, n, seq, fstamp, pstamp, sstamp = f[:8]
    plane, dropped = np.array(f[8:12]), f[12]
    if magic != MAGIC:
        raise DataError(f"stream message: bad magic {magic!r}")
    if version != VERSION:
        raise DataError(f"stream message: version {version}, this reader knows {VERSION}")
    table = np.frombuffer(parts[2], dtype="<i4").reshape(-1, 5)
    if len(table) != n:
        raise DataError(f"stream message: {len(table)} table rows for {n} hulls")
    verts = np.frombuffer(parts[3], dtype="<f8").reshape(-1, 3)
    faces = np.frombuffer(parts[4], dtype="<u4").reshape(-1, 3)
    planes = np.frombuffer(parts[5], dtype="<f8").reshape(-1, 4)
    sums = table[:, 1:].sum(axis=0) if n else np.zeros(4, dtype=np.int64)
    raw_ids = bytes(parts[6])
    if (len(verts), len(faces), len(planes), len(raw_ids)) != tuple(int(s) for s in sums):
        raise DataError("stream message: array sizes do not match the hull table")
    ends = np.cumsum(table[:, 4]) if n else np.zeros(0, dtype=np.int64)
    starts = ends - table[:, 4] if n else ends
    ids = tuple(raw_ids[s:e].decode("utf-8") for s, e in zip(starts, ends, strict=True))
    return HullMessage(
        seq=int(seq),
        frame_stamp=fstamp,
        publish_stamp=pstamp,
        source_stamp=sstamp,
        support_plane=plane if flags & FLAG_PLANE else None,
        dropped=int(dropped),
        ids=ids,
        table=table,
        vertices=verts,
        faces=faces,
        planes=planes,
    )


def check_address(address: str, allow_remote: bool = False) -> str:
    """A ZeroMQ endpoint (tcp://host:port, ipc://, inproc://); loopback unless allowed."""
    if not isinstance(address, str) or "://" not in address:
        raise ConfigError(
            f"stream address {address!r}: expected e.g. tcp://127.0.0.1:5556"
        )
    rest = address.split("://", 1)[1]
    if not allow_remote and not (
        address.startswith(("ipc://", "inproc://")) or rest.startswith(_LOOPBACK)
    ):
        raise ConfigError(
            f"stream address {address!r}: only loopback (tcp://127.0.0.1:PORT) unless "
            "remote addresses are explicitly allowed"
        )
    return address


def _zmq():
    try:
        import zmq
    except ImportError:
        raise ConfigError(
            "hull streaming needs pyzmq: pip install pyzmq (a kinect2hull dependency)"
        ) from None
    return zmq


class Publisher:
    """PUB socket bound to `address`; `publish` never blocks (drops at `hwm`)."""

    def __init__(self, address: str, hwm: int = 16, allow_remote: bool = False):
        zmq = _zmq()
        self.address = check_address(address, allow_remote)
        self._ctx = zmq.Context.instance()
        self._sock = self._ctx.socket(zmq.PUB)
        self._sock.setsockopt(zmq.SNDHWM, int(hwm))
        self._sock.setsockopt(zmq.LINGER, 0)
        try:
            self._sock.bind(self.address)
        except zmq.ZMQError as exc:
            self._sock.close()
            raise ConfigError(f"stream address {address}: cannot bind ({exc})") from None
        self.seq = 0
        self._noblock = zmq.NOBLOCK
        self._again = zmq.Again

    def publish(self, hulls: list[Hull], frame_stamp: float, **kw) -> list[bytes]:
        """Send one hull set with the next sequence number; returns the parts sent."""
        parts = encode(hulls, self.seq, frame_stamp, **kw)
        self.send_parts(parts)
        return parts

    def send_parts(self, parts: list[bytes]) -> None:
        """Send already encoded parts (PUB drops the message for subscribers whose queue
        is full; it never blocks)."""
        try:
            self._sock.send_multipart(parts, flags=self._noblock, copy=False)
        except self._again:  # no subscriber queue can take it: counted as sent anyway
            pass
        self.seq += 1

    def close(self) -> None:
        self._sock.close(0)

    def __enter__(self) -> Publisher:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Subscriber:
    """SUB socket connected to a publisher; `latest()` returns the newest hull set
    without blocking (older queued messages are skipped, and counted in `missed`)."""

    def __init__(self, address: str, hwm: int = 16, allow_remote: bool = False):
        zmq = _zmq()
        self._zmq = zmq
        self.address = check_address(address, allow_remote)
        self._ctx = zmq.Context.instance()
        self._sock = self._ctx.socket(zmq.SUB)
        self._sock.setsockopt(zmq.RCVHWM, int(hwm))
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt(zmq.SUBSCRIBE, TOPIC)
        self._sock.connect(self.address)
        self.last: HullMessage | None = None
        self.received = 0
        self.missed = 0  # messages lost in transport (gaps in seq), not skipped ones
        self._prev_seq: int | None = None

    def _count(self, parts: list[bytes]) -> None:
        """Update `received` and `missed` (gaps in seq) from a message's header."""
        if len(parts) != N_PARTS or len(parts[1]) != HEADER.size:
            raise DataError(f"stream message: expected {N_PARTS} parts with a header")
        seq = HEADER.unpack(bytes(parts[1]))[4]
        if self._prev_seq is not None and seq > self._prev_seq + 1:
            self.missed += seq - self._prev_seq - 1
        self._prev_seq = seq
        self.received += 1

    def recv(self, timeout_s: float) -> HullMessage | None:
        """The next message in order, waiting at most timeout_s; None on timeout."""
        if self._sock.poll(int(max(timeout_s, 0.0) * 1000)) == 0:
            return None
        parts = self._sock.recv_multipart(copy=True)
        self._count(parts)
        self.last = decode(parts)
        return self.last

    def latest(self) -> HullMessage | None:
        """The newest message received so far (draining the queue; never blocks), or
        None before the first one. Only the newest is decoded."""
        newest = None
        while True:
            try:
                parts = self._sock.recv_multipart(flags=self._zmq.NOBLOCK, copy=True)
            except self._zmq.Again:
                break
            self._count(parts)
            newest = parts
        if newest is not None:
            self.last = decode(newest)
        return self.last

    def close(self) -> None:
        self._sock.close(0)

    def __enter__(self) -> Subscriber:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
