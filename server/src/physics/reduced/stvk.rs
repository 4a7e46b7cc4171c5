//! `ReducedStvk`: St Venant–Kirchhoff elasticity of a fine tetrahedral
//! model (P1 or P2) projected exactly onto a reduced basis `Φ`, after
//! Barbič & James, "Real-time subspace integration for St.
//! Venant–Kirchhoff deformable models" (SIGGRAPH 2005).
//!
//! Why StVK: its Green strain is quadratic in the displacement, so in
//! basis coordinates `q` (`u = Φ q`) its energy is a quartic polynomial
//! whose coefficients can be summed over the fine mesh's quadrature
//! points once, offline. Online, force and tangent cost `O(p r²)` with
//! `p = r(r+1)/2`, independent of the fine mesh — the fine model's large
//! rotations and membrane stiffening at a reduced model's cost, with no
//! sampling of elements (cubature) and no approximation beyond the basis.
//! Corotational elasticity has no such closed form (its polar
//! decomposition is not polynomial).
//!
//! At a quadrature point of weight `w`, with `G_i = Σ_a φ_i(a) ⊗ ∇N_a`
//! the displacement gradient of basis vector `i`:
//!
//! ```text
//! E(q) = Σ_i q_i a_i + ½ Σ_ij q_i q_j b_ij,  a_i = sym G_i,  b_ij = sym(G_iᵀ G_j)
//! W(q) = Σ w ½ ⟨E, E⟩,  ⟨X, Y⟩ = 2μ X:Y + λ tr X tr Y
//!      = ½ qᵀ Λ q + qᵀ T z + ½ zᵀ Q z
//! ```
//!
//! where `z` holds `z_(ij) = c_ij q_i q_j` over the pairs `i ≤ j`
//! (`c = ½` on the diagonal, 1 off it), `T = Σ w ⟨a_i, b_(jk)⟩` (`r × p`)
//! and `Q = Σ w ⟨b_(ij), b_(kl)⟩` (`p × p`). `Λ = Φᵀ K Φ` is the basis'
//! own (diagonal) linear stiffness. With `J = ∂z/∂q` (column `n` holds
//! `q_j` at the rows `(n, j)`, so `z = ½ J q`) and `y = Tᵀ q + Q z`:
//!
//! ```text
//! ∇W = Λ q + T z + Jᵀ y
//! ∇²W = Λ + T J + (T J)ᵀ + Jᵀ Q J + Y,  Y_mn = y_(mn)
//! ```
//!
//! The basis is what makes the projection worth having: linear modes
//! alone cannot rotate, so a reduced StVK on them locks; their *modal
//! derivatives* (`−K⁻¹ H[ψ_i, ψ_j]`, [`hessian_load`]) carry the
//! second-order response and are added to the basis offline
//! ([`super::ritz`]).

use crate::mesh::TetMesh;
use crate::physics::forcefield::{tet10, TetShape};
use crate::physics::material::Lame;
use crate::physics::per_element::PerElement;
use crate::{Mat3, Real, Vec3};
use nalgebra::{DMatrix, Matrix3};

/// One quadrature point of the fine mesh at rest: the volume it stands
/// for and its element's nodes and shape-function gradients (4 for a
/// linear tetrahedron, 10 for a quadratic one).
#[derive(Debug, Clone)]
pub struct StrainPoint {
    pub weight: Real,
    pub nodes: [u32; 10],
    pub grad: [Vec3; 10],
    pub count: usize,
}

impl StrainPoint {
    /// `Σ_a v(a) ⊗ ∇N_a`: the gradient of the node field `v` (node-major
    /// `3 n` values) at the point.
    #[inline]
    pub fn gradient(&self, v: &[Real]) -> Mat3 {
        let mut g = Mat3::zeros();
        for a in 0..self.count {
            let k = 3 * self.nodes[a] as usize;
            g += Vec3::new(v[k], v[k + 1], v[k + 2]) * self.grad[a].transpose();
        }
        g
    }
}

