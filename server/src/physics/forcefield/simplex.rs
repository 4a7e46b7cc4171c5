//! `SimplexShape`: what a linear simplex knows of its rest shape — its
//! measure (volume of a tetrahedron; area × thickness of a membrane
//! triangle), the gradients `m_j = ∇λ_j` of its barycentric coordinates,
//! and the projector onto its rest space (`I` for a tetrahedron, the
//! in-plane projector `P = I − n nᵀ` for a triangle).
//!
//! Written once for both, so every model on it (linear FEM, tensor-mass,
//! St Venant–Kirchhoff) serves tetrahedral volumes and triangular
//! membranes alike: a membrane's strain is the in-plane part
//! `ε = ½ (P G + Gᵀ P)` and its identity is `P`. The edge tensors of the
//! triangular tensor-mass model therefore carry `μ (m_i · m_j) P`, not the
//! `μ (m_i · m_j) I` of SOFA's implementation (see `TensorMassTri`).

use crate::physics::per_element::PerElement;
use crate::{Mat3, Real, Vec3};

#[derive(Debug, Clone, Copy)]
pub struct SimplexShape<const N: usize> {
    /// Rest volume (tetrahedra) or area × thickness (triangles); > 0.
    pub measure: Real,
    /// Gradients of the barycentric coordinates; they sum to zero.
    pub grad: [Vec3; N],
    /// Identity of the rest space: `I` (tetrahedra) or `P` (triangles).
    pub proj: Mat3,
}

/// A tetrahedron's rest shape.
pub type TetShape = SimplexShape<4>;
/// A membrane triangle's rest shape.
pub type TriShape = SimplexShape<3>;

impl SimplexShape<4> {
    /// From the rest positions of the four corners.
    pub fn new(p: [Vec3; 4]) -> Self {
        let dm = Mat3::from_columns(&[p[1] - p[0], p[2] - p[0], p[3] - p[0]]);
        // Rows of Dm⁻¹ are ∇λ_1..3; a valid mesh has det > 0 (validated).
        let inv = dm.try_inverse().unwrap_or_else(Mat3::zeros);
        let g1 = inv.row(0).transpose();
        let g2 = inv.row(1).transpose();
        let g3 = inv.row(2).transpose();
        SimplexShape {
            measure: dm.determinant() / 6.0,
            grad: [-(g1 + g2 + g3), g1, g2, g3],
            proj: Mat3::identity(),
        }
    }
}

impl SimplexShape<4> {
    /// The rest shapes of every tetrahedron of a mesh.
    pub fn of_tets(rest: &[Vec3], tets: &[[usize; 4]]) -> Vec<Self> {
        tets.iter().map(|t| Self::new(t.map(|i| rest[i]))).collect()
    }
}

impl SimplexShape<3> {
    /// The rest shapes of every triangle of a membrane of `thickness`
    /// (one for all, or one per triangle).
    pub fn of_tris(
        rest: &[Vec3],
        tris: &[[usize; 3]],
        thickness: impl Into<PerElement<Real>>,
    ) -> Vec<Self> {
        let thickness = thickness.into();
        tris.iter()
            .enumerate()
            .map(|(e, t)| Self::new(t.map(|i| rest[i]), thickness.at(e)))
            .collect()
    }

    /// From the rest positions of the three corners and the thickness.
    pub fn new(p: [Vec3; 3], thickness: Real) -> Self {
        let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
        let n = e1.cross(&e2);
        let twice_area = n.norm();
        let nh = if twice_area > 0.0 {
            n / twice_area
        } else {
            Vec3::zeros()
        };
        let s = if twice_area > 0.0 {
            1.0 / twice_area
        } else {
            0.0
        };
        // ∇λ_1 ⊥ e2 with ∇λ_1 · e1 = 1, and likewise for λ_2.
        let g1 = e2.cross(&nh) * s;
        let g2 = nh.cross(&e1) * s;
        SimplexShape {
            measure: 0.5 * twice_area * thickness,
            grad: [-(g1 + g2), g1, g2],
            proj: Mat3::identity() - nh * nh.transpose(),
        }
    }
}

impl<const N: usize> SimplexShape<N> {
    /// Displacement (or deformation) gradient `Σ_j w_j ⊗ m_j`.
    #[inline]
    pub fn gradient(&self, w: [Vec3; N]) -> Mat3 {
        let mut g = Mat3::zeros();
        for j in 0..N {
            g += w[j] * self.grad[j].transpose();
        }
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tet_gradients_reproduce_linear_fields() {
        let p = [
            Vec3::new(0.1, 0.0, 0.0),
            Vec3::new(1.0, 0.2, 0.0),
            Vec3::new(0.0, 1.1, 0.3),
            Vec3::new(0.2, 0.1, 0.9),
        ];
        let s = TetShape::new(p);
        let g = Mat3::new(0.3, -1.0, 2.0, 0.5, 0.1, 0.0, -0.7, 0.4, 1.2);
        let w = p.map(|x| g * x + Vec3::new(1.0, 2.0, 3.0));
        assert!((s.gradient(w) - g).norm() < 1e-13);
        assert!(s.grad.iter().sum::<Vec3>().norm() < 1e-13);
        assert!(s.measure > 0.0);
    }

    #[test]
    fn tri_gradients_reproduce_in_plane_part_of_linear_fields() {
        let p = [
            Vec3::new(0.1, 0.0, 0.2),
            Vec3::new(1.0, 0.3, 0.0),
            Vec3::new(0.2, 0.9, 0.5),
        ];
        let s = TriShape::new(p, 0.01);
        let g = Mat3::new(0.3, -1.0, 2.0, 0.5, 0.1, 0.0, -0.7, 0.4, 1.2);
        let w = p.map(|x| g * x + Vec3::new(1.0, 2.0, 3.0));
        // Only the in-plane directions are seen: G P.
        assert!((s.gradient(w) - g * s.proj).norm() < 1e-12);
        let area = 0.5 * (p[1] - p[0]).cross(&(p[2] - p[0])).norm();
        assert!((s.measure - 0.01 * area).abs() < 1e-15);
        for m in s.grad {
            assert!(
                (s.proj * m - m).norm() < 1e-13,
                "gradients lie in the plane"
            );
        }
    }
}
