//! `ModalEuler`: the implicit Euler step of a fine model restricted to its
//! Ritz basis ([`super::ritz`]) — the Galerkin projection of the same
//! step the fine model would take, so that as the basis grows its answer
//! becomes the fine model's at the same `dt`. For a fine StVK model the
//! internal force and tangent are the projected energy's
//! ([`super::stvk`]) and the step is the same Baraff–Witkin linearised
//! step as the full model's, its `r × r` matrix dense and factored every
//! step. The scene's coarse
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

use super::stvk::{ReducedStvk, StvkScratch};
use crate::physics::contact::{ContactPoint, ContactSet};
use crate::physics::integrate::StepReport;
use crate::physics::linalg::dense;
use crate::physics::system::{MechanicalSystem, State};
use crate::{Mat3, Real, Vec3};

/// The series compliance (× 1/k) of a contact the others' dent lifts
/// off: its penalty in series becomes a millionth of the law's.
const LIFTED_OFF: Real = 1e6;

/// What the online model needs, computed offline from the fine model
/// (and what the on-disk cache holds).
#[derive(Debug, Clone, PartialEq)]
pub struct ModalModel {
    /// `λᵢ = ωᵢ²` (1/s²).
    pub eigenvalues: Vec<Real>,
    /// `Ψ` on the coarse nodes: `3 n_c × r`, column-major, fixed
    /// components zero.
    pub coarse: Vec<Real>,
    /// `Φᵀ f_k` of each of the scene's loads on the fine model, load after
    /// load (`r` values each; dead loads at rest). A step takes
    /// `Σ_k s_k Φᵀ f_k`, `s_k` the load's scale now (its waveform's).
    pub load: Vec<Real>,
    /// Vibration modes, static corrections, modal derivatives and static
    /// snapshots of the fine non-linear model in the basis.
    pub modes: usize,
    pub corrections: usize,
    pub derivatives: usize,
    pub snapshots: usize,
    /// Nodes of the fine model it came from.
    pub fine_nodes: usize,
    /// The coarse nodes the tool can touch, and the fine model's residual
    /// compliance among them (`3 t × 3 t`, row-major, m/N): the dent a
    /// point force makes that the basis does not hold.
    pub touchable: Vec<u32>,
    pub residual: Vec<Real>,
    /// The fine model's StVK energy projected on the basis, when the
    /// fine model is St Venant–Kirchhoff (`fem-stvk`); none: linear.
    pub stvk: Option<ReducedStvk>,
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
    /// `Σ k_a k_b n_a n_bᵀ u_aᵀ A⁻¹ u_b` of the last step in contact.
    relief: Mat3,
    /// `I/k + C` among the contacts and their shares `λ` (scratch).
    cc: Vec<Real>,
    lam: Vec<Real>,
    /// The last step was solved with contacts (its `a` factored with
    /// their blocks): `relief` is theirs.
    factored: bool,
    /// The internal force `∇W(q)` and `∇²W(q)·q̇` of the step's start,
    /// the tangent `∇²W(q)` (`r × r`) and the projected StVK's scratch.
    internal: Vec<Real>,
    damped: Vec<Real>,
    tangent: Vec<Real>,
    scratch: StvkScratch,
    /// Coarse node → its index in `model.touchable` (`u32::MAX`: none).
    touch_index: Vec<u32>,
}

