//! Implicit (backward) Euler for a rod: Newton iterations on the step's
//! nodal increments `(Δx, Δφ)`, each a direct block-tridiagonal solve.
//!
//! The step solves `M (v⁺ − v)/dt = f(x + Δx, exp(Δφ) q) − (αM + βK) v⁺`
//! with `v⁺ = Δx/dt` and the spatial spin `ω⁺ = Δφ/dt` (the gyroscopic
//! term `ω × Jω` is left out: a wire's rotary inertia is 10⁻¹⁶ kg·m²), by
//! `[M(1/dt² + α/dt) + K(1 + β/dt)] δ = r`. Clamped nodes keep their pose.
//! Newton is globalised: an increment that would turn a node more than a
//! radian is scaled down to that (the quaternion curvature means nothing
//! past a half turn), and then halved until the step's potential
//! (elastic, loads, inertia) falls, so a wire buckling against the wall
//! cannot throw the linearisation far from where it holds. Without it a
//! pushed wire (compression, whose geometric term the tangent leaves out)
//! cycles between iterates.
//! When the tangent with the tension's geometric stiffness is not
//! positive definite (tension beyond the section's shear stiffness, far
//! outside an instrument's range) the iteration is solved without it.
//! A step that meets a tangent that is not positive definite, or a value
//! that is not finite, leaves the rod as it found it and says why.

use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector6};

use super::rod::Rod;
use crate::physics::linalg::{BlockTridiagonal, NotPositiveDefinite};
use crate::{Real, Vec3};

/// The step's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RodIntegration {
    /// Step size (s).
    pub dt: Real,
    /// Newton iterations at most; the last iterate is kept when they run
    /// out (the step's report says so).
    pub max_newton: usize,
    /// Converged when no node's increment moves it more than this (m)…
    pub position_tolerance: Real,
    /// …or turns it more than this (rad).
    pub rotation_tolerance: Real,
    /// Rayleigh damping `αM + βK`: α (1/s) and β (s).
    pub mass_damping: Real,
    pub stiffness_damping: Real,
}

impl RodIntegration {
    /// A step of `dt` with 10 nm / 10 µrad tolerances and no damping (10 nm
    /// is 0.1 mN of a 10⁴ N/m contact, a haptic device resolves 10 µm;
    /// 10 µrad of a wire's 1 mm element is 10⁻⁹ N·m of twist).
    pub fn new(dt: Real) -> RodIntegration {
        RodIntegration {
            dt,
            max_newton: 12,
            position_tolerance: 1e-8,
            rotation_tolerance: 1e-5,
            mass_damping: 0.0,
            stiffness_damping: 0.0,
        }
    }
}

/// Forces on the rod that depend on where it is (contact, a load): each
/// adds its forces and torques `[f; τ]` per node and `−∂[f; τ]/∂(x, φ)`
/// to the tangent, at every Newton iterate. A load with a state (a
/// friction contact's stick) is told when a step begins and when it is
/// accepted, and changes its state only then: a refused step leaves it
/// as it was.
///
/// `energy` is the load's potential at the iterate, measured from the
/// step's start (for friction, the return map's potential at the
/// iterate's normal force): the step's line search descends the sum of it,
/// the rod's energy and the inertia's.
pub trait RodLoad {
    fn add(&mut self, rod: &Rod, forces: &mut [Vector6<Real>], tangent: &mut BlockTridiagonal);

    fn energy(&self, rod: &Rod) -> Real;

    fn begin(&mut self, _rod: &Rod) {}

    fn commit(&mut self, _rod: &Rod) {}
}

impl<T: RodLoad + ?Sized> RodLoad for &mut T {
    fn add(&mut self, rod: &Rod, forces: &mut [Vector6<Real>], tangent: &mut BlockTridiagonal) {
        (**self).add(rod, forces, tangent)
    }
    fn energy(&self, rod: &Rod) -> Real {
        (**self).energy(rod)
    }
    fn begin(&mut self, rod: &Rod) {
        (**self).begin(rod)
    }
    fn commit(&mut self, rod: &Rod) {
        (**self).commit(rod)
    }
}

