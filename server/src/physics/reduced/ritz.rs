//! `RitzBasis`: the lowest vibration modes of a fine linear model, found by
//! subspace iteration on its sparse Cholesky factor (Bathe, *Finite
//! Element Procedures*, §11.6), with the static response to each of the
//! scene's loads added and the whole span diagonalised again
//! (Rayleigh–Ritz). The vectors are `M`-orthonormal and `K`-orthogonal:
//! `Φᵀ M Φ = I`, `Φᵀ K Φ = Λ`, so in their coordinates the implicit step
//! is diagonal.
//!
//! Why subspace iteration and not a crate: the Rust eigensolvers for
//! sparse generalised problems are bindings to ARPACK (Fortran, a system
//! library CI would have to build) or dense-only (nalgebra, faer). The
//! factor we already keep for direct solves makes inverse iteration on a
//! block of `p = m + max(8, m/2)` vectors converge in tens of iterations,
//! and Rayleigh–Ritz on the small dense block is nalgebra's.
//!
//! Why static corrections: a truncated modal basis answers a load with
//! the modes it excites only; the static shape `K⁻¹ f` of each of the
//! scene's loads carries its local deformation (the dent under a pushed
//! patch), which the lowest modes miss. With it in the basis, the
//! reduced model's static answer to that load is the fine model's,
//! exactly.

use crate::physics::linalg::SparseCholesky;
use crate::physics::system::MechanicalSystem;
use crate::{Real, Vec3};
use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// Relative change of every kept eigenvalue between iterations below
/// which subspace iteration stops (the eigenvectors are then accurate to
/// about its square root, ~1e-5, far below the model's discretisation
/// error).
const EIGEN_TOLERANCE: Real = 1e-10;
const MAX_ITERATIONS: usize = 200;
/// A static correction whose part outside the modes is smaller than this
/// (relative, in the mass norm) adds nothing the modes cannot carry.
const CORRECTION_FLOOR: Real = 1e-8;

/// The reduced basis on the fine model's dofs.
pub struct RitzBasis {
    /// `3 n × r`, column-major: one Ritz vector per column, node-major.
    pub vectors: DMatrix<Real>,
    /// `φᵢᵀ K φᵢ` (1/s²), ascending.
    pub eigenvalues: Vec<Real>,
    /// Vibration modes asked for.
    pub modes: usize,
    /// Static corrections kept (one per load at most).
    pub corrections: usize,
    /// Modal derivatives and static snapshots kept (see [`Derivatives`]).
    pub derivatives: usize,
    pub snapshots: usize,
    pub iterations: usize,
    /// `P K⁻¹ Pᵀ − S Λ⁻¹ Sᵀ` at the probes (`3 m × 3 m`, row-major,
    /// symmetric): what the basis misses of the fine model's static
    /// compliance there — the dent a point force, or the tool's patch,
    /// makes.
    pub residual: Vec<Real>,
}

/// A point of the fine model as its nodes' weights (the fine shape
/// functions at it): a load there is spread by them, a displacement
/// there interpolated by them.
pub type FinePoint = Vec<(usize, Real)>;

/// Where the tool meets the reduced model: the fine load a contact there
/// applies (a point's shape functions, or the contact patch), and the
/// point the reduced model reads its basis at for it (the coarse node).
#[derive(Debug, Clone)]
pub struct Probe {
    pub load: FinePoint,
    pub sample: FinePoint,
}

/// `H[ψ_i, ψ_j]` of a fine non-linear model (see [`Derivatives`]).
pub type HessianLoad<'a> = dyn Fn(&[Real], &[Real]) -> Vec<Real> + 'a;

