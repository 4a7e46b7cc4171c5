//! `RotatedMemory`: a viscoelastic wall's memory on a corotational model —
//! at each strain point (an element of a linear mesh, a quadrature point
//! of a quadratic one) each Prony term's stress `q_k` in the point's
//! rotated frame, the elastic stress `σ̂(E^n)` and rotation `R^n` of the
//! last accepted state, and the step's constant Piola stress
//! `R^n ĉ`, `ĉ = Σ_k (a_k q_k − γ_k σ̂(E^n))`. The update is
//! [`super::Viscoelastic`]'s (exact for strain linear within a step), on
//! the rotation-free strain `E = sym(S) − I`; why the constant part goes
//! through the step's start rotation is said in `fem_corotational.rs`.

use super::PronyTerm;
use crate::physics::material::Lame;
use crate::{Mat3, Real};

pub(crate) struct RotatedMemory {
    terms: Vec<PronyTerm>,
    decay: Vec<Real>,
    gain: Vec<Real>,
    /// `s = g∞ + Σ γ_k`: what the elastic stress is scaled by in a step.
    pub scale: Real,
    /// Point after point, `terms.len()` each.
    q: Vec<Mat3>,
    stress: Vec<Mat3>,
    rotation: Vec<Mat3>,
    /// The step's constant Piola stress at each point.
    pub constant: Vec<Mat3>,
}

impl RotatedMemory {
    /// An empty memory of `points` strain points, for a first step `h`.
    pub fn new(terms: &[PronyTerm], points: usize, h: Real) -> Self {
        let mut m = RotatedMemory {
            terms: terms.to_vec(),
            decay: vec![0.0; terms.len()],
            gain: vec![0.0; terms.len()],
            scale: 1.0,
            q: vec![Mat3::zeros(); points * terms.len()],
            stress: vec![Mat3::zeros(); points],
            rotation: vec![Mat3::identity(); points],
            constant: vec![Mat3::zeros(); points],
        };
        m.set_step(h);
        m
    }

    /// A step of size `h`: its decays, gains, scale and constants.
    pub fn set_step(&mut self, h: Real) {
        for (k, t) in self.terms.iter().enumerate() {
            (self.decay[k], self.gain[k]) = t.step(h);
        }
        self.scale = super::viscoelastic::long_term(&self.terms) + self.gain.iter().sum::<Real>();
        self.update_constants();
    }

    /// Point `p` at an accepted state of stretch `s` and rotation `r`,
    /// material `lame`: its terms' stresses move on. Call
    /// [`Self::update_constants`] once every point has.
    pub fn advance(&mut self, p: usize, lame: Lame, s: &Mat3, r: &Mat3) {
        let m = self.terms.len();
        let e = (s + s.transpose()) * 0.5 - Mat3::identity();
        let sigma = e * (2.0 * lame.mu) + Mat3::identity() * (lame.lambda * e.trace());
        let change = sigma - self.stress[p];
        for k in 0..m {
            let q = &mut self.q[p * m + k];
            *q = *q * self.decay[k] + change * self.gain[k];
        }
        self.stress[p] = sigma;
        self.rotation[p] = *r;
    }

    pub fn update_constants(&mut self) {
        let m = self.terms.len();
        let g: Real = self.gain.iter().sum();
        for p in 0..self.stress.len() {
            let mut c = -self.stress[p] * g;
            for k in 0..m {
                c += self.q[p * m + k] * self.decay[k];
            }
            self.constant[p] = self.rotation[p] * c;
        }
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.q.fill(Mat3::zeros());
        self.stress.fill(Mat3::zeros());
        self.rotation.fill(Mat3::identity());
        self.update_constants();
    }
}
