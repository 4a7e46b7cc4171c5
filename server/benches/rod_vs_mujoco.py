"""Our rod and MuJoCo's side by side, in one run, on two problems with
answers neither code computes: each code at several element counts, the
settled tip's distance from the answer and the steps per second.

The wire is the CI check's: 0.035 in (0.889 mm) solid nitinol, E 60 GPa,
nu 0.33, 6,450 kg/m^3.

- `cantilever`: 0.1 m, clamped at its base along x, a dead tip load
  PL^2/EI = 3 along -y, 2,000 steps of 1 ms from straight. The answer is
  the elastica, solved here by scipy (shooting).
- `tube`: pushed round a rigid, frictionless 90-degree bend (a 2 mm lumen
  radius, a 20 mm bend radius, the clamp on the axis 10 mm before the
  bend) from 10 mm to 50 mm past the clamp at 50 mm/s, then held for
  1.2 s. The answer is the rigid tube's: the discrete elastica of 400
  inextensible segments of least bending energy whose nodes keep inside
  the lumen, solved here by scipy's SLSQP (200 segments move its tip by
  under a micrometre). Ours: the rod deployed through an introducer into
  `BentTube`, only the inserted part simulated. MuJoCo's: the whole 50 mm
  rod, straight in the lead-in with its tip at the bend, its clamp pushed
  along a slide joint; the tube's walls are boxes, 90 of them round the
  bend, with a floor and a ceiling 50 um from the wire (the problem is
  planar: the wire may not leave the bend's plane, which a round tube
  would hold it to and flat walls would not).

MuJoCo (PyPI, 4.x): a `flexcomp` of dim 1 (discrete elastic rods) with
`<elasticity young shear>` on a circular section of the wire's radius,
stretching held by edge equality constraints whose solref is the wire's
own axial stiffness EA/l per vertex mass (E / rho l^2, critically damped;
MuJoCo's default mass-scaled solref let the light wire stretch by 70 %
under the cantilever's load), Rayleigh damping 0.01 s, the `discrete`
integrator and the Newton solver, as MuJoCo's modelling guide advises for
stiff rods. The clamp pins the first two points, the first one edge
*behind* the clamp point, so that the free rod is exactly `elements`
edges long (pinning the first two points of the rod itself holds its
whole first edge rigid: the first-order error our earlier table showed).
MuJoCo refuses edges shorter than the wire's diameter (56 edges in
50 mm). Its contacts are soft constraints whose time constant may not be
under two steps; the tube is run at 1, 0.2 and 0.1 ms steps. Ours: `cargo
bench -p vesselsim-server --bench instrument -- cantilever` and `-- tube`
(1 ms steps; contact 1e5 N/m a node).

Usage: python3 server/benches/rod_vs_mujoco.py [cantilever] [tube]
(pip install mujoco scipy). Prints each problem's table and, for each
accuracy bound, each code's fastest run (in simulated time per wall-clock
time: the real-time factor, steps per second times the step) that meets
it. The tube's bounds are tighter: a penalty contact's give (64 um in
ours, 40-540 um in MuJoCo's) is part of its error, 0.13 % of L in ours.
"""

import json
import os
import subprocess
import sys
import time

import mujoco
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize

RADIUS, YOUNG, POISSON, DENSITY = 0.889e-3 / 2, 60e9, 0.33, 6450.0
EI = YOUNG * np.pi * RADIUS**4 / 4
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")

# The cantilever.
CANTILEVER_LENGTH, ALPHA, CANTILEVER_STEPS = 0.1, 3.0, 2000
# The tube: the same numbers as `tube()` in server/benches/instrument.rs,
# which echoes them for `check_same_problem`.
LENGTH, LEAD, BEND_R, LUMEN_R = 0.05, 0.01, 0.02, 2e-3
START, SPEED, HOLD = 0.01, 0.05, 1.2
GAP = LUMEN_R - RADIUS