/// Modal derivatives to add to the basis, for a non-linear fine model
/// (Barbič & James 2005): `−K⁻¹ H[ψ_i, ψ_j]` for every pair of seeds,
/// the seeds being the lowest `seeds` modes and each load's static shape.
/// They are what a linear basis lacks to rotate and to stiffen as a
/// membrane: the second-order response to the modes it holds.
pub struct Derivatives<'a> {
    pub seeds: usize,
    /// `H[ψ_i, ψ_j]` on the fine dofs (node-major `3 n` values): the
    /// second derivative of the internal force at rest along the two.
    pub hessian: &'a HessianLoad<'a>,
    /// The fine model's own static equilibria under its loads
    /// ([`super::snapshots`]), added after the derivatives.
    pub snapshots: &'a [Vec<Real>],
}

/// Computes `modes` modes of `sys` at rest (its stiffness at `rest`, its
/// lumped mass, its fixed nodes) and one static correction per load in
/// `loads` (node forces), and the residual compliance at `probes`.
/// With `derivatives`, the modal derivatives of its seeds are added (the
/// modes are then of the stiffness at rest of a non-linear `sys`).
/// `progress(fraction, stage)` is called as the work advances.
pub fn compute(
    sys: &MechanicalSystem,
    rest: &[Vec3],
    modes: usize,
    loads: &[Vec<Vec3>],
    probes: &[Probe],
    derivatives: Option<Derivatives>,
    mut progress: impl FnMut(Real, &str),
) -> Result<RitzBasis, String> {
    let n = sys.n();
    if sys.fixed.constrained().is_empty() {
        return Err("a reduced model needs fixed nodes: a floating vessel has rigid-body modes of zero stiffness".into());
    }
    if !sys.is_linear() && derivatives.is_none() {
        return Err(
            "a reduced model is built from a linear model (fem-linear or tensor-mass)".into(),
        );
    }
    let free = sys.fixed.free();
    let dofs = 3 * n - sys.fixed.fixed_dofs();
    if modes == 0 || modes >= dofs {
        return Err(format!(
            "modes = {modes}: expected between 1 and {} (the fine model's free dofs)",
            dofs - 1
        ));
    }
    progress(0.0, "factoring the fine stiffness");
    let (k, chol) = sys.factored_stiffness(rest)?;
    // Lumped mass per scalar dof, zero on fixed components.
    let mass: Vec<Real> = (0..3 * n)
        .map(|d| sys.mass[d / 3] * free[d / 3][d % 3])
        .collect();
    let p = (modes + (modes / 2).max(8)).min(dofs);
    let mut x = initial_block(&mass, p);
    let mut solve =
        |rhs: &DMatrix<Real>, out: &mut DMatrix<Real>| solve_columns(&chol, rhs, free, out);
    let mut previous = vec![Real::INFINITY; modes];
    let mut y = DMatrix::zeros(3 * n, p);
    let mut iterations = 0;
    let mut eig = Vec::new();
    while iterations < MAX_ITERATIONS {
        iterations += 1;
        // Y = K⁻¹ M X; then Yᵀ K Y = Yᵀ M X needs no product with K.
        let mx = scale_rows(&x, &mass);
        solve(&mx, &mut y);
        let kr = y.transpose() * &mx;
        let my = scale_rows(&y, &mass);
        let mr = y.transpose() * &my;
        let (vals, z) = generalised_eigen(kr, mr)?;
        x = &y * z;
        let change = vals
            .iter()
            .zip(&previous)
            .take(modes)
            .map(|(v, p)| ((v - p) / v).abs())
            .fold(0.0, Real::max);
        previous.copy_from_slice(&vals[..modes]);
        eig = vals;
        // Progress as the digits gained towards the tolerance.
        let digits = change.max(EIGEN_TOLERANCE).log10() / EIGEN_TOLERANCE.log10();
        progress(0.9 * digits.clamp(0.0, 1.0), "subspace iteration");
        if change < EIGEN_TOLERANCE {
            break;
        }
    }
    if previous.iter().any(|v| !v.is_finite()) || eig.len() < modes {
        return Err(format!(
            "subspace iteration did not converge in {MAX_ITERATIONS} iterations"
        ));
    }
    progress(0.9, "static corrections");
    let mut basis: Vec<DVector<Real>> = (0..modes).map(|j| x.column(j).into_owned()).collect();
    let mut corrections = 0;
    let mut shapes = Vec::new();
    for f in loads {
        let mut rhs = DMatrix::zeros(3 * n, 1);
        for i in 0..n {
            for a in 0..3 {
                rhs[(3 * i + a, 0)] = f[i][a] * free[i][a];
            }
        }
        let mut s = DMatrix::zeros(3 * n, 1);
        solve(&rhs, &mut s);
        let s = s.column(0).into_owned();
        let whole = mass_norm(&s, &mass);
        if whole == 0.0 {
            continue;
        }
        shapes.push(&s / whole);
        if add_orthogonal(&mut basis, s, &mass) {
            corrections += 1;
        }
    }
    let (mut kept_derivatives, mut kept_snapshots) = (0, 0);
    if let Some(d) = derivatives {
        let mut seeds: Vec<DVector<Real>> = (0..d.seeds.min(modes))
            .map(|j| x.column(j).into_owned())
            .collect();
        seeds.extend(shapes);
        let total = seeds.len() * (seeds.len() + 1) / 2;
        let mut done = 0;
        for i in 0..seeds.len() {
            for j in i..seeds.len() {
                let h = (d.hessian)(seeds[i].as_slice(), seeds[j].as_slice());
                let mut rhs = DMatrix::zeros(3 * n, 1);
                for (k, v) in h.iter().enumerate() {
                    rhs[(k, 0)] = -v * free[k / 3][k % 3];
                }
                let mut s = DMatrix::zeros(3 * n, 1);
                solve(&rhs, &mut s);
                if add_orthogonal(&mut basis, s.column(0).into_owned(), &mass) {
                    kept_derivatives += 1;
                }
                done += 1;
                progress(
                    0.9 + 0.01 * done as Real / total as Real,
                    "modal derivatives",
                );
            }
        }
        for u in d.snapshots {
            if add_orthogonal(&mut basis, DVector::from_column_slice(u), &mass) {
                kept_snapshots += 1;
            }
        }
    }
    // Rayleigh–Ritz on modes + corrections: K-diagonal again.
    let b = DMatrix::from_columns(&basis);
    let mut kb = DMatrix::zeros(3 * n, b.ncols());
    apply_columns(&b, free, &mut kb, |v, kv| k.mul(v, kv));
    let kr = b.transpose() * &kb;
    let mr = b.transpose() * scale_rows(&b, &mass);
    let (eigenvalues, z) = generalised_eigen(kr, mr)?;
    let vectors = b * z;
    let residual = residual_flexibility(&vectors, &eigenvalues, probes, &mut solve, |x| {
        progress(
            0.92 + 0.08 * x,
            "residual flexibility at the touchable nodes",
        )
    });
    progress(1.0, "done");
    Ok(RitzBasis {
        vectors,
        eigenvalues,
        modes,
        corrections,
        derivatives: kept_derivatives,
        snapshots: kept_snapshots,
        iterations,
        residual,
    })
}

