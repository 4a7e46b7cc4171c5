//! Preconditioned conjugate gradient for the implicit step's SPD system.
//!
//! Preconditioners: block-Jacobi (the inverse of each 3×3 diagonal block),
//! block incomplete Cholesky ([`Ic0`]) or a complete sparse Cholesky factor
//! ([`SparseCholesky`]) of this or an earlier matrix (with the current
//! matrix's factor CG converges in one iteration; with a frozen one, in a
//! few while the tangent has not moved far), or one V-cycle of geometric
//! multigrid on a generated tube's grid ([`TubeMultigrid`]: cost linear in
//! the nodes, a flat ~10 iterations),
//! warm start from the caller's initial guess (dropped when it is worse
//! than zero), a *relative* residual
//! tolerance `‖r‖ ≤ tol · ‖b‖` (so the answer does not depend on the unit
//! system, unlike an absolute threshold) and an iteration cap.
//! `tolerance = 0` runs exactly `max_iterations` iterations, for
//! like-for-like comparisons. Scratch vectors live in [`Cg`] so a solve
//! never allocates.

use super::{axpy, dot, BlockCsr, FillOrdering, Ic0, SparseCholesky, TubeGrid, TubeMultigrid};
use crate::physics::compliance::NodeCompliance;
use crate::physics::contact::{ContactSet, LowRankUpdate, FELT_TOLERANCE};
use crate::physics::exact_contact::ExactContactUpdate;
use crate::{Mat3, Real, Vec3};

/// Cap on the iterations of one felt-stiffness column's solve.
const FELT_MAX_ITERATIONS: usize = 100;

/// What the scene's `[solver]` table sets for CG.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CgSettings {
    pub max_iterations: usize,
    pub tolerance: Real,
}

/// The outcome of one solve.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CgResult {
    pub iterations: usize,
    /// `‖r‖ / ‖b‖` at exit (0 when b = 0; infinite when `b` or the
    /// residual is not finite: the solve failed).
    pub relative_residual: Real,
    /// False when the matrix showed a non-positive curvature `pᵀAp ≤ 0`
    /// (an indefinite tangent, e.g. StVK under strong compression); the
    /// iterate at that point is returned.
    pub positive_definite: bool,
}

/// Which preconditioner a solve uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preconditioner {
    BlockJacobi,
    /// Block IC(0); falls back to block-Jacobi if factoring breaks down.
    IncompleteCholesky,
    /// Sparse Cholesky; falls back to block-Jacobi if `A` is not positive
    /// definite.
    Cholesky,
    /// One V-cycle of geometric multigrid on a generated tube's grid
    /// ([`TubeMultigrid`]); falls back to block-Jacobi without a grid.
    Multigrid,
}

/// The preconditioner's data, apart from CG's vectors so both can be
/// borrowed at once.
#[derive(Debug)]
struct Precond {
    jacobi: Vec<Mat3>,
    /// Factor storage, made on first use and refilled after that (so a
    /// refresh in the step never allocates).
    ic0: Option<Ic0>,
    use_ic0: bool,
    chol: Option<SparseCholesky>,
    use_chol: bool,
    mg: Option<TubeMultigrid>,
    use_mg: bool,
}

impl Precond {
    fn apply(&mut self, a: &BlockCsr, r: &[Vec3], z: &mut [Vec3]) {
        if self.use_chol {
            if let Some(ch) = self.chol.as_mut() {
                ch.solve(r, z);
                return;
            }
        }
        if self.use_mg {
            if let Some(mg) = self.mg.as_mut() {
                mg.apply(r, z);
                return;
            }
        }
        match self.ic0.as_ref() {
            Some(ic) if self.use_ic0 => ic.apply(a, r, z),
            _ => {
                for ((zi, ri), mi) in z.iter_mut().zip(r).zip(self.jacobi.iter()) {
                    *zi = mi * ri;
                }
            }
        }
    }
}