def elastica(alpha):
    """theta'' = -alpha cos(theta), theta(0) = 0, theta'(1) = 0; x' = cos, y' = -sin."""
    def shoot(m0):
        s = solve_ivp(lambda t, y: [y[1], -alpha * np.cos(y[0]), np.cos(y[0]), -np.sin(y[0])],
                      [0, 1], [0, m0, 0, 0], rtol=1e-12, atol=1e-13)
        return s.y[:, -1]
    m0 = brentq(lambda m: shoot(m)[1], 1e-12, alpha, xtol=1e-14)
    end = shoot(m0)
    return np.array([end[2], end[3]])


def off_axis(p):
    """Signed distance of points p (k x 2) from the tube's centreline, and its gradient."""
    x, y = p[:, 0], p[:, 1]
    d, g = np.empty(len(p)), np.zeros_like(p)
    lead = x < 0
    d[lead], g[lead, 1] = y[lead], 1.0
    out = ~lead & (y > BEND_R)
    d[out], g[out, 0] = x[out] - BEND_R, 1.0
    arc = ~lead & ~out
    dx, dy = x[arc], y[arc] - BEND_R
    rho = np.hypot(dx, dy)
    d[arc], g[arc, 0], g[arc, 1] = BEND_R - rho, -dx / rho, -dy / rho
    return d, g


def rigid_tube(n):
    """The least-energy discrete elastica of n segments inside the rigid tube: its tip (x, y)."""
    h = LENGTH / n
    tri = np.tri(n, n)

    def nodes(th):
        p = np.zeros((n + 1, 2))
        p[0] = [-LEAD, 0.0]
        p[1:, 0] = -LEAD + h * np.cumsum(np.cos(th))
        p[1:, 1] = h * np.cumsum(np.sin(th))
        return p

    def turns(th):
        # The clamp holds the direction of a segment behind it along x.
        return np.diff(np.concatenate([[0.0], th]))

    def energy(th):
        return 0.5 * EI / h * np.sum(turns(th) ** 2)

    def energy_gradient(th):
        t = turns(th)
        g = EI / h * t
        g[:-1] -= EI / h * t[1:]
        return g

    def inside(th):
        d, _ = off_axis(nodes(th)[1:])
        return GAP**2 - d * d

    def inside_jacobian(th):
        d, g = off_axis(nodes(th)[1:])
        along = g[:, :1] * -np.sin(th)[None, :] + g[:, 1:] * np.cos(th)[None, :]
        return -2.0 * d[:, None] * along * h * tri

    # From the centreline's shape, which is inside.
    th0 = np.clip(((np.arange(n) + 0.5) * h - LEAD) / BEND_R, 0.0, np.pi / 2)
    r = minimize(energy, th0, jac=energy_gradient, method="SLSQP",
                 constraints=[{"type": "ineq", "fun": inside, "jac": inside_jacobian}],
                 options={"maxiter": 2000, "ftol": 1e-16})
    if not r.success:
        sys.exit(f"the rigid tube's answer at {n} segments: SLSQP failed: {r.message}")
    return nodes(r.x)[-1]


def rod_xml(elements, length, body_pos, extra_world="", joint="", contact="", dt=1e-3):
    """MuJoCo's rod of `elements` edges from its clamp, with a pinned edge behind the clamp."""
    shear = YOUNG / (2 * (1 + POISSON))
    edge = length / elements
    mass = DENSITY * np.pi * RADIUS**2 * (length + edge)
    k = YOUNG / (DENSITY * edge**2)
    return f"""<mujoco>
  <option timestep="{dt}" gravity="0 0 0" integrator="discrete" solver="Newton" tolerance="1e-8" iterations="200"/>
  <worldbody>
    {extra_world}
    <body name="clamp" pos="{body_pos} 0 0">
      {joint}
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <flexcomp name="rod" type="grid" dim="1" count="{elements + 2} 1 1" spacing="{edge} 1 1"
                pos="{(elements - 1) * edge / 2} 0 0" radius="{RADIUS}" mass="{mass}" dof="full">
        <elasticity young="{YOUNG}" shear="{shear}" section="circle" damping="0.01"/>
        <edge equality="true" solref="{-k} {-2 * np.sqrt(k)}"/>
        {contact or '<contact contype="0" conaffinity="0"/>'}
        <pin id="0 1"/>
      </flexcomp>
    </body>
  </worldbody>
</mujoco>"""


