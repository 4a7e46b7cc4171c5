//! What an instrument's datasheet says, turned into the stiffnesses and
//! inertias per unit length a rod is made of.
//!
//! A guidewire or catheter is a tube (a wire is a tube of inner diameter
//! 0): area `A = π(D² − d²)/4`, second moment `I = π(D⁴ − d⁴)/64` about
//! either bending axis and polar moment `J = 2I`. Stretch `EA`, shear
//! `κGA` (Timoshenko's coefficient κ for a thin or full circle, Cowper
//! 1966), bending `EI` and twist `GJ`; mass `ρA` and rotary inertia
//! `ρI, ρI, ρJ` per metre.

use crate::{Real, Vec3};

/// A circular tube's cross-section (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    pub outer_diameter: Real,
    /// 0 for a solid wire.
    pub inner_diameter: Real,
}

/// An isotropic elastic material: Young's and shear moduli (Pa) and the
/// density (kg/m³).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RodMaterial {
    pub young: Real,
    pub shear: Real,
    pub density: Real,
}

impl RodMaterial {
    /// A material from E and Poisson's ratio: `G = E / 2(1 + ν)`.
    pub fn from_poisson(young: Real, poisson: Real, density: Real) -> RodMaterial {
        RodMaterial {
            young,
            shear: young / (2.0 * (1.0 + poisson)),
            density,
        }
    }
}

/// Stiffness and inertia of a rod's section per unit length, in the
/// material frame `(d1, d2, d3)` with `d3` along the rod.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionStiffness {
    /// Shear, shear and stretch stiffness: `(κGA, κGA, EA)` (N).
    pub shear_stretch: Vec3,
    /// Bending, bending and twist stiffness: `(EI, EI, GJ)` (N·m²).
    pub bend_twist: Vec3,
    /// Mass per metre `ρA` (kg/m).
    pub linear_density: Real,
    /// Rotary inertia per metre `(ρI, ρI, ρJ)` (kg·m).
    pub rotary_inertia: Vec3,
}

impl Section {
    pub fn area(&self) -> Real {
        std::f64::consts::FRAC_PI_4 * (self.outer_diameter.powi(2) - self.inner_diameter.powi(2))
    }

    /// Second moment of area about a diameter.
    pub fn second_moment(&self) -> Real {
        std::f64::consts::PI / 64.0 * (self.outer_diameter.powi(4) - self.inner_diameter.powi(4))
    }

    pub fn polar_moment(&self) -> Real {
        2.0 * self.second_moment()
    }

    /// Timoshenko's shear coefficient of a hollow circle for Poisson's
    /// ratio ν (Cowper 1966, eq. for a hollow circular section); it is
    /// 6(1+ν)/(7+6ν) for a solid one.
    fn shear_coefficient(&self, poisson: Real) -> Real {
        let m = self.inner_diameter / self.outer_diameter;
        let m2 = m * m;
        let a = (1.0 + m2).powi(2);
        6.0 * (1.0 + poisson) * a / ((7.0 + 6.0 * poisson) * a + (20.0 + 12.0 * poisson) * m2)
    }

    /// The section of this tube in this material.
    pub fn stiffness(&self, material: &RodMaterial) -> SectionStiffness {
        let (a, i, j) = (self.area(), self.second_moment(), self.polar_moment());
        let poisson = material.young / (2.0 * material.shear) - 1.0;
        let ga = self.shear_coefficient(poisson) * material.shear * a;
        SectionStiffness {
            shear_stretch: Vec3::new(ga, ga, material.young * a),
            bend_twist: Vec3::new(material.young * i, material.young * i, material.shear * j),
            linear_density: material.density * a,
            rotary_inertia: Vec3::new(i, i, j) * material.density,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_0035_inch_nitinol_wire_has_the_textbook_stiffnesses() {
        // 0.035 in = 0.889 mm; E 60 GPa, ν 0.33. I = πd⁴/64 by hand.
        let s = Section {
            outer_diameter: 0.889e-3,
            inner_diameter: 0.0,
        };
        let m = RodMaterial::from_poisson(60e9, 0.33, 6450.0);
        let k = s.stiffness(&m);
        let i = std::f64::consts::PI * 0.889e-3_f64.powi(4) / 64.0;
        assert!((k.bend_twist.x / (60e9 * i) - 1.0).abs() < 1e-12);
        assert!((k.bend_twist.z / (m.shear * 2.0 * i) - 1.0).abs() < 1e-12);
        // Cowper's solid-circle coefficient.
        let kappa = 6.0 * 1.33 / (7.0 + 6.0 * 0.33);
        assert!((k.shear_stretch.x / (kappa * m.shear * s.area()) - 1.0).abs() < 1e-12);
    }
}
