"""Python client of vesseld, built from the project's Rust client library.

    import vesselsim
    with vesselsim.connect("tcp://127.0.0.1:7878", role="master") as c:
        c.subscribe(contact=True)
        c.servo_cp([0.0025, 0.0, 0.015])
        sample = c.wait_contact(timeout_s=1.0)
        print(sample.force_n)          # numpy array, N

URLs as everywhere in vesselsim: ``tcp://HOST:PORT``, ``shm://INSTANCE`` (same
host, read-only) or ``shm://INSTANCE@HOST:PORT`` (a master over shared memory,
leased over TCP). Positions in metres, forces in newtons, quaternions
``[w, x, y, z]``. Refused commands are reported by the server; read them with
``errors()``.
"""

from ._native import (  # noqa: F401
    Client,
    ContactSample,
    DisplacementFrame,
    ErrorEstimate,
    Scene,
    VesselsimError,
    connect,
)

__all__ = [
    "Client",
    "ContactSample",
    "DisplacementFrame",
    "ErrorEstimate",
    "Scene",
    "VesselsimError",
    "connect",
]
