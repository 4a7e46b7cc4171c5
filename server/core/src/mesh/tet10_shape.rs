//! The 10-node tetrahedron's geometry: its quadratic shape functions and
//! the quadrature every integral over it uses, at rest, on straight or
//! curved elements (the force fields of
//! [`crate::physics::forcefield::tet10`] and the mesh's own validation).
//!
//! Node order (VTK's quadratic tetra, type 24): corners 0–3, then the
//! mid-edge nodes of edges 01, 12, 02, 03, 13, 23
//! ([`super::quadratic::MID_EDGES`]).
//!
//! Quadrature: the 14-point rule of degree 5 with positive weights
//! (Walkington 2000; libMesh's fifth-order tetrahedral rule). On a curved
//! element `det J · J⁻ᵀ ∇_ξ N` is cubic in the reference coordinates, so
//! a rule of degree 3 or more is what integrates `∫ ∇N dV` exactly and
//! passes the patch test: the 4-point rule of degree 2 (Abaqus' C3D10),
//! enough for straight elements, left a linear field 1e-5 of its size off
//! on the generator's curved tube (`server/tests/it/quadratic.rs`).

use super::quadratic::MID_EDGES;
use crate::{Mat3, Real, Vec3};

/// Points of the rule.
pub const POINTS: usize = 14;

/// The 14-point rule: barycentric coordinates `(L0, L1, L2, L3)` of the
/// points and their weights as fractions of the reference volume (they
/// sum to one). Orbits: 4 points `(a, a, a, 1 − 3a)` for each of two `a`,
/// and 6 points `(b, b, ½ − b, ½ − b)`.
pub fn gauss_points() -> [([Real; 4], Real); POINTS] {
    const A1: Real = 0.092_735_250_310_891_22;
    const W1: Real = 0.073_493_043_116_361_96;
    const A2: Real = 0.310_885_919_263_300_6;
    const W2: Real = 0.112_687_925_718_015_85;
    const B: Real = 0.045_503_704_125_649_65;
    const W3: Real = 0.042_546_020_777_081_467;
    let mut out = [([0.0; 4], 0.0); POINTS];
    let mut k = 0;
    for (a, w) in [(A1, W1), (A2, W2)] {
        for i in 0..4 {
            let mut l = [a; 4];
            l[i] = 1.0 - 3.0 * a;
            out[k] = (l, w);
            k += 1;
        }
    }
    let c = 0.5 - B;
    for [i, j] in MID_EDGES {
        let mut l = [c; 4];
        l[i] = B;
        l[j] = B;
        out[k] = (l, W3);
        k += 1;
    }
    out
}

/// Values of the ten shape functions at barycentric point `l`.
pub fn shape_values(l: [Real; 4]) -> [Real; 10] {
    let mut n = [0.0; 10];
    for i in 0..4 {
        n[i] = l[i] * (2.0 * l[i] - 1.0);
    }
    for (k, [i, j]) in MID_EDGES.iter().enumerate() {
        n[4 + k] = 4.0 * l[*i] * l[*j];
    }
    n
}

/// Derivatives of the ten shape functions with respect to the reference
/// coordinates `ξ = (L1, L2, L3)` (so `L0 = 1 − ξ₁ − ξ₂ − ξ₃`).
pub fn shape_derivatives(l: [Real; 4]) -> [Vec3; 10] {
    // ∂L_m/∂ξ: L0 → (−1, −1, −1), L1..3 → unit vectors.
    let dl = |m: usize| -> Vec3 {
        match m {
            0 => Vec3::new(-1.0, -1.0, -1.0),
            1 => Vec3::x(),
            2 => Vec3::y(),
            _ => Vec3::z(),
        }
    };
    let mut d = [Vec3::zeros(); 10];
    for (i, di) in d.iter_mut().enumerate().take(4) {
        *di = dl(i) * (4.0 * l[i] - 1.0);
    }
    for (k, [i, j]) in MID_EDGES.iter().enumerate() {
        d[4 + k] = (dl(*i) * l[*j] + dl(*j) * l[*i]) * 4.0;
    }
    d
}

