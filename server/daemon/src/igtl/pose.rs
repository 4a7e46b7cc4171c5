//! The tool's pose as OpenIGTLink carries it: a homogeneous matrix in
//! millimetres (the unit of 3D Slicer and PLUS), against the engine's
//! position in metres and unit quaternion `[w, x, y, z]`. A matrix whose
//! rotation is not one (not orthonormal, or a reflection) is refused here,
//! as a frame that cannot be decoded; the pose it gives is then checked
//! like every transport's by [`crate::command::check`].

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// How far `RᵀR` may be from the identity: a tracker's float32 matrix
/// carries ~1e-7 of rounding, a re-orthonormalised one far less; 1e-3
/// (the quaternion tolerance of `servo_cp`) refuses only a matrix that is
/// not a rotation.
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-3;

const MM_PER_M: f64 = 1e3;

/// Position (m) and orientation of a TRANSFORM's matrix (mm).
pub fn from_matrix(m: &[[f64; 4]; 3]) -> Result<([f64; 3], [f64; 4]), String> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err("TRANSFORM: non-finite matrix entry".into());
    }
    let r = Matrix3::from_fn(|i, j| m[i][j]);
    let off = (r.transpose() * r - Matrix3::identity()).abs().max();
    if off > ORTHONORMAL_TOLERANCE || r.determinant() <= 0.0 {
        return Err(format!(
            "TRANSFORM: the 3×3 part is not a rotation (|RᵀR − I| = {off:.2e}, det = {:.3}); expected an orthonormal matrix with det +1",
            r.determinant()
        ));
    }
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let position = [m[0][3] / MM_PER_M, m[1][3] / MM_PER_M, m[2][3] / MM_PER_M];
    Ok((position, [q.w, q.i, q.j, q.k]))
}

/// The TRANSFORM matrix (mm) of a position (m) and unit quaternion.
pub fn to_matrix(position_m: [f64; 3], orientation: [f64; 4]) -> [[f64; 4]; 3] {
    let [w, x, y, z] = orientation;
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    let r = q.to_rotation_matrix();
    let t = Vector3::from(position_m) * MM_PER_M;
    let mut m = [[0.0; 4]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().take(3).enumerate() {
            *v = r[(i, j)];
        }
        row[3] = t[i];
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quarter_turn_about_z_in_millimetres() {
        // Rz(90°): x → y. Its quaternion is [cos 45°, 0, 0, sin 45°].
        let m = [
            [0.0, -1.0, 0.0, 2.5],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 15.0],
        ];
        let (p, q) = from_matrix(&m).unwrap();
        assert_eq!(p, [0.0025, 0.0, 0.015]);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let sign = q[0].signum();
        for (got, want) in q.iter().zip([h, 0.0, 0.0, h]) {
            assert!((got * sign - want).abs() < 1e-12, "{q:?}");
        }
        let back = to_matrix(p, q);
        for (a, b) in back.iter().flatten().zip(m.iter().flatten()) {
            assert!((a - b).abs() < 1e-12, "{back:?}");
        }
    }

    #[test]
    fn a_matrix_that_is_not_a_rotation_is_refused() {
        let scaled = [
            [2.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ];
        assert!(from_matrix(&scaled).unwrap_err().contains("not a rotation"));
        let mirror = [
            [-1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ];
        assert!(from_matrix(&mirror).unwrap_err().contains("det"));
        let nan = [
            [f64::NAN, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ];
        assert!(from_matrix(&nan).unwrap_err().contains("non-finite"));
    }
}
