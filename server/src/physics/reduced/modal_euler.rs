//! `ModalEuler`: the implicit Euler step of a fine linear model restricted
//! to its Ritz basis ([`super::ritz`]) — the Galerkin projection of the
//! same step the fine model would take, so that as the basis grows its
//! answer becomes the fine model's at the same `dt`. The scene's coarse
//! mesh only shows it: its nodes are points of the fine mesh, moved by
//! the basis interpolated there (`Ψ = P Φ`), and the tool's contacts and
//! a console's forces act on them and reach the fine model through `Ψᵀ`.
//!
//! In modal coordinates `q` (`u_fine = Φ q`) with `Φᵀ M Φ = I`,
//! `Φᵀ K Φ = Λ` and Rayleigh damping `α M + β K`, the step's matrix is
//! diagonal, `aᵢ = 1 + h α + (h β + h²) λᵢ`, and a free step costs
//! `O(r)` plus `x = X + Ψ q` on the coarse nodes. Contacts add
//! `Σ_c (J_c Ψ)ᵀ S_c (J_c Ψ)` (the same penalty blocks `S_c` as the full
//! step, [`ContactSet::block`]): a dense `r × r` system, factored each
//! step in contact (r ≈ 50: a few µs).

use crate::physics::contact::ContactSet;
use crate::physics::integrate::StepReport;
use crate::physics::linalg::dense;
use crate::physics::system::{MechanicalSystem, State};
use crate::{Mat3, Real, Vec3};

/// What the online model needs, computed offline from the fine model
/// (and what the on-disk cache holds).
#[derive(Debug, Clone, PartialEq)]
pub struct ModalModel {
    /// `λᵢ = ωᵢ²` (1/s²).
    pub eigenvalues: Vec<Real>,
    /// `Ψ` on the coarse nodes: `3 n_c × r`, column-major, fixed
    /// components zero.
    pub coarse: Vec<Real>,
    /// `Φᵀ f` of the scene's loads on the fine model (constant: dead
    /// loads at rest).
    pub load: Vec<Real>,
    /// Vibration modes and static corrections in the basis.
    pub modes: usize,
    pub corrections: usize,
    /// Nodes of the fine model it came from.
    pub fine_nodes: usize,
}

impl ModalModel {
    pub fn rank(&self) -> usize {
        self.eigenvalues.len()
    }
    pub fn coarse_nodes(&self) -> usize {
        self.coarse.len() / (3 * self.rank().max(1))
    }
    /// Column `j` of `Ψ`.
    fn column(&self, j: usize) -> &[Real] {
        let n3 = 3 * self.coarse_nodes();
        &self.coarse[j * n3..(j + 1) * n3]
    }
}

pub struct ModalEuler {
    model: ModalModel,
    h: Real,
    rest: Vec<Vec3>,
    q: Vec<Real>,
    qd: Vec<Real>,
    q_start: Vec<Real>,
    qd_start: Vec<Real>,
    /// The coarse state this integrator last wrote, and the one it
    /// started its last step from: anything else in the state (a reset,
    /// an edit) is projected back onto the basis.
    x_out: Vec<Vec3>,
    v_out: Vec<Vec3>,
    x_start: Vec<Vec3>,
    v_start: Vec<Vec3>,
    /// Cholesky factor of `ΨᵀΨ` for that projection.
    gram: Vec<Real>,
    f: Vec<Vec3>,
    g: Vec<Real>,
    b: Vec<Real>,
    /// The step's dense matrix in contact and its factor.
    a: Vec<Real>,
    /// `J_c Ψ` per contact, `3 × r` row-major (up to `MAX_CONTACTS`).
    jpsi: Vec<Real>,
    /// `(J_c Ψ)ᵀ n_c` per contact, and a solve's scratch.
    u: Vec<Real>,
    t: Vec<Real>,
    /// `Σ n_a n_bᵀ u_aᵀ A⁻¹ u_b` of the last step in contact.
    relief: Mat3,
    factored: bool,
}

impl ModalEuler {
    /// An integrator of `model` on a coarse mesh at rest positions `rest`.
    pub fn new(model: ModalModel, rest: &[Vec3], h: Real) -> Result<Self, String> {
        let r = model.rank();
        let n = rest.len();
        if model.coarse.len() != 3 * n * r || model.load.len() != r || r == 0 {
            return Err(format!(
                "reduced model of rank {r} for {} coarse values does not fit a mesh of {n} nodes",
                model.coarse.len()
            ));
        }
        let mut gram = vec![0.0; r * r];
        for i in 0..r {
            for j in 0..=i {
                let d: Real = model
                    .column(i)
                    .iter()
                    .zip(model.column(j))
                    .map(|(a, b)| a * b)
                    .sum();
                gram[i * r + j] = d;
                gram[j * r + i] = d;
            }
        }
        if !dense::cholesky(&mut gram, r, r) {
            return Err("the reduced basis is degenerate on the coarse nodes (two modes look alike there): use fewer modes or a finer display mesh".into());
        }
        let most = crate::physics::contact::MAX_CONTACTS;
        Ok(ModalEuler {
            h,
            rest: rest.to_vec(),
            q: vec![0.0; r],
            qd: vec![0.0; r],
            q_start: vec![0.0; r],
            qd_start: vec![0.0; r],
            x_out: rest.to_vec(),
            v_out: vec![Vec3::zeros(); n],
            x_start: rest.to_vec(),
            v_start: vec![Vec3::zeros(); n],
            gram,
            f: vec![Vec3::zeros(); n],
            g: vec![0.0; r],
            b: vec![0.0; r],
            a: vec![0.0; r * r],
            jpsi: vec![0.0; 3 * r * most],
            u: vec![0.0; r * most],
            t: vec![0.0; r],
            relief: Mat3::zeros(),
            factored: false,
            model,
        })
    }