/// The quadrature points the fine models integrate with: one per linear
/// tetrahedron (its strain is constant), the 14-point rule of
/// [`tet10`] on quadratic ones — so that the projection is the fine
/// StVK's energy exactly (`server/tests/it/reduced_stvk.rs`). Degenerate
/// elements (no positive volume) contribute nothing, as in the models.
///
/// `stiffness` scales each element's weights: a wall whose Young's
/// modulus varies at one Poisson ratio has Lamé pairs proportional to it,
/// so its energy is the reference material's with weights `E_e / E_ref`.
pub fn strain_points(mesh: &TetMesh, stiffness: &PerElement<Real>) -> Vec<StrainPoint> {
    let mut out = Vec::new();
    if mesh.order() == 2 {
        for (el, e) in mesh.elements10().into_iter().enumerate() {
            let Ok(points) = tet10::quadrature(&e.map(|i| mesh.nodes[i])) else {
                continue;
            };
            let nodes = e.map(|i| i as u32);
            let scale = stiffness.at(el);
            out.extend(points.iter().map(|p| StrainPoint {
                weight: p.weight * scale,
                nodes,
                grad: p.grad,
                count: 10,
            }));
        }
        return out;
    }
    for (el, t) in mesh.tets.iter().enumerate() {
        // The linear models' own rest shape (volume and ∇λ_k).
        let shape = TetShape::new(t.map(|i| mesh.nodes[i]));
        if !(shape.measure > 0.0) {
            continue;
        }
        let mut grad = [Vec3::zeros(); 10];
        grad[..4].copy_from_slice(&shape.grad);
        let mut nodes = [0u32; 10];
        for k in 0..4 {
            nodes[k] = t[k] as u32;
        }
        out.push(StrainPoint {
            weight: shape.measure * stiffness.at(el),
            nodes,
            grad,
            count: 4,
        });
    }
    out
}

/// `C : X = λ tr X I + 2 μ X`.
#[inline]
fn stress(lame: Lame, x: &Mat3) -> Mat3 {
    Mat3::identity() * (lame.lambda * x.trace()) + x * (2.0 * lame.mu)
}

fn sym(x: &Mat3) -> Mat3 {
    (x + x.transpose()) * 0.5
}

/// `H[ψ_i, ψ_j]`: the second derivative of the fine StVK's internal
/// force (`∂W/∂u`) at rest along `psi_i` and `psi_j` (node-major `3 n`
/// values each), `Σ w (S_b + G_j S_i + G_i S_j) ∇N_a` at node `a` with
/// `S_i = C : sym G_i` and `S_b = C : sym(G_iᵀ G_j)` (the third
/// derivative of the energy at rest). Its negative solved with `K` is the
/// modal derivative of the two.
pub fn hessian_load(
    points: &[StrainPoint],
    lame: Lame,
    psi_i: &[Real],
    psi_j: &[Real],
) -> Vec<Real> {
    let mut out = vec![0.0; psi_i.len()];
    for p in points {
        let gi = p.gradient(psi_i);
        let gj = p.gradient(psi_j);
        let si = stress(lame, &sym(&gi));
        let sj = stress(lame, &sym(&gj));
        let sb = stress(lame, &sym(&(gi.transpose() * gj)));
        let m = (sb + gj * si + gi * sj) * p.weight;
        for a in 0..p.count {
            let k = 3 * p.nodes[a] as usize;
            let g = m * p.grad[a];
            out[k] += g.x;
            out[k + 1] += g.y;
            out[k + 2] += g.z;
        }
    }
    out
}

/// Index of the pair `(i, j)` (either order) among `p = r(r+1)/2`.
#[inline]
pub fn pair(i: usize, j: usize) -> usize {
    let (a, b) = if i <= j { (i, j) } else { (j, i) };
    b * (b + 1) / 2 + a
}

/// Quadrature points projected per block: the blocks' matrices
/// (`6 × BLOCK` rows) stay in cache-sized pieces for the products.
const BLOCK: usize = 256;

/// The projected StVK energy's coefficients beyond `Λ` (see the module's
/// documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedStvk {
    pub rank: usize,
    /// `T`, `r × p` row-major.
    pub coupling: Vec<Real>,
    /// `Q`, `p × p` row-major (symmetric).
    pub quartic: Vec<Real>,
    /// `Φᵀ K Φ` as the points integrate it (`r × r`): equals `Λ` up to
    /// round-off when the points are the fine model's (a check, not used
    /// online).
    pub linear: Vec<Real>,
}

