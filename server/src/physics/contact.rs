//! Penalty contact response: the active contacts of one step between the
//! rigid tool and the vessel surface, each a point on the surface written
//! as a weighted sum of mechanical nodes (`q = Σ w_j x_j`, the barycentric
//! spread, through any collision-mesh mapping), with a unit normal `n`
//! pointing from the surface towards the tool and a depth `d > 0`.
//!
//! Per contact (physics.md, "Contact"): normal force magnitude
//! `λ = max(0, k d + c ḋ)` with `ḋ = n·(q̇ − v_tool)`, pushing the surface
//! along `−n`; optional regularised Coulomb friction
//! `f_t = −μ λ s / √(|s|² + ε²)` against the tangential slip `s`. The
//! implicit step sees the stiffness `k Jᵀ n nᵀ J`, the damping
//! `c Jᵀ n nᵀ J` and friction as a lagged viscosity `η Jᵀ (I − n nᵀ) J`
//! with `η = μ λ / √(|s|² + ε²)` — all symmetric positive semi-definite,
//! applied matrix-free so the mesh's sparsity pattern never changes.
//!
//! [`LowRankUpdate`] turns any preconditioner `P₀ ≈ A` into the exact
//! inverse of `P₀ + Σ s_c u_c u_cᵀ` for the deepest contacts' normal
//! directions `u_c = Jᵀ n` (Sherman–Morrison–Woodbury), so that with a
//! kept Cholesky factor the contact step still converges in one or two CG
//! iterations, and it gives the tool's felt stiffness at no extra solve.
//!
//! Storage is fixed at build time: a step with contacts allocates nothing.

use crate::{Mat3, Real, Vec3};

/// Most contacts one step keeps (the deepest, when there are more).
pub const MAX_CONTACTS: usize = 64;
/// Most mechanical nodes one contact point spreads onto: a collision
/// triangle whose three vertices each map into a different quadratic
/// tetrahedron reaches 3 × 10; a contact patch
/// ([`crate::collision::ContactPatch`]) one node per surface vertex in
/// its disc (~40 for a 1 mm patch on a 0.3 mm surface mesh).
pub const MAX_CONTACT_NODES: usize = 64;
/// Contacts whose normal directions enter the low-rank update.
pub const LOW_RANK_MAX: usize = 16;
/// Slip speed (m/s) below which friction is viscous rather than Coulomb:
/// the regularisation that keeps friction smooth and the step stable.
pub const FRICTION_SLIP_REGULARISATION: Real = 1e-3;

/// One active contact.
#[derive(Debug, Clone, Copy)]
pub struct ContactPoint {
    /// The contact point on the vessel surface at the step's start (m).
    pub point: Vec3,
    /// The nearest point of the tool's core (sphere centre or capsule
    /// axis point); the tool touches at `tool_point − radius · normal`.
    pub tool_point: Vec3,
    /// Unit normal from the surface towards the tool.
    pub normal: Vec3,
    /// Penetration depth (m), > 0.
    pub depth: Real,
    /// Velocity of the tool's material at the contact (m/s).
    pub tool_velocity: Vec3,
    pub nodes: [u32; MAX_CONTACT_NODES],
    pub weights: [Real; MAX_CONTACT_NODES],
    pub count: usize,
    /// Identifies the contact from one step to the next (the surface
    /// feature it lies on), so work done for it can be reused.
    pub key: u64,
    /// Found only at the end of the step (the wall ran into the tool
    /// within it), not touching at its start: its force follows the
    /// unclamped linear law `k d + c ḋ` so that the implicit step's
    /// linearisation about the start is exact, and the step is solved
    /// again without it if that force comes out pulling
    /// ([`ContactSet::drop_pulling`]).
    pub predicted: bool,
    /// The wall's compliance at the contact along its normal (m/N) that
    /// the model does not resolve itself, in series with the penalty: a
    /// reduced model's residual flexibility there. Zero for full models.
    pub wall_compliance: Real,
}

impl ContactPoint {
    pub fn empty() -> Self {
        ContactPoint {
            point: Vec3::zeros(),
            tool_point: Vec3::zeros(),
            normal: Vec3::z(),
            depth: 0.0,
            tool_velocity: Vec3::zeros(),
            nodes: [0; MAX_CONTACT_NODES],
            weights: [0.0; MAX_CONTACT_NODES],
            count: 0,
            key: u64::MAX,
            predicted: false,
            wall_compliance: 0.0,
        }
    }

    /// What a penalty `k` (stiffness or damping) becomes in series with
    /// the wall's compliance `c` here: `k / (1 + k c)`, `k` itself when
    /// `c = 0`.
    #[inline]
    fn in_series(&self, k: Real, stiffness: Real) -> Real {
        if self.wall_compliance == 0.0 {
            k
        } else {
            k / (1.0 + stiffness * self.wall_compliance)
        }
    }

    /// Adds weight `w` on node `j`, merging with an entry already there.
    /// Returns false when the point already spreads onto the most nodes.
    pub fn push_node(&mut self, j: u32, w: Real) -> bool {
        for k in 0..self.count {
            if self.nodes[k] == j {
                self.weights[k] += w;
                return true;
            }
        }
        if self.count == MAX_CONTACT_NODES {
            return false;
        }
        self.nodes[self.count] = j;
        self.weights[self.count] = w;
        self.count += 1;
        true
    }