/// CG scratch space for systems of `n` nodes.
#[derive(Debug)]
pub struct Cg {
    /// The Cholesky preconditioner's fill-reducing ordering.
    pub ordering: FillOrdering,
    /// The generated tube's grid and its spacings, for multigrid.
    tube: Option<(TubeGrid, [Real; 3])>,
    r: Vec<Vec3>,
    z: Vec<Vec3>,
    p: Vec<Vec3>,
    ap: Vec<Vec3>,
    precond: Precond,
}

impl Cg {
    pub fn new(n: usize) -> Self {
        Cg {
            ordering: FillOrdering::Auto,
            tube: None,
            r: vec![Vec3::zeros(); n],
            z: vec![Vec3::zeros(); n],
            p: vec![Vec3::zeros(); n],
            ap: vec![Vec3::zeros(); n],
            precond: Precond {
                jacobi: vec![Mat3::identity(); n],
                ic0: None,
                use_ic0: false,
                chol: None,
                use_chol: false,
                mg: None,
                use_mg: false,
            },
        }
    }

    /// The preconditioner in use (after any fall-back).
    pub fn preconditioner(&self) -> Preconditioner {
        if self.precond.use_chol {
            Preconditioner::Cholesky
        } else if self.precond.use_mg {
            Preconditioner::Multigrid
        } else if self.precond.use_ic0 {
            Preconditioner::IncompleteCholesky
        } else {
            Preconditioner::BlockJacobi
        }
    }

    /// The multigrid hierarchy in use, if any (for its levels and timing).
    pub fn multigrid(&self) -> Option<&TubeMultigrid> {
        self.precond.mg.as_ref().filter(|_| self.precond.use_mg)
    }

    /// The Cholesky factor, when one was made (for fill and timing).
    pub fn cholesky(&self) -> Option<&SparseCholesky> {
        self.precond.chol.as_ref()
    }

    /// The mesh is a generated tube on `grid` with nodes at `points`
    /// (what [`Preconditioner::Multigrid`] coarsens); points that are not
    /// the grid's leave multigrid unavailable (block-Jacobi instead).
    pub fn set_tube_grid(&mut self, grid: TubeGrid, points: &[Vec3]) {
        self.tube = grid.spacings(points).ok().map(|h| (grid, h));
    }

    /// Whether [`Cg::set_tube_grid`] gave a grid (multigrid can be built).
    pub fn has_tube_grid(&self) -> bool {
        self.tube.is_some()
    }

    /// Recomputes the preconditioner of kind `kind` from `a`. The Cholesky
    /// pattern is analysed once and reused.
    pub fn set_preconditioner(&mut self, a: &BlockCsr, kind: Preconditioner) {
        self.update_preconditioner(a);
        match kind {
            Preconditioner::BlockJacobi => {}
            Preconditioner::IncompleteCholesky => {
                let ic = self
                    .precond
                    .ic0
                    .get_or_insert_with(|| Ic0::new(a.n(), a.nnz_blocks()));
                self.precond.use_ic0 = ic.factor(a);
            }
            Preconditioner::Cholesky => {
                if self.precond.chol.is_none() {
                    self.precond.chol = SparseCholesky::analyse_with(a, self.ordering).ok();
                }
                if let Some(ch) = self.precond.chol.as_mut() {
                    self.precond.use_chol = ch.factor(a).is_ok();
                }
            }
            Preconditioner::Multigrid => {
                // Built once; a new matrix on the same pattern (a
                // non-linear model's refresh) is refilled in place.
                self.precond.use_mg = match self.precond.mg.as_mut() {
                    Some(mg) => mg.refresh(a).is_ok(),
                    None => {
                        self.precond.mg = self
                            .tube
                            .as_ref()
                            .and_then(|&(grid, h)| TubeMultigrid::build(a, grid, h).ok());
                        self.precond.mg.is_some()
                    }
                };
            }
        }
    }

    /// Whether the preconditioner is a complete factor (of `a` when it was
    /// built for the current matrix: one CG iteration).
    pub fn is_complete_factor(&self) -> bool {
        self.precond.use_chol && self.precond.chol.is_some()
    }

    /// `z ← P⁻¹ r` with the current preconditioner.
    pub fn precondition(&mut self, a: &BlockCsr, r: &[Vec3], z: &mut [Vec3]) {
        self.precond.apply(a, r, z);
    }

