//! External loads: a total force spread over a selection, a pressure on
//! boundary faces that follows the deforming surface, a dead traction's
//! nodal forces, and gravity.

use crate::{Real, Vec3};

#[derive(Debug, Clone)]
pub enum Load {
    /// The same force on each listed node (the scene's total divided by the
    /// number of nodes, so the resultant is exactly the total).
    Force { nodes: Vec<usize>, per_node: Vec3 },
    /// Pressure `p` (Pa) on faces: each face gets `−p A n` (n its unit
    /// normal `(b − a) × (c − a)` at the current positions), a third on
    /// each corner. On a solid's boundary face n points out of the solid,
    /// so pressure in a lumen pushes the wall away from the axis.
    ///
    /// `rest_area_normals`, when present, freezes `A n` at the rest shape
    /// (a dead load): the consistent load for linear theory. A following
    /// load on a linear model lacks the geometric stiffness of the wall's
    /// tension that balances it physically, and can go unstable on soft
    /// (membrane) modes.
    Pressure {
        faces: Vec<[usize; 3]>,
        pressure: Real,
        rest_area_normals: Option<Vec<Vec3>>,
    },
    /// Pressure `p` (Pa) on the 6-node faces of a quadratic mesh (corners
    /// `a, b, c`, then the mid-edge nodes of `ab, bc, ca`), consistent with
    /// the quadratic shape functions: node `k` gets `−p ∫ N_k n dA` over the
    /// curved face (a flat face gives its corners nothing and each mid-edge
    /// node a third). `rest_loads`, when present, freezes `∫ N_k n dA` at the
    /// rest shape (a dead load), as `rest_area_normals` does for `Pressure`.
    QuadraticPressure {
        faces: Vec<[usize; 6]>,
        pressure: Real,
        rest_loads: Option<Vec<[Vec3; 6]>>,
    },
    /// Fixed forces on listed nodes: a dead traction integrated on the rest
    /// faces at build ([`crate::physics::traction`]).
    Nodal {
        nodes: Vec<usize>,
        forces: Vec<Vec3>,
    },
    /// Uniform acceleration (m/s²) times each node's consistent weight
    /// `∫ ρ N_i dV` (kg, [`crate::physics::mass::body_force_weights`]):
    /// the lumped mass on linear elements, the element integral on
    /// quadratic ones (negative at their corners). `None`: the lumped mass.
    Gravity {
        acceleration: Vec3,
        weights: Option<Vec<Real>>,
    },
}

/// The 6-point rule of degree 4 on a triangle (Dunavant 1985): barycentric
/// points and weights summing to one. `N_k n dA` on a 6-node face is of
/// degree 4 in the face's coordinates, so this integrates it exactly.
pub(crate) const FACE_RULE: [([Real; 3], Real); 6] = {
    const A: Real = 0.445_948_490_915_965;
    const WA: Real = 0.223_381_589_678_011;
    const B: Real = 0.091_576_213_509_771;
    const WB: Real = 0.109_951_743_655_322;
    [
        ([A, A, 1.0 - 2.0 * A], WA),
        ([A, 1.0 - 2.0 * A, A], WA),
        ([1.0 - 2.0 * A, A, A], WA),
        ([B, B, 1.0 - 2.0 * B], WB),
        ([B, 1.0 - 2.0 * B, B], WB),
        ([1.0 - 2.0 * B, B, B], WB),
    ]
};

/// `∫ N_k n dA` for the six nodes of a 6-node face at positions `p`
/// (`n dA = x_ξ × x_η dξ dη`, outward for a face wound `a, b, c`).
pub fn quadratic_face_loads(p: &[Vec3; 6]) -> [Vec3; 6] {
    let mut out = [Vec3::zeros(); 6];
    for (l, w) in FACE_RULE {
        let (n, dxi, deta) = quadratic_face_shape(l);
        let (mut xi, mut eta) = (Vec3::zeros(), Vec3::zeros());
        for k in 0..6 {
            xi += p[k] * dxi[k];
            eta += p[k] * deta[k];
        }
        // The reference triangle's area is ½.
        let nda = xi.cross(&eta) * (0.5 * w);
        for k in 0..6 {
            out[k] += nda * n[k];
        }
    }
    out
}