    /// `J v`: the velocity (or position) of the surface point.
    #[inline]
    pub fn gather(&self, v: &[Vec3]) -> Vec3 {
        let mut s = Vec3::zeros();
        for k in 0..self.count {
            s += v[self.nodes[k] as usize] * self.weights[k];
        }
        s
    }

    /// `J v` with fixed components masked out (`free` as in
    /// [`crate::physics::constraint::FixedNodes::free`]).
    #[inline]
    fn gather_free(&self, free: &[Vec3], v: &[Vec3]) -> Vec3 {
        let mut s = Vec3::zeros();
        for k in 0..self.count {
            let j = self.nodes[k] as usize;
            s += v[j].component_mul(&free[j]) * self.weights[k];
        }
        s
    }

    /// `y ← y + Jᵀ g`, fixed components masked out.
    #[inline]
    fn scatter_free(&self, free: &[Vec3], g: Vec3, y: &mut [Vec3]) {
        for k in 0..self.count {
            let j = self.nodes[k] as usize;
            y[j] += g.component_mul(&free[j]) * self.weights[k];
        }
    }

    /// `y ← y + Jᵀ g`.
    #[inline]
    fn scatter(&self, g: Vec3, y: &mut [Vec3]) {
        for k in 0..self.count {
            y[self.nodes[k] as usize] += g * self.weights[k];
        }
    }
}

/// The penalty law of a tool, from the scene's `[tool]` table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PenaltyLaw {
    /// N/m.
    pub stiffness: Real,
    /// N·s/m.
    pub damping: Real,
    /// Coulomb coefficient (0: frictionless).
    pub friction: Real,
}

/// What the tool feels from the current contacts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolReaction {
    /// Force on the tool (N): minus the sum of the contact forces on the
    /// vessel.
    pub force: Vec3,
    /// Torque on the tool about its origin (N·m).
    pub torque: Vec3,
}

/// The step's active contacts and their linearisation.
pub struct ContactSet {
    pub law: PenaltyLaw,
    contacts: Vec<ContactPoint>,
    /// Normal force magnitude of each contact at the last force evaluation.
    lambda: Vec<Real>,
    /// Friction viscosity of each contact (lagged), N·s/m.
    eta: Vec<Real>,
    /// Contacts found beyond [`MAX_CONTACTS`] in the last detection.
    pub dropped: usize,
    /// Whether a reduced wall puts the dent its basis does not hold in
    /// series with the penalty ([`ContactPoint::wall_compliance`]). True
    /// for the rigid tool, whose contacts the wall's step finds itself;
    /// false for [`ContactSet::from_deformable`].
    pub dent_in_series: bool,
}

impl ContactSet {
    pub fn new(law: PenaltyLaw) -> Self {
        ContactSet {
            law,
            contacts: Vec::with_capacity(MAX_CONTACTS),
            lambda: vec![0.0; MAX_CONTACTS],
            eta: vec![0.0; MAX_CONTACTS],
            dropped: 0,
            dent_in_series: true,
        }
    }

    /// The contacts of a body that stepped against the wall's surface as
    /// the wall's model holds it (an instrument's nodes), each at the
    /// depth whose penalty is the force the body met. The wall must take
    /// back that same force: a series dent would hand it a fraction of it
    /// (a tenth on the reduced carotid) for a dent the body never saw, so
    /// the two would not be action and reaction, and the exchange grew
    /// into a 50 Hz oscillation of the wall that the guard refused.
    pub fn from_deformable(law: PenaltyLaw) -> Self {
        ContactSet {
            dent_in_series: false,
            ..ContactSet::new(law)
        }
    }

    pub fn is_empty(&self) -> bool {
        self.contacts.is_empty()
    }

    pub fn len(&self) -> usize {
        self.contacts.len()
    }

    pub fn contacts(&self) -> &[ContactPoint] {
        &self.contacts
    }

    pub fn clear(&mut self) {
        self.contacts.clear();
        self.dropped = 0;
    }