    /// Recomputes the block-Jacobi preconditioner from `a`'s diagonal.
    pub fn update_preconditioner(&mut self, a: &BlockCsr) {
        self.precond.use_ic0 = false;
        self.precond.use_chol = false;
        self.precond.use_mg = false;
        for (i, pi) in self.precond.jacobi.iter_mut().enumerate() {
            let d = a.values[a.diag_slot(i)];
            // A singular diagonal block cannot occur for an SPD matrix;
            // fall back to the identity rather than poison the solve.
            *pi = d.try_inverse().unwrap_or_else(Mat3::identity);
        }
    }

    /// Solves `a x = b`, starting from the `x` given (warm start).
    /// Call [`Cg::update_preconditioner`] whenever `a` changed.
    pub fn solve(
        &mut self,
        a: &BlockCsr,
        b: &[Vec3],
        x: &mut [Vec3],
        settings: CgSettings,
    ) -> CgResult {
        let Cg {
            r,
            z,
            p,
            ap,
            precond,
            ..
        } = self;
        pcg(
            [r, z, p, ap],
            |v, y| a.mul(v, y),
            |r, z| precond.apply(a, r, z),
            b,
            x,
            settings,
        )
    }

    /// Solves `(a + Σ Jᵀ S_c J) x = b`: the implicit matrix plus the
    /// contacts' part, applied matrix-free. The preconditioner is `direct`
    /// (a factor of `a` or of an earlier matrix) when given, else this
    /// solver's own, updated by the contacts' normal directions through
    /// `low_rank` (set up here; `generation` names the preconditioner so
    /// kept columns are dropped when it changes).
    #[allow(clippy::too_many_arguments)]
    pub fn solve_with_contacts(
        &mut self,
        a: &BlockCsr,
        contacts: &ContactSet,
        free: &[Vec3],
        h: Real,
        low_rank: &mut LowRankUpdate,
        generation: u64,
        direct: Option<&mut SparseCholesky>,
        b: &[Vec3],
        x: &mut [Vec3],
        settings: CgSettings,
    ) -> CgResult {
        let Cg {
            r,
            z,
            p,
            ap,
            precond,
            ..
        } = self;
        // One V-cycle's compliance is not the wall's: with multigrid the
        // felt stiffness gets columns solved by CG, preconditioned by it.
        let refine = direct.is_none() && precond.use_mg;
        let mut base = base_solve(precond, a, direct);
        low_rank.setup(contacts, free, h, generation, &mut base);
        if refine {
            low_rank.refine_felt(free, |u, y| {
                let r = pcg(
                    [&mut *r, &mut *z, &mut *p, &mut *ap],
                    |v, w| a.mul(v, w),
                    &mut base,
                    u,
                    y,
                    CgSettings {
                        max_iterations: FELT_MAX_ITERATIONS,
                        tolerance: FELT_TOLERANCE,
                    },
                );
                r.positive_definite && r.relative_residual <= FELT_TOLERANCE
            });
        }
        let on = ContactOperator {
            a,
            contacts,
            free,
            h,
        };
        on.pcg(
            [r, z, p, ap],
            |r, z| {
                base(r, z);
                low_rank.correct(free, z);
            },
            b,
            x,
            settings,
        )
    }
}

