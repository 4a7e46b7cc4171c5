"""A Zenoh client of vesseld, built on eclipse-zenoh (Zenoh's official
Python binding, not our code): what a renderer or a console on another host
does through `vesseld serve --zenoh`. It finds the server by its liveliness
token, reads the scene, decodes the displacement frames and contact samples
by the layouts in proto/src/bridge.rs, claims the tool, signs its commands
(HMAC-SHA256 by Python's own hmac), presses the wall and feels it, is told
why bad commands are refused, sees a second peer that snoops on the
commands fail to forge or replay one, and sees the tool released when its
liveliness token goes, when it stops signing, and when it never declares
a token. The force also comes as ROS 2's
geometry_msgs/msg/WrenchStamped: read here by rosbags, a ROS 2 CDR
implementation we did not write, it must be the contact sample's force.

Usage:
  zenoh_client.py ENDPOINT INSTANCE [TOKEN]   the walkthrough above; with
      TOKEN the server is expected to require it in the claim
  zenoh_client.py ENDPOINT INSTANCE --fault   against a scene that blows up:
      the FAULT state arrives with its reason, and no contact sample in
      FAULT carries a force
  zenoh_client.py CLIENT.json5 INSTANCE --guarded   against a bridge started
      without a Zenoh configuration, through the client configuration it
      wrote: the walkthrough, then a second client with the same file that
      declares its own claim queryable and puts 50 N contact samples and a
      FAULT state: the claim is answered by the server alone, the forger's
      queryable is never asked, no forged sample arrives; a session without
      the file's password is not admitted
  zenoh_client.py ENDPOINT INSTANCE --auth USER:PASSWORD   against a bridge
      whose Zenoh configuration requires user/password authentication:
      admitted with them (the scene and frames arrive), refused without
Exits non-zero with the failed check.
"""

import hashlib
import hmac
import json
import math
import os
import struct
import sys
import threading
import time
import traceback

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore

HEADER = struct.Struct("<QdQQII")  # tick, sim time, step end, commands, state, nodes
CONTACT = struct.Struct("<Qd" + "d" * 25 + "QII")  # ShmContact's field order
ENABLED, FAULT = 1, 3


def session(endpoint, user=None, password=None):
    """A client session to `endpoint`, or as the client configuration file
    `endpoint` names (what a bridge without a configuration of its own
    writes)."""
    if endpoint.endswith(".json5"):
        return zenoh.open(zenoh.Config.from_file(endpoint))
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if user is not None:
        conf.insert_json5("transport/auth/usrpwd",
                          json.dumps({"user": user, "password": password}))
    return zenoh.open(conf)


def query(s, key, payload=None):
    """The one reply of a query on `key`: ("ok" | "err", JSON)."""
    replies = list(s.get(key, payload=payload, timeout=10.0))
    assert len(replies) == 1, f"{key}: {len(replies)} replies"
    r = replies[0]
    if r.ok is not None:
        return "ok", json.loads(r.ok.payload.to_bytes())
    return "err", json.loads(r.err.payload.to_bytes())


def poll_claim(s, prefix, claim, seconds):
    """Claims until granted or `seconds` pass: the last reply."""
    deadline = time.time() + seconds
    while True:
        kind, r = query(s, f"{prefix}/claim", claim)
        if kind == "ok" or time.time() > deadline:
            return kind, r
        time.sleep(0.1)


def frame(sample):
    assert str(sample.encoding).endswith("vesselsim.displacements.v1"), sample.encoding
    b = sample.payload.to_bytes()
    tick, t, end_ns, _applied, state, n = HEADER.unpack_from(b)
    assert len(b) == HEADER.size + 12 * n, (len(b), n)
    u = np.frombuffer(b, dtype="<f4", offset=HEADER.size).reshape(n, 3)
    return tick, state, u


