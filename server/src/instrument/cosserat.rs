//! One element of a discrete Cosserat rod: two nodes, each a position and
//! an orientation, and the strains between them, their energy, its
//! gradient and a Gauss–Newton tangent.
//!
//! Strains in the material frame (Simo–Reissner; discretised as in Lang,
//! Linn & Arnold 2011, "Discrete Cosserat rods in quaternion form"):
//! - curvature and twist `κ = (2/l₀) Im(q̄ₐ q_b)` — the relative rotation
//!   `θ n` between the nodes as `2 sin(θ/2) n / l₀`, exact to `θ²/24`;
//! - shear and stretch `Γ = R_mᵀ (x_b − xₐ)/l₀ − e₃`, in the frame
//!   `q_m = (qₐ + q_b)/|qₐ + q_b|` half-way between the nodes, so a bent
//!   element whose chord bisects its end frames has no shear (no locking)
//!   and no stretch.
//!
//! Energy `½ l₀ [(Γ − Γ₀)ᵀ S (Γ − Γ₀) + (κ − κ₀)ᵀ B (κ − κ₀)]` with the
//! section's diagonal `S = (κGA, κGA, EA)` and `B = (EI, EI, GJ)`; `κ₀`
//! is the pre-shape. Variations are spatial: `δx`, and `δφ` with
//! `q ← exp(δφ/2) q`, so the gradient's rotational part is the torque.
//! The tangent is `l₀ (J_Γᵀ S J_Γ + J_κᵀ B J_κ)` plus, in an element under
//! tension, the axial force's geometric stiffness: what holds a taut
//! wire sideways (`T l₀²/EI` of the bending block: 2.5 for a 0.3 mm line at
//! 1 N, so Newton diverges without it). Under compression the geometric
//! term is left out, so the tangent stays positive semi-definite and the
//! direct solve never meets a buckling pivot; Newton converges on it more
//! slowly. Also left out: the bending moment's geometric term (relative
//! size `κ l₀`, the turn of one element) and the curvature of the half-way
//! frame's map (it multiplies `n × Δx`, zero for the axial force `n ∥ d₃`
//! unless the element shears, which is why the shear force is left out of
//! the geometric term: with it the cantilever's Newton stalls).

use nalgebra::{Quaternion, SMatrix, SVector, UnitQuaternion};

use super::section::SectionStiffness;
use crate::{Mat3, Real, Vec3};

pub type Jacobian = SMatrix<Real, 3, 12>;
pub type ElementVector = SVector<Real, 12>;
pub type ElementMatrix = SMatrix<Real, 12, 12>;

/// What an element is at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElementRest {
    /// Rest length `l₀` (m).
    pub length: Real,
    /// Rest curvature and twist `κ₀` (1/m), the pre-shape.
    pub curvature: Vec3,
    pub section: SectionStiffness,
}

/// An element's strains at a configuration and their Jacobians with
/// respect to `[δxₐ, δφₐ, δx_b, δφ_b]`.
#[derive(Debug, Clone, Copy)]
pub struct ElementStrain {
    pub shear_stretch: Vec3,
    pub curvature: Vec3,
    pub d_shear_stretch: Jacobian,
    pub d_curvature: Jacobian,
    /// The half-way frame, the chord, and the maps `δφ_m = Tₐ δφₐ + T_b δφ_b`
    /// the geometric stiffness needs.
    midframe: Mat3,
    chord: Vec3,
    map_a: Mat3,
    map_b: Mat3,
}

/// `Im((0, u) ⊗ r) = (w I − [v]) u` for `r = (w, v)`, as a matrix in `u`.
fn left_pure_product(r: &Quaternion<Real>) -> Mat3 {
    Mat3::identity() * r.w - r.imag().cross_matrix()
}

/// The rest curvature `κ₀` that makes an element of length `l₀` bend by
/// `angle` about `axis` (a unit vector of the material frame).
pub fn curvature_of_bend(axis: Vec3, angle: Real, l0: Real) -> Vec3 {
    axis * (2.0 * (0.5 * angle).sin() / l0)
}

