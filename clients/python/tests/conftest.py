"""A real vesseld for every test: the binary named by $VESSELD (the Rust test
that runs this suite sets it), else the workspace's target/debug or
target/release build, serving the embedded default scene on a free loopback
port and its own shared-memory instance."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]


def vesseld_binary():
    named = os.environ.get("VESSELD")
    if named:
        return named
    for build in ("debug", "release"):
        candidate = ROOT / "target" / build / "vesseld"
        if candidate.exists():
            return str(candidate)
    pytest.fail("no vesseld: set VESSELD or run `cargo build -p vesselsim-daemon`")


class Server:
    def __init__(self, *extra):
        self.instance = f"pytest-{os.getpid()}-{id(self)}"
        self.proc = subprocess.Popen(
            [vesseld_binary(), "serve", "--listen", "127.0.0.1:0", "--instance", self.instance, *extra],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        first = self.proc.stdout.readline()
        self.addr = next(w for w in first.split() if w.startswith("127.0.0.1:"))
        self.shm_line = self.proc.stdout.readline()
        self.url = f"tcp://{self.addr}"

    def stop(self):
        self.proc.terminate()
        try:
            return self.proc.wait(timeout=10)
        finally:
            self.proc.stdout.close()


@pytest.fixture
def server():
    s = Server()
    yield s
    assert s.stop() == 0, "vesseld did not stop cleanly on SIGTERM"
