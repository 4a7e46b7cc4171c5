"""The Python package against a real vesseld: numpy displacements over TCP
and shared memory, a master that presses the wall and feels it, the
server's refusals, clean-up by the context manager, and the model's error
estimate (a reduced scene's checks, a full model's "none")."""

import pathlib
import subprocess
import sys
import time

import numpy as np
import pytest

import vesselsim

# The default scene: a tube of 3 mm lumen radius, 0.6 mm wall, 30 mm long
# along z, a 1 mm sphere for a tool.
CENTRE = [0.0, 0.0, 0.015]
PRESSED = [0.0025, 0.0, 0.015]  # the sphere 0.5 mm into the wall at +x


def test_displacements_arrive_as_numpy_arrays(server):
    with vesselsim.connect(server.url, role="observer") as c:
        n = c.nodes
        c.subscribe(displacements="all", decimation=10)
        f = c.next_displacements(timeout_s=5.0)
        assert f is not None, "no frame within 5 s"
        assert f.displacements_m.shape == (n, 3) and f.displacements_m.dtype == np.float32
        assert np.array_equal(f.nodes, np.arange(n, dtype=np.uint32))
        u = np.linalg.norm(f.displacements_m, axis=1)
        # 2 kPa in the lumen moves the wall by tens of µm: finite and < 1 mm.
        assert np.isfinite(u).all() and u.max() < 1e-3
        g = c.next_displacements(timeout_s=5.0)
        assert g.tick - f.tick == 10, "decimation 10"


def test_the_scene_comes_as_arrays(server):
    with vesselsim.connect(server.url) as c:
        s = c.scene()
        assert s.rest_positions_m.shape == (c.nodes, 3)
        assert s.surface_triangles.shape[1] == 3
        assert s.surface_triangles.max() < c.nodes
        r = np.hypot(s.rest_positions_m[:, 0], s.rest_positions_m[:, 1])
        assert abs(r.min() - 0.003) < 1e-9 and abs(r.max() - 0.0036) < 1e-9
        assert s.tool_shape == "sphere" and s.tool_radius_m == pytest.approx(0.001)


def test_a_master_presses_the_wall_and_feels_it(server):
    with vesselsim.connect(server.url, role="master", name="pytest") as c:
        c.subscribe(contact=True, state=True)
        c.servo_cp(CENTRE)
        free = c.wait_contact(timeout_s=2.0)
        assert free is not None and not free.in_contact
        c.servo_cp(PRESSED)
        felt = None
        for _ in range(2000):
            s = c.wait_contact(timeout_s=1.0)
            if s is not None and s.in_contact and s.tick > free.tick + 200:
                felt = s
                break
        assert felt is not None, "no contact after pressing"
        # The wall at +x pushes the tool back, toward the axis.
        assert felt.force_n[0] < 0 and abs(felt.force_n[0]) > 10 * abs(felt.force_n[1])
        assert 0.0 < felt.depth_m < 0.0005
        assert felt.stiffness_n_per_m.shape == (3, 3)
        np.testing.assert_allclose(felt.tool_position_m, PRESSED, atol=1e-12)
        assert felt.state == "enabled"
        assert c.errors() == []


def test_refusals_come_back_with_their_reason(server):
    with vesselsim.connect(server.url, role="master") as c:
        seq = c.servo_cp([1.0, 0.0, 0.0])
        with vesselsim.connect(server.url, role="observer") as o:
            o.servo_cp(CENTRE)
            o.next_displacements(timeout_s=0.5)
            assert any(code == "NotAllowed" for _, code, _ in o.errors())
        c.servo_cp(CENTRE, orientation=[2.0, 0.0, 0.0, 0.0])
        errors = []
        for _ in range(50):
            errors += c.errors()
            if len(errors) >= 2:
                break
            c.next_displacements(timeout_s=0.1)
        assert (seq, "InvalidCommand") in [(s, k) for s, k, _ in errors], errors
        assert any("workspace" in m for _, _, m in errors), errors
        assert any("quaternion" in m for _, _, m in errors), errors
    with pytest.raises(ValueError, match="role"):
        vesselsim.connect(server.url, role="surgeon")
    with pytest.raises(ValueError, match="exactly one"):
        with vesselsim.connect(server.url, role="master") as c:
            c.servo_cf([0.1, 0.0, 0.0])


def test_the_context_manager_releases_the_tool(server):
    with vesselsim.connect(server.url, role="master") as c:
        assert not c.closed
    assert c.closed
    # The server refuses a second master while one holds the tool: that
    # this connects proves the first let go.
    for _ in range(50):
        try:
            with vesselsim.connect(server.url, role="master"):
                break
        except vesselsim.VesselsimError as e:
            assert "master" in str(e)
    else:
        pytest.fail("the tool was not released after the with block")
    with pytest.raises(vesselsim.VesselsimError, match="closed"):
        c.servo_cp(CENTRE)


