//! `TetShape`: what a linear tetrahedron knows of its rest shape — its
//! volume and the gradients `m_j = ∇λ_j` of its barycentric coordinates.

use crate::{Mat3, Real, Vec3};

#[derive(Debug, Clone, Copy)]
pub struct TetShape {
    /// Rest volume V (> 0 for a valid, positively oriented element).
    pub volume: Real,
    /// Gradients of the four barycentric coordinates; they sum to zero.
    pub grad: [Vec3; 4],
}

impl TetShape {
    /// From the rest positions of the four corners.
    pub fn new(p: [Vec3; 4]) -> Self {
        let dm = Mat3::from_columns(&[p[1] - p[0], p[2] - p[0], p[3] - p[0]]);
        let volume = dm.determinant() / 6.0;
        // Rows of Dm⁻¹ are ∇λ_1..3; a valid mesh has det > 0 (validated).
        let inv = dm.try_inverse().unwrap_or_else(Mat3::zeros);
        let g1 = inv.row(0).transpose();
        let g2 = inv.row(1).transpose();
        let g3 = inv.row(2).transpose();
        TetShape {
            volume,
            grad: [-(g1 + g2 + g3), g1, g2, g3],
        }
    }

    /// Displacement (or deformation) gradient `Σ_j w_j ⊗ m_j`.
    #[inline]
    pub fn gradient(&self, w: [Vec3; 4]) -> Mat3 {
        w[0] * self.grad[0].transpose()
            + w[1] * self.grad[1].transpose()
            + w[2] * self.grad[2].transpose()
            + w[3] * self.grad[3].transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradients_reproduce_linear_fields() {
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
        assert!(s.volume > 0.0);
    }
}