/// One quadrature point of an element at rest: its weight (the volume it
/// stands for, `w det J`) and the gradients `∇N_a` of the shape functions
/// in rest coordinates.
#[derive(Debug, Clone, Copy)]
pub struct Tet10Point {
    pub weight: Real,
    pub grad: [Vec3; 10],
}

/// The element's quadrature points at rest, or the smallest `det J` when
/// the element is inverted or degenerate at one of them (`det J ≤ 0`).
pub fn quadrature(p: &[Vec3; 10]) -> Result<[Tet10Point; POINTS], Real> {
    let mut out = [Tet10Point {
        weight: 0.0,
        grad: [Vec3::zeros(); 10],
    }; POINTS];
    let mut worst = Real::INFINITY;
    for (q, (l, w)) in gauss_points().into_iter().enumerate() {
        let d = shape_derivatives(l);
        // J = Σ_a X_a ⊗ ∂N_a/∂ξ.
        let mut j = Mat3::zeros();
        for a in 0..10 {
            j += p[a] * d[a].transpose();
        }
        let det = j.determinant();
        worst = worst.min(det);
        let Some(inv) = j.try_inverse() else {
            continue;
        };
        let inv_t = inv.transpose();
        let mut grad = [Vec3::zeros(); 10];
        for a in 0..10 {
            grad[a] = inv_t * d[a];
        }
        // The reference tetrahedron's volume is 1/6.
        out[q] = Tet10Point {
            weight: det * w / 6.0,
            grad,
        };
    }
    if !(worst > 0.0) {
        return Err(worst);
    }
    Ok(out)
}

/// The shape functions' reference derivatives at the quadrature points,
/// computed once: what [`smallest_det_j`] multiplies by.
fn point_derivatives() -> &'static [[Vec3; 10]; POINTS] {
    static TABLE: std::sync::OnceLock<[[Vec3; 10]; POINTS]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| gauss_points().map(|(l, _)| shape_derivatives(l)))
}

/// The smallest `det J` over the element's quadrature points at positions
/// `p`: where [`quadrature`] would refuse it (`≤ 0`), without the inverses
/// and gradients, for a check run every step.
pub fn smallest_det_j(p: &[Vec3; 10]) -> Real {
    let mut worst = Real::INFINITY;
    for d in point_derivatives() {
        let mut j = Mat3::zeros();
        for a in 0..10 {
            j += p[a] * d[a].transpose();
        }
        worst = worst.min(j.determinant());
    }
    worst
}

/// The volume of a 10-node element by its quadrature.
pub fn volume(p: &[Vec3; 10]) -> Real {
    match quadrature(p) {
        Ok(q) => q.iter().map(|g| g.weight).sum(),
        Err(_) => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The guard's cheap check is the quadrature's own: the same smallest
    /// `det J`, to round-off, on a straight element (det J = 6 V at every
    /// point: 1 for the unit tetrahedron) and on one folded by a mid-edge
    /// node pushed past the far corner (where `quadrature` refuses it and
    /// says its smallest `det J`).
    #[test]
    fn the_smallest_det_j_is_the_quadratures() {
        let c = [Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z()];
        let mut p = [Vec3::zeros(); 10];
        p[..4].copy_from_slice(&c);
        for (k, [i, j]) in MID_EDGES.iter().enumerate() {
            p[4 + k] = (c[*i] + c[*j]) * 0.5;
        }
        assert!((smallest_det_j(&p) - 1.0).abs() < 1e-14);
        assert!(quadrature(&p).is_ok());
        p[4] = Vec3::new(1.4, 0.0, 0.0);
        let folded = smallest_det_j(&p);
        assert!(folded < 0.0, "{folded}");
        assert_eq!(quadrature(&p).err(), Some(folded));
    }
}