/// A 6-node face's shape functions at barycentric point `l` (`l[1] = ξ`,
/// `l[2] = η`) and their derivatives in ξ and η.
pub(crate) fn quadratic_face_shape(l: [Real; 3]) -> ([Real; 6], [Real; 6], [Real; 6]) {
    let n = [
        l[0] * (2.0 * l[0] - 1.0),
        l[1] * (2.0 * l[1] - 1.0),
        l[2] * (2.0 * l[2] - 1.0),
        4.0 * l[0] * l[1],
        4.0 * l[1] * l[2],
        4.0 * l[2] * l[0],
    ];
    let dxi = [
        -(4.0 * l[0] - 1.0),
        4.0 * l[1] - 1.0,
        0.0,
        4.0 * (l[0] - l[1]),
        4.0 * l[2],
        -4.0 * l[2],
    ];
    let deta = [
        -(4.0 * l[0] - 1.0),
        0.0,
        4.0 * l[2] - 1.0,
        -4.0 * l[1],
        4.0 * l[1],
        4.0 * (l[0] - l[2]),
    ];
    (n, dxi, deta)
}

impl Load {
    /// `A n` of each face at positions `x` (for a dead pressure load).
    pub fn area_normals(faces: &[[usize; 3]], x: &[Vec3]) -> Vec<Vec3> {
        faces
            .iter()
            .map(|&[a, b, c]| (x[b] - x[a]).cross(&(x[c] - x[a])) * 0.5)
            .collect()
    }

    /// `f ← f + s f_ext(x)`, `s` the load's factor at this time.
    pub fn add_force(&self, x: &[Vec3], mass: &[Real], s: Real, f: &mut [Vec3]) {
        match self {
            Load::Force { nodes, per_node } => {
                for &i in nodes {
                    f[i] += per_node * s;
                }
            }
            Load::Nodal { nodes, forces } => {
                for (&i, fi) in nodes.iter().zip(forces) {
                    f[i] += fi * s;
                }
            }
            Load::Pressure {
                faces,
                pressure,
                rest_area_normals,
            } => {
                for (k, &[a, b, c]) in faces.iter().enumerate() {
                    // ½ (b − a) × (c − a) is A n.
                    let an = match rest_area_normals {
                        Some(fixed) => fixed[k],
                        None => (x[b] - x[a]).cross(&(x[c] - x[a])) * 0.5,
                    };
                    let share = an * (-pressure * s / 3.0);
                    f[a] += share;
                    f[b] += share;
                    f[c] += share;
                }
            }
            Load::QuadraticPressure {
                faces,
                pressure,
                rest_loads,
            } => {
                for (k, face) in faces.iter().enumerate() {
                    let loads = match rest_loads {
                        Some(fixed) => fixed[k],
                        None => quadratic_face_loads(&face.map(|i| x[i])),
                    };
                    for (&i, l) in face.iter().zip(loads) {
                        f[i] -= l * (*pressure * s);
                    }
                }
            }
            Load::Gravity {
                acceleration,
                weights,
            } => {
                let w = weights.as_deref().unwrap_or(mass);
                for (fi, &m) in f.iter_mut().zip(w) {
                    *fi += acceleration * (m * s);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flat_six_node_face_loads_only_its_mid_edge_nodes() {
        // ∫ N_k dA over a flat triangle: 0 at the corners, A/3 at the
        // mid-edge nodes (the quadratic shape functions' integrals).
        let (a, b, c) = (
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.5, 1.5, 0.0),
        );
        let p = [a, b, c, (a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5];
        let an = (b - a).cross(&(c - a)) * 0.5;
        let l = quadratic_face_loads(&p);
        for k in 0..3 {
            assert!(l[k].norm() < 1e-15, "corner {k}: {:?}", l[k]);
            assert!(
                (l[3 + k] - an / 3.0).norm() < 1e-15,
                "mid {k}: {:?}",
                l[3 + k]
            );
        }
    }
}