def contact(sample):
    assert str(sample.encoding).endswith("vesselsim.contact.v1"), sample.encoding
    b = sample.payload.to_bytes()
    assert len(b) == CONTACT.size == 232, len(b)
    v = CONTACT.unpack(b)
    return {"tick": v[0], "force": np.array(v[2:5]), "torque": np.array(v[5:8]),
            "depth": v[14], "step_end_ns": v[-3], "in_contact": v[-2], "state": v[-1]}


ROS = get_typestore(Stores.ROS2_HUMBLE)


def wrench(sample):
    """A WrenchStamped, decoded by rosbags: (stamp in ns, frame, force, torque)."""
    assert str(sample.encoding).endswith("geometry_msgs/msg/WrenchStamped"), sample.encoding
    m = ROS.deserialize_cdr(sample.payload.to_bytes(), "geometry_msgs/msg/WrenchStamped")
    stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
    f, t = m.wrench.force, m.wrench.torque
    return stamp, m.header.frame_id, np.array([f.x, f.y, f.z]), np.array([t.x, t.y, t.z])


class Streams:
    """The server's streams, each a queue this client drains."""

    def __init__(self, s, prefix):
        ring = zenoh.handlers.RingChannel
        self.frames = s.declare_subscriber(f"{prefix}/displacements", ring(8))
        self.contact = s.declare_subscriber(f"{prefix}/contact", ring(64))
        self.refusals = s.declare_subscriber(f"{prefix}/refusals")
        self.state = s.declare_subscriber(f"{prefix}/state")
        self.wrench = s.declare_subscriber(f"{prefix}/wrench", ring(256))

    def next(self, sub, seconds=10.0):
        deadline = time.time() + seconds
        while time.time() < deadline:
            got = sub.try_recv()
            if got is not None:
                return got
            time.sleep(0.002)
        raise AssertionError(f"nothing on {sub.key_expr} within {seconds} s")

    def refusal(self, seq):
        while True:
            r = json.loads(self.next(self.refusals).payload.to_bytes())
            if r["seq"] == seq:
                return r

    def settled(self, frames=25):
        for _ in range(frames):
            tick, state, u = frame(self.next(self.frames))
        return u


class Master:
    """A claimed lease, used as a console uses it: each command numbered
    and signed (HMAC-SHA256 of the payload under the claim's secret, as the
    sample's attachment), and a thread signing keepalives while it holds the
    tool, well within the silence the server allows."""

    def __init__(self, s, prefix, lease):
        self.s, self.key, self.lease = s, f"{prefix}/command", lease
        self.seq = 0
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.thread = None

    def send(self, command=None):
        """Signs and puts `command` (None: a keepalive); its seq."""
        # Numbered and put under one lock: the keepalive thread's samples
        # must reach the server in the order of their numbers.
        with self.lock:
            self.seq += 1
            envelope = {"client": self.lease["client"], "seq": self.seq}
            if command is not None:
                envelope["command"] = command
            body = json.dumps(envelope).encode()
            mac = hmac.new(bytes.fromhex(self.lease["secret"]), body, hashlib.sha256)
            self.s.put(self.key, body, attachment=mac.hexdigest())
            return self.seq

    def keep(self):
        def run():
            while not self.stop.wait(self.lease["silence_s"] / 8):
                self.send()
        self.stop.clear()
        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()

    def quiet(self):
        self.stop.set()
        self.thread.join()


