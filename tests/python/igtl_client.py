"""An OpenIGTLink client of vesseld, built on pyigtl (the OpenIGTLink
implementation 3D Slicer's Python users reach for), as 3D Slicer would use
the server: it reads the surface and the tool, drives the tool with a
tracked instrument's TRANSFORM, and is told why a bad one is refused.

pyigtl packs and unpacks TRANSFORM and STRING and computes the CRC-64; its
POLYDATA unpacking is unfinished upstream, so the surface is decoded here by
the protocol's layout and then re-packed with pyigtl's own POLYDATA encoder:
the bytes must be the server's, byte for byte.

Usage: igtl_client.py HOST PORT [TOKEN]: with TOKEN, the server is expected
to require it (a STRING message named Token) before the tool moves. Exits non-zero with the failed check.
"""

import socket
import struct
import sys
import threading
import time

import numpy as np
import pyigtl
from pyigtl.messages import CRC64, MessageBase

HEADER = MessageBase.IGTL_HEADER_SIZE


class Peer:
    def __init__(self, host, port):
        self.sock = socket.create_connection((host, port), timeout=10)
        self.buf = b""
        self.lock = threading.Lock()
        self.streamed = None
        self.streamer = None

    def _read(self, n):
        while len(self.buf) < n:
            chunk = self.sock.recv(1 << 16)
            assert chunk, "the server closed the connection"
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def next(self):
        """The next message: (header fields, body), its CRC checked by pyigtl's CRC64."""
        head = self._read(HEADER)
        fields = MessageBase.parse_header(head)
        crc = struct.unpack("> Q", head[50:58])[0]
        body = self._read(fields["body_size"])
        assert CRC64(body) == crc, f"{fields['message_type']}: CRC-64 mismatch"
        return fields, body

    def until(self, kind, device, seconds=10.0, where=lambda f, b: True):
        deadline = time.time() + seconds
        while time.time() < deadline:
            f, b = self.next()
            if f["message_type"] == kind and f["device_name"] == device and where(f, b):
                return f, b
        raise AssertionError(f"no {kind} {device} within {seconds} s")

    def send(self, message):
        with self.lock:
            self.sock.sendall(message.pack())

    def stream(self, message):
        """Sends `message` now and again every 33 ms, as a tracker streams
        its pose (a tracker silent for 2 s loses the tool), until another
        is streamed."""
        with self.lock:
            self.streamed = message.pack()
            self.sock.sendall(self.streamed)
        if self.streamer is None:
            self.streamer = threading.Thread(target=self._stream, daemon=True)
            self.streamer.start()

    def _stream(self):
        while True:
            time.sleep(1 / 30)
            with self.lock:
                try:
                    self.sock.sendall(self.streamed)
                except OSError:
                    return


def polydata(body):
    """Points (mm) and triangles of a POLYDATA body, by the protocol's layout."""
    counts = struct.unpack("> 10I", body[:40])
    npoints, nvert, svert, nlines, slines, npoly, spoly, nstrips, sstrips, nattr = counts
    assert (nvert, nlines, nstrips, nattr) == (0, 0, 0, 0), counts
    at = 40
    points = np.frombuffer(body[at:at + 12 * npoints], dtype=">f4").reshape(-1, 3)
    at += 12 * npoints
    polys = np.frombuffer(body[at:at + spoly], dtype=">u4").reshape(-1, 4)
    assert len(polys) == npoly and (polys[:, 0] == 3).all(), "triangles expected"
    assert polys[:, 1:].max() < npoints
    return points.astype(np.float64), polys


def transform(body, fields):
    m = pyigtl.TransformMessage()
    m.unpack(fields, body)
    return np.asarray(m.matrix)


def status(body):
    """STATUS: code, error name, message (the protocol's layout)."""
    code, _sub = struct.unpack("> H q", body[:10])
    name = body[10:30].split(b"\0")[0].decode()
    text = body[30:].split(b"\0")[0].decode()
    return code, name, text


def pose(x, y, z, rotation=np.eye(3)):
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = [x, y, z]
    return pyigtl.TransformMessage(m, device_name="Tool")


def settled_surface(peer, frames=20):
    """The surface after `frames` more frames (the wall has settled)."""
    for _ in range(frames):
        f, b = peer.until("POLYDATA", "Vessel")
    return polydata(b), b