    /// Adds a contact; past [`MAX_CONTACTS`] the shallowest one is
    /// replaced (and counted in `dropped`). Never allocates.
    pub fn push(&mut self, c: ContactPoint) {
        if self.contacts.len() < MAX_CONTACTS {
            self.contacts.push(c);
            return;
        }
        self.dropped += 1;
        let (k, shallowest) = self
            .contacts
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.depth.total_cmp(&b.1.depth))
            .map(|(k, c)| (k, c.depth))
            .expect("full");
        if c.depth > shallowest {
            self.contacts[k] = c;
        }
    }

    /// Removes contact `k` (the last takes its place).
    pub fn swap_remove(&mut self, k: usize) {
        self.contacts.swap_remove(k);
    }

    /// The active-set test after a solve with predicted contacts (their
    /// forces last evaluated at the step's end): removes those whose force
    /// came out pulling — the wall did not reach the tool there — and
    /// returns whether any was removed (the step must be solved again).
    pub fn drop_pulling(&mut self) -> bool {
        let before = self.contacts.len();
        let mut k = 0;
        while k < self.contacts.len() {
            if self.contacts[k].predicted && self.lambda[k] < 0.0 {
                let last = self.contacts.len() - 1;
                self.contacts.swap_remove(k);
                self.lambda.swap(k, last);
                self.eta.swap(k, last);
            } else {
                k += 1;
            }
        }
        let dropped = self.contacts.len() < before;
        if dropped {
            self.sort_by_depth();
        }
        dropped
    }

    /// Marks contact `k` as predicted (or not).
    pub fn mark_predicted(&mut self, k: usize, predicted: bool) {
        self.contacts[k].predicted = predicted;
    }

    /// Gives every predicted contact the clamped law of the others (the
    /// conservative fall-back when the active set does not settle: a
    /// spring that only pushes, engaged from the step's start).
    pub fn clamp_predicted(&mut self) {
        for c in &mut self.contacts {
            c.predicted = false;
        }
    }

    /// Sorts the contacts deepest first (the low-rank update takes the
    /// first [`LOW_RANK_MAX`]). Allocation-free.
    pub fn sort_by_depth(&mut self) {
        self.contacts
            .sort_unstable_by(|a, b| b.depth.total_cmp(&a.depth));
    }

    /// Depth of contact `c` after the nodes moved from `x0` to `x`
    /// (linearised about the detection: the normal is kept).
    #[inline]
    fn depth_at(c: &ContactPoint, x: &[Vec3]) -> Real {
        c.depth + c.normal.dot(&(c.gather(x) - c.point))
    }

    /// Depth of contact `i` at positions `x` (linearised about detection).
    pub fn depth_now(&self, i: usize, x: &[Vec3]) -> Real {
        Self::depth_at(&self.contacts[i], x)
    }

    /// Contact `i`'s penetration into the wall as it is at positions `x`:
    /// its depth, less the dent a reduced model holds only as a series
    /// compliance (`d k_eff / k`, the penalty spring's own compression;
    /// the depth itself for full models).
    pub fn penetration_now(&self, i: usize, x: &[Vec3]) -> Real {
        let c = &self.contacts[i];
        let d = Self::depth_at(c, x);
        if c.wall_compliance == 0.0 {
            d
        } else {
            d * self.stiffness_of(c) / self.law.stiffness
        }
    }

    /// The penalty energy `Σ ½ k d²` at positions `x` (linearised depths,
    /// clamped at zero but for predicted contacts; for tests).
    pub fn energy(&self, x: &[Vec3]) -> Real {
        self.contacts
            .iter()
            .map(|c| {
                let d = Self::depth_at(c, x);
                let d = if c.predicted { d } else { d.max(0.0) };
                0.5 * self.stiffness_of(c) * d * d
            })
            .sum()
    }

    /// Evaluates each contact's normal force and friction viscosity at
    /// positions `x`, velocities `v` (kept for the implicit matrix and
    /// the tool's reaction).
    pub fn evaluate(&mut self, x: &[Vec3], v: &[Vec3]) {
        let mu = self.law.friction;
        for (i, c) in self.contacts.iter().enumerate() {
            let (k, cd) = (self.stiffness_of(c), self.damping_of(c));
            let d = Self::depth_at(c, x);
            let rel = c.gather(v) - c.tool_velocity;
            let ddot = c.normal.dot(&rel);
            let lambda = if c.predicted {
                // Negative (pulling) at the step's start, where the wall
                // has not reached the tool yet: the solve then sees the
                // force `k d₁ + c ḋ₁` of the end of the step, not a spring
                // anchored at the start.
                k * d + cd * ddot
            } else if d > 0.0 {
                (k * d + cd * ddot).max(0.0)
            } else {
                0.0
            };
            let mut eta = 0.0;
            if mu > 0.0 && lambda > 0.0 {
                let slip = rel - c.normal * ddot;
                eta = mu * lambda
                    / (slip.norm_squared()
                        + FRICTION_SLIP_REGULARISATION * FRICTION_SLIP_REGULARISATION)
                        .sqrt();
            }
            self.lambda[i] = lambda;
            self.eta[i] = eta;
        }
    }

    /// Evaluates the contacts at `x`, `v` (see [`ContactSet::evaluate`])
    /// and adds their forces on the vessel to `f`.
    pub fn add_forces(&mut self, x: &[Vec3], v: &[Vec3], f: &mut [Vec3]) {
        self.evaluate(x, v);
        self.add_evaluated_forces(v, f);
    }

    /// Adds the forces on the vessel of the normal forces and friction
    /// last evaluated, slip at velocities `v` (a step's, read after it).
    pub fn add_evaluated_forces(&self, v: &[Vec3], f: &mut [Vec3]) {
        for (i, c) in self.contacts.iter().enumerate() {
            let rel = c.gather(v) - c.tool_velocity;
            let slip = rel - c.normal * c.normal.dot(&rel);
            let g = -c.normal * self.lambda[i] - slip * self.eta[i];
            c.scatter(g, f);
        }
    }

    /// The force and torque on the tool for the normal forces and friction
    /// last evaluated by [`ContactSet::add_forces`], slip at velocities `v`; torque about
    /// `origin`.
    pub fn reaction(&self, v: &[Vec3], origin: Vec3, tool_radius: Real) -> ToolReaction {
        let mut force = Vec3::zeros();
        let mut torque = Vec3::zeros();
        for (i, c) in self.contacts.iter().enumerate() {
            let rel = c.gather(v) - c.tool_velocity;
            let slip = rel - c.normal * c.normal.dot(&rel);
            // Minus the force on the vessel: λ n + η s.
            let fc = c.normal * self.lambda[i] + slip * self.eta[i];
            let at = c.tool_point - c.normal * tool_radius;
            force += fc;
            torque += (at - origin).cross(&fc);
        }
        ToolReaction { force, torque }
    }

    /// `Σ k n nᵀ`: the contacts' stiffness against the tool if the wall
    /// were rigid (the felt stiffness is minus this, less what the wall's
    /// give relieves).
    pub fn rigid_stiffness(&self) -> Mat3 {
        self.contacts
            .iter()
            .map(|c| c.normal * c.normal.transpose() * self.stiffness_of(c))
            .sum()
    }

    /// Contact `c`'s penalty stiffness (N/m): the law's, in series with
    /// the wall's compliance the model does not resolve.
    #[inline]
    pub fn stiffness_of(&self, c: &ContactPoint) -> Real {
        c.in_series(self.law.stiffness, self.law.stiffness)
    }

    /// Contact `c`'s penalty damping (N·s/m), scaled as its stiffness.
    #[inline]
    fn damping_of(&self, c: &ContactPoint) -> Real {
        c.in_series(self.law.damping, self.law.stiffness)
    }

    /// Sets contact `i`'s unresolved wall compliance (m/N, ≥ 0).
    pub fn set_wall_compliance(&mut self, i: usize, compliance: Real) {
        self.contacts[i].wall_compliance = compliance.max(0.0);
    }

    /// Normal force magnitude of contact `i` at the last evaluation.
    pub fn normal_force(&self, i: usize) -> Real {
        self.lambda[i]
    }

    /// The 3×3 block `S_c` contact `i` adds to the implicit matrix
    /// `A = … + Σ Jᵀ S_c J`, for a step `h`.
    #[inline]
    pub fn block(&self, i: usize, h: Real) -> Mat3 {
        let c = &self.contacts[i];
        let nn = c.normal * c.normal.transpose();
        let (s_n, s_t) = self.block_scales(i, h);
        nn * s_n + (Mat3::identity() - nn) * s_t
    }

    /// The scales of contact `i`'s block `S_c = s_n n nᵀ + s_t (I − n nᵀ)`:
    /// `s_n = h² k + h c` (damping while it pushes or is predicted),
    /// `s_t = h η` (friction's lagged viscosity).
    #[inline]
    pub fn block_scales(&self, i: usize, h: Real) -> (Real, Real) {
        let c = &self.contacts[i];
        let damping = if self.lambda[i] > 0.0 || c.predicted {
            self.damping_of(c)
        } else {
            0.0
        };
        (h * h * self.stiffness_of(c) + h * damping, h * self.eta[i])
    }

    /// `y ← y + Σ Jᵀ S_c J x`, fixed components projected out: the
    /// contacts' part of the implicit matrix-vector product.
    pub fn mul_add(&self, free: &[Vec3], h: Real, x: &[Vec3], y: &mut [Vec3]) {
        for (i, c) in self.contacts.iter().enumerate() {
            let s = self.block(i, h) * c.gather_free(free, x);
            c.scatter_free(free, s, y);
        }
    }

    /// `y ← y + K_c v` with `K_c = Σ k Jᵀ n nᵀ J` (the `h K v` term of the
    /// right-hand side).
    pub fn stiffness_mul_add(&self, v: &[Vec3], y: &mut [Vec3]) {
        for c in &self.contacts {
            let s = c.normal * (self.stiffness_of(c) * c.normal.dot(&c.gather(v)));
            c.scatter(s, y);
        }
    }

    /// The contacts' diagonal blocks `Σ w_j² S_c` per node (for a
    /// block-Jacobi preconditioner), added to `diag`.
    pub fn add_diagonal(&self, h: Real, diag: &mut [Mat3]) {
        for (i, c) in self.contacts.iter().enumerate() {
            let s = self.block(i, h);
            for k in 0..c.count {
                diag[c.nodes[k] as usize] += s * (c.weights[k] * c.weights[k]);
            }
        }
    }
}

