"""The elastica in PyElastica: a cantilever under a dead tip load, solved by
an independent Cosserat-rod code (PyElastica, PyPI) and printed as JSON.

The rod is clamped at its base along x and loaded at its tip by P along
-y with PL^2/EI = alpha; PyElastica's explicit position-Verlet steps it
with uniform damping until it is at rest. The elastica is scale-free, so
the rod's size and stiffness are chosen for an explicit code's step
(E 1 MPa, 0.1 m x 2 mm): the vesselsim test builds its own rod with
exactly these numbers and compares the tips.
"""
import argparse
import contextlib
import importlib.metadata
import json
import sys
import time

import numpy as np
import elastica as ea


class Cantilever(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
    pass


def solve(alpha, elements, length, radius, young, poisson, density, dt, final_time):
    second_moment = np.pi * radius**4 / 4.0
    load = alpha * young * second_moment / length**2
    sim = Cantilever()
    rod = ea.CosseratRod.straight_rod(
        elements,
        np.zeros(3),
        np.array([1.0, 0.0, 0.0]),
        np.array([0.0, 0.0, 1.0]),
        length,
        radius,
        density,
        youngs_modulus=young,
        shear_modulus=young / (2.0 * (1.0 + poisson)),
    )
    sim.append(rod)
    sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,))
    sim.add_forcing_to(rod).using(
        ea.EndpointForces, np.zeros(3), np.array([0.0, -load, 0.0]), ramp_up_time=0.2 * final_time
    )
    # About twice the first mode's angular frequency: near critical.
    omega = 1.8751**2 * np.sqrt(young * second_moment / (density * np.pi * radius**2 * length**4))
    sim.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=2.0 * omega, time_step=dt)
    sim.finalize()
    steps = int(round(final_time / dt))
    ea.integrate(ea.PositionVerlet(), sim, final_time, steps, progress_bar=False)
    tip = rod.position_collection[:, -1]
    speed = float(np.abs(rod.velocity_collection).max())
    return load, tip, speed


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--alpha", type=float, default=3.0)
    p.add_argument("--elements", default="25,50,100", help="comma-separated element counts")
    p.add_argument("--final-time", type=float, default=3.0)
    a = p.parse_args()
    rod = dict(length=0.1, radius=1e-3, young=1e6, poisson=0.5, density=1000.0)
    runs = []
    for n in [int(e) for e in a.elements.split(",")]:
        started = time.time()
        # The explicit step's bound falls with the element's length.
        dt = 1e-3 / n
        # PyElastica prints its final time on stdout, which is the JSON's.
        with contextlib.redirect_stdout(sys.stderr):
            load, tip, speed = solve(a.alpha, n, dt=dt, final_time=a.final_time, **rod)
        runs.append(
            dict(
                elements=n,
                dt_s=dt,
                tip_m=[float(t) for t in tip],
                largest_speed_m_per_s=speed,
                seconds=round(time.time() - started, 1),
            )
        )
    out = dict(
        produced_by="python3 tests/python/pyelastica_cantilever.py " + " ".join(sys.argv[1:]),
        pyelastica=importlib.metadata.version("pyelastica"),
        alpha=a.alpha,
        length_m=rod["length"],
        radius_m=rod["radius"],
        young_pa=rod["young"],
        poisson=rod["poisson"],
        density_kg_per_m3=rod["density"],
        tip_load_n=load,
        final_time_s=a.final_time,
        runs=runs,
    )
    json.dump(out, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
