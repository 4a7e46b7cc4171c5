//! Linear-elastic material constants: Young's modulus and Poisson ratio to
//! Lamé coefficients, plane stress for membranes; the same on each element
//! when the wall's properties vary ([`ElementMaterial`]).

use crate::physics::per_element::PerElement;
use crate::Real;

/// An isotropic elastic material, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus E (Pa).
    pub young_modulus: Real,
    /// Poisson ratio ν, in (−1, 0.5).
    pub poisson_ratio: Real,
    /// Density ρ (kg/m³).
    pub density: Real,
    /// Wall thickness t (m), used by triangle (membrane) models.
    pub thickness: Option<Real>,
}

/// Lamé coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lame {
    pub lambda: Real,
    pub mu: Real,
}

impl Lame {
    /// Energy density `λ/2 tr(E)² + μ E:E` of a symmetric strain `E` (the
    /// small strain of linear FEM, the Green strain of StVK).
    #[inline]
    pub fn energy_density(&self, strain: &crate::Mat3) -> Real {
        let tr = strain.trace();
        0.5 * self.lambda * tr * tr + self.mu * strain.norm_squared()
    }
}

impl Lame {
    /// λ = E ν / ((1 + ν)(1 − 2ν)),  μ = E / (2 (1 + ν)).
    pub fn of(young_modulus: Real, poisson_ratio: Real) -> Lame {
        let (e, nu) = (young_modulus, poisson_ratio);
        Lame {
            lambda: e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
            mu: e / (2.0 * (1.0 + nu)),
        }
    }

    /// The plane-stress pair of membranes: λ* = 2 λ μ / (λ + 2 μ).
    pub fn plane_stress(self) -> Lame {
        let Lame { lambda, mu } = self;
        Lame {
            lambda: 2.0 * lambda * mu / (lambda + 2.0 * mu),
            mu,
        }
    }
}

/// The wall's material on each element: what [`Material`] is once the
/// scene's properties are read from the mesh (one value for all elements,
/// or one per element where a property names an array). Poisson's ratio
/// is one for the wall.
#[derive(Debug, Clone, PartialEq)]
pub struct ElementMaterial {
    pub young_modulus: PerElement<Real>,
    pub poisson_ratio: Real,
    pub density: PerElement<Real>,
    /// Membranes' thickness (m).
    pub thickness: Option<PerElement<Real>>,
}

impl ElementMaterial {
    /// Every element of `m`.
    pub fn uniform(m: &Material) -> Self {
        ElementMaterial {
            young_modulus: PerElement::All(m.young_modulus),
            poisson_ratio: m.poisson_ratio,
            density: PerElement::All(m.density),
            thickness: m.thickness.map(PerElement::All),
        }
    }

    /// Each element's Lamé pair.
    pub fn lame(&self) -> PerElement<Lame> {
        let nu = self.poisson_ratio;
        self.young_modulus.map(|e| Lame::of(e, nu))
    }

    /// Each element's plane-stress Lamé pair (membranes).
    pub fn lame_plane_stress(&self) -> PerElement<Lame> {
        let nu = self.poisson_ratio;
        self.young_modulus.map(|e| Lame::of(e, nu).plane_stress())
    }
}

impl Material {
    /// λ = E ν / ((1 + ν)(1 − 2ν)),  μ = E / (2 (1 + ν)).
    pub fn lame(&self) -> Lame {
        Lame::of(self.young_modulus, self.poisson_ratio)
    }

    /// Plane-stress Lamé coefficients for membranes: λ* = 2 λ μ / (λ + 2 μ).
    pub fn lame_plane_stress(&self) -> Lame {
        self.lame().plane_stress()
    }

    /// Checks the constants, naming the field that is wrong.
    /// The ranges are [`crate::limits`]'s: what can run.
    pub fn check(&self) -> Result<(), String> {
        use crate::limits::{DENSITY, THICKNESS, YOUNG_MODULUS};
        YOUNG_MODULUS
            .check(self.young_modulus)
            .map_err(|e| format!("young_modulus = {e}"))?;
        if !(self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return Err(format!(
                "poisson_ratio = {}: expected a number in (-1, 0.5)",
                self.poisson_ratio
            ));
        }
        DENSITY
            .check(self.density)
            .map_err(|e| format!("density = {e}"))?;
        if let Some(t) = self.thickness {
            THICKNESS.check(t).map_err(|e| format!("thickness = {e}"))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lame_from_young_and_poisson() {
        let m = Material {
            young_modulus: 1.0e6,
            poisson_ratio: 0.25,
            density: 1000.0,
            thickness: None,
        };
        let l = m.lame();
        // E = μ(3λ + 2μ)/(λ + μ) and ν = λ / (2(λ + μ)) invert the formulas.
        let e = l.mu * (3.0 * l.lambda + 2.0 * l.mu) / (l.lambda + l.mu);
        let nu = l.lambda / (2.0 * (l.lambda + l.mu));
        assert!((e - 1.0e6).abs() < 1e-6);
        assert!((nu - 0.25).abs() < 1e-15);
        assert!(m.check().is_ok());
        let bad = Material {
            poisson_ratio: 0.5,
            ..m
        };
        assert!(bad.check().unwrap_err().contains("poisson_ratio"));
    }
}