/// Online scratch of [`ReducedStvk::evaluate`] (no allocation per step).
#[derive(Debug, Clone)]
pub struct StvkScratch {
    z: Vec<Real>,
    y: Vec<Real>,
    /// `(Q J)ᵀ`, `r × p`.
    qj: Vec<Real>,
    /// `T J`, `r × r`.
    tj: Vec<Real>,
}

impl StvkScratch {
    pub fn new(r: usize) -> Self {
        let p = r * (r + 1) / 2;
        StvkScratch {
            z: vec![0.0; p],
            y: vec![0.0; p],
            qj: vec![0.0; r * p],
            tj: vec![0.0; r * r],
        }
    }
}

impl ReducedStvk {
    /// Sums the coefficients over `points` for the basis `phi`
    /// (`3 n × r`, its fixed components zero). `progress(fraction)` as it
    /// goes: this is the offline stage's longest part on a large fine
    /// mesh (`6 · points · p²` flops).
    pub fn project(
        points: &[StrainPoint],
        lame: Lame,
        phi: &DMatrix<Real>,
        mut progress: impl FnMut(Real),
    ) -> Self {
        let r = phi.ncols();
        let p = r * (r + 1) / 2;
        let factor = metric_factor(lame);
        let mut coupling = DMatrix::<Real>::zeros(r, p);
        let mut quartic = DMatrix::<Real>::zeros(p, p);
        let mut linear = DMatrix::<Real>::zeros(r, r);
        let columns: Vec<Vec<Real>> = (0..r)
            .map(|j| phi.column(j).iter().copied().collect())
            .collect();
        let count = points.chunks(BLOCK).len().max(1);
        let mut g = vec![Mat3::zeros(); r];
        for (k, block) in points.chunks(BLOCK).enumerate() {
            let rows = 6 * block.len();
            let mut a = DMatrix::<Real>::zeros(rows, r);
            let mut b = DMatrix::<Real>::zeros(rows, p);
            for (s, pt) in block.iter().enumerate() {
                let root = pt.weight.sqrt();
                for (gi, col) in g.iter_mut().zip(&columns) {
                    *gi = pt.gradient(col);
                }
                for i in 0..r {
                    let v = weighted(&factor, &sym(&g[i]), root);
                    for c in 0..6 {
                        a[(6 * s + c, i)] = v[c];
                    }
                    for j in i..r {
                        let v = weighted(&factor, &sym(&(g[i].transpose() * g[j])), root);
                        let col = pair(i, j);
                        for c in 0..6 {
                            b[(6 * s + c, col)] = v[c];
                        }
                    }
                }
            }
            coupling.gemm_tr(1.0, &a, &b, 1.0);
            quartic.gemm_tr(1.0, &b, &b, 1.0);
            linear.gemm_tr(1.0, &a, &a, 1.0);
            progress((k + 1) as Real / count as Real);
        }
        ReducedStvk {
            rank: r,
            coupling: row_major(&coupling),
            quartic: row_major(&quartic),
            linear: row_major(&linear),
        }
    }

    fn pairs(&self) -> usize {
        self.rank * (self.rank + 1) / 2
    }

    /// `z(q)` into `s.z` and `y = Tᵀ q + Q z` into `s.y`, with `(Q J)ᵀ`
    /// into `s.qj` and `T J` into `s.tj` on the way.
    fn prepare(&self, q: &[Real], s: &mut StvkScratch) {
        let (r, p) = (self.rank, self.pairs());
        for j in 0..r {
            for i in 0..=j {
                s.z[pair(i, j)] = if i == j { 0.5 } else { 1.0 } * q[i] * q[j];
            }
        }
        // (Q J) column n = Σ_j q_j Q[:, (n, j)]; Q is symmetric, so rows.
        s.qj.fill(0.0);
        for n in 0..r {
            let out = &mut s.qj[n * p..(n + 1) * p];
            for (j, &qj) in q.iter().enumerate() {
                let row = &self.quartic[pair(n, j) * p..(pair(n, j) + 1) * p];
                for (o, v) in out.iter_mut().zip(row) {
                    *o += qj * v;
                }
            }
        }
        for m in 0..r {
            let row = &self.coupling[m * p..(m + 1) * p];
            for n in 0..r {
                s.tj[m * r + n] = (0..r).map(|j| row[pair(n, j)] * q[j]).sum();
            }
        }
        // y = Tᵀ q + Q z, Q z = ½ Q J q.
        s.y.fill(0.0);
        for (m, &qm) in q.iter().enumerate() {
            let t = &self.coupling[m * p..(m + 1) * p];
            let qj = &s.qj[m * p..(m + 1) * p];
            for c in 0..p {
                s.y[c] += qm * (t[c] + 0.5 * qj[c]);
            }
        }
    }