impl Cg {
    /// Solves `(a + Σ Jᵀ S_c J) x = b` preconditioned by the exact inverse
    /// of that matrix ([`ExactContactUpdate`] over `direct`, or this
    /// solver's complete factor, both of `a` itself, with the columns kept
    /// in `cache` for generation `generation`): one iteration. `None` when
    /// the contacts reach more nodes than the update or the cache holds,
    /// and nothing was solved.
    #[allow(clippy::too_many_arguments)]
    pub fn solve_with_exact_contacts(
        &mut self,
        a: &BlockCsr,
        contacts: &ContactSet,
        free: &[Vec3],
        h: Real,
        update: &mut ExactContactUpdate,
        cache: &mut NodeCompliance,
        generation: u64,
        direct: Option<&mut SparseCholesky>,
        b: &[Vec3],
        x: &mut [Vec3],
        settings: CgSettings,
    ) -> Option<CgResult> {
        let Cg {
            r,
            z,
            p,
            ap,
            precond,
            ..
        } = self;
        let is_direct = direct.is_some();
        let mut base = base_solve(precond, a, direct);
        if !update.setup(contacts, free, h, cache, generation, &mut base) {
            return None;
        }
        let cache = &*cache;
        if is_direct && update.covers_all(contacts) {
            // A direct solve stays direct: the factor and the update are the
            // exact inverse of the whole matrix, as the factor alone is of a
            // free step's.
            base(b, x);
            update.correct(cache, x);
            return Some(CgResult {
                iterations: 0,
                relative_residual: 0.0,
                positive_definite: true,
            });
        }
        let on = ContactOperator {
            a,
            contacts,
            free,
            h,
        };
        Some(on.pcg(
            [r, z, p, ap],
            |r, z| {
                base(r, z);
                update.correct(cache, z);
            },
            b,
            x,
            settings,
        ))
    }
}

/// `z ← P₀⁻¹ r` for a contact solve: the direct factor when there is one,
/// else the solver's own preconditioner.
fn base_solve<'a>(
    precond: &'a mut Precond,
    a: &'a BlockCsr,
    mut direct: Option<&'a mut SparseCholesky>,
) -> impl FnMut(&[Vec3], &mut [Vec3]) + 'a {
    move |r, z| match direct.as_deref_mut() {
        Some(d) => d.solve(r, z),
        None => precond.apply(a, r, z),
    }
}

/// The step's matrix with the contacts in it, `a + Σ Jᵀ S_c J` (their part
/// applied matrix-free), as both contact solves iterate on it.
struct ContactOperator<'a> {
    a: &'a BlockCsr,
    contacts: &'a ContactSet,
    free: &'a [Vec3],
    h: Real,
}

impl ContactOperator<'_> {
    fn pcg(
        &self,
        scratch: [&mut Vec<Vec3>; 4],
        precondition: impl FnMut(&[Vec3], &mut [Vec3]),
        b: &[Vec3],
        x: &mut [Vec3],
        settings: CgSettings,
    ) -> CgResult {
        let op = |v: &[Vec3], y: &mut [Vec3]| {
            self.a.mul(v, y);
            self.contacts.mul_add(self.free, self.h, v, y);
        };
        pcg(scratch, op, precondition, b, x, settings)
    }
}

