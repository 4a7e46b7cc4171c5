//! Static equilibrium `f(x) = 0` by Newton's method with CG on the
//! projected tangent `K`. It is the reference the dynamic runs settle to,
//! and what the accuracy tests (Lamé tube, cantilever, patch test) use.

use super::linalg::{dot, Cg, CgSettings};
use super::system::MechanicalSystem;
use crate::{Mat3, Real, Vec3};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticReport {
    pub newton_iterations: usize,
    pub cg_iterations: usize,
    /// `‖f(x)‖ / ‖f(x₀)‖` over the free components at exit.
    pub relative_residual: Real,
}

/// Moves `x` to equilibrium. Fixed components keep their values in `x`
/// (so a prescribed displacement is imposed by setting them beforehand).
pub fn solve_static(
    sys: &MechanicalSystem,
    x: &mut [Vec3],
    tolerance: Real,
    max_newton: usize,
    cg_settings: CgSettings,
) -> StaticReport {
    let n = sys.n();
    let mut f = vec![Vec3::zeros(); n];
    let mut dx = vec![Vec3::zeros(); n];
    let mut k = sys.pattern.clone();
    let mut cg = Cg::new(n);
    let mut report = StaticReport {
        newton_iterations: 0,
        cg_iterations: 0,
        relative_residual: 1.0,
    };
    sys.forces(x, &mut f);
    sys.fixed.project(&mut f);
    let f0 = dot(&f, &f).sqrt();
    if f0 == 0.0 {
        report.relative_residual = 0.0;
        return report;
    }
    for _ in 0..max_newton {
        sys.stiffness(x, &mut k);
        // A floating part (no fixed nodes) has a singular K; a tiny mass-
        // like shift keeps CG well defined without changing a fixed
        // problem's answer beyond round-off.
        let shift = 1e-12 * k.values.iter().map(|b| b.norm()).fold(0.0, Real::max);
        for i in 0..n {
            let d = k.diag_slot(i);
            k.values[d] += Mat3::identity() * shift;
        }
        k.project(sys.fixed.free(), sys.fixed.constrained());
        cg.update_preconditioner(&k);
        dx.fill(Vec3::zeros());
        let r = cg.solve(&k, &f, &mut dx, cg_settings);
        report.cg_iterations += r.iterations;
        report.newton_iterations += 1;
        for (xi, d) in x.iter_mut().zip(&dx) {
            *xi += d;
        }
        sys.forces(x, &mut f);
        sys.fixed.project(&mut f);
        report.relative_residual = dot(&f, &f).sqrt() / f0;
        if report.relative_residual <= tolerance {
            break;
        }
    }
    report
}

/// The static compliance of `sys` at rest under a contact (m/N): the
/// displacement along `direction` (a unit vector) of the contact's spread
/// point under a force along it spread by the contact's weights,
/// `dᵀ J K⁻¹ Jᵀ d`, by Newton–CG to `tolerance`. `sys.applied` is left as
/// it was. `Err` with the report when the solve does not converge.
pub fn contact_compliance(
    sys: &mut MechanicalSystem,
    rest: &[Vec3],
    contact: &super::contact::ContactPoint,
    direction: Vec3,
    tolerance: Real,
) -> Result<Real, StaticReport> {
    let kept = sys.applied.clone();
    // 10 mN: small against the wall's stiffness, far above round-off.
    let f = direction * 0.01;
    for k in 0..contact.count {
        sys.applied[contact.nodes[k] as usize] += f * contact.weights[k];
    }
    let mut x = rest.to_vec();
    let r = solve_static(
        sys,
        &mut x,
        tolerance,
        3,
        CgSettings {
            max_iterations: 100_000,
            tolerance: 0.1 * tolerance,
        },
    );
    sys.applied = kept;
    if !(r.relative_residual <= 100.0 * tolerance) {
        return Err(r);
    }
    let u: Vec3 = (0..contact.count)
        .map(|k| {
            let j = contact.nodes[k] as usize;
            (x[j] - rest[j]) * contact.weights[k]
        })
        .sum();
    Ok(u.dot(&direction) / 0.01)
}

/// [`contact_compliance`] of a linear model, by a sparse Cholesky factor
/// of its stiffness at rest instead of CG: exact to round-off, and on a
/// large quadratic mesh (17.6k nodes) tens of times faster than CG to
/// 1e-12. `Err` when the model is not linear or its stiffness does not
/// factor (a floating, unclamped wall).
pub fn contact_compliance_direct(
    sys: &MechanicalSystem,
    rest: &[Vec3],
    contact: &super::contact::ContactPoint,
    direction: Vec3,
) -> Result<Real, String> {
    if !sys.is_linear() {
        return Err("a direct compliance needs a linear model (its stiffness does not depend on the displacement)".into());
    }
    let free = sys.fixed.free();
    let (_, mut chol) = sys.factored_stiffness(rest)?;
    let mut f = vec![Vec3::zeros(); sys.n()];
    for j in 0..contact.count {
        let i = contact.nodes[j] as usize;
        f[i] += direction.component_mul(&free[i]) * contact.weights[j];
    }
    let mut u = vec![Vec3::zeros(); sys.n()];
    chol.solve(&f, &mut u);
    Ok((0..contact.count)
        .map(|j| {
            let i = contact.nodes[j] as usize;
            u[i].component_mul(&free[i]).dot(&direction) * contact.weights[j]
        })
        .sum())
}