    pub fn model(&self) -> &ModalModel {
        &self.model
    }

    /// `½ qᵀ Λ q`: the fine model's elastic energy in the basis (J).
    pub fn elastic_energy(&self) -> Real {
        0.5 * self
            .q
            .iter()
            .zip(&self.model.eigenvalues)
            .map(|(q, l)| l * q * q)
            .sum::<Real>()
    }

    pub fn step_size(&self) -> Real {
        self.h
    }

    pub fn set_step_size(&mut self, h: Real) {
        self.h = h;
    }

    /// After a rejected step: back to the modal state it started from.
    pub fn discard_step(&mut self) {
        self.q.copy_from_slice(&self.q_start);
        self.qd.copy_from_slice(&self.qd_start);
        self.x_out.copy_from_slice(&self.x_start);
        self.v_out.copy_from_slice(&self.v_start);
        self.factored = false;
    }

    /// Modal coordinates of a state this integrator did not write: the
    /// least-squares fit `(ΨᵀΨ)⁻¹ Ψᵀ u` (exact for a state in the basis'
    /// span, as a reset to rest is).
    fn sync(&mut self, state: &State) {
        if state.x == self.x_out && state.v == self.v_out {
            return;
        }
        let r = self.model.rank();
        let (q, qd) = (&mut self.q, &mut self.qd);
        for j in 0..r {
            let c = self.model.column(j);
            let (mut a, mut b) = (0.0, 0.0);
            for i in 0..self.rest.len() {
                let u = state.x[i] - self.rest[i];
                for k in 0..3 {
                    a += c[3 * i + k] * u[k];
                    b += c[3 * i + k] * state.v[i][k];
                }
            }
            q[j] = a;
            qd[j] = b;
        }
        dense::solve(&self.gram, r, r, q, 1);
        dense::solve(&self.gram, r, r, qd, 1);
    }

    /// `out ← Ψᵀ f` (node forces to generalised forces).
    fn project(&self, f: &[Vec3], out: &mut [Real]) {
        for (j, o) in out.iter_mut().enumerate() {
            let c = self.model.column(j);
            *o = f
                .iter()
                .enumerate()
                .map(|(i, fi)| c[3 * i] * fi.x + c[3 * i + 1] * fi.y + c[3 * i + 2] * fi.z)
                .sum();
        }
    }

    /// Contact `k`'s `J Ψ` (3 × r, row-major) into `out`.
    fn contact_rows(&self, contacts: &ContactSet, k: usize, out: &mut [Real]) {
        let r = self.model.rank();
        out[..3 * r].fill(0.0);
        let c = &contacts.contacts()[k];
        for e in 0..c.count {
            let (node, w) = (c.nodes[e] as usize, c.weights[e]);
            for j in 0..r {
                let col = self.model.column(j);
                for a in 0..3 {
                    out[a * r + j] += w * col[3 * node + a];
                }
            }
        }
    }

    /// One step of the coarse state (see the module's documentation).
    pub fn step(
        &mut self,
        sys: &MechanicalSystem,
        state: &mut State,
        mut contacts: Option<&mut ContactSet>,
    ) -> StepReport {
        let (h, alpha, beta) = (self.h, sys.rayleigh_mass, sys.rayleigh_stiffness);
        let r = self.model.rank();
        self.sync(state);
        self.q_start.copy_from_slice(&self.q);
        self.qd_start.copy_from_slice(&self.qd);
        self.x_start.copy_from_slice(&state.x);
        self.v_start.copy_from_slice(&state.v);
        // Forces on the coarse nodes: a console's, and the contacts' at
        // the start of the step.
        self.f.copy_from_slice(&sys.applied);
        if let Some(c) = contacts.as_deref_mut() {
            c.add_forces(&state.x, &state.v, &mut self.f);
        }
        let mut g = std::mem::take(&mut self.g);
        self.project(&self.f, &mut g);
        let mut b = std::mem::take(&mut self.b);
        for j in 0..r {
            let l = self.model.eigenvalues[j];
            b[j] = h
                * (self.model.load[j] + g[j]
                    - l * self.q[j]
                    - alpha * self.qd[j]
                    - (beta + h) * l * self.qd[j]);
        }
        let in_contact = contacts.as_deref().is_some_and(|c| !c.is_empty());
        let mut report = StepReport {
            positive_definite: true,
            ..Default::default()
        };
        if let (true, Some(c)) = (in_contact, contacts.as_deref()) {
            // −h² K_c v₀, as the full step.
            self.f.fill(Vec3::zeros());
            c.stiffness_mul_add(&state.v, &mut self.f);
            self.project(&self.f, &mut g);
            for j in 0..r {
                b[j] -= h * h * g[j];
            }
            self.assemble_contact(c, h, alpha, beta);
            self.factored = dense::cholesky(&mut self.a, r, r);
            report.positive_definite = self.factored;
            if self.factored {
                dense::solve(&self.a, r, r, &mut b, 1);
                self.relief = self.normal_compliance(c);
            } else {
                b.fill(Real::NAN);
            }
        } else {
            self.factored = false;
            for j in 0..r {
                let l = self.model.eigenvalues[j];
                b[j] /= 1.0 + h * alpha + (h * beta + h * h) * l;
            }
        }
        for j in 0..r {
            self.qd[j] += b[j];
            self.q[j] += h * self.qd[j];
        }
        self.g = g;
        self.b = b;
        self.write(state);
        report.worst_residual = if self.q.iter().all(|v| v.is_finite()) {
            0.0
        } else {
            Real::INFINITY
        };
        if let Some(c) = contacts {
            c.evaluate(&state.x, &state.v);
        }
        report
    }