/// A Sherman–Morrison–Woodbury update of a preconditioner by the normal
/// directions of the deepest contacts (see the module doc).
///
/// With `U = [u_1 … u_m]`, `u_c = Jᵀ n_c` (projected), `S = diag(s_c)`,
/// `s_c = h² k + h c`, and `Y = P₀⁻¹ U`:
/// `(P₀ + U S Uᵀ)⁻¹ r = P₀⁻¹ r − Y (S⁻¹ + Uᵀ Y)⁻¹ Yᵀ r`.
///
/// Each column of `Y` costs one application of `P₀` (a Cholesky solve), so
/// columns are kept from step to step for contacts that persist (same
/// surface feature, same `P₀`), and refreshed one per step once they are
/// [`LOW_RANK_REFRESH_STEPS`] old: a held or sliding tool costs about one
/// solve per step beyond the contact-free step. A column that drifted from
/// its contact only makes the preconditioner less exact, never the answer:
/// CG iterates on the exact operator.
///
/// The `m × m` capacitance matrix is factored by a dense Cholesky written
/// here because nalgebra's dynamic matrices would allocate in the step.
pub struct LowRankUpdate {
    m: usize,
    /// Column slots, each a node vector `P₀⁻¹ u` for the contact `keys[slot]`.
    y: Vec<Vec<Vec3>>,
    keys: [u64; LOW_RANK_MAX],
    /// The contact each slot was computed for: `y[b] = P₀⁻¹ u(slot[b])`
    /// exactly, so the update is the exact inverse of `P₀ + Σ s u uᵀ` over
    /// these (slightly dated) contacts — symmetric positive definite, as
    /// CG's preconditioner must be.
    slot: [ContactPoint; LOW_RANK_MAX],
    /// Steps since each slot was computed.
    age: [u32; LOW_RANK_MAX],
    /// The `P₀` generation the slots were computed with.
    generation: Option<u64>,
    /// Slot of each of the current contacts.
    col: [usize; LOW_RANK_MAX],
    /// Scratch: `u_c` as a node vector.
    u: Vec<Vec3>,
    /// `C₀ = Uᵀ Y` (row-major, LOW_RANK_MAX²).
    c0: Vec<Real>,
    /// Cholesky factor of `S⁻¹ + C₀` (lower, row-major).
    l: Vec<Real>,
    /// `s_c` per column.
    s: [Real; LOW_RANK_MAX],
    t: [Real; LOW_RANK_MAX],
    ok: bool,
    /// Columns computed in the last setup (for statistics and tests).
    pub computed: usize,
    /// `A⁻¹ u` per slot, solved to [`FELT_TOLERANCE`], for the felt
    /// stiffness when `P₀` is not a factor of `A` ([`Self::refine_felt`]);
    /// `exact_for[b]` is the key slot `b`'s column was solved for.
    exact: Vec<Vec<Vec3>>,
    exact_for: [u64; LOW_RANK_MAX],
    /// `Uᵀ A⁻¹ U` over the current contacts from those columns, and the
    /// Cholesky factor of `S⁻¹ +` it, when every contact has its column.
    g_exact: Vec<Real>,
    l_exact: Vec<Real>,
    exact_ok: bool,
}

