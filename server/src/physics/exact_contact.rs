//! `ExactContactUpdate`: the exact inverse of the step's matrix with the
//! tool's contacts in it, `(A + Σ_c J_cᵀ S_c J_c)⁻¹`, from the kept columns
//! of `A⁻¹` at the touched nodes ([`NodeCompliance`]) — Sherman–Morrison–
//! Woodbury over every direction a contact stiffens: its normal (penalty
//! and damping, `s_n = h² k + h c`) and, with friction, its two tangents
//! (the lagged viscosity, `s_t = h η`). With it as CG's preconditioner a
//! step in contact converges in one iteration, like a free step, however
//! the contacts moved since the last one.
//!
//! Everything is small and dense in the basis of the touched nodes' dofs
//! (`D`, at most [`EXACT_MAX_NODES`] nodes): `U` (`3|D| × r`) holds the
//! directions spread by the contact weights, `G = (A⁻¹)_DD` the compliance
//! among those dofs, and
//! `(A + U S Uᵀ)⁻¹ r = A⁻¹ r − A⁻¹ U (S⁻¹ + Uᵀ G U)⁻¹ Uᵀ A⁻¹ r`,
//! where the last product `A⁻¹ U t` is a sum of `3|D|` kept columns. The
//! same factor gives the tool's felt stiffness through the exact
//! compliance of the wall.

use super::compliance::NodeCompliance;
use super::contact::{ContactSet, LOW_RANK_MAX};
use crate::physics::linalg::dense;
use crate::{Mat3, Real, Vec3};

/// Most distinct nodes the contacts of one step may spread onto for the
/// exact update (16 contacts on triangles of a mapped surface reach ~40).
pub const EXACT_MAX_NODES: usize = 64;
const RANK: usize = 3 * LOW_RANK_MAX;
const DOFS: usize = 3 * EXACT_MAX_NODES;

pub struct ExactContactUpdate {
    nodes: [u32; EXACT_MAX_NODES],
    nd: usize,
    /// Contacts in the update (the deepest [`LOW_RANK_MAX`]).
    m: usize,
    /// Directions in the update.
    r: usize,
    /// `U` (`DOFS × RANK`, row-major): direction `p` on dof `3 d + axis`.
    u: Vec<Real>,
    /// `G U`.
    gu: Vec<Real>,
    /// `Uᵀ G U` (`RANK × RANK`).
    c: Vec<Real>,
    /// Cholesky factor of `S⁻¹ + Uᵀ G U`.
    l: Vec<Real>,
    g: Vec<Real>,
    /// Each contact's normal: its direction index and vector.
    normal_index: [usize; LOW_RANK_MAX],
    normals: [Vec3; LOW_RANK_MAX],
    /// `S`: each direction's scale.
    s: [Real; RANK],
    t: [Real; RANK],
    coef: [Real; DOFS],
    ok: bool,
}

impl Default for ExactContactUpdate {
    fn default() -> Self {
        Self::new()
    }
}

impl ExactContactUpdate {
    pub fn new() -> Self {
        ExactContactUpdate {
            nodes: [0; EXACT_MAX_NODES],
            nd: 0,
            m: 0,
            r: 0,
            u: vec![0.0; DOFS * RANK],
            gu: vec![0.0; DOFS * RANK],
            c: vec![0.0; RANK * RANK],
            l: vec![0.0; RANK * RANK],
            g: vec![0.0; DOFS * DOFS],
            normal_index: [0; LOW_RANK_MAX],
            normals: [Vec3::zeros(); LOW_RANK_MAX],
            s: [0.0; RANK],
            t: [0.0; RANK],
            coef: [0.0; DOFS],
            ok: false,
        }
    }

    /// Whether the last [`Self::setup`] succeeded (the update is in use).
    pub fn is_set(&self) -> bool {
        self.ok
    }

    /// Whether every one of `contacts` is in the update (at most
    /// [`LOW_RANK_MAX`] of them): then it is the exact inverse.
    pub fn covers_all(&self, contacts: &ContactSet) -> bool {
        self.ok && contacts.len() == self.m
    }

    /// Directions in the update (0 when not set up).
    pub fn rank(&self) -> usize {
        if self.ok {
            self.r
        } else {
            0
        }
    }

    /// The distinct nodes the first [`LOW_RANK_MAX`] contacts spread onto
    /// (deepest first), into `self.nodes`; false past [`EXACT_MAX_NODES`].
    fn collect_nodes(&mut self, contacts: &ContactSet) -> bool {
        self.nd = 0;
        for c in contacts.contacts().iter().take(LOW_RANK_MAX) {
            for k in 0..c.count {
                let j = c.nodes[k];
                if self.nodes[..self.nd].contains(&j) {
                    continue;
                }
                if self.nd == EXACT_MAX_NODES {
                    return false;
                }
                self.nodes[self.nd] = j;
                self.nd += 1;
            }
        }
        true
    }