/// Two loads at once: the wall and a hand's force, say.
impl<A: RodLoad, B: RodLoad> RodLoad for (A, B) {
    fn add(&mut self, rod: &Rod, forces: &mut [Vector6<Real>], tangent: &mut BlockTridiagonal) {
        self.0.add(rod, forces, tangent);
        self.1.add(rod, forces, tangent);
    }
    fn energy(&self, rod: &Rod) -> Real {
        self.0.energy(rod) + self.1.energy(rod)
    }
    fn begin(&mut self, rod: &Rod) {
        self.0.begin(rod);
        self.1.begin(rod);
    }
    fn commit(&mut self, rod: &Rod) {
        self.0.commit(rod);
        self.1.commit(rod);
    }
}

/// No load.
pub struct Unloaded;

impl RodLoad for Unloaded {
    fn add(&mut self, _: &Rod, _: &mut [Vector6<Real>], _: &mut BlockTridiagonal) {}
    fn energy(&self, _: &Rod) -> Real {
        0.0
    }
}

/// Constant forces and torques per node, `[f; τ]`.
#[derive(Debug, Clone)]
pub struct DeadLoad {
    pub loads: Vec<Vector6<Real>>,
    start_position: Vec<Vec3>,
    start_orientation: Vec<UnitQuaternion<Real>>,
}

impl DeadLoad {
    pub fn new(loads: Vec<Vector6<Real>>) -> DeadLoad {
        DeadLoad {
            loads,
            start_position: Vec::new(),
            start_orientation: Vec::new(),
        }
    }
}

impl RodLoad for DeadLoad {
    fn add(&mut self, _: &Rod, forces: &mut [Vector6<Real>], _: &mut BlockTridiagonal) {
        for (f, l) in forces.iter_mut().zip(&self.loads) {
            *f += l;
        }
    }

    /// `−f·Δx − τ·Δφ`, the turn read as the rotation vector from the
    /// step's start (a dead torque has no potential over finite turns;
    /// over one step's this is its work to second order).
    fn energy(&self, rod: &Rod) -> Real {
        let mut work = 0.0;
        for (i, l) in self.loads.iter().enumerate() {
            let moved = rod.position[i] - self.start_position[i];
            let turned = (rod.orientation[i] * self.start_orientation[i].inverse()).scaled_axis();
            work += linear(l).dot(&moved) + angular(l).dot(&turned);
        }
        -work
    }

    fn begin(&mut self, rod: &Rod) {
        self.start_position.clone_from(&rod.position);
        self.start_orientation.clone_from(&rod.orientation);
    }
}

/// What a step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RodStepReport {
    pub newton_iterations: usize,
    /// Whether the last increment was within the tolerances.
    pub converged: bool,
    /// The last increment's largest move (m) and turn (rad).
    pub last_move: Real,
    pub last_turn: Real,
}

/// Why a step was refused (the rod is left as it was).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RodStepError {
    NotPositiveDefinite { node: usize },
    NotFinite,
}

impl std::fmt::Display for RodStepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RodStepError::NotPositiveDefinite { node } => {
                write!(
                    f,
                    "the rod's tangent is not positive definite at node {node}"
                )
            }
            RodStepError::NotFinite => {
                write!(f, "the rod's step produced a value that is not finite")
            }
        }
    }
}

/// The integrator's scratch, sized to the rod on each step.
#[derive(Debug, Clone, Default)]
pub struct RodEuler {
    matrix: BlockTridiagonal,
    forces: Vec<Vector6<Real>>,
    rhs: Vec<Vector6<Real>>,
    velocity: Vec<Vector6<Real>>,
    start_position: Vec<Vec3>,
    start_orientation: Vec<UnitQuaternion<Real>>,
    start_velocity: Vec<Vec3>,
    start_spin: Vec<Vec3>,
    turned: Vec<Vec3>,
    /// The iteration's residual (the solve overwrites `rhs` with the
    /// increment) and the iterate before a trial of the line search.
    residual: Vec<Vector6<Real>>,
    trial_position: Vec<Vec3>,
    trial_orientation: Vec<UnitQuaternion<Real>>,
    trial_turned: Vec<Vec3>,
    /// Each node's mass block this step.
    mass: Vec<Matrix6<Real>>,
}