/// Relative residual to which [`LowRankUpdate::refine_felt`] solves each
/// contact's column: the felt stiffness to ~1e-4 (a haptic loop's local
/// model needs per cent, not round-off), in a few V-cycles.
pub const FELT_TOLERANCE: Real = 1e-4;

/// A kept column is recomputed once it is this many steps old.
pub const LOW_RANK_REFRESH_STEPS: u32 = 8;

impl LowRankUpdate {
    pub fn new(n: usize) -> Self {
        LowRankUpdate {
            m: 0,
            y: (0..LOW_RANK_MAX).map(|_| vec![Vec3::zeros(); n]).collect(),
            keys: [u64::MAX; LOW_RANK_MAX],
            slot: [ContactPoint::empty(); LOW_RANK_MAX],
            age: [0; LOW_RANK_MAX],
            generation: None,
            col: [0; LOW_RANK_MAX],
            u: vec![Vec3::zeros(); n],
            c0: vec![0.0; LOW_RANK_MAX * LOW_RANK_MAX],
            l: vec![0.0; LOW_RANK_MAX * LOW_RANK_MAX],
            s: [0.0; LOW_RANK_MAX],
            t: [0.0; LOW_RANK_MAX],
            ok: false,
            computed: 0,
            exact: (0..LOW_RANK_MAX).map(|_| vec![Vec3::zeros(); n]).collect(),
            exact_for: [u64::MAX; LOW_RANK_MAX],
            g_exact: vec![0.0; LOW_RANK_MAX * LOW_RANK_MAX],
            l_exact: vec![0.0; LOW_RANK_MAX * LOW_RANK_MAX],
            exact_ok: false,
        }
    }

    /// Columns in use (0 when not set up or the update was refused).
    pub fn rank(&self) -> usize {
        if self.ok {
            self.m
        } else {
            0
        }
    }

    /// Builds the update for `contacts` (deepest first) against the base
    /// preconditioner `base` (`z ← P₀⁻¹ r`) of generation `generation`
    /// (a new generation discards every kept column).
    pub fn setup(
        &mut self,
        contacts: &ContactSet,
        free: &[Vec3],
        h: Real,
        generation: u64,
        mut base: impl FnMut(&[Vec3], &mut [Vec3]),
    ) {
        let m = contacts.len().min(LOW_RANK_MAX);
        self.m = m;
        self.ok = false;
        self.exact_ok = false;
        self.computed = 0;
        if self.generation != Some(generation) {
            self.keys = [u64::MAX; LOW_RANK_MAX];
            self.exact_for = [u64::MAX; LOW_RANK_MAX];
            self.generation = Some(generation);
        }
        for a in self.age.iter_mut() {
            *a = a.saturating_add(1);
        }
        if m == 0 {
            return;
        }
        // Match contacts to kept slots by key; unmatched ones take slots
        // no current contact needs.
        let mut used = [false; LOW_RANK_MAX];
        let mut fresh = [false; LOW_RANK_MAX];
        for a in 0..m {
            let key = contacts.contacts[a].key;
            let found =
                (0..LOW_RANK_MAX).find(|&b| !used[b] && key != u64::MAX && self.keys[b] == key);
            match found {
                Some(b) => {
                    used[b] = true;
                    self.col[a] = b;
                }
                None => fresh[a] = true,
            }
        }
        // The stalest matched column is refreshed (one per step).
        let stalest = (0..m)
            .filter(|&a| !fresh[a])
            .max_by_key(|&a| self.age[self.col[a]])
            .filter(|&a| self.age[self.col[a]] >= LOW_RANK_REFRESH_STEPS);
        if let Some(a) = stalest {
            fresh[a] = true;
            used[self.col[a]] = false;
        }
        for a in 0..m {
            if !fresh[a] {
                continue;
            }
            let b = (0..LOW_RANK_MAX)
                .filter(|&b| !used[b])
                .max_by_key(|&b| (self.keys[b] == u64::MAX, self.age[b]))
                .expect("more slots than contacts");
            used[b] = true;
            self.col[a] = b;
            let c = &contacts.contacts[a];
            self.u.fill(Vec3::zeros());
            c.scatter_free(free, c.normal, &mut self.u);
            base(&self.u, &mut self.y[b]);
            self.exact_for[b] = u64::MAX;
            self.keys[b] = c.key;
            self.slot[b] = *c;
            self.age[b] = 0;
            self.computed += 1;
        }
        let law = contacts.law;
        for a in 0..m {
            let damping = if contacts.lambda[a] > 0.0 {
                law.damping
            } else {
                0.0
            };
            self.s[a] = h * h * law.stiffness + h * damping;
        }
        capacitance(&self.slot, &self.col, m, free, &self.y, &mut self.c0);
        self.ok = factor_shifted(&self.c0, &self.s, m, &mut self.l);
    }

