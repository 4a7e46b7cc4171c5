//! `Viscoelastic`: a wall that relaxes and creeps — a Prony series on a
//! linear model (tensor-mass, linear FEM on 4- and 10-node tetrahedra and
//! on membrane triangles). The relaxation modulus is
//!
//! ```text
//! E(t) = E₀ (g∞ + Σ_k g_k e^{−t/τ_k}),   g∞ = 1 − Σ_k g_k,
//! ```
//!
//! `E₀` the scene's (instantaneous) Young's modulus; λ and μ relax alike
//! (ν constant). One term is the standard linear solid. The stress is the
//! hereditary integral `σ = g∞ C₀:ε + Σ_k q_k` with
//! `q_k(t) = ∫ g_k e^{−(t−s)/τ_k} C₀:ε̇(s) ds`, which over a step of length
//! `h` in which the strain moves linearly updates exactly (Taylor, Pister
//! & Goudreau 1970; Simo & Hughes, *Computational Inelasticity*, §10.3):
//!
//! ```text
//! q_k^{n+1} = a_k q_k^n + γ_k C₀:(ε^{n+1} − ε^n),
//! a_k = e^{−h/τ_k},   γ_k = g_k (τ_k / h) (1 − a_k).
//! ```
//!
//! The model being linear, assembly commutes with the update, so the
//! memory is kept as each term's nodal forces `H_k` (what `−∫ Bᵀ q_k`
//! assembles to) instead of per element or quadrature point: `H_k ←
//! a_k H_k + γ_k (F(x^{n+1}) − F(x^n))` with `F` the elastic force at
//! `E₀`. Within a step the field is the elastic one scaled by
//! `s = g∞ + Σ_k γ_k` plus the constant force `c = Σ_k (a_k H_k −
//! γ_k F(x^n))`: the gradient of the pseudo-energy `s W(x) − c·(x − X)`, so
//! the implicit step's matrix is `s K` (constant at a constant step, its
//! factor kept) and the finite-difference checks of energy, force and
//! tangent hold. [`ForceField::begin_step`] sets a step's coefficients;
//! [`ForceField::commit`] advances the memory after an accepted step only,
//! so a rejected step leaves nothing behind. The corotational model, which
//! is not linear, keeps the same memory per element in its rotated frame
//! ([`super::FemCorotational::with_prony`]).

use super::ForceField;
use crate::physics::linalg::BlockCsr;
use crate::{Real, Vec3};
use std::cell::RefCell;

/// One Prony term: the share `g` of `E₀` that relaxes with time `τ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PronyTerm {
    pub fraction: Real,
    /// τ (s).
    pub tau: Real,
}

impl PronyTerm {
    /// Over a step of `h`: the decay `a = e^{−h/τ}` of the term's stress
    /// and the gain `γ = g (τ/h)(1 − a)` of a strain increment (through
    /// `exp_m1`, so a step far shorter than τ keeps its digits: γ → g).
    pub fn step(&self, h: Real) -> (Real, Real) {
        let x = -h / self.tau;
        (x.exp(), self.fraction * (self.tau / h) * -x.exp_m1())
    }
}

/// The long-term share `g∞ = 1 − Σ g_k` of `terms`.
pub fn long_term(terms: &[PronyTerm]) -> Real {
    1.0 - terms.iter().map(|k| k.fraction).sum::<Real>()
}

/// The relaxation modulus `E(t) / E₀` of `terms`.
pub fn relaxation(terms: &[PronyTerm], t: Real) -> Real {
    long_term(terms)
        + terms
            .iter()
            .map(|k| k.fraction * (-t / k.tau).exp())
            .sum::<Real>()
}

pub struct Viscoelastic {
    inner: Box<dyn ForceField>,
    terms: Vec<PronyTerm>,
    rest: Vec<Vec3>,
    /// Each term's memory force `H_k`, term after term (`n` each).
    memory: Vec<Vec3>,
    /// The elastic force at the last accepted state, `F(x^n)`.
    last: Vec<Vec3>,
    /// This step's `a_k`, `γ_k`, `s` and constant force `c`.
    decay: Vec<Real>,
    gain: Vec<Real>,
    scale: Real,
    constant: Vec<Vec3>,
    /// `F(x)` while a force or a commit is evaluated (never allocates).
    scratch: RefCell<Vec<Vec3>>,
}

impl Viscoelastic {
    /// `inner` must be linear (its stiffness independent of `x`) and built
    /// with the instantaneous modulus `E₀`; `h` is the first step's size.
    pub fn new(inner: Box<dyn ForceField>, terms: &[PronyTerm], rest: &[Vec3], h: Real) -> Self {
        debug_assert!(inner.is_linear(), "a Prony series needs a linear model");
        let n = rest.len();
        let mut v = Viscoelastic {
            inner,
            terms: terms.to_vec(),
            rest: rest.to_vec(),
            memory: vec![Vec3::zeros(); n * terms.len()],
            last: vec![Vec3::zeros(); n],
            decay: vec![0.0; terms.len()],
            gain: vec![0.0; terms.len()],
            scale: 1.0,
            constant: vec![Vec3::zeros(); n],
            scratch: RefCell::new(vec![Vec3::zeros(); n]),
        };
        v.begin_step(h);
        v
    }

    /// `c = Σ_k (a_k H_k − γ_k F(x^n))` for the coefficients set.
    fn update_constant(&mut self) {
        let n = self.rest.len();
        let g: Real = self.gain.iter().sum();
        for i in 0..n {
            let mut c = -self.last[i] * g;
            for k in 0..self.terms.len() {
                c += self.memory[k * n + i] * self.decay[k];
            }
            self.constant[i] = c;
        }
    }
}

impl ForceField for Viscoelastic {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    /// The step's pseudo-energy `s W(x) − c·(x − X)` (see the module).
    fn energy(&self, x: &[Vec3]) -> Real {
        let work: Real = self
            .constant
            .iter()
            .zip(x.iter().zip(&self.rest))
            .map(|(c, (xi, xr))| c.dot(&(xi - xr)))
            .sum();
        self.scale * self.inner.energy(x) - work
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        let mut elastic = self.scratch.borrow_mut();
        elastic.fill(Vec3::zeros());
        self.inner.add_force(x, &mut elastic);
        for ((fi, e), c) in f.iter_mut().zip(elastic.iter()).zip(&self.constant) {
            *fi += e * self.scale + c;
        }
    }

    fn add_stiffness(&self, x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        self.inner.add_stiffness(x, k, scale * self.scale);
    }

    fn is_linear(&self) -> bool {
        true
    }

    fn begin_step(&mut self, h: Real) {
        for (k, term) in self.terms.iter().enumerate() {
            (self.decay[k], self.gain[k]) = term.step(h);
        }
        self.scale = long_term(&self.terms) + self.gain.iter().sum::<Real>();
        self.update_constant();
    }

    fn commit(&mut self, x: &[Vec3]) {
        let n = self.rest.len();
        {
            let mut elastic = self.scratch.borrow_mut();
            elastic.fill(Vec3::zeros());
            self.inner.add_force(x, &mut elastic);
            for k in 0..self.terms.len() {
                let (a, g) = (self.decay[k], self.gain[k]);
                for i in 0..n {
                    let h = &mut self.memory[k * n + i];
                    *h = *h * a + (elastic[i] - self.last[i]) * g;
                }
            }
            self.last.copy_from_slice(&elastic);
        }
        self.update_constant();
    }

    fn reset_memory(&mut self) {
        self.memory.fill(Vec3::zeros());
        self.last.fill(Vec3::zeros());
        self.update_constant();
    }
}