/// Adds `s` to `basis` mass-orthogonal to what it holds, normalised,
/// unless what is left of it is below [`CORRECTION_FLOOR`] of its whole
/// (the basis carries it already). Twice, as Gram–Schmidt needs to keep
/// orthogonality in floating point.
fn add_orthogonal(basis: &mut Vec<DVector<Real>>, mut s: DVector<Real>, mass: &[Real]) -> bool {
    let whole = mass_norm(&s, mass);
    if !(whole > 0.0) {
        return false;
    }
    for _ in 0..2 {
        for b in basis.iter() {
            let c = mass_dot(b, &s, mass);
            s.axpy(-c, b, 1.0);
        }
    }
    let rest_norm = mass_norm(&s, mass);
    if rest_norm > CORRECTION_FLOOR * whole {
        s /= rest_norm;
        basis.push(s);
        true
    } else {
        false
    }
}

/// `R = P K⁻¹ Pᵀ − S Λ⁻¹ Sᵀ` at `probes` (see [`RitzBasis::residual`]),
/// `P` the probes' loads and `S = Sample Φ` the basis read where the
/// reduced model reads it: what a load there gets from the fine model
/// less what the basis gives it, so that basis and residual together are
/// the fine model's compliance at each probe exactly. With `S` the loads'
/// own points it is `P (K⁻¹ − ΦΛ⁻¹Φᵀ) Pᵀ`, positive semi-definite (the
/// `K`-orthogonal projection of `K⁻¹` onto the basis never exceeds it).
/// One fine solve per probe and axis.
fn residual_flexibility(
    vectors: &DMatrix<Real>,
    eigenvalues: &[Real],
    probes: &[Probe],
    solve: &mut impl FnMut(&DMatrix<Real>, &mut DMatrix<Real>),
    mut progress: impl FnMut(Real),
) -> Vec<Real> {
    let m3 = 3 * probes.len();
    let rank = eigenvalues.len();
    // S (m3 × rank), row 3j + a: probe j's sample of each mode along a.
    let mut sampled = vec![0.0; m3 * rank];
    for (j, p) in probes.iter().enumerate() {
        for a in 0..3 {
            for i in 0..rank {
                sampled[(3 * j + a) * rank + i] = p
                    .sample
                    .iter()
                    .map(|&(node, w)| w * vectors[(3 * node + a, i)])
                    .sum();
            }
        }
    }
    let mut out = vec![0.0; m3 * m3];
    // The probes' loads are solved a block at a time: one block solve of
    // many columns costs a few single solves (see `solve_block`).
    let chunk = (BLOCK_COLUMNS / 3).max(1);
    let mut done = 0;
    for (c, block) in probes.chunks(chunk).enumerate() {
        let mut rhs = DMatrix::zeros(vectors.nrows(), 3 * block.len());
        for (k, p) in block.iter().enumerate() {
            for a in 0..3 {
                for &(node, w) in &p.load {
                    rhs[(3 * node + a, 3 * k + a)] += w;
                }
            }
        }
        let mut s = DMatrix::zeros(vectors.nrows(), 3 * block.len());
        solve(&rhs, &mut s);
        for k in 0..3 * block.len() {
            let col = 3 * c * chunk + k;
            let sj = &sampled[col * rank..(col + 1) * rank];
            for (jp, q) in probes.iter().enumerate() {
                for b in 0..3 {
                    let row = 3 * jp + b;
                    let fine: Real = q
                        .load
                        .iter()
                        .map(|&(node, w)| w * s[(3 * node + b, k)])
                        .sum();
                    let basis: Real = (0..rank)
                        .map(|i| sampled[row * rank + i] * sj[i] / eigenvalues[i])
                        .sum();
                    out[row * m3 + col] = fine - basis;
                }
            }
        }
        done += block.len();
        progress(done as Real / probes.len() as Real);
    }
    for r in 0..m3 {
        for c in 0..r {
            let v = 0.5 * (out[r * m3 + c] + out[c * m3 + r]);
            out[r * m3 + c] = v;
            out[c * m3 + r] = v;
        }
    }
    out
}