fn linear(v: &Vector6<Real>) -> Vec3 {
    v.fixed_rows::<3>(0).into_owned()
}

fn angular(v: &Vector6<Real>) -> Vec3 {
    v.fixed_rows::<3>(3).into_owned()
}

impl RodEuler {
    pub fn new() -> RodEuler {
        RodEuler::default()
    }

    /// One step of `params.dt`.
    pub fn step(
        &mut self,
        rod: &mut Rod,
        params: &RodIntegration,
        load: &mut dyn RodLoad,
    ) -> Result<RodStepReport, RodStepError> {
        self.begin(rod);
        load.begin(rod);
        self.predict(rod, params.dt);
        let mut report = RodStepReport {
            newton_iterations: 0,
            converged: false,
            last_move: Real::INFINITY,
            last_turn: Real::INFINITY,
        };
        while report.newton_iterations < params.max_newton && !report.converged {
            report.newton_iterations += 1;
            if let Err(e) = self.newton_iteration(rod, params, load, &mut report) {
                self.restore(rod);
                return Err(e);
            }
            report.converged = report.last_move <= params.position_tolerance
                && report.last_turn <= params.rotation_tolerance;
        }
        let inv_dt = 1.0 / params.dt;
        for i in 0..rod.nodes() {
            rod.velocity[i] = (rod.position[i] - self.start_position[i]) * inv_dt;
            rod.spin[i] = self.turned[i] * inv_dt;
        }
        load.commit(rod);
        Ok(report)
    }

    fn begin(&mut self, rod: &Rod) {
        let n = rod.nodes();
        self.matrix.resize(n);
        for v in [&mut self.forces, &mut self.rhs, &mut self.velocity] {
            v.clear();
            v.resize(n, Vector6::zeros());
        }
        self.start_position.clone_from(&rod.position);
        self.start_orientation.clone_from(&rod.orientation);
        self.start_velocity.clone_from(&rod.velocity);
        self.start_spin.clone_from(&rod.spin);
        self.turned.clear();
        self.turned.resize(n, Vec3::zeros());
        self.make_mass_blocks(rod);
    }

    /// Newton starts from the last step's velocities carried on (`x + dt v`,
    /// `exp(dt ω) q`), not from rest: in a steady push the first iterate
    /// is then nearly the answer (the benchmark's 3.7 iterations a step fell
    /// to 2.0).
    fn predict(&mut self, rod: &mut Rod, dt: Real) {
        for i in 0..rod.nodes() {
            if rod.clamped[i] {
                continue;
            }
            let (dx, dphi) = (rod.velocity[i] * dt, rod.spin[i] * dt);
            rod.position[i] += dx;
            rod.orientation[i] = UnitQuaternion::from_scaled_axis(dphi) * rod.orientation[i];
            self.turned[i] = dphi;
        }
    }

    fn restore(&self, rod: &mut Rod) {
        rod.position.clone_from(&self.start_position);
        rod.orientation.clone_from(&self.start_orientation);
        rod.velocity.clone_from(&self.start_velocity);
        rod.spin.clone_from(&self.start_spin);
    }

