//! `MechanicalSystem`: everything that makes forces on the nodes — lumped
//! masses, elastic force fields, external loads, fixed nodes and Rayleigh
//! damping `D = α M + β K` — and `State`, the positions and velocities the
//! integrators advance.

use super::constraint::FixedNodes;
use super::forcefield::ForceField;
use super::linalg::{BlockCsr, SparseCholesky};
use super::load::Load;
use crate::{Real, Vec3};

/// Positions and velocities of the nodes.
#[derive(Debug, Clone)]
pub struct State {
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
}

pub struct MechanicalSystem {
    pub mass: Vec<Real>,
    pub fields: Vec<Box<dyn ForceField>>,
    pub loads: Vec<Load>,
    /// Each load's factor (its waveform's value, `physics::schedule`); a
    /// load without one counts 1.
    pub load_scale: Vec<Real>,
    pub fixed: FixedNodes,
    /// Rayleigh α (1/s).
    pub rayleigh_mass: Real,
    /// Rayleigh β (s).
    pub rayleigh_stiffness: Real,
    /// The block pattern (diagonal + edges) every field assembles into.
    pub pattern: BlockCsr,
    /// Forces applied from outside at run time (a console's `servo_cf`),
    /// one per node, zero unless set; added to the loads every step.
    pub applied: Vec<Vec3>,
}

impl MechanicalSystem {
    pub fn n(&self) -> usize {
        self.mass.len()
    }

    /// True when every force field has a constant stiffness.
    pub fn is_linear(&self) -> bool {
        self.fields.iter().all(|f| f.is_linear())
    }

    /// Before a step of size `h` (fields with a memory set their step).
    pub fn begin_step(&mut self, h: Real) {
        for f in &mut self.fields {
            f.begin_step(h);
        }
    }

    /// The first element a field could not form its tangent for in this
    /// step ([`ForceField::inverted_element`]).
    pub fn inverted_element(&self) -> Option<usize> {
        self.fields.iter().find_map(|f| f.inverted_element())
    }

    /// After an accepted step ending at `x` (fields with a memory advance it).
    pub fn commit(&mut self, x: &[Vec3]) {
        for f in &mut self.fields {
            f.commit(x);
        }
    }

    /// Back to rest: fields with a memory forget it.
    pub fn reset_memory(&mut self) {
        for f in &mut self.fields {
            f.reset_memory();
        }
    }

    /// `f ← f_elastic(x) + f_ext(x)` (no damping).
    pub fn forces(&self, x: &[Vec3], f: &mut [Vec3]) {
        f.fill(Vec3::zeros());
        for ff in &self.fields {
            ff.add_force(x, f);
        }
        for (k, load) in self.loads.iter().enumerate() {
            let scale = self.load_scale.get(k).copied().unwrap_or(1.0);
            load.add_force(x, &self.mass, scale, f);
        }
        for (fi, a) in f.iter_mut().zip(&self.applied) {
            *fi += a;
        }
    }

    /// `k ← K(x)`.
    pub fn stiffness(&self, x: &[Vec3], k: &mut BlockCsr) {
        k.set_zero();
        for ff in &self.fields {
            ff.add_stiffness(x, k, 1.0);
        }
    }

    /// `K(x)` with the fixed components projected out (identity rows and
    /// columns), and its sparse Cholesky factor: what offline solves with
    /// the stiffness (a reduced basis, a static compliance) start from.
    /// `Err` when it does not factor (a floating, unclamped wall).
    pub fn factored_stiffness(&self, x: &[Vec3]) -> Result<(BlockCsr, SparseCholesky), String> {
        let mut k = self.pattern.clone();
        self.stiffness(x, &mut k);
        k.project(self.fixed.free(), self.fixed.constrained());
        let mut chol = SparseCholesky::analyse(&k)?;
        chol.factor(&k)?;
        Ok((k, chol))
    }

    pub fn elastic_energy(&self, x: &[Vec3]) -> Real {
        self.fields.iter().map(|f| f.energy(x)).sum()
    }

    pub fn kinetic_energy(&self, v: &[Vec3]) -> Real {
        0.5 * v
            .iter()
            .zip(&self.mass)
            .map(|(vi, &m)| m * vi.norm_squared())
            .sum::<Real>()
    }
}