    fn local(&self, j: u32) -> usize {
        self.nodes[..self.nd]
            .iter()
            .position(|&k| k == j)
            .expect("collected")
    }

    /// Builds the update for `contacts` (deepest first) at step size `h`,
    /// making any columns `cache` lacks for matrix generation `generation`
    /// with `solve` (`z ← A⁻¹ r`). False when the contacts reach more nodes
    /// than the update or the cache holds (the caller falls back to the
    /// per-contact update).
    pub fn setup(
        &mut self,
        contacts: &ContactSet,
        free: &[Vec3],
        h: Real,
        cache: &mut NodeCompliance,
        generation: u64,
        solve: impl FnMut(&[Vec3], &mut [Vec3]),
    ) -> bool {
        self.ok = false;
        if !self.collect_nodes(contacts) || !cache.ensure(&self.nodes[..self.nd], generation, solve)
        {
            return false;
        }
        self.m = contacts.len().min(LOW_RANK_MAX);
        self.build_directions(contacts, free, h);
        self.gather_compliance(cache);
        self.factor()
    }

    /// `U` and `S` from each contact's block `s_n n nᵀ + s_t (I − n nᵀ)`.
    fn build_directions(&mut self, contacts: &ContactSet, free: &[Vec3], h: Real) {
        let dofs = 3 * self.nd;
        self.u[..dofs * RANK].fill(0.0);
        self.r = 0;
        for a in 0..self.m {
            let c = &contacts.contacts()[a];
            let (s_n, s_t) = contacts.block_scales(a, h);
            let n = c.normal;
            let t1 = n.cross(&least_aligned_axis(n)).normalize();
            let t2 = n.cross(&t1);
            self.normal_index[a] = self.r;
            self.normals[a] = n;
            for (dir, s) in [(n, s_n), (t1, s_t), (t2, s_t)] {
                if s <= 0.0 {
                    continue;
                }
                let p = self.r;
                for k in 0..c.count {
                    let j = c.nodes[k];
                    let d = self.local(j);
                    let g = dir.component_mul(&free[j as usize]) * c.weights[k];
                    for axis in 0..3 {
                        self.u[(3 * d + axis) * RANK + p] += g[axis];
                    }
                }
                self.s[p] = s;
                self.r += 1;
            }
        }
    }

    /// `G = (A⁻¹)_DD`, `G U` and `C = Uᵀ G U`.
    fn gather_compliance(&mut self, cache: &NodeCompliance) {
        let dofs = 3 * self.nd;
        for e in 0..self.nd {
            for b in 0..3 {
                let col = cache.column(self.nodes[e], b);
                for d in 0..self.nd {
                    for a in 0..3 {
                        self.g[(3 * d + a) * DOFS + 3 * e + b] =
                            col[3 * self.nodes[d] as usize + a];
                    }
                }
            }
        }
        let r = self.r;
        for i in 0..dofs {
            for p in 0..r {
                let mut s = 0.0;
                for k in 0..dofs {
                    s += self.g[i * DOFS + k] * self.u[k * RANK + p];
                }
                self.gu[i * RANK + p] = s;
            }
        }
        for p in 0..r {
            for q in 0..=p {
                let mut s = 0.0;
                for i in 0..dofs {
                    s += self.u[i * RANK + p] * self.gu[i * RANK + q];
                }
                self.c[p * RANK + q] = s;
                self.c[q * RANK + p] = s;
            }
        }
    }

    /// `L = chol(S⁻¹ + C)`.
    fn factor(&mut self) -> bool {
        let r = self.r;
        for p in 0..r {
            for q in 0..r {
                self.l[p * RANK + q] =
                    self.c[p * RANK + q] + if p == q { 1.0 / self.s[p] } else { 0.0 };
            }
        }
        self.ok = r > 0 && dense::cholesky(&mut self.l, r, RANK);
        self.ok
    }

    /// `z ← (A + U S Uᵀ)⁻¹ r`, given `z = A⁻¹ r` already.
    pub fn correct(&mut self, cache: &NodeCompliance, z: &mut [Vec3]) {
        if !self.ok {
            return;
        }
        let (r, dofs) = (self.r, 3 * self.nd);
        // t = Uᵀ A⁻¹ r = Uᵀ z.
        for p in 0..r {
            let mut s = 0.0;
            for d in 0..self.nd {
                let zd = z[self.nodes[d] as usize];
                for axis in 0..3 {
                    s += self.u[(3 * d + axis) * RANK + p] * zd[axis];
                }
            }
            self.t[p] = s;
        }
        dense::solve(&self.l, r, RANK, &mut self.t, 1);
        // z −= A⁻¹ U t, a sum of the touched dofs' columns.
        for i in 0..dofs {
            let mut s = 0.0;
            for p in 0..r {
                s += self.u[i * RANK + p] * self.t[p];
            }
            self.coef[i] = s;
        }
        for d in 0..self.nd {
            for axis in 0..3 {
                let s = self.coef[3 * d + axis];
                if s != 0.0 {
                    cache.add_column(self.nodes[d], axis, -s, z);
                }
            }
        }
    }