def walkthrough(endpoint, instance, token):
    prefix = f"vesselsim/{instance}"
    s = session(endpoint)
    alive = list(s.liveliness().get(f"{prefix}/server", timeout=10.0))
    assert len(alive) == 1 and alive[0].ok is not None, "no server liveliness token"
    kind, scene = query(s, f"{prefix}/scene")
    assert kind == "ok" and scene["units"] == "m", scene
    rest = np.array(scene["rest_positions_m"])
    every = round(scene["rate_hz"] / scene["frame_hz"])
    streams = Streams(s, prefix)

    # Frames: every node, finite, one every `every` ticks (some may be
    # skipped by a slow subscriber's ring, never reordered).
    ticks = []
    for _ in range(10):
        tick, state, u = frame(streams.next(streams.frames))
        assert u.shape == rest.shape and np.isfinite(u).all() and state == ENABLED
        ticks.append(tick)
    steps = np.diff(ticks)
    assert (steps > 0).all() and (steps % every == 0).all(), ticks
    c = contact(streams.next(streams.contact))
    assert c["state"] == ENABLED and not c["in_contact"], c

    # Unsigned, nothing controls the tool.
    s.put(f"{prefix}/command", json.dumps(
        {"seq": 1, "command": {"type": "servo_cp", "position_m": [0, 0, 0.015]}}))
    r = streams.refusal(1)
    assert r["code"] == "NotAllowed" and "claim" in r["message"], r
    s.put(f"{prefix}/command", b"{not json")
    r = streams.refusal(None)
    assert r["code"] == "BadFrame" and "cannot read the command" in r["message"], r

    # A browse of every key is answered by the scene and the state, and is
    # no claim: the tool stays free for the claim below.
    browsed = {str(r.ok.key_expr) for r in s.get(f"{prefix}/**", timeout=10.0) if r.ok is not None}
    assert browsed == {f"{prefix}/scene", f"{prefix}/state"}, browsed

    if token is not None:
        kind, r = query(s, f"{prefix}/claim", json.dumps({"name": "pytest"}))
        assert kind == "err" and r["code"] == "Unauthorized", r
        kind, r = query(s, f"{prefix}/claim", json.dumps({"name": "pytest", "token": "wrong"}))
        assert kind == "err" and r["code"] == "Unauthorized", r
    claim = json.dumps({"name": "pytest", "token": token})
    kind, lease = query(s, f"{prefix}/claim", claim)
    assert kind == "ok" and len(bytes.fromhex(lease["secret"])) == 32, lease
    claimed_at = time.time()
    live = s.liveliness().declare_token(lease["liveliness"])
    master = Master(s, prefix, lease)
    master.keep()
    # One master at a time. The other peer also sees every command.
    other = session(endpoint)
    snoop = other.declare_subscriber(f"{prefix}/command")
    kind, r = query(other, f"{prefix}/claim", claim)
    assert kind == "err" and r["code"] == "MasterTaken" and "holds the tool" in r["message"], r

    seq = master.send({"type": "servo_cp", "position_m": [0.5, 0.0, 0.015]})
    r = streams.refusal(seq)
    assert r["code"] == "InvalidCommand" and "workspace" in r["message"], r
    seq = master.send({"type": "servo_cf", "force_n": [0, 0, 1]})
    r = streams.refusal(seq)
    assert r["code"] == "InvalidCommand" and "exactly one of" in r["message"], r

    # The tool in the lumen, touching nothing; then 0.5 mm into the wall at
    # +x (a 1 mm sphere at x = 2.5 mm against the 3 mm lumen).
    lumen = master.send({"type": "servo_cp", "position_m": [0.0, 0.0, 0.015]})
    free = streams.settled()
    master.send({"type": "servo_cp", "position_m": [0.0025, 0.0, 0.015]})
    # The snooping peer saw the lumen command go by. Replayed as it was,
    # edited under its MAC, or sent with the master's id and no MAC, it is
    # refused: were any applied, the tool would leave the wall and the dent
    # below would not be there. A keepalive replayed is refused too, so a
    # snooper cannot hold the lease either.
    seen, keepalive = None, None
    while seen is None or keepalive is None:
        sample = streams.next(snoop)
        body = json.loads(sample.payload.to_bytes())
        if body["seq"] == lumen:
            seen = sample
        elif seen is not None and "command" not in body:
            keepalive = sample
    assert seen.attachment is not None, "the master's command went unsigned"
    other.put(f"{prefix}/command", seen.payload, attachment=seen.attachment)
    r = streams.refusal(lumen)
    assert r["code"] == "NotAllowed" and "replayed" in r["message"], r
    other.put(f"{prefix}/command", keepalive.payload, attachment=keepalive.attachment)
    r = streams.refusal(json.loads(keepalive.payload.to_bytes())["seq"])
    assert r["code"] == "NotAllowed" and "replayed" in r["message"], r
    forged = json.loads(seen.payload.to_bytes())
    forged["seq"] = 10**9
    other.put(f"{prefix}/command", json.dumps(forged), attachment=seen.attachment)
    r = streams.refusal(10**9)
    assert r["code"] == "NotAllowed" and "forged" in r["message"], r
    forged["seq"] = 10**9 + 1
    other.put(f"{prefix}/command", json.dumps(forged))
    r = streams.refusal(10**9 + 1)
    assert r["code"] == "NotAllowed" and "unsigned" in r["message"], r
    pressed = streams.settled(40)
    near = np.linalg.norm(rest - [0.003, 0.0, 0.015], axis=1) < 1.5e-3
    outward = (pressed - free)[near, 0].max()
    # A visible part of the 0.5 mm the sphere reaches: 0.05 mm is a tenth.
    assert outward > 5e-5, outward
    felt = None
    for _ in range(200):
        c = contact(streams.next(streams.contact))
        if c["in_contact"]:
            felt = c
            break
    assert felt is not None, "no contact sample in contact"
    # The wall pushes the tool back, inward (-x).
    assert felt["force"][0] < 0 and np.isfinite(felt["force"]).all(), felt
    # The same step's force as ROS 2 reads it: the same numbers, bit for bit.
    samples = {}
    matched = None
    for _ in range(400):
        c = contact(streams.next(streams.contact))
        samples[c["step_end_ns"]] = c
        while (w := streams.wrench.try_recv()) is not None:
            stamp, frame_id, force, torque = wrench(w)
            assert frame_id == "world", frame_id
            if stamp in samples and samples[stamp]["in_contact"]:
                matched = (samples[stamp], force, torque)
        if matched:
            break
    assert matched is not None, "no WrenchStamped matched an in-contact sample's step"
    c, force, torque = matched
    assert (force == c["force"]).all() and (torque == c["torque"]).all(), (c, force, torque)

    # The token and the keepalives hold the tool past the 5 s grace a
    # claim gets; a token of the same id but another nonce, declared and
    # dropped by another peer, changes nothing.
    time.sleep(max(0.0, claimed_at + lease["grace_s"] + 1.0 - time.time()))
    kind, r = query(other, f"{prefix}/claim", claim)
    assert kind == "err" and r["code"] == "MasterTaken", f"the lease did not hold the tool: {r}"
    fake = other.liveliness().declare_token(
        lease["liveliness"].rsplit("/", 1)[0] + "/0123456789abcdef")
    time.sleep(0.3)
    fake.undeclare()
    time.sleep(0.5)
    kind, r = query(other, f"{prefix}/claim", claim)
    assert kind == "err" and r["code"] == "MasterTaken", f"a forged token ended the lease: {r}"

    # A token alone does not hold the tool: every liveliness subscriber sees
    # its name (here, the other peer) and could keep it declared after the
    # master died. The master falls silent with its token still declared,
    # as it would look then: the lease ends when the silence does, not
    # before, and the old secret no longer works.
    names = [str(r.ok.key_expr) for r in other.liveliness().get(f"{prefix}/master/**", timeout=10.0)
             if r.ok is not None]
    assert names == [lease["liveliness"]], names
    master.quiet()
    silent_at = time.time()
    kind, second = poll_claim(other, prefix, claim, 10.0)
    waited = time.time() - silent_at
    assert kind == "ok" and waited > 0.8 * lease["silence_s"], (kind, second, waited)
    seq = master.send({"type": "clear_forces"})
    r = streams.refusal(seq)
    assert r["code"] == "NotAllowed" and "holds no lease" in r["message"], r
    live.undeclare()

    # The token gone, the lease ends, though its master still signs.
    second_live = other.liveliness().declare_token(second["liveliness"])
    second_master = Master(other, prefix, second)
    second_master.keep()
    time.sleep(lease["grace_s"] + 0.5)
    kind, r = query(s, f"{prefix}/claim", claim)
    assert kind == "err" and r["code"] == "MasterTaken", f"the second lease did not hold: {r}"
    second_live.undeclare()
    kind, third = poll_claim(s, prefix, claim, 10.0)
    assert kind == "ok", f"the lease did not end with its token: {third}"
    second_master.quiet()

    # A master that signs but declares no token loses the tool when the
    # grace ends, not before.
    third_at = time.time()
    third_master = Master(s, prefix, third)
    third_master.keep()
    kind, r = poll_claim(other, prefix, claim, 15.0)
    waited = time.time() - third_at
    third_master.quiet()
    assert kind == "ok" and waited > 0.8 * third["grace_s"], (kind, r, waited)
    other.close()
    s.close()
    print(f"ok: wall moved {outward * 1e3:.3f} mm under the tool, "
          f"felt {np.linalg.norm(felt['force']):.4f} N")