def test_shared_memory_frames_are_numpy_too(server):
    with vesselsim.connect(f"shm://{server.instance}") as c:
        c.subscribe(displacements="all", contact=True)
        f = c.next_displacements(timeout_s=5.0)
        assert f is not None, "no shared-memory frame within 5 s"
        assert f.displacements_m.ndim == 2 and f.displacements_m.shape[1] == 3
        assert np.isfinite(f.displacements_m).all()


def test_the_example_drives_the_tool_and_plots_the_force(server, tmp_path):
    example = pathlib.Path(__file__).resolve().parents[1] / "examples" / "press_and_plot.py"
    out = tmp_path / "force.png"
    run = subprocess.run([sys.executable, str(example), "--server", server.url, "--out", str(out)],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert out.stat().st_size > 10_000, "no plot written"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    peak = float(run.stdout.split("peak")[1].split()[0])
    assert peak > 0.0, run.stdout


def test_a_master_pushes_and_turns_a_guidewire_and_reads_its_joints_and_effort():
    from conftest import ROOT, Server

    served = Server("--scene", str(ROOT / "config" / "scenes" / "carotid_guidewire.toml"))
    try:
        with vesselsim.connect(served.url, role="master", name="pytest") as c:
            assert c.scene().instruments == ["wire"]
            c.subscribe(contact=True)
            # 5 mm in at the start; 20 mm at the scene's 0.2 m/s is 75 ticks,
            # half a radian at 2π rad/s another 80.
            c.servo_jp(0, 0.02, 0.5)
            reached = None
            for _ in range(2000):
                j = c.wait_joints(timeout_s=1.0)
                assert j is not None, "no joint sample"
                assert j.position.shape == (1, 2) and j.effort.shape == (1, 2)
                assert np.isfinite(j.effort).all() and np.isfinite(j.tip_m).all()
                if j.position[0, 0] == 0.02 and j.position[0, 1] == 0.5:
                    reached = j
                    break
            assert reached is not None, "the wire never reached its command"
            assert reached.state == "enabled"
            assert reached.tip_m.shape == (1, 3)
            # The renderer's view: the centreline from the entry to the tip.
            c.subscribe(displacements="surface", decimation=10)
            shapes = c.next_instruments(timeout_s=2.0)
            assert shapes is not None and len(shapes.centrelines) == 1
            line = shapes.centrelines[0]
            assert line.dtype == np.float32 and line.shape[1] == 3 and line.shape[0] >= 10
            np.testing.assert_allclose(line[-1], reached.tip_m[0], atol=2e-3)
            assert shapes.radius_m[0] == pytest.approx(0.889e-3 / 2)
            # Beyond the travel: refused, with the travel named.
            seq = c.servo_jp(0, 5.0, 0.0)
            errors = []
            for _ in range(50):
                errors += c.errors()
                if errors:
                    break
                c.wait_joints(timeout_s=0.1)
            assert (seq, "InvalidCommand") in [(s, k) for s, k, _ in errors], errors
            assert any("travel" in m for _, _, m in errors), errors
    finally:
        assert served.stop() == 0


def test_a_full_model_says_it_has_no_error_estimate(server):
    with vesselsim.connect(server.url, role="observer", name="pytest") as c:
        c.subscribe(stats=True)
        e = c.error_estimate(timeout_s=5.0)
        assert e is not None, "no step statistics"
        assert e.state == "none"
        assert e.force_n is None and e.displacement_m == 0.0


def test_a_reduced_scene_says_how_far_off_it_is_over_tcp_and_shared_memory():
    from conftest import ROOT, Server

    served = Server("--scene", str(ROOT / "config" / "scenes" / "tet_reduced_p2_468_tool.toml"))
    try:
        with vesselsim.connect(served.url, role="master", name="pytest") as c:
            c.subscribe(contact=True, stats=True)
            # The tool held 0.5 mm in the lumen wall until a check in
            # contact comes (the fine model's build and first touch take
            # seconds); each pose also keeps the master's lease.
            ready, deadline = None, time.monotonic() + 60.0
            while ready is None and time.monotonic() < deadline:
                c.servo_cp([0.0025, 0.0, 0.015])
                e = c.error_estimate(timeout_s=0.1)
                if e is not None and e.state == "ready" and e.force_n is not None:
                    ready = e
            assert ready is not None, "no check in contact within a minute"
            assert 5e-3 < ready.fine_force_n < 0.1, ready
            assert 0.0 < ready.force_relative < 0.2, ready
            assert ready.displacement_m > 0.0 and ready.took_s > 0.0
            # The same checks on shared memory, the newest at once.
            with vesselsim.connect(f"shm://{served.instance}", name="pytest-shm") as s:
                on_shm = s.error_estimate(timeout_s=5.0)
                assert on_shm is not None and on_shm.state == "ready", on_shm
                assert on_shm.tick >= ready.tick
    finally:
        assert served.stop() == 0