/// Right-hand sides solved together by [`solve_columns`]: enough for the
/// factor's sweeps to run as matrix products, few enough that a block of
/// a large fine mesh stays tens of megabytes.
const BLOCK_COLUMNS: usize = 96;

/// `out ← K⁻¹ x` column by column through `chol`, solved in blocks of
/// [`BLOCK_COLUMNS`], fixed components zeroed.
fn solve_columns(chol: &SparseCholesky, x: &DMatrix<Real>, free: &[Vec3], out: &mut DMatrix<Real>) {
    let rows = x.nrows();
    let mut start = 0;
    while start < x.ncols() {
        let k = BLOCK_COLUMNS.min(x.ncols() - start);
        let range = rows * start..rows * (start + k);
        let mut block = x.as_slice()[range.clone()].to_vec();
        chol.solve_block(&mut block, k)
            .expect("a block of the factor's own size");
        out.as_mut_slice()[range].copy_from_slice(&block);
        start += k;
    }
    for mut c in out.column_iter_mut() {
        for (d, v) in c.iter_mut().enumerate() {
            *v *= free[d / 3][d % 3];
        }
    }
}

/// `out[:, j] ← op(x[:, j])` for a node-space operator, fixed components
/// zeroed.
fn apply_columns(
    x: &DMatrix<Real>,
    free: &[Vec3],
    out: &mut DMatrix<Real>,
    mut op: impl FnMut(&[Vec3], &mut [Vec3]),
) {
    let n = free.len();
    let (mut v, mut y) = (vec![Vec3::zeros(); n], vec![Vec3::zeros(); n]);
    for j in 0..x.ncols() {
        let c = x.column(j);
        for (i, vi) in v.iter_mut().enumerate() {
            *vi = Vec3::new(c[3 * i], c[3 * i + 1], c[3 * i + 2]);
        }
        op(&v, &mut y);
        let mut o = out.column_mut(j);
        for i in 0..n {
            for a in 0..3 {
                o[3 * i + a] = y[i][a] * free[i][a];
            }
        }
    }
}