def present_token(peer, token):
    """A wrong token is refused, the right one accepted; before it, no pose moves the tool."""
    peer.send(pose(0.0, 0.0, 15.0))
    code, _, text = status(peer.until("STATUS", "Tool")[1])
    assert code == 5 and "requires a token" in text, (code, text)
    peer.send(pyigtl.StringMessage("not-the-token-at-all", device_name="Token"))
    code, _, text = status(peer.until("STATUS", "Token")[1])
    assert code == 5, (code, text)
    peer.send(pyigtl.StringMessage(token, device_name="Token"))
    code, _, text = status(peer.until("STATUS", "Token")[1])
    assert code == 1, (code, text)


def main(host, port, token=None):
    peer = Peer(host, port)
    f, b = peer.until("STATUS", "vesseld")
    code, _, text = status(b)
    assert code == 1, (code, text)
    if token is not None:
        present_token(peer, token)

    (points, polys), body = settled_surface(peer, 2)
    # pyigtl's encoder gives the same bytes for the same surface.
    again = pyigtl.PolyDataMessage(points=points.astype(np.float32),
                                   polygons=polys.reshape(-1).astype(np.uint32),
                                   device_name="Vessel").pack()
    assert again[HEADER:] == body, "POLYDATA differs from pyigtl's encoding"
    # Millimetres: the default tube's lumen is 3 mm, its wall 0.6 mm.
    r = np.hypot(points[:, 0], points[:, 1])
    assert 2.9 < r.min() < 3.1 and 3.5 < r.max() < 3.7, (r.min(), r.max())
    assert 29.9 < points[:, 2].max() < 30.1, points[:, 2].max()

    # The tool in the lumen's centre, touching nothing.
    peer.stream(pose(0.0, 0.0, 15.0))
    f, b = peer.until("TRANSFORM", "SimTool")
    m = transform(b, f)
    assert np.allclose(m[:3, 3], [0.0, 0.0, 15.0], atol=1e-3), m
    (free, _), _ = settled_surface(peer)

    # Pressed 0.5 mm into the wall at +x (a 1 mm sphere at x = 2.5 mm).
    peer.stream(pose(2.5, 0.0, 15.0))
    (pressed, _), _ = settled_surface(peer, 30)
    moved = pressed - free
    near = np.linalg.norm(free - [3.0, 0.0, 15.0], axis=1) < 1.5
    far = (free[:, 0] < -2.5) & (np.abs(free[:, 2] - 15.0) < 3.0)
    assert near.any() and far.any()
    outward = moved[near, 0]
    # The wall gives way under the tool, outward (+x), by a visible part of
    # the 0.5 mm the sphere would reach: 0.05 mm is a tenth of it.
    assert outward.max() > 0.05, outward.max()
    # The segment also bends away as a beam clamped at its ends, so the
    # opposite wall follows in +x; but the wall under the tool is dented,
    # not only carried: it moves further than the opposite side.
    far_move = moved[far, 0].mean()
    assert 0.0 <= far_move < 0.9 * outward.max(), (far_move, outward.max())

    # Refused, each with its reason, and the tool stays where it was (the
    # streamed pose keeps it there).
    peer.send(pose(500.0, 0.0, 15.0))
    code, _, text = status(peer.until("STATUS", "Tool")[1])
    assert code == 12 and "workspace" in text, (code, text)
    peer.send(pose(2.5, 0.0, 15.0, rotation=2.0 * np.eye(3)))
    code, _, text = status(peer.until("STATUS", "Tool")[1])
    assert code == 12 and "not a rotation" in text, (code, text)
    corrupt = bytearray(pose(0.0, 0.0, 15.0).pack())
    corrupt[HEADER + 40] ^= 0x01
    with peer.lock:
        peer.sock.sendall(bytes(corrupt))
    code, _, text = status(peer.until("STATUS", "Tool")[1])
    assert code == 9 and "CRC" in text, (code, text)
    f, b = peer.until("TRANSFORM", "SimTool")
    assert np.allclose(transform(b, f)[:3, 3], [2.5, 0.0, 15.0], atol=1e-3)

    # A second tracker while the first holds the tool: access denied.
    other = Peer(host, port)
    if token is not None:
        other.send(pyigtl.StringMessage(token, device_name="Token"))
        assert status(other.until("STATUS", "Token")[1])[0] == 1
    other.send(pose(0.0, 0.0, 15.0))
    code, _, text = status(other.until("STATUS", "Tool")[1])
    assert code == 5 and "holds the tool" in text, (code, text)
    f, b = peer.until("TRANSFORM", "SimTool")
    assert np.allclose(transform(b, f)[:3, 3], [2.5, 0.0, 15.0], atol=1e-3)
    print(f"ok: wall moved {outward.max():.3f} mm under the tool, {far_move:.4f} mm opposite")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), *sys.argv[3:4])