    /// Solves `A z = u` for every current contact's slot that lacks it
    /// (`solve(u, z)`, `z` holding the preconditioner's column as a
    /// starting guess, true when it converged), so that [`Self::felt_stiffness`] uses the vessel's
    /// true compliance rather than the preconditioner's. Call after
    /// [`Self::setup`] when `P₀` is not a factor of `A` (multigrid: one
    /// V-cycle's compliance is ~10 % stiffer than the wall's).
    pub fn refine_felt(
        &mut self,
        free: &[Vec3],
        mut solve: impl FnMut(&[Vec3], &mut [Vec3]) -> bool,
    ) {
        let m = self.m;
        if !self.ok {
            return;
        }
        for a in 0..m {
            let b = self.col[a];
            let key = self.keys[b];
            if self.exact_for[b] == key && key != u64::MAX {
                continue;
            }
            let c = &self.slot[b];
            self.u.fill(Vec3::zeros());
            c.scatter_free(free, c.normal, &mut self.u);
            self.exact[b].copy_from_slice(&self.y[b]);
            if !solve(&self.u, &mut self.exact[b]) {
                // Not converged: the felt stiffness keeps P₀'s compliance
                // this step, and the column is solved again next time.
                self.exact_for[b] = u64::MAX;
                return;
            }
            self.exact_for[b] = key;
        }
        capacitance(
            &self.slot,
            &self.col,
            m,
            free,
            &self.exact,
            &mut self.g_exact,
        );
        self.exact_ok = factor_shifted(&self.g_exact, &self.s, m, &mut self.l_exact);
    }

    /// `z ← (P₀ + U S Uᵀ)⁻¹ r`, given `z = P₀⁻¹ r` already.
    pub fn correct(&mut self, free: &[Vec3], z: &mut [Vec3]) {
        if !self.ok {
            return;
        }
        let m = self.m;
        // t = Yᵀ r = Uᵀ P₀⁻¹ r = Uᵀ z.
        for a in 0..m {
            let c = &self.slot[self.col[a]];
            self.t[a] = c.normal.dot(&c.gather_free(free, z));
        }
        dense_solve(&self.l, m, &mut self.t);
        for a in 0..m {
            let ta = self.t[a];
            if ta != 0.0 {
                for (zi, yi) in z.iter_mut().zip(&self.y[self.col[a]]) {
                    *zi -= yi * ta;
                }
            }
        }
    }

    /// The 3×3 stiffness `∂F_tool/∂x_tool` the tool feels over one step:
    /// `−(Σ k n nᵀ − h² Σ k² G_ab n_a n_bᵀ)` with `G = Uᵀ A⁻¹ U`, the
    /// compliance of the contact normals through the vessel (exact when
    /// `P₀ = A`, or to [`FELT_TOLERANCE`] after [`Self::refine_felt`] —
    /// of the matrix of its generation, for a non-linear model the last
    /// refreshed tangent, as with a frozen factor). Contacts beyond the update count as
    /// against a rigid wall.
    pub fn felt_stiffness(&self, contacts: &ContactSet, h: Real) -> Mat3 {
        // The law's own stiffness: the full models' contacts carry no series
        // compliance (only the reduced step sets one, and it has its own
        // felt stiffness, `ModalEuler::felt_stiffness`).
        let k = contacts.law.stiffness;
        let kc = contacts.rigid_stiffness();
        if !self.ok {
            return -kc;
        }
        let m = self.m;
        // The compliance: the refined columns' when made, else P₀'s.
        let (c0, l) = if self.exact_ok {
            (&self.g_exact, &self.l_exact)
        } else {
            (&self.c0, &self.l)
        };
        // G = C₀ − C₀ (S⁻¹ + C₀)⁻¹ C₀, column by column.
        let mut col = [0.0; LOW_RANK_MAX];
        let mut relief = Mat3::zeros();
        for b in 0..m {
            for a in 0..m {
                col[a] = c0[a * LOW_RANK_MAX + b];
            }
            dense_solve(l, m, &mut col);
            for a in 0..m {
                let mut g = c0[a * LOW_RANK_MAX + b];
                for e in 0..m {
                    g -= c0[a * LOW_RANK_MAX + e] * col[e];
                }
                relief +=
                    self.slot[self.col[a]].normal * self.slot[self.col[b]].normal.transpose() * g;
            }
        }
        let felt = kc - relief * (h * h * k * k);
        // Symmetric by construction up to round-off.
        -(felt + felt.transpose()) * 0.5
    }
}