    /// `A = diag(aᵢ) + Σ_c (J_c Ψ)ᵀ S_c (J_c Ψ)` into `self.a`.
    fn assemble_contact(&mut self, contacts: &ContactSet, h: Real, alpha: Real, beta: Real) {
        let r = self.model.rank();
        self.a.fill(0.0);
        for j in 0..r {
            let l = self.model.eigenvalues[j];
            self.a[j * r + j] = 1.0 + h * alpha + (h * beta + h * h) * l;
        }
        let mut rows = std::mem::take(&mut self.jpsi);
        for k in 0..contacts.len() {
            let block = &mut rows[3 * r * k..3 * r * (k + 1)];
            self.contact_rows(contacts, k, block);
            let s = contacts.block(k, h);
            for i in 0..r {
                let si = s * Vec3::new(block[i], block[r + i], block[2 * r + i]);
                for j in 0..r {
                    self.a[i * r + j] +=
                        si.x * block[j] + si.y * block[r + j] + si.z * block[2 * r + j];
                }
            }
        }
        self.jpsi = rows;
    }

    /// `Σ n_a n_bᵀ G_ab`, `G_ab = u_aᵀ A⁻¹ u_b`, `u_a = (J_a Ψ)ᵀ n_a`:
    /// the wall's normal compliance under the contacts as the reduced
    /// step sees it (with `A` factored).
    fn normal_compliance(&mut self, contacts: &ContactSet) -> Mat3 {
        let r = self.model.rank();
        let m = contacts.len();
        for a in 0..m {
            let n = contacts.contacts()[a].normal;
            let rows = &self.jpsi[3 * r * a..3 * r * (a + 1)];
            for j in 0..r {
                self.u[a * r + j] = n.x * rows[j] + n.y * rows[r + j] + n.z * rows[2 * r + j];
            }
        }
        let mut relief = Mat3::zeros();
        for b in 0..m {
            self.t.copy_from_slice(&self.u[b * r..(b + 1) * r]);
            dense::solve(&self.a, r, r, &mut self.t, 1);
            for a in 0..m {
                let g: Real = self.u[a * r..(a + 1) * r]
                    .iter()
                    .zip(&self.t)
                    .map(|(x, y)| x * y)
                    .sum();
                relief +=
                    contacts.contacts()[a].normal * contacts.contacts()[b].normal.transpose() * g;
            }
        }
        relief
    }

    fn write(&mut self, state: &mut State) {
        let r = self.model.rank();
        state.x.copy_from_slice(&self.rest);
        state.v.fill(Vec3::zeros());
        for j in 0..r {
            let c = self.model.column(j);
            let (q, qd) = (self.q[j], self.qd[j]);
            for (i, (x, v)) in state.x.iter_mut().zip(state.v.iter_mut()).enumerate() {
                let p = Vec3::new(c[3 * i], c[3 * i + 1], c[3 * i + 2]);
                *x += p * q;
                *v += p * qd;
            }
        }
        self.x_out.copy_from_slice(&state.x);
        self.v_out.copy_from_slice(&state.v);
    }

    /// The 3×3 stiffness the tool felt over the last step in contact,
    /// `−(K_c − h² k² Σ n_a n_bᵀ G_ab)`: the rigid penalty relieved by the
    /// wall's compliance as the reduced step sees it (the formula of
    /// [`crate::physics::exact_contact`]).
    pub fn felt_stiffness(&self, contacts: &ContactSet) -> Mat3 {
        let kc = contacts.rigid_stiffness();
        if !self.factored || contacts.is_empty() {
            return -kc;
        }
        let (h, k) = (self.h, contacts.law.stiffness);
        let felt = kc - self.relief * (h * h * k * k);
        -(felt + felt.transpose()) * 0.5
    }
}