/// A deterministic start block (splitmix64 values), zero on fixed dofs.
fn initial_block(mass: &[Real], p: usize) -> DMatrix<Real> {
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    DMatrix::from_fn(mass.len(), p, |d, _| {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        let u = (z >> 11) as Real / (1u64 << 53) as Real - 0.5;
        if mass[d] > 0.0 {
            u
        } else {
            0.0
        }
    })
}

fn scale_rows(x: &DMatrix<Real>, s: &[Real]) -> DMatrix<Real> {
    let mut y = x.clone();
    for mut c in y.column_iter_mut() {
        for (v, w) in c.iter_mut().zip(s) {
            *v *= w;
        }
    }
    y
}

fn mass_dot(a: &DVector<Real>, b: &DVector<Real>, mass: &[Real]) -> Real {
    a.iter()
        .zip(b.iter())
        .zip(mass)
        .map(|((x, y), m)| x * y * m)
        .sum()
}

fn mass_norm(a: &DVector<Real>, mass: &[Real]) -> Real {
    mass_dot(a, a, mass).sqrt()
}

/// `K z = λ M z` for small dense symmetric `K`, positive definite `M`:
/// eigenvalues ascending and `Z` with `Zᵀ M Z = I`.
fn generalised_eigen(
    kr: DMatrix<Real>,
    mr: DMatrix<Real>,
) -> Result<(Vec<Real>, DMatrix<Real>), String> {
    let mr = (&mr + mr.transpose()) * 0.5;
    let l = nalgebra::Cholesky::new(mr)
        .ok_or("the reduced mass is not positive definite (a degenerate basis)")?
        .unpack();
    let linv = l
        .clone()
        .try_inverse()
        .ok_or("the reduced mass factor is singular")?;
    let c = &linv * kr * linv.transpose();
    let c = (&c + c.transpose()) * 0.5;
    let e = SymmetricEigen::new(c);
    let mut order: Vec<usize> = (0..e.eigenvalues.len()).collect();
    order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    let vals = order.iter().map(|&i| e.eigenvalues[i]).collect();
    let q = DMatrix::from_columns(
        &order
            .iter()
            .map(|&i| e.eigenvectors.column(i).into_owned())
            .collect::<Vec<_>>(),
    );
    Ok((vals, linv.transpose() * q))
}