    /// The 3×3 stiffness `∂F_tool/∂x_tool` over one step (see
    /// [`super::contact::LowRankUpdate::felt_stiffness`]), with the exact
    /// normal compliance `G_n = U_nᵀ (A + U S Uᵀ)⁻¹ U_n` of the wall under
    /// every contact, friction's grip included.
    pub fn felt_stiffness(&self, contacts: &ContactSet, h: Real) -> Mat3 {
        // The law's own stiffness: the full models' contacts carry no series
        // compliance (only the reduced step sets one, and it has its own
        // felt stiffness, `ModalEuler::felt_stiffness`).
        let k = contacts.law.stiffness;
        let kc = contacts.rigid_stiffness();
        if !self.ok {
            return -kc;
        }
        let (m, r) = (self.m, self.r);
        let mut col = [0.0; RANK];
        let mut relief = Mat3::zeros();
        for b in 0..m {
            let nb = self.normal_index[b];
            col[..r].copy_from_slice(&self.c[nb * RANK..nb * RANK + r]);
            dense::solve(&self.l, r, RANK, &mut col, 1);
            for a in 0..m {
                let na = self.normal_index[a];
                let mut g = self.c[na * RANK + nb];
                for p in 0..r {
                    g -= self.c[na * RANK + p] * col[p];
                }
                relief += self.normals[a] * self.normals[b].transpose() * g;
            }
        }
        let felt = kc - relief * (h * h * k * k);
        -(felt + felt.transpose()) * 0.5
    }
}