    /// `W(q) − ½ qᵀ Λ q`: the energy beyond the linear model's (J).
    pub fn energy_beyond_linear(&self, q: &[Real], s: &mut StvkScratch) -> Real {
        self.prepare(q, s);
        let p = self.pairs();
        let tz: Real = (0..self.rank)
            .map(|m| {
                q[m] * self.coupling[m * p..(m + 1) * p]
                    .iter()
                    .zip(&s.z)
                    .map(|(t, z)| t * z)
                    .sum::<Real>()
            })
            .sum();
        // ½ zᵀ Q z = ½ zᵀ (y − Tᵀ q) = ½ (zᵀ y − qᵀ T z).
        let zy: Real = s.z.iter().zip(&s.y).map(|(z, y)| z * y).sum();
        tz + 0.5 * (zy - tz)
    }

    /// `force ← ∇W(q)` (the internal force, generalised) and `tangent ←
    /// ∇²W(q)` (`r × r` row-major), with `lambda` the basis' linear
    /// stiffness `Λ` (diagonal).
    pub fn evaluate(
        &self,
        lambda: &[Real],
        q: &[Real],
        force: &mut [Real],
        tangent: &mut [Real],
        s: &mut StvkScratch,
    ) {
        let (r, p) = (self.rank, self.pairs());
        self.prepare(q, s);
        for m in 0..r {
            // Λq + T z + Jᵀ y; T z = ½ (T J) q.
            let tz: Real = 0.5 * (0..r).map(|n| s.tj[m * r + n] * q[n]).sum::<Real>();
            let jy: Real = (0..r).map(|j| s.y[pair(m, j)] * q[j]).sum();
            force[m] = lambda[m] * q[m] + tz + jy;
        }
        for m in 0..r {
            for n in 0..r {
                // (Jᵀ Q J)_mn = Σ_j q_j (Q J)_{(m, j), n}.
                let jqj: Real = (0..r).map(|j| q[j] * s.qj[n * p + pair(m, j)]).sum();
                tangent[m * r + n] = s.tj[m * r + n] + s.tj[n * r + m] + jqj + s.y[pair(m, n)];
            }
            tangent[m * r + m] += lambda[m];
        }
    }
}

/// `Lᵀ` with `L Lᵀ` the isotropic elasticity on the scaled Voigt vector
/// `(x₁₁, x₂₂, x₃₃, √2 x₁₂, √2 x₁₃, √2 x₂₃)`, whose dot product is `X:Y`:
/// the normal block `2μ I + λ 1 1ᵀ`, the shear block `2μ I`.
fn metric_factor(lame: Lame) -> (Matrix3<Real>, Real) {
    let normal = Matrix3::identity() * (2.0 * lame.mu) + Matrix3::repeat(lame.lambda);
    let l = normal
        .cholesky()
        .expect("2μ I + λ 1 1ᵀ is positive definite for a valid material (μ > 0, λ > −2μ/3)")
        .l();
    (l.transpose(), (2.0 * lame.mu).sqrt())
}

/// `√w Lᵀ v(X)` for a symmetric `X`: its row of the products whose Gram
/// matrices are the energy's coefficients.
#[inline]
fn weighted(factor: &(Matrix3<Real>, Real), x: &Mat3, root: Real) -> [Real; 6] {
    let (lt, shear) = factor;
    let n = lt * Vec3::new(x[(0, 0)], x[(1, 1)], x[(2, 2)]) * root;
    let s = shear * std::f64::consts::SQRT_2 * root;
    [n.x, n.y, n.z, s * x[(0, 1)], s * x[(0, 2)], s * x[(1, 2)]]
}

fn row_major(m: &DMatrix<Real>) -> Vec<Real> {
    let mut out = Vec::with_capacity(m.len());
    for i in 0..m.nrows() {
        out.extend(m.row(i).iter());
    }
    out
}