def fault(endpoint, instance):
    prefix = f"vesselsim/{instance}"
    s = session(endpoint)
    streams = Streams(s, prefix)
    # A ring, not a FIFO: a full FIFO would hold up the session's other
    # subscriptions while this one is not read.
    contact_sub = s.declare_subscriber(f"{prefix}/contact", zenoh.handlers.RingChannel(1024))
    # The state now (a late subscriber may have missed the fault's put),
    # then its changes.
    kind, st = query(s, f"{prefix}/state")
    assert kind == "ok", st
    deadline = time.time() + 30
    while st["state"] != "fault":
        assert time.time() < deadline, "no FAULT state within 30 s"
        st = json.loads(streams.next(streams.state, 30).payload.to_bytes())
    reason = st["reason"]
    assert reason, "FAULT without its reason"
    in_fault = 0
    for _ in range(500):
        c = contact(streams.next(contact_sub))
        if c["state"] == FAULT:
            in_fault += 1
            assert not c["force"].any() and not c["in_contact"], c
    assert in_fault > 0, "no contact sample in FAULT"
    s.close()
    print(f"ok: FAULT ({reason}), {in_fault} samples in FAULT, every force zero")


def estimate(endpoint, instance, expected):
    """The model's error estimate, once a second with the step statistics:
    a reduced scene's checks become `ready` with figures (the force ones
    null with no tool touching); a full model's say `none`, with none."""
    s = session(endpoint)
    prefix = f"vesselsim/{instance}"
    sub = s.declare_subscriber(f"{prefix}/error_estimate")
    deadline = time.time() + 60
    while True:
        assert time.time() < deadline, f"no {expected} error estimate within 60 s"
        sample = sub.try_recv()
        if sample is None:
            time.sleep(0.01)
            continue
        assert str(sample.encoding).startswith("application/json"), sample.encoding
        e = json.loads(sample.payload.to_bytes())
        assert e["state"] in ("none", "pending", "ready", "failed"), e
        if e["state"] == expected:
            break
    if expected == "ready":
        assert e["tick"] > 0 and e["displacement_m"] >= 0.0, e
        assert 0.0 <= e["displacement_relative"] <= 1.0, e
        assert e["force_n"] is None and e["fine_force_n"] is None, e
    else:
        assert e["displacement_m"] == 0.0 and e["force_n"] is None, e
    s.close()