impl ModalEuler {
    /// An integrator of `model` on a coarse mesh at rest positions `rest`.
    pub fn new(model: ModalModel, rest: &[Vec3], h: Real) -> Result<Self, String> {
        let r = model.rank();
        let n = rest.len();
        let t3 = 3 * model.touchable.len();
        if model.coarse.len() != 3 * n * r
            || r == 0
            || !model.load.len().is_multiple_of(r)
            || model.residual.len() != t3 * t3
            || model.touchable.iter().any(|&j| j as usize >= n)
        {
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
        let mut touch_index = vec![u32::MAX; n];
        for (k, &j) in model.touchable.iter().enumerate() {
            touch_index[j as usize] = k as u32;
        }
        Ok(ModalEuler {
            touch_index,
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
            cc: vec![0.0; most * most],
            lam: vec![0.0; most],
            factored: false,
            internal: vec![0.0; r],
            damped: vec![0.0; r],
            tangent: vec![0.0; if model.stvk.is_some() { r * r } else { 0 }],
            scratch: StvkScratch::new(if model.stvk.is_some() { r } else { 0 }),
            model,
        })
    }

    pub fn model(&self) -> &ModalModel {
        &self.model
    }

    /// The fine model's elastic energy in the basis (J): `½ qᵀ Λ q`, and
    /// the projected StVK's higher-order part when there is one (a
    /// report's figure: it allocates its scratch).
    pub fn elastic_energy(&self) -> Real {
        let linear = 0.5
            * self
                .q
                .iter()
                .zip(&self.model.eigenvalues)
                .map(|(q, l)| l * q * q)
                .sum::<Real>();
        match &self.model.stvk {
            Some(w) => linear + w.energy_beyond_linear(&self.q, &mut StvkScratch::new(w.rank)),
            None => linear,
        }
    }

    pub fn step_size(&self) -> Real {
        self.h
    }

    pub fn set_step_size(&mut self, h: Real) {
        self.h = h;
    }

    /// Back to rest (a scene's reset): `q = q̇ = 0`, matching a state at
    /// the rest positions.
    pub fn reset(&mut self) {
        self.q.fill(0.0);
        self.qd.fill(0.0);
        self.x_out.copy_from_slice(&self.rest);
        self.v_out.fill(Vec3::zeros());
        self.factored = false;
    }

    /// After a rejected step: back to the modal state it started from.
    pub fn discard_step(&mut self) {
        self.q.copy_from_slice(&self.q_start);
        self.qd.copy_from_slice(&self.qd_start);
        self.x_out.copy_from_slice(&self.x_start);
        self.v_out.copy_from_slice(&self.v_start);
        self.factored = false;
    }

    /// Modal coordinates of the state the step starts from: those it
    /// wrote or started its last step from, else (an edit from outside)
    /// the least-squares fit `(ΨᵀΨ)⁻¹ Ψᵀ u`, exact for a state in the
    /// basis' span.
    fn sync(&mut self, state: &State) {
        if state.x == self.x_out && state.v == self.v_out {
            return;
        }
        if state.x == self.x_start && state.v == self.v_start {
            // Back at the last step's start (the step is solved again
            // with the contacts its end found): its modal state, exactly.
            self.q.copy_from_slice(&self.q_start);
            self.qd.copy_from_slice(&self.qd_start);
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
        if let Some(c) = contacts.as_deref_mut() {
            self.set_wall_compliance(c);
        }
        // Forces on the coarse nodes: a console's, and the contacts' at
        // the start of the step.
        self.f.copy_from_slice(&sys.applied);
        if let Some(c) = contacts.as_deref_mut() {
            c.add_forces(&state.x, &state.v, &mut self.f);
        }
        let mut g = std::mem::take(&mut self.g);
        self.project(&self.f, &mut g);
        self.internal_forces();
        let mut b = std::mem::take(&mut self.b);
        for j in 0..r {
            // The loads at their scales now (a load past the system's
            // scales is at its value).
            let load: Real = self
                .model
                .load
                .chunks_exact(r)
                .enumerate()
                .map(|(k, l)| sys.load_scale.get(k).copied().unwrap_or(1.0) * l[j])
                .sum();
            b[j] = h
                * (load + g[j]
                    - self.internal[j]
                    - alpha * self.qd[j]
                    - (beta + h) * self.damped[j]);
        }
        let in_contact = contacts.as_deref().is_some_and(|c| !c.is_empty());
        let nonlinear = self.model.stvk.is_some();
        let mut report = StepReport {
            positive_definite: true,
            ..Default::default()
        };
        let touching = contacts.as_deref().filter(|_| in_contact);
        if in_contact || nonlinear {
            if let Some(c) = touching {
                // −h² K_c v₀, as the full step.
                self.f.fill(Vec3::zeros());
                c.stiffness_mul_add(&state.v, &mut self.f);
                self.project(&self.f, &mut g);
                for j in 0..r {
                    b[j] -= h * h * g[j];
                }
            }
            self.assemble(touching, h, alpha, beta);
            let factored = dense::cholesky(&mut self.a, r, r);
            report.positive_definite = factored;
            // `relief` is the contacts' only when this step was solved
            // with them: a non-linear model factors out of contact too.
            self.factored = factored && touching.is_some();
            if factored {
                dense::solve(&self.a, r, r, &mut b, 1);
                if let Some(c) = touching {
                    self.relief = self.normal_compliance(c);
                }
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

    /// `n_aᵀ J_a R J_bᵀ n_b`: the dent along contact `a`'s normal that a
    /// unit normal force at contact `b` makes and the basis does not hold.
    fn residual_between(&self, contacts: &ContactSet, a: usize, b: usize) -> Real {
        let t3 = 3 * self.model.touchable.len();
        let (ca, cb) = (&contacts.contacts()[a], &contacts.contacts()[b]);
        let (na, nb) = (ca.normal, cb.normal);
        let mut sum = 0.0;
        for k in 0..ca.count {
            let tk = self.touch_index[ca.nodes[k] as usize];
            if tk == u32::MAX {
                continue;
            }
            for l in 0..cb.count {
                let tl = self.touch_index[cb.nodes[l] as usize];
                if tl == u32::MAX {
                    continue;
                }
                let (rk, rl) = (3 * tk as usize, 3 * tl as usize);
                let mut q = 0.0;
                for x in 0..3 {
                    for y in 0..3 {
                        q += na[x] * self.model.residual[(rk + x) * t3 + rl + y] * nb[y];
                    }
                }
                sum += ca.weights[k] * cb.weights[l] * q;
            }
        }
        sum
    }

    /// The dent along contact `c`'s normal under a unit force there that
    /// the basis does not hold: `Σ_k w_k C_kk − nᵀ JΨ Λ⁻¹ (JΨ)ᵀ n`, with
    /// `C_kk = nᵀ (R_kk + Ψ_k Λ⁻¹ Ψ_kᵀ) n` the fine model's whole
    /// compliance at touchable node `k` (exact there, for the point or
    /// the patch the residual was built for). So the compliance a contact
    /// meets, basis and dent together, is the fine model's interpolated
    /// from the nodes it spreads onto: it varies smoothly along the wall.
    /// Why not `nᵀ J R Jᵀ n`: `R_kk` is the dent of a load *at* node `k`;
    /// with the small `R_kl` between neighbours that product treats a
    /// contact between nodes as a load spread over them and misses most
    /// of its dent (up to `1 − Σ w_k²`, two thirds mid-face), and the
    /// basis read between nodes (`Σ w_k Ψ_k`) holds less than the nodes'
    /// mean (Jensen), which the second term gives back.
    pub fn dent_along(&self, c: &ContactPoint) -> Real {
        let t3 = 3 * self.model.touchable.len();
        let n = c.normal;
        let r = self.model.rank();
        let mut interpolated = 0.0;
        let mut spread = 0.0;
        for i in 0..r {
            let col = self.model.column(i);
            let mut g = 0.0;
            for k in 0..c.count {
                let j = 3 * c.nodes[k] as usize;
                let psi = n.x * col[j] + n.y * col[j + 1] + n.z * col[j + 2];
                g += c.weights[k] * psi;
                interpolated += c.weights[k] * psi * psi / self.model.eigenvalues[i];
            }
            spread += g * g / self.model.eigenvalues[i];
        }
        for k in 0..c.count {
            let t = self.touch_index[c.nodes[k] as usize];
            if t == u32::MAX {
                continue;
            }
            let m = 3 * t as usize;
            let mut q = 0.0;
            for x in 0..3 {
                for y in 0..3 {
                    q += n[x] * self.model.residual[(m + x) * t3 + m + y] * n[y];
                }
            }
            interpolated += c.weights[k] * q;
        }
        // A patch's residual is only nearly positive semi-definite: a
        // dent below zero would be a wall that pulls, so it is none.
        (interpolated - spread).max(0.0)
    }

    /// Each contact's residual compliance in series with the penalty,
    /// set before the step first evaluates the contacts. Contacts around
    /// one node share its dent: their normal forces at the step's start
    /// depths solve `(I/k + C) λ = d`, `C_ab` the residual between them
    /// ([`Self::residual_between`]), and each contact is given the series
    /// compliance `d_a/λ_a − 1/k` that reproduces its share. At rest this
    /// is the coupled answer exactly; within a step the shares are those
    /// of its start. A contact the others' dent lifts off (`λ_a ≤ 0`)
    /// gets no stiffness; one without depth (found at the step's end)
    /// keeps its own dent `C_aa`.
    fn set_wall_compliance(&mut self, contacts: &mut ContactSet) {
        let m = contacts.len();
        if m == 0 || self.model.touchable.is_empty() || !contacts.dent_in_series {
            return;
        }
        let k = contacts.law.stiffness;
        for a in 0..m {
            for b in 0..=a {
                self.cc[a * m + b] = if a == b {
                    self.dent_along(&contacts.contacts()[a]) + 1.0 / k
                } else {
                    self.residual_between(contacts, a, b)
                };
                self.cc[b * m + a] = self.cc[a * m + b];
            }
            self.lam[a] = contacts.contacts()[a].depth.max(0.0);
        }
        let solved = dense::cholesky(&mut self.cc[..m * m], m, m);
        if solved {
            dense::solve(&self.cc[..m * m], m, m, &mut self.lam[..m], 1);
        }
        for a in 0..m {
            let d = contacts.contacts()[a].depth;
            let compliance = if !solved || d <= 0.0 {
                self.dent_along(&contacts.contacts()[a])
            } else if self.lam[a] <= 0.0 {
                LIFTED_OFF / k
            } else {
                (d / self.lam[a] - 1.0 / k).max(0.0)
            };
            contacts.set_wall_compliance(a, compliance);
        }
    }

    /// The generalised internal force at the step's start into
    /// `self.internal`, and the stiffness' product with `q̇` (its
    /// Rayleigh damping and the step's `h K v` term) into `self.damped`:
    /// `Λ q` and `Λ q̇` for a linear model, `∇W(q)` and `∇²W(q) q̇` (with
    /// the tangent into `self.tangent`) for the projected StVK.
    fn internal_forces(&mut self) {
        let r = self.model.rank();
        let lambda = &self.model.eigenvalues;
        match &self.model.stvk {
            Some(w) => {
                w.evaluate(
                    lambda,
                    &self.q,
                    &mut self.internal,
                    &mut self.tangent,
                    &mut self.scratch,
                );
                for m in 0..r {
                    let row = &self.tangent[m * r..(m + 1) * r];
                    self.damped[m] = row.iter().zip(&self.qd).map(|(k, v)| k * v).sum();
                }
            }
            None => {
                for j in 0..r {
                    self.internal[j] = lambda[j] * self.q[j];
                    self.damped[j] = lambda[j] * self.qd[j];
                }
            }
        }
    }

    /// `A = (1 + hα) I + h (h + β) K + Σ_c (J_c Ψ)ᵀ S_c (J_c Ψ)` into
    /// `self.a`, `K` the tangent of the step's start (`Λ`, diagonal, for
    /// a linear model).
    fn assemble(&mut self, contacts: Option<&ContactSet>, h: Real, alpha: Real, beta: Real) {
        let r = self.model.rank();
        if self.model.stvk.is_some() {
            for (a, k) in self.a.iter_mut().zip(&self.tangent) {
                *a = (h * beta + h * h) * k;
            }
            for j in 0..r {
                self.a[j * r + j] += 1.0 + h * alpha;
            }
        } else {
            self.a.fill(0.0);
            for j in 0..r {
                let l = self.model.eigenvalues[j];
                self.a[j * r + j] = 1.0 + h * alpha + (h * beta + h * h) * l;
            }
        }
        let Some(contacts) = contacts else {
            return;
        };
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

    /// `Σ k_a k_b n_a n_bᵀ G_ab`, `G_ab = u_aᵀ A⁻¹ u_b`, `u_a = (J_a Ψ)ᵀ n_a`:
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
                let (ca, cb) = (&contacts.contacts()[a], &contacts.contacts()[b]);
                let kk = contacts.stiffness_of(ca) * contacts.stiffness_of(cb);
                relief += ca.normal * cb.normal.transpose() * (g * kk);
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
    /// `−(K_c − h² Σ k_a k_b n_a n_bᵀ G_ab)`: the rigid penalty relieved by the
    /// wall's compliance as the reduced step sees it (the formula of
    /// [`crate::physics::exact_contact`]).
    pub fn felt_stiffness(&self, contacts: &ContactSet) -> Mat3 {
        let kc = contacts.rigid_stiffness();
        if !self.factored || contacts.is_empty() {
            return -kc;
        }
        let felt = kc - self.relief * (self.h * self.h);
        -(felt + felt.transpose()) * 0.5
    }
}