impl ElementStrain {
    pub fn at(
        xa: &Vec3,
        qa: &UnitQuaternion<Real>,
        xb: &Vec3,
        qb: &UnitQuaternion<Real>,
        l0: Real,
    ) -> ElementStrain {
        let qa = *qa.quaternion();
        let mut qb = *qb.quaternion();
        // q and −q are one rotation: take the one nearer qₐ.
        if qa.dot(&qb) < 0.0 {
            qb = -qb;
        }
        let p = qa.conjugate() * qb;
        let curvature = p.imag() * (2.0 / l0);
        let sum = qa + qb;
        let norm = sum.norm();
        let qm = sum / norm;
        let rm = UnitQuaternion::new_unchecked(qm)
            .to_rotation_matrix()
            .into_inner();
        let ra = UnitQuaternion::new_unchecked(qa)
            .to_rotation_matrix()
            .into_inner();
        let dx = xb - xa;
        let shear_stretch = rm.transpose() * dx / l0 - Vec3::z();

        // δφ_m = Tₐ δφₐ + T_b δφ_b for the half-way frame.
        let ta = left_pure_product(&(qa * qm.conjugate())) / norm;
        let tb = left_pure_product(&(qb * qm.conjugate())) / norm;
        let rmt = rm.transpose() / l0;
        let turn = rmt * dx.cross_matrix();
        let mut dg = Jacobian::zeros();
        dg.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-rmt));
        dg.fixed_view_mut::<3, 3>(0, 3).copy_from(&(turn * ta));
        dg.fixed_view_mut::<3, 3>(0, 6).copy_from(&rmt);
        dg.fixed_view_mut::<3, 3>(0, 9).copy_from(&(turn * tb));

        let c = left_pure_product(&p) * ra.transpose() / l0;
        let mut dk = Jacobian::zeros();
        dk.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-c));
        dk.fixed_view_mut::<3, 3>(0, 9).copy_from(&c);
        ElementStrain {
            shear_stretch,
            curvature,
            d_shear_stretch: dg,
            d_curvature: dk,
            midframe: rm,
            chord: dx,
            map_a: ta,
            map_b: tb,
        }
    }

    /// The element's energy at a configuration, without the Jacobians (the
    /// line search's trials need only this).
    pub fn energy_at(
        xa: &Vec3,
        qa: &UnitQuaternion<Real>,
        xb: &Vec3,
        qb: &UnitQuaternion<Real>,
        rest: &ElementRest,
    ) -> Real {
        let l0 = rest.length;
        let qa = *qa.quaternion();
        let mut qb = *qb.quaternion();
        if qa.dot(&qb) < 0.0 {
            qb = -qb;
        }
        let k = (qa.conjugate() * qb).imag() * (2.0 / l0) - rest.curvature;
        let qm = UnitQuaternion::new_normalize(qa + qb);
        let g = qm.inverse_transform_vector(&(xb - xa)) / l0 - Vec3::z();
        let s = &rest.section;
        0.5 * l0
            * (g.component_mul(&g).dot(&s.shear_stretch) + k.component_mul(&k).dot(&s.bend_twist))
    }

    /// The strain's departure from rest: `(Γ − e₃·0, κ − κ₀)`.
    fn departure(&self, rest: &ElementRest) -> (Vec3, Vec3) {
        (self.shear_stretch, self.curvature - rest.curvature)
    }

    pub fn energy(&self, rest: &ElementRest) -> Real {
        let (g, k) = self.departure(rest);
        let s = &rest.section;
        0.5 * rest.length
            * (g.component_mul(&g).dot(&s.shear_stretch) + k.component_mul(&k).dot(&s.bend_twist))
    }

    /// `∂E/∂[δxₐ, δφₐ, δx_b, δφ_b]`: minus the forces and torques on the
    /// nodes.
    pub fn gradient(&self, rest: &ElementRest) -> ElementVector {
        let (g, k) = self.departure(rest);
        let s = &rest.section;
        (self.d_shear_stretch.transpose() * g.component_mul(&s.shear_stretch)
            + self.d_curvature.transpose() * k.component_mul(&s.bend_twist))
            * rest.length
    }

    /// The tangent (see the module's note); `geometric` adds the tension's
    /// geometric stiffness.
    pub fn tangent(&self, rest: &ElementRest, geometric: bool) -> ElementMatrix {
        let s = &rest.section;
        let sg = Mat3::from_diagonal(&s.shear_stretch);
        let sk = Mat3::from_diagonal(&s.bend_twist);
        let material = (self.d_shear_stretch.transpose() * sg * self.d_shear_stretch
            + self.d_curvature.transpose() * sk * self.d_curvature)
            * rest.length;
        let tension = self.shear_stretch.z * s.shear_stretch.z;
        if geometric && tension > 0.0 {
            material + self.geometric_stiffness(Vec3::new(0.0, 0.0, tension))
        } else {
            material
        }
    }

    /// The second derivative of `σᵀ Γ l₀ = (R_m σ)·Δx` at a frozen section
    /// force σ: in `(Δx, φ_m)`, `[[0, −[n]×], [[n]×, sym(n Δxᵀ) − (n·Δx) I]]`
    /// with `n = R_m σ`, mapped onto the nodes.
    fn geometric_stiffness(&self, force: Vec3) -> ElementMatrix {
        let n = self.midframe * force;
        let cross = n.cross_matrix();
        let turn = (n * self.chord.transpose() + self.chord * n.transpose()) * 0.5
            - Mat3::identity() * n.dot(&self.chord);
        // The map is [−I, Tₐ, I, T_b] on (Δx, φ_m); its product with the
        // local matrix, block by block (the dense product cost six times
        // as much, a third of the step).
        let (ta, tb) = (&self.map_a, &self.map_b);
        let (xa, xb) = (cross * ta, cross * tb);
        let (turn_a, turn_b) = (turn * ta, turn * tb);
        let mut k = ElementMatrix::zeros();
        let mut put = |r: usize, c: usize, m: &Mat3| {
            k.fixed_view_mut::<3, 3>(r, c).copy_from(m);
            k.fixed_view_mut::<3, 3>(c, r).copy_from(&m.transpose());
        };
        put(0, 3, &xa);
        put(0, 9, &xb);
        put(6, 3, &(-xa));
        put(6, 9, &(-xb));
        put(3, 9, &(ta.transpose() * turn_b));
        k.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(ta.transpose() * turn_a));
        k.fixed_view_mut::<3, 3>(9, 9)
            .copy_from(&(tb.transpose() * turn_b));
        k
    }
}