/// Preconditioned CG on the operator `op` (`y ← A v`) with the
/// preconditioner `precondition` (`z ← P⁻¹ r`), scratch `[r, z, p, ap]`.
fn pcg(
    [r, z, p, ap]: [&mut Vec<Vec3>; 4],
    mut op: impl FnMut(&[Vec3], &mut [Vec3]),
    mut precondition: impl FnMut(&[Vec3], &mut [Vec3]),
    b: &[Vec3],
    x: &mut [Vec3],
    settings: CgSettings,
) -> CgResult {
    let bnorm = dot(b, b).sqrt();
    if !bnorm.is_finite() {
        // A right side that is not finite (a diverged state, or a force
        // past f64's range) has no answer: say so instead of "converging"
        // on it in zero iterations. The caller's guard fails the step.
        return CgResult {
            iterations: 0,
            relative_residual: Real::INFINITY,
            positive_definite: true,
        };
    }
    if bnorm == 0.0 {
        x.fill(Vec3::zeros());
        return CgResult {
            iterations: 0,
            relative_residual: 0.0,
            positive_definite: true,
        };
    }
    op(x, r);
    for (ri, bi) in r.iter_mut().zip(b) {
        *ri = bi - *ri;
    }
    let threshold = settings.tolerance * bnorm;
    let mut rnorm = dot(r, r).sqrt();
    // A warm start worse than none (the motion reversed), or one left
    // non-finite by a rejected step, is dropped.
    if !(rnorm <= bnorm) {
        x.fill(Vec3::zeros());
        r.copy_from_slice(b);
        rnorm = bnorm;
    }
    precondition(r, z);
    p.copy_from_slice(z);
    let mut rz = dot(r, z);
    let mut it = 0;
    let mut positive_definite = true;
    while it < settings.max_iterations && rnorm > threshold && rz != 0.0 {
        op(p, ap);
        let pap = dot(p, ap);
        if pap <= 0.0 || !pap.is_finite() {
            positive_definite = false;
            break;
        }
        let alpha = rz / pap;
        axpy(alpha, p, x);
        axpy(-alpha, ap, r);
        it += 1;
        rnorm = dot(r, r).sqrt();
        if rnorm <= threshold || it >= settings.max_iterations {
            // Converged or out of budget: skip the preconditioner
            // (with a Cholesky factor it costs as much as the rest).
            break;
        }
        precondition(r, z);
        let rz_new = dot(r, z);
        let beta = rz_new / rz;
        rz = rz_new;
        for (pi, zi) in p.iter_mut().zip(z.iter()) {
            *pi = zi + *pi * beta;
        }
    }
    CgResult {
        iterations: it,
        // NaN (an operator or preconditioner that produced one) is
        // reported as an infinite residual: never as converged.
        relative_residual: if rnorm.is_finite() {
            rnorm / bnorm
        } else {
            Real::INFINITY
        },
        positive_definite,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1D chain Laplacian plus mass, in 3 independent components.
    fn chain(n: usize) -> BlockCsr {
        let edges: Vec<[usize; 2]> = (0..n - 1).map(|i| [i, i + 1]).collect();
        let mut a = BlockCsr::from_edges(n, &edges);
        for i in 0..n {
            let d = a.diag_slot(i);
            a.values[d] =
                Mat3::identity() * (2.0 + 0.01) + Mat3::from_diagonal(&Vec3::new(0.0, 1.0, 2.0));
        }
        for &[i, j] in &edges {
            let (s, t) = (a.slot(i, j).unwrap(), a.slot(j, i).unwrap());
            a.values[s] = -Mat3::identity();
            a.values[t] = -Mat3::identity();
        }
        a
    }

    #[test]
    fn converges_to_relative_tolerance_and_warm_start_helps() {
        let n = 50;
        let a = chain(n);
        let b: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new(1.0, (i as Real).sin(), -0.5))
            .collect();
        let mut cg = Cg::new(n);
        cg.update_preconditioner(&a);
        let settings = CgSettings {
            max_iterations: 500,
            tolerance: 1e-10,
        };
        let mut x = vec![Vec3::zeros(); n];
        let res = cg.solve(&a, &b, &mut x, settings);
        assert!(res.relative_residual <= 1e-10 && res.positive_definite);
        let mut ax = vec![Vec3::zeros(); n];
        a.mul(&x, &mut ax);
        let err: Real = ax
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).norm_squared())
            .sum::<Real>()
            .sqrt();
        let bn = dot(&b, &b).sqrt();
        // The true residual tracks the recursive one to round-off.
        assert!(err / bn < 1e-9, "true residual {}", err / bn);
        // Warm start at the solution: zero (or almost zero) iterations.
        let again = cg.solve(&a, &b, &mut x, settings);
        assert!(again.iterations <= 1, "{again:?}");
        // Scaling b by 1e-9 (a change of units) changes nothing relative.
        let small: Vec<Vec3> = b.iter().map(|v| v * 1e-9).collect();
        let mut y = vec![Vec3::zeros(); n];
        let r2 = cg.solve(&a, &small, &mut y, settings);
        assert_eq!(r2.iterations, res.iterations);
    }

    #[test]
    fn zero_tolerance_runs_exactly_max_iterations() {
        let n = 40;
        let a = chain(n);
        let b: Vec<Vec3> = (0..n).map(|i| Vec3::new(1.0, i as Real, 0.3)).collect();
        let mut cg = Cg::new(n);
        cg.update_preconditioner(&a);
        let mut x = vec![Vec3::zeros(); n];
        let res = cg.solve(
            &a,
            &b,
            &mut x,
            CgSettings {
                max_iterations: 7,
                tolerance: 0.0,
            },
        );
        assert_eq!(res.iterations, 7);
    }
}
