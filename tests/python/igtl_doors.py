"""The OpenIGTLink doors of issue 31, tried with pyigtl as an attacker or a
careless tracker would, against `vesseld serve --igtl` with max_clients = M:

1. a first TRANSFORM outside the workspace is refused and claims nothing:
   another tracker's valid pose then takes the tool;
2. a tracker that sends one pose and then nothing loses the tool after the
   lease's 2 s of silence (told by a STATUS on Tool), and a third tracker's
   pose takes it;
3. M + 8 connections opened at once: at most M are served (each served
   one gets the server's STATUS), the rest are closed unserved.

Usage: igtl_doors.py HOST PORT M. Exits non-zero with the failed check.
"""

import socket
import sys
import time

import pyigtl

from igtl_client import Peer, pose, status, transform
import numpy as np


def served(sock, seconds):
    """Whether the server sends anything on `sock` within `seconds`."""
    sock.settimeout(seconds)
    try:
        return len(sock.recv(1 << 16)) > 0
    except (socket.timeout, ConnectionResetError):
        return False


def main(host, port, max_clients):
    # 1. A pose outside the workspace claims nothing.
    stray = Peer(host, port)
    stray.send(pose(500.0, 0.0, 15.0))
    code, _, text = status(stray.until("STATUS", "Tool")[1])
    assert code == 12 and "workspace" in text, (code, text)
    tracker = Peer(host, port)
    last_pose = time.time()
    tracker.send(pose(0.0, 0.5, 15.0))
    f, b = tracker.until("TRANSFORM", "SimTool",
                         where=lambda f, b: np.allclose(transform(b, f)[:3, 3], [0, 0.5, 15], atol=1e-3))
    # The stray one cannot move it: it never held it.
    stray.send(pose(0.0, 0.0, 15.0))
    code, _, text = status(stray.until("STATUS", "Tool")[1])
    assert code == 5 and "holds the tool" in text, (code, text)

    # 2. Then the tracker falls silent: after 2 s it is told and the tool
    # is free for another tracker.
    code, _, text = status(tracker.until("STATUS", "Tool", seconds=6.0)[1])
    silent_for = time.time() - last_pose
    assert code == 13 and "released" in text, (code, text)
    # 2 s from the pose's arrival; the upper bound is loose for a loaded machine.
    assert 1.9 < silent_for < 5.0, f"released after {silent_for:.2f} s of silence, expected 2 s"
    third = Peer(host, port)
    third.send(pose(0.0, -0.5, 15.0))
    third.until("TRANSFORM", "SimTool",
                where=lambda f, b: np.allclose(transform(b, f)[:3, 3], [0, -0.5, 15], atol=1e-3))
    for p in (stray, tracker, third):
        p.sock.close()
    time.sleep(0.5)

    # 3. A burst of connections: at most max_clients are served.
    burst = [socket.create_connection((host, port), timeout=5) for _ in range(max_clients + 8)]
    count = sum(served(s, 2.0) for s in burst)
    assert 0 < count <= max_clients, f"{count} of {len(burst)} served with max_clients = {max_clients}"
    for s in burst:
        s.close()
    print(f"ok: silent tracker released after {silent_for:.2f} s; {count} of {len(burst)} served")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
