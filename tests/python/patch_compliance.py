"""An independent reference for the tool's felt compliance: scikit-fem's
quadratic tetrahedra on its own meshes of the vessel wall.

The problem (docs/physics.md conventions, SI units): a tube of inner radius
R, wall t, length L, both ends clamped, linear elasticity (E, nu); on the
inner wall around q = (R, 0, L/2) a traction along +x with the bell profile
p(r) = (1 - r^2/a^2)^2 for r = |y - q| < a, of total force F. The compliance
is the p-weighted mean displacement along x over F:
    C = (integral of p u_x dA / integral of p dA) / F,
the continuum quantity vesselsim's patch contact (collision/patch.rs)
discretises with lumped vertex weights.

Independent of vesselsim: scikit-fem assembles and solves; the meshes are
scikit-fem tensor meshes of (theta, rho, z), graded towards the load, their
P2 nodes mapped onto the true cylinder (isoparametric geometry), half the
tube with the mirror condition u_y = 0 on y = 0. Prints one JSON object:
the compliance on each mesh and the Richardson extrapolation of the last two.

    python3 patch_compliance.py --radius 0.0005 --levels 3
"""

import argparse
import json
import time

import numpy as np
import scipy.sparse.linalg
from skfem import (Basis, ElementTetP2, ElementVector, FacetBasis, Functional,
                   LinearForm, MeshTet, MeshTet2, asm, condense, solve)
from skfem.models.elasticity import lame_parameters, linear_elasticity


def graded(lo, hi, centre, n, fine):
    """n cells on [lo, hi], about `fine` times smaller at `centre` than a
    uniform mesh's: a tanh-free power grading on each side."""
    s = np.linspace(-1.0, 1.0, n + 1)
    g = np.sign(s) * np.abs(s) ** fine
    left, right = centre - lo, hi - centre
    return np.where(g < 0, centre + g * left, centre + g * right)


def compliance(R, t, L, E, nu, a, n_theta, n_rho, n_z):
    theta = np.pi * np.linspace(0.0, 1.0, n_theta + 1) ** 1.6
    rho = np.linspace(R, R + t, n_rho + 1)
    z = graded(0.0, L, 0.5 * L, n_z, 1.6)
    m = MeshTet2.from_mesh(MeshTet.init_tensor(theta, rho, z))
    m = m.morphed(
        lambda p: p[1] * np.cos(p[0]),
        lambda p: p[1] * np.sin(p[0]),
        lambda p: p[2],
    )
    e = ElementVector(ElementTetP2())
    ib = Basis(m, e, intorder=4)
    lam, mu = lame_parameters(E, nu)
    K = asm(linear_elasticity(lam, mu), ib)
    h = t / n_rho
    inner = m.facets_satisfying(
        lambda x: np.abs(np.sqrt(x[0] ** 2 + x[1] ** 2) - R) < 0.25 * h)
    fb = FacetBasis(m, e, facets=inner, intorder=8)
    q = np.array([R, 0.0, 0.5 * L])

    def bell(x):
        r2 = ((x[0] - q[0]) ** 2 + (x[1] - q[1]) ** 2 + (x[2] - q[2]) ** 2) / a ** 2
        return np.where(r2 < 1.0, (1.0 - r2) ** 2, 0.0)

    mass = Functional(lambda w: bell(w.x)).assemble(fb)
    load = LinearForm(lambda v, w: bell(w.x) * v.value[0]).assemble(fb)
    # Half the tube carries half the force.
    F = 1.0
    f = 0.5 * F * load / mass
    ends = ib.get_dofs(lambda x: (x[2] < 1e-9 * L) | (x[2] > L * (1 - 1e-9))).all()
    mirror = ib.get_dofs(lambda x: np.abs(x[1]) < 1e-9 * R).all("u^2")
    D = np.unique(np.concatenate([ends, mirror]))
    u = solve(*condense(K, f, D=D),
              solver=lambda A, b: scipy.sparse.linalg.spsolve(A, b, permc_spec="MMD_AT_PLUS_A"))
    # Mean of u_x weighted by p over the half patch: load . u / (F/2).
    mean_ux = (f @ u) / (0.5 * F)
    return mean_ux / F, ib.N // 3


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--radius", type=float, default=0.0005)
    ap.add_argument("--levels", type=int, default=3)
    args = ap.parse_args()
    R, t, L, E, nu = 0.003, 0.0006, 0.03, 5.0e5, 0.45
    out = {"patch_radius_m": args.radius, "meshes": []}
    for k in range(args.levels):
        s = 1 + k
        t0 = time.time()
        c, nodes = compliance(R, t, L, E, nu, args.radius, 16 * s, s, 12 * s)
        out["meshes"].append({"level": s, "nodes": int(nodes), "compliance_m_per_n": c,
                              "seconds": round(time.time() - t0, 1)})
    if args.levels >= 2:
        # Refinement by s = 1, 2, 3...: with an error ~ h^p, p fitted from
        # the last three when there are three, else the P2 energy order 4.
        cs = [m["compliance_m_per_n"] for m in out["meshes"]]
        hs = [1.0 / (1 + k) for k in range(len(cs))]
        p = 4.0
        if len(cs) >= 3:
            d1, d2 = cs[-2] - cs[-3], cs[-1] - cs[-2]
            if d1 != 0 and d2 / d1 > 0:
                # d2/d1 = (h3^p - h2^p)/(h2^p - h1^p), solved by bisection.
                lo, hi = 0.5, 8.0
                for _ in range(100):
                    mid = 0.5 * (lo + hi)
                    r = (hs[-1] ** mid - hs[-2] ** mid) / (hs[-2] ** mid - hs[-3] ** mid)
                    lo, hi = (mid, hi) if r > d2 / d1 else (lo, mid)
                p = 0.5 * (lo + hi)
        ratio = (hs[-2] / hs[-1]) ** p
        out["order"] = p
        out["extrapolated_m_per_n"] = cs[-1] + (cs[-1] - cs[-2]) / (ratio - 1.0)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