def mujoco_cantilever(elements):
    load = ALPHA * EI / CANTILEVER_LENGTH**2
    # The clamp body fixed (no joint) at the origin.
    m = mujoco.MjModel.from_xml_string(rod_xml(elements, CANTILEVER_LENGTH, 0.0))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    root = d.flexvert_xpos[1].copy()
    tip_body = m.flex_vertbodyid[m.flex_vertadr[0] + m.flex_vertnum[0] - 1]
    d.xfrc_applied[tip_body, 1] = -load
    started = time.perf_counter()
    for _ in range(CANTILEVER_STEPS):
        mujoco.mj_step(m, d)
    seconds = time.perf_counter() - started
    tip = (d.flexvert_xpos[-1] - root) / CANTILEVER_LENGTH
    return {"code": "mujoco " + mujoco.__version__, "elements": elements, "dt": 1e-3,
            "tip": tip[:2].tolist(), "steps_per_s": CANTILEVER_STEPS / seconds,
            "largest_speed_m_per_s": float(np.abs(d.qvel).max())}


def tube_walls(contact):
    """The tube as boxes: its lead-in, 90 boxes round each side of the bend, its lead-out, and a
    floor and a ceiling 50 um from the wire."""
    w = 5e-3  # the boxes' half thickness: deep enough that nothing tunnels
    out = []

    def box(cx, cy, half_x, half_y, degrees=0.0, cz=0.0, half_z=0.003):
        out.append(f'<geom type="box" size="{half_x} {half_y} {half_z}" pos="{cx} {cy} {cz}" '
                   f'euler="0 0 {degrees}" condim="1" {contact}/>')

    lead = LENGTH + 0.02
    for side in (1, -1):
        box(-lead / 2, side * (LUMEN_R + w), lead / 2, w)
        box(BEND_R + side * (LUMEN_R + w), BEND_R + 0.03, w, 0.03)
        box(0.0, 0.0, 0.1, 0.1, cz=side * (RADIUS + 5e-5 + w), half_z=w)
    segments = 90
    step = (np.pi / 2) / segments
    for k in range(segments):
        phi = (k + 0.5) * step
        for wall, side in ((BEND_R + LUMEN_R, 1), (BEND_R - LUMEN_R, -1)):
            centre = wall + side * w
            # Faces tangent to the wall's circle at the segment's middle,
            # just long enough to meet the next (the corners are 1 um out).
            box(centre * np.sin(phi), BEND_R - centre * np.cos(phi),
                1.02 * wall * np.tan(step / 2), w, np.degrees(phi))
    return "\n    ".join(out)


def mujoco_tube(elements, dt):
    # The stiffest contact MuJoCo allows at this step: a time constant of
    # two steps (a stiffness given outright, as the edges' is, blew the
    # light wire through the wall at 1 ms: the contact's spring is
    # explicit in MuJoCo's solver).
    contact = f'solref="{2 * dt} 1" solimp="0.99 0.9999 0.0001"'
    xml = rod_xml(elements, LENGTH, -LENGTH, extra_world=tube_walls(contact),
                  joint='<joint name="push" type="slide" axis="1 0 0"/>',
                  contact=f'<contact condim="1" {contact} selfcollide="none"/>', dt=dt)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    push = int(round((LENGTH - LEAD) / SPEED / dt))
    steps = push + int(round(HOLD / dt))
    started = time.perf_counter()
    for step in range(steps):
        # The clamp driven, not pushed by a force: its position and rate set each step.
        d.qpos[0] = SPEED * min(step + 1, push) * dt
        d.qvel[0] = SPEED if step < push else 0.0
        mujoco.mj_step(m, d)
    seconds = time.perf_counter() - started
    d.qpos[0], d.qvel[0] = LENGTH - LEAD, 0.0
    mujoco.mj_forward(m, d)
    deepest = max([-d.contact[i].dist for i in range(d.ncon)] or [0.0])
    return {"code": "mujoco " + mujoco.__version__, "elements": elements, "dt": dt,
            "tip": d.flexvert_xpos[-1].tolist(), "deepest_m": deepest,
            "steps_per_s": steps / seconds, "largest_speed_m_per_s": float(np.abs(d.qvel).max())}