    /// The forces at the current iterate and `K` into the matrix.
    fn assemble_elastic(&mut self, rod: &Rod, geometric: bool) {
        for d in self
            .matrix
            .diag
            .iter_mut()
            .chain(self.matrix.upper.iter_mut())
        {
            *d = Matrix6::zeros();
        }
        for f in self.forces.iter_mut() {
            *f = Vector6::zeros();
        }
        for e in 0..rod.rest.len() {
            let strain = rod.strain(e);
            let g = strain.gradient(&rod.rest[e]);
            let k = strain.tangent(&rod.rest[e], geometric);
            self.forces[e] -= g.fixed_rows::<6>(0);
            self.forces[e + 1] -= g.fixed_rows::<6>(6);
            self.matrix.diag[e] += k.fixed_view::<6, 6>(0, 0);
            self.matrix.diag[e + 1] += k.fixed_view::<6, 6>(6, 6);
            self.matrix.upper[e] += k.fixed_view::<6, 6>(0, 6);
        }
    }

    /// Node `i`'s velocity and spin at the step's start, `[v; ω]`.
    fn start_velocities(&self, i: usize) -> Vector6<Real> {
        let mut v = Vector6::zeros();
        v.fixed_rows_mut::<3>(0).copy_from(&self.start_velocity[i]);
        v.fixed_rows_mut::<3>(3).copy_from(&self.start_spin[i]);
        v
    }

    /// Each node's mass block at the step's start orientation, made once a
    /// step (the Newton iterations and the line search's trials reuse them).
    fn make_mass_blocks(&mut self, rod: &Rod) {
        self.mass.clear();
        for i in 0..rod.nodes() {
            let r = self.start_orientation[i].to_rotation_matrix().into_inner();
            let j = r * Matrix3::from_diagonal(&rod.inertia[i]) * r.transpose();
            let mut m = Matrix6::zeros();
            m.fixed_view_mut::<3, 3>(0, 0).fill_diagonal(rod.mass[i]);
            m.fixed_view_mut::<3, 3>(3, 3).copy_from(&j);
            self.mass.push(m);
        }
    }

    fn newton_iteration(
        &mut self,
        rod: &mut Rod,
        params: &RodIntegration,
        load: &mut dyn RodLoad,
        report: &mut RodStepReport,
    ) -> Result<(), RodStepError> {
        let solved = match self.solve_increment(rod, params, load, true)? {
            Ok(()) => Ok(()),
            Err(_) => self.solve_increment(rod, params, load, false)?,
        };
        solved.map_err(|e| RodStepError::NotPositiveDefinite { node: e.node })?;
        self.line_search(rod, params, load, report);
        if !(report.last_move.is_finite() && report.last_turn.is_finite()) {
            return Err(RodStepError::NotFinite);
        }
        Ok(())
    }

    /// The step's potential at the iterate: the rod's energy, the loads'
    /// and the inertia's `½ (Δ/dt − v)ᵀ M (Δ/dt − v) + ½ (α/dt) Δᵀ M Δ`
    /// (stiffness damping is left out of it).
    fn potential(&self, rod: &Rod, params: &RodIntegration, load: &dyn RodLoad) -> Real {
        let dt = params.dt;
        let mut phi = rod.energy() + load.energy(rod);
        for i in 0..rod.nodes() {
            let m = self.mass[i];
            let mut d = Vector6::zeros();
            d.fixed_rows_mut::<3>(0)
                .copy_from(&(rod.position[i] - self.start_position[i]));
            d.fixed_rows_mut::<3>(3).copy_from(&self.turned[i]);
            let w = d / dt - self.start_velocities(i);
            phi += 0.5 * (w.dot(&(m * w)) + params.mass_damping / dt * d.dot(&(m * d)));
        }
        phi
    }

