//! Static snapshots: the fine non-linear model's own equilibria under a
//! scene's load at several multiples of it, solved by Newton on the fine
//! mesh offline, to enrich a reduced basis with the shapes a deep dent
//! actually takes (a POD-style training set for the loads the scene
//! declares; Goury & Duriez 2018 train on trajectories, we on statics).
//!
//! Why statics, and why up to twice the load: a dead load applied at once
//! drives the wall past its static answer while it rings — up to twice
//! it for a lightly damped linear system — so the states a step load
//! visits lie between rest and twice its static shape. Modal derivatives
//! ([`super::stvk`]) give those shapes' second-order part only; a dent
//! deeper than the wall is thick stiffens as a membrane beyond that.

use crate::physics::linalg::SparseCholesky;
use crate::physics::system::MechanicalSystem;
use crate::{Real, Vec3};

/// Newton stops when the out-of-balance force is below this share of the
/// load (the snapshot is then exact far below the basis' own error).
const TOLERANCE: Real = 1e-8;
const MAX_ITERATIONS: usize = 12;
/// Halvings of a Newton step that raises the residual before the solve
/// is declared failed.
const MAX_HALVINGS: usize = 12;

/// The displacements (node-major, `3 n`) at which the elastic force of
/// `sys` balances `s · load` for each `s` in `multiples` (ascending, each
/// solve starting from the last), on the free dofs of `sys`. A multiple
/// at which Newton does not converge ends the list: what was found is
/// returned with the reason it stopped.
pub fn static_snapshots(
    sys: &MechanicalSystem,
    rest: &[Vec3],
    load: &[Vec3],
    multiples: &[Real],
    mut progress: impl FnMut(Real),
) -> (Vec<Vec<Real>>, Option<String>) {
    let mut out = Vec::new();
    let mut newton = Newton::new(sys, rest, load);
    if !(newton.scale > 0.0) {
        return (out, None);
    }
    let mut x = rest.to_vec();
    let mut reached = 0.0;
    for (step, &target) in multiples.iter().enumerate() {
        // Load increments towards the target, halved when Newton fails
        // from the last equilibrium (a large rotation needs them),
        // lengthened again when it succeeds.
        let mut increment = target - reached;
        while reached < target {
            let s = (reached + increment).min(target);
            let start = x.clone();
            match newton.solve(&mut x, s) {
                Ok(()) => {
                    reached = s;
                    increment *= 2.0;
                }
                Err(why) => {
                    x = start;
                    increment *= 0.5;
                    if increment < MIN_INCREMENT * target {
                        return (out, Some(why));
                    }
                }
            }
        }
        out.push(
            x.iter()
                .zip(rest)
                .flat_map(|(p, q)| {
                    let u = p - q;
                    [u.x, u.y, u.z]
                })
                .collect(),
        );
        progress((step + 1) as Real / multiples.len() as Real);
    }
    (out, None)
}

/// The smallest load increment, as a share of the target multiple,
/// before the continuation gives up.
const MIN_INCREMENT: Real = 1.0 / 16.0;

/// Newton on `f_elastic(x) + s · load = 0` over the free dofs of a fine
/// system, with its tangent's sparse factor kept between solves.
struct Newton<'a> {
    sys: &'a MechanicalSystem,
    load: &'a [Vec3],
    /// `|load|` on the free dofs.
    scale: Real,
    k: crate::physics::linalg::BlockCsr,
    chol: Option<SparseCholesky>,
    f: Vec<Vec3>,
    du: Vec<Vec3>,
}

impl<'a> Newton<'a> {
    fn new(sys: &'a MechanicalSystem, rest: &[Vec3], load: &'a [Vec3]) -> Self {
        let free = sys.fixed.free();
        let scale = load
            .iter()
            .zip(free)
            .map(|(f, m)| f.component_mul(m).norm_squared())
            .sum::<Real>()
            .sqrt();
        let n = rest.len();
        Newton {
            sys,
            load,
            scale,
            k: sys.pattern.clone(),
            chol: None,
            f: vec![Vec3::zeros(); n],
            du: vec![Vec3::zeros(); n],
        }
    }

    /// The out-of-balance force at `x` under `s` × the load into `self.f`
    /// (free dofs), and its norm.
    fn residual(&mut self, x: &[Vec3], s: Real) -> Real {
        let free = self.sys.fixed.free();
        self.f.fill(Vec3::zeros());
        for field in &self.sys.fields {
            field.add_force(x, &mut self.f);
        }
        let mut sum = 0.0;
        for i in 0..x.len() {
            self.f[i] = (self.f[i] + self.load[i] * s).component_mul(&free[i]);
            sum += self.f[i].norm_squared();
        }
        sum.sqrt()
    }

    /// Equilibrium at `s` × the load from `x`, in place.
    fn solve(&mut self, x: &mut [Vec3], s: Real) -> Result<(), String> {
        let free = self.sys.fixed.free();
        let goal = TOLERANCE * self.scale * s.abs().max(1.0);
        let mut r = self.residual(x, s);
        let mut iterations = 0;
        while r > goal {
            iterations += 1;
            if iterations > MAX_ITERATIONS {
                return Err(format!("Newton did not converge at {s:.4} × the load in {MAX_ITERATIONS} iterations (residual {:.2e} of the load)", r / self.scale));
            }
            self.sys.stiffness(x, &mut self.k);
            self.k.project(free, self.sys.fixed.constrained());
            if self.chol.is_none() {
                self.chol = Some(SparseCholesky::analyse(&self.k)?);
            }
            let c = self.chol.as_mut().expect("analysed above");
            c.factor(&self.k).map_err(|e| {
                format!("at {s:.4} × the load the tangent is not positive definite ({e})")
            })?;
            c.solve(&self.f, &mut self.du);
            // Backtracking: a full step that raises the out-of-balance
            // force is halved until it does not.
            let start = x.to_vec();
            let du = std::mem::take(&mut self.du);
            let mut t = 1.0;
            let mut halvings = 0;
            loop {
                for i in 0..x.len() {
                    x[i] = start[i] + du[i].component_mul(&free[i]) * t;
                }
                let trial = self.residual(x, s);
                if trial < r {
                    r = trial;
                    break;
                }
                if halvings == MAX_HALVINGS {
                    self.du = du;
                    return Err(format!(
                        "Newton stalled at {s:.4} × the load (residual {:.2e} of the load)",
                        r / self.scale
                    ));
                }
                t *= 0.5;
                halvings += 1;
            }
            self.du = du;
        }
        Ok(())
    }
}