/// `out ← Uᵀ Y` over the first `m` contacts (`u_a` the normal of the
/// contact in slot `col[a]`, `Y` the node vectors `columns[col[b]]`),
/// symmetrised (the operator behind `Y` is symmetric; round-off is not).
fn capacitance(
    slot: &[ContactPoint],
    col: &[usize],
    m: usize,
    free: &[Vec3],
    columns: &[Vec<Vec3>],
    out: &mut [Real],
) {
    for a in 0..m {
        let ca = &slot[col[a]];
        for b in 0..m {
            out[a * LOW_RANK_MAX + b] = ca.normal.dot(&ca.gather_free(free, &columns[col[b]]));
        }
    }
    for a in 0..m {
        for b in 0..a {
            let v = 0.5 * (out[a * LOW_RANK_MAX + b] + out[b * LOW_RANK_MAX + a]);
            out[a * LOW_RANK_MAX + b] = v;
            out[b * LOW_RANK_MAX + a] = v;
        }
    }
}

/// `l ← chol(S⁻¹ + c)` over the first `m` contacts (`s` their `s_c`);
/// false if not positive definite.
fn factor_shifted(c: &[Real], s: &[Real], m: usize, l: &mut [Real]) -> bool {
    for a in 0..m {
        for b in 0..m {
            l[a * LOW_RANK_MAX + b] =
                c[a * LOW_RANK_MAX + b] + if a == b { 1.0 / s[a] } else { 0.0 };
        }
    }
    dense_cholesky(l, m)
}

/// In-place Cholesky of the leading `m × m` block of a row-major
/// `LOW_RANK_MAX`-strided matrix; false if not positive definite.
fn dense_cholesky(a: &mut [Real], m: usize) -> bool {
    crate::physics::linalg::dense::cholesky(a, m, LOW_RANK_MAX)
}