def ours(problem):
    out = subprocess.run(["cargo", "bench", "-q", "-p", "vesselsim-server", "--bench", "instrument",
                          "--", problem], cwd=ROOT, capture_output=True, text=True, check=True)
    rows = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    for r in rows:
        r.setdefault("dt", 1e-3)
    return rows


def check_same_problem(rows):
    want = {"length": LENGTH, "lead": LEAD, "bend_radius": BEND_R, "lumen_radius": LUMEN_R,
            "start": START, "speed": SPEED, "hold_s": HOLD}
    for r in rows:
        got = {k: r["problem"][k] for k in want}
        if got != want:
            sys.exit(f"the bench's tube is {got}, this script's {want}: not the same problem")


def report(title, rows, answer, scale, unit, bounds):
    print(f"\n{title}")
    print(f"{'code':<16} {'elements':>8} {'dt (ms)':>7} {'error (' + unit + ')':>12} "
          f"{'deepest (um)':>12} {'steps/s':>9} {'real-time x':>11} {'settled (m/s)':>14}")
    for r in rows:
        r["error"] = float(np.linalg.norm(np.array(r["tip"][:2]) - answer)) / scale
        deepest = f"{r['deepest_m'] * 1e6:.0f}" if "deepest_m" in r else "-"
        print(f"{r['code']:<16} {r['elements']:>8} {r['dt'] * 1e3:>7.1f} {r['error']:>12.5f} "
              f"{deepest:>12} {r['steps_per_s']:>9.0f} {r['steps_per_s'] * r['dt']:>11.1f} "
              f"{r['largest_speed_m_per_s']:>14.1e}")
    for bound in bounds:
        best = {}
        for r in rows:
            if r["error"] <= bound and r["largest_speed_m_per_s"] < 1e-3:
                code = r["code"].split()[0]
                rate = r["steps_per_s"] * r["dt"]
                if code not in best or rate > best[code]["steps_per_s"] * best[code]["dt"]:
                    best[code] = r
        said = ", ".join(f"{c} {r['elements']} elements at {r['dt'] * 1e3:g} ms, "
                         f"{r['steps_per_s']:.0f} steps/s ({r['steps_per_s'] * r['dt']:.1f}x real time)"
                         for c, r in sorted(best.items()))
        print(f"within {bound * 100:g} % of L, fastest: {said or 'neither'}")


def main():
    problems = [a for a in sys.argv[1:] if a in ("cantilever", "tube")] or ["cantilever", "tube"]
    every = []
    if "cantilever" in problems:
        answer = elastica(ALPHA)
        rows = ours("cantilever") + [mujoco_cantilever(n) for n in (5, 10, 20, 40, 80)]
        report(f"cantilever: the elastica (scipy) puts the tip at ({answer[0]:.5f}, {answer[1]:.5f}) L",
               rows, answer, 1.0, "L", (0.05, 0.02, 0.01))
        every += rows
    if "tube" in problems:
        coarse, answer = rigid_tube(200), rigid_tube(400)
        rows = ours("tube")
        check_same_problem(rows)
        rows += [mujoco_tube(n, dt) for dt in (1e-3, 2e-4, 1e-4) for n in (5, 10, 20, 40)]
        report(f"tube: the rigid tube's answer (scipy, 400 segments) puts the tip at "
               f"({answer[0] * 1e3:.4f}, {answer[1] * 1e3:.4f}) mm "
               f"({np.linalg.norm(answer - coarse) * 1e6:.2f} um from 200 segments')",
               rows, answer, LENGTH, "L", (0.01, 0.005, 0.0025))
        every += rows
    json.dump(every, sys.stderr)


if __name__ == "__main__":
    main()