    /// Takes the solved increment, scaled to the move and turn caps and
    /// then halved until the step's potential falls by Armijo's fraction
    /// of what the increment promises (at most 12 halvings; the last is
    /// kept if none does, and Newton goes on from there).
    fn line_search(
        &mut self,
        rod: &mut Rod,
        params: &RodIntegration,
        load: &dyn RodLoad,
        report: &mut RodStepReport,
    ) {
        let (mut most_moved, mut most_turned) = (0.0, 0.0);
        let mut promised = 0.0;
        for (r, d) in self.residual.iter().zip(&self.rhs) {
            most_moved = Real::max(most_moved, linear(d).norm());
            most_turned = Real::max(most_turned, angular(d).norm());
            promised += r.dot(d);
        }
        report.last_move = most_moved;
        report.last_turn = most_turned;
        let mut scale = (1.0 / most_turned).min(1.0);
        let before = self.potential(rod, params, load);
        // Near convergence the promised fall is below the potential's
        // round-off; a rise within that is no evidence against the step.
        let round_off = 1e-12 * before.abs();
        self.trial_position.clone_from(&rod.position);
        self.trial_orientation.clone_from(&rod.orientation);
        self.trial_turned.clone_from(&self.turned);
        for _ in 0..12 {
            self.apply_increment(rod, scale);
            let after = self.potential(rod, params, load);
            if after <= before - 1e-4 * scale * promised + round_off {
                return;
            }
            rod.position.clone_from(&self.trial_position);
            rod.orientation.clone_from(&self.trial_orientation);
            self.turned.clone_from(&self.trial_turned);
            scale *= 0.5;
        }
        self.apply_increment(rod, scale);
    }

    /// Assembles the iteration's system and solves it into `rhs`.
    fn solve_increment(
        &mut self,
        rod: &Rod,
        params: &RodIntegration,
        load: &mut dyn RodLoad,
        geometric: bool,
    ) -> Result<Result<(), NotPositiveDefinite>, RodStepError> {
        let dt = params.dt;
        let (alpha, beta) = (params.mass_damping, params.stiffness_damping);
        self.assemble_elastic(rod, geometric);
        load.add(rod, &mut self.forces, &mut self.matrix);
        for i in 0..rod.nodes() {
            let dx = (rod.position[i] - self.start_position[i]) / dt;
            let dphi = self.turned[i] / dt;
            self.velocity[i].fixed_rows_mut::<3>(0).copy_from(&dx);
            self.velocity[i].fixed_rows_mut::<3>(3).copy_from(&dphi);
        }
        // rhs ← K v⁺ for the stiffness damping.
        self.matrix.mul(&self.velocity, &mut self.rhs);
        let stiffness_scale = 1.0 + beta / dt;
        let mass_scale = 1.0 / (dt * dt) + alpha / dt;
        for i in 0..rod.nodes() {
            let m = self.mass[i];
            let previous = self.start_velocities(i);
            let inertia = m * ((self.velocity[i] - previous) / dt + self.velocity[i] * alpha);
            self.rhs[i] = self.forces[i] - self.rhs[i] * beta - inertia;
            self.matrix.diag[i] = self.matrix.diag[i] * stiffness_scale + m * mass_scale;
            if i + 1 < rod.nodes() {
                self.matrix.upper[i] *= stiffness_scale;
            }
        }
        self.hold_clamped(rod);
        if !self.rhs.iter().all(|r| r.iter().all(|v| v.is_finite())) {
            return Err(RodStepError::NotFinite);
        }
        self.residual.clone_from(&self.rhs);
        Ok(self.matrix.solve(&mut self.rhs))
    }

    /// Moves the rod by `scale` times the solved increment.
    fn apply_increment(&mut self, rod: &mut Rod, scale: Real) {
        for i in 0..rod.nodes() {
            let (dx, dphi) = (linear(&self.rhs[i]) * scale, angular(&self.rhs[i]) * scale);
            rod.position[i] += dx;
            rod.orientation[i] = UnitQuaternion::from_scaled_axis(dphi) * rod.orientation[i];
            self.turned[i] += dphi;
        }
    }

    /// Clamped nodes: identity rows and columns, zero right-hand side.
    fn hold_clamped(&mut self, rod: &Rod) {
        for i in 0..rod.nodes() {
            if !rod.clamped[i] {
                continue;
            }
            self.matrix.diag[i] = Matrix6::identity();
            self.rhs[i] = Vector6::zeros();
            if i > 0 {
                self.matrix.upper[i - 1] = Matrix6::zeros();
            }
            if i + 1 < rod.nodes() {
                self.matrix.upper[i] = Matrix6::zeros();
            }
        }
    }
}