/// Solves `L Lᵀ t = t` with the factor from [`dense_cholesky`].
fn dense_solve(l: &[Real], m: usize, t: &mut [Real]) {
    crate::physics::linalg::dense::solve(l, m, LOW_RANK_MAX, t, 1);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(nodes: &[(u32, Real)], normal: Vec3, depth: Real, x: &[Vec3]) -> ContactPoint {
        let mut c = ContactPoint::empty();
        for &(j, w) in nodes {
            assert!(c.push_node(j, w));
        }
        c.normal = normal.normalize();
        c.depth = depth;
        c.point = c.gather(x);
        c.tool_point = c.point + c.normal * (0.001 - depth);
        c
    }

    fn nodes4() -> Vec<Vec3> {
        vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.002, 0.0, 0.0),
            Vec3::new(0.0, 0.002, 0.0),
            Vec3::new(0.001, 0.001, 0.001),
        ]
    }

    #[test]
    fn force_is_minus_the_energy_gradient_and_stiffness_its_hessian() {
        let x = nodes4();
        let law = PenaltyLaw {
            stiffness: 800.0,
            damping: 0.0,
            friction: 0.0,
        };
        let mut set = ContactSet::new(law);
        set.push(point(
            &[(0, 0.2), (1, 0.5), (2, 0.3)],
            Vec3::new(0.1, 0.2, 1.0),
            2e-4,
            &x,
        ));
        set.push(point(
            &[(1, 0.6), (3, 0.4)],
            Vec3::new(-1.0, 0.0, 0.3),
            1e-4,
            &x,
        ));
        let v = vec![Vec3::zeros(); 4];
        let mut f = vec![Vec3::zeros(); 4];
        set.add_forces(&x, &v, &mut f);
        // Central differences of a quadratic are exact up to round-off:
        // relative 1e-6 leaves room for cancellation at step 1e-7 m.
        let step = 1e-7;
        let scale = f.iter().map(|g| g.norm()).fold(0.0, Real::max);
        for j in 0..4 {
            for a in 0..3 {
                let mut xp = x.clone();
                xp[j][a] += step;
                let mut xm = x.clone();
                xm[j][a] -= step;
                let fd = -(set.energy(&xp) - set.energy(&xm)) / (2.0 * step);
                assert!(
                    (fd - f[j][a]).abs() <= 1e-6 * scale,
                    "node {j} comp {a}: {fd} vs {}",
                    f[j][a]
                );
            }
        }
        // K = −∂f/∂x: h = 1 with no damping makes mul_add apply K itself.
        let free = vec![Vec3::repeat(1.0); 4];
        for j in 0..4 {
            for a in 0..3 {
                let mut e = vec![Vec3::zeros(); 4];
                e[j][a] = 1.0;
                let mut ke = vec![Vec3::zeros(); 4];
                set.mul_add(&free, 1.0, &e, &mut ke);
                let mut xp = x.clone();
                xp[j][a] += step;
                let mut fp = vec![Vec3::zeros(); 4];
                set.add_forces(&xp, &v, &mut fp);
                for i in 0..4 {
                    let fd = -(fp[i] - f[i]) / step;
                    assert!((fd - ke[i]).norm() <= 1e-6 * 800.0, "K[{i}][{j},{a}]");
                }
            }
        }
    }

    #[test]
    fn low_rank_update_inverts_the_updated_matrix_and_felt_stiffness_is_series() {
        // P₀ = diag(p) (a "vessel" of independent nodes), one contact on
        // node 0 along z: the exact felt stiffness is the series spring
        // k_eff = k − h² k² g, g = 1/(p/… ) — checked against the formula
        // k_eff = k / (1 + h² k / p) for P₀ = p I (the step's response).
        let n = 3;
        let x = vec![Vec3::zeros(); n];
        let p = 2.0e-3;
        let h = 1e-3;
        let law = PenaltyLaw {
            stiffness: 1000.0,
            damping: 0.0,
            friction: 0.0,
        };
        let mut set = ContactSet::new(law);
        set.push(point(&[(0, 1.0)], Vec3::z(), 1e-4, &x));
        let free = vec![Vec3::repeat(1.0); n];
        let mut lr = LowRankUpdate::new(n);
        let base = |r: &[Vec3], z: &mut [Vec3]| {
            for (zi, ri) in z.iter_mut().zip(r) {
                *zi = ri / p;
            }
        };
        lr.setup(&set, &free, h, 0, base);
        assert_eq!(lr.rank(), 1);
        // Check (P₀ + U S Uᵀ) z = r.
        let r = vec![
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(-1.0, 0.5, 0.0),
            Vec3::zeros(),
        ];
        let mut z = vec![Vec3::zeros(); n];
        base(&r, &mut z);
        lr.correct(&free, &mut z);
        let mut az: Vec<Vec3> = z.iter().map(|v| v * p).collect();
        set.mul_add(&free, h, &z, &mut az);
        for (a, b) in az.iter().zip(&r) {
            assert!((a - b).norm() < 1e-9, "{a} vs {b}");
        }
        let kf = lr.felt_stiffness(&set, h);
        let expect = law.stiffness / (1.0 + h * h * law.stiffness / p);
        assert!(
            (kf[(2, 2)] + expect).abs() < 1e-9 * expect,
            "{} vs {}",
            kf[(2, 2)],
            -expect
        );
        assert!(kf[(0, 0)].abs() < 1e-12 && kf[(1, 1)].abs() < 1e-12);
    }

    #[test]
    fn kept_columns_are_reused_and_keep_the_preconditioner_symmetric() {
        let n = 4;
        let x = nodes4();
        let p = [2.0e-3, 3.0e-3, 1.5e-3, 2.5e-3];
        let base = |r: &[Vec3], z: &mut [Vec3]| {
            for ((zi, ri), pi) in z.iter_mut().zip(r).zip(p) {
                *zi = ri / pi;
            }
        };
        let law = PenaltyLaw {
            stiffness: 1000.0,
            damping: 0.0,
            friction: 0.0,
        };
        let free = vec![Vec3::repeat(1.0); n];
        let mut lr = LowRankUpdate::new(n);
        let mut set = ContactSet::new(law);
        let mut a = point(&[(0, 0.5), (1, 0.5)], Vec3::new(0.0, 0.2, 1.0), 1e-4, &x);
        a.key = 7;
        let mut b = point(&[(2, 0.3), (3, 0.7)], Vec3::new(1.0, 0.0, 0.1), 2e-4, &x);
        b.key = 9;
        set.push(a);
        set.push(b);
        lr.setup(&set, &free, 1e-3, 1, base);
        assert_eq!(lr.computed, 2);
        // The contacts slide (new weights, turned normals), same features:
        // nothing is recomputed, and the update is still symmetric.
        set.clear();
        let mut a2 = point(&[(0, 0.4), (1, 0.6)], Vec3::new(0.0, 0.25, 1.0), 1.2e-4, &x);
        a2.key = 7;
        let mut b2 = point(&[(2, 0.35), (3, 0.65)], Vec3::new(1.0, 0.05, 0.1), 2e-4, &x);
        b2.key = 9;
        set.push(b2);
        set.push(a2);
        lr.setup(&set, &free, 1e-3, 1, base);
        assert_eq!(lr.computed, 0);
        assert_eq!(lr.rank(), 2);
        let apply = |lr: &mut LowRankUpdate, r: &[Vec3]| {
            let mut z = vec![Vec3::zeros(); n];
            base(r, &mut z);
            lr.correct(&free, &mut z);
            z
        };
        let r1 = vec![
            Vec3::new(1.0, 0.0, 2.0),
            Vec3::new(0.0, -1.0, 0.5),
            Vec3::new(0.3, 0.3, 0.3),
            Vec3::new(-1.0, 2.0, 0.0),
        ];
        let r2 = vec![
            Vec3::new(0.0, 1.0, -1.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(0.5, 0.5, -0.5),
        ];
        let (z1, z2) = (apply(&mut lr, &r1), apply(&mut lr, &r2));
        let d12: Real = r2.iter().zip(&z1).map(|(a, b)| a.dot(b)).sum();
        let d21: Real = r1.iter().zip(&z2).map(|(a, b)| a.dot(b)).sum();
        assert!(
            (d12 - d21).abs() < 1e-9 * d12.abs().max(1.0),
            "{d12} vs {d21}"
        );
        // A new preconditioner generation drops every kept column.
        lr.setup(&set, &free, 1e-3, 2, base);
        assert_eq!(lr.computed, 2);
    }
}