/// The coordinate axis least aligned with `n` (a tangent basis that never
/// degenerates).
fn least_aligned_axis(n: Vec3) -> Vec3 {
    let a = n.abs();
    if a.x <= a.y && a.x <= a.z {
        Vec3::x()
    } else if a.y <= a.z {
        Vec3::y()
    } else {
        Vec3::z()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::contact::{ContactPoint, LowRankUpdate, PenaltyLaw};
    use nalgebra::DMatrix;

    /// A coupled SPD "step matrix" on `n` nodes (a chain of springs in
    /// every direction plus mass), dense, and its inverse.
    fn chain(n: usize) -> (DMatrix<Real>, DMatrix<Real>) {
        let d = 3 * n;
        let mut a = DMatrix::<Real>::zeros(d, d);
        for i in 0..d {
            a[(i, i)] += 2.0e-3 + 1.0e-4 * (i % 5) as Real;
        }
        for i in 0..n - 1 {
            for ax in 0..3 {
                for bx in 0..3 {
                    let k = if ax == bx { 1.0e-3 } else { 2.0e-4 };
                    let (p, q) = (3 * i + ax, 3 * (i + 1) + bx);
                    a[(3 * i + ax, 3 * i + bx)] += k;
                    a[(3 * (i + 1) + ax, 3 * (i + 1) + bx)] += k;
                    a[(p, q)] -= k;
                    a[(q, p)] -= k;
                }
            }
        }
        let inv = a.clone().try_inverse().expect("SPD");
        (a, inv)
    }

    fn apply(m: &DMatrix<Real>, r: &[Vec3], z: &mut [Vec3]) {
        let v = DMatrix::from_iterator(3 * r.len(), 1, r.iter().flat_map(|p| [p.x, p.y, p.z]));
        let w = m * v;
        for (i, zi) in z.iter_mut().enumerate() {
            *zi = Vec3::new(w[3 * i], w[3 * i + 1], w[3 * i + 2]);
        }
    }

    fn contact(
        nodes: &[(u32, Real)],
        normal: Vec3,
        x: &[Vec3],
        tool_velocity: Vec3,
    ) -> ContactPoint {
        let mut c = ContactPoint::empty();
        for &(j, w) in nodes {
            assert!(c.push_node(j, w));
        }
        c.normal = normal.normalize();
        c.depth = 2e-4;
        c.point = c.gather(x);
        c.tool_point = c.point + c.normal * 8e-4;
        c.tool_velocity = tool_velocity;
        c.key = 1;
        c
    }

    fn scene(friction: Real) -> (ContactSet, Vec<Vec3>) {
        let n = 8;
        let x: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new(i as Real * 1e-3, 0.0, 0.0))
            .collect();
        let mut set = ContactSet::new(PenaltyLaw {
            stiffness: 2000.0,
            damping: 0.05,
            friction,
        });
        // Two contacts sharing node 2, one sliding across the other's normal.
        set.push(contact(
            &[(1, 0.3), (2, 0.7)],
            Vec3::new(0.2, 0.1, 1.0),
            &x,
            Vec3::new(0.01, 0.0, 0.0),
        ));
        set.push(contact(
            &[(2, 0.2), (3, 0.5), (5, 0.3)],
            Vec3::new(-1.0, 0.4, 0.3),
            &x,
            Vec3::new(0.0, 0.0, 0.02),
        ));
        let v = vec![Vec3::zeros(); n];
        set.evaluate(&x, &v);
        (set, x)
    }

    #[test]
    fn the_update_inverts_the_matrix_with_every_contact_direction_in_it() {
        let (a, inv) = chain(8);
        let (set, _) = scene(0.2);
        let mut free = vec![Vec3::repeat(1.0); 8];
        free[5] = Vec3::new(1.0, 0.0, 1.0);
        let touchable: Vec<usize> = (0..8).collect();
        let mut cache = NodeCompliance::new(8, &touchable);
        let mut up = ExactContactUpdate::new();
        let h = 1e-3;
        assert!(up.setup(&set, &free, h, &mut cache, 0, |r, z| apply(&inv, r, z)));
        // Normal and two tangents per contact (both slide: friction acts).
        assert_eq!(up.rank(), 6);
        let r: Vec<Vec3> = (0..8)
            .map(|i| Vec3::new(1.0 + i as Real, -0.5 * i as Real, 0.25).component_mul(&free[i]))
            .collect();
        let mut z = vec![Vec3::zeros(); 8];
        apply(&inv, &r, &mut z);
        up.correct(&cache, &mut z);
        let mut az = vec![Vec3::zeros(); 8];
        apply(&a, &z, &mut az);
        set.mul_add(&free, h, &z, &mut az);
        // Round-off of a dense inverse of condition ~10: 1e-10 relative.
        let scale = r.iter().map(|v| v.norm()).fold(0.0, Real::max);
        for (i, (p, q)) in az.iter().zip(&r).enumerate() {
            assert!((p - q).norm() <= 1e-10 * scale, "node {i}: {p} vs {q}");
        }
    }

    #[test]
    fn without_friction_the_felt_stiffness_is_the_fresh_per_contact_updates() {
        // The per-contact update with columns solved this step is exact
        // for normal-only contacts; the two must agree to round-off.
        let (_, inv) = chain(8);
        let (set, _) = scene(0.0);
        let free = vec![Vec3::repeat(1.0); 8];
        let touchable: Vec<usize> = (0..8).collect();
        let mut cache = NodeCompliance::new(8, &touchable);
        let mut up = ExactContactUpdate::new();
        let h = 1e-3;
        assert!(up.setup(&set, &free, h, &mut cache, 0, |r, z| apply(&inv, r, z)));
        assert_eq!(up.rank(), 2);
        let mut lr = LowRankUpdate::new(8);
        lr.setup(&set, &free, h, 0, |r, z| apply(&inv, r, z));
        let (ke, kl) = (up.felt_stiffness(&set, h), lr.felt_stiffness(&set, h));
        assert!((ke - kl).norm() <= 1e-9 * kl.norm(), "{ke} vs {kl}");
        // Softer than the rigid wall's Σ k n nᵀ, and not zero.
        let rigid = set.rigid_stiffness();
        assert!((-ke).trace() < rigid.trace() && (-ke).trace() > 0.1 * rigid.trace());
    }

    #[test]
    fn contacts_past_the_cache_or_the_update_are_refused_not_half_done() {
        let (_, inv) = chain(8);
        let (set, _) = scene(0.2);
        let free = vec![Vec3::repeat(1.0); 8];
        // Room for two nodes; the contacts touch five.
        let touchable: Vec<usize> = (0..8).collect();
        let mut cache = NodeCompliance::with_budget(8, &touchable, 2 * 3 * 8 * 3 * 8);
        let mut up = ExactContactUpdate::new();
        assert!(!up.setup(&set, &free, 1e-3, &mut cache, 0, |r, z| apply(&inv, r, z)));
        assert!(!up.is_set() && up.rank() == 0);
        let mut z = vec![Vec3::new(1.0, 2.0, 3.0); 8];
        up.correct(&cache, &mut z);
        assert!(z.iter().all(|v| *v == Vec3::new(1.0, 2.0, 3.0)));
    }
}
