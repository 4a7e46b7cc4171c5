//! The rotation of a deformation gradient, `F = R S` (polar decomposition,
//! `R` a rotation, `S` symmetric), as corotational elements need it.
//!
//! Scaled Newton iteration `R ← ½ (R + R⁻ᵀ)` from `F` converges
//! quadratically for `det F > 0`; an inverted or degenerate element goes
//! through the SVD instead, with the sign fixed so that `det R = +1`.

use crate::{Mat3, Real};

/// Rotation factor of `f`.
pub fn rotation(f: &Mat3) -> Mat3 {
    if f.determinant() > 1e-12 * f.norm_squared().powf(1.5).max(Real::MIN_POSITIVE) {
        let mut r = *f;
        for _ in 0..30 {
            let Some(inv) = r.try_inverse() else { break };
            let next = (r + inv.transpose()) * 0.5;
            let change = (next - r).norm();
            r = next;
            if change <= 1e-14 * r.norm() {
                return r;
            }
        }
        if (r.transpose() * r - Mat3::identity()).norm() < 1e-10 {
            return r;
        }
    }
    let svd = f.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Mat3::identity();
    };
    let mut d = Mat3::identity();
    if (u * v_t).determinant() < 0.0 {
        // Reflect the direction of the smallest singular value.
        let k = (0..3)
            .min_by(|&a, &b| svd.singular_values[a].total_cmp(&svd.singular_values[b]))
            .unwrap_or(2);
        d[(k, k)] = -1.0;
    }
    u * d * v_t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_rotation_and_symmetric_stretch() {
        let r0 = *nalgebra::Rotation3::from_euler_angles(0.3, -1.1, 2.0).matrix();
        let s0 = Mat3::new(1.2, 0.1, 0.0, 0.1, 0.9, 0.05, 0.0, 0.05, 1.05);
        let r = rotation(&(r0 * s0));
        assert!((r - r0).norm() < 1e-12);
        // Inverted element: still a proper rotation.
        let flip = Mat3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, -0.5));
        let r = rotation(&(r0 * flip));
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        assert!((r.transpose() * r - Mat3::identity()).norm() < 1e-12);
    }
}