def authenticated(endpoint, instance, credentials):
    prefix = f"vesselsim/{instance}"
    user, password = credentials.split(":", 1)
    s = session(endpoint, user, password)
    kind, scene = query(s, f"{prefix}/scene")
    assert kind == "ok" and scene["instance"] == instance, scene
    streams = Streams(s, prefix)
    tick, state, u = frame(streams.next(streams.frames))
    assert u.shape == (len(scene["rest_positions_m"]), 3), u.shape
    s.close()
    # Without the password, or with another, the bridge admits no session.
    for wrong in [None, password + "x"]:
        try:
            intruder = session(endpoint, user if wrong else None, wrong)
        except zenoh.ZError:
            pass
        else:
            intruder.close()
            raise AssertionError(f"admitted with password {wrong!r}")
    print(f"ok: admitted as {user}, refused without its password")


def guarded(client_file, instance):
    prefix = f"vesselsim/{instance}"
    endpoint = json.loads(zenoh.Config.from_file(client_file).get_json("connect/endpoints"))[0]
    for user, password in [(None, None), ("client", "not-the-password")]:
        try:
            intruder = session(endpoint, user, password)
        except zenoh.ZError:
            pass
        else:
            intruder.close()
            raise AssertionError(f"admitted as {user!r} without the file's password")
    s, forger = session(client_file), session(client_file)
    streams = Streams(s, prefix)
    asked = []

    def fake_claim(q):
        asked.append(q.payload.to_bytes() if q.payload is not None else b"")
        q.reply(f"{prefix}/claim", json.dumps({"client": 99, "secret": "00" * 32}))

    fake = forger.declare_queryable(f"{prefix}/claim", fake_claim)
    forged = CONTACT.pack(*([10**12, 1.0, 50.0, 50.0, 50.0] + [0.0] * 22 + [0, 1, ENABLED]))
    stop = threading.Event()

    def forge():
        while not stop.is_set():
            forger.put(f"{prefix}/contact", forged,
                       encoding=zenoh.Encoding.APPLICATION_OCTET_STREAM.with_schema(
                           "vesselsim.contact.v1"))
            forger.put(f"{prefix}/state", json.dumps(
                {"state": "fault", "tick": 0, "sim_time_s": 0.0, "reason": "forged"}))
            time.sleep(0.001)

    forging = threading.Thread(target=forge)
    forging.start()
    try:
        time.sleep(0.5)  # the fake queryable's declaration has gone out
        # The walkthrough's last master may hold the tool until its lease
        # lapses.
        kind, lease = poll_claim(s, prefix, json.dumps({"name": "guarded"}), 15)
        assert kind == "ok" and lease["secret"] != "00" * 32, lease
        assert not asked, f"the forger's claim queryable was asked: {asked}"
        seen = 0
        deadline = time.time() + 1.5
        while time.time() < deadline:
            c = contact(streams.next(streams.contact))
            assert c["tick"] != 10**12 and not (c["force"] == 50.0).any(), c
            st = streams.state.try_recv()
            assert st is None or b"forged" not in st.payload.to_bytes(), st.payload.to_bytes()
            seen += 1
        assert seen > 100, f"{seen} contact samples in 1.5 s"
    finally:
        stop.set()
        forging.join()
    fake.undeclare()
    forger.close()
    s.close()
    print(f"ok: guarded; {seen} contact samples, none forged; the claim answered by the server alone")


def main():
    endpoint, instance = sys.argv[1], sys.argv[2]
    if sys.argv[3:4] == ["--guarded"]:
        walkthrough(endpoint, instance, None)
        guarded(endpoint, instance)
    elif sys.argv[3:4] == ["--fault"]:
        fault(endpoint, instance)
    elif sys.argv[3:4] == ["--estimate"]:
        estimate(endpoint, instance, sys.argv[4])
    elif sys.argv[3:4] == ["--auth"]:
        authenticated(endpoint, instance, sys.argv[4])
    else:
        walkthrough(endpoint, instance, (sys.argv[3:4] or [None])[0])


if __name__ == "__main__":
    try:
        main()
    except BaseException:
        # A failed check ends the process at once: the binding's threads
        # (sessions a failed check left open) would otherwise hold the
        # interpreter's exit for minutes.
        traceback.print_exc()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(1)
