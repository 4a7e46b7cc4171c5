//! External loads: a total force spread over a selection, a pressure on
//! boundary faces that follows the deforming surface, and gravity.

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
    /// Uniform acceleration (m/s²) times the lumped mass.
    Gravity { acceleration: Vec3 },
}

impl Load {
    /// `A n` of each face at positions `x` (for a dead pressure load).
    pub fn area_normals(faces: &[[usize; 3]], x: &[Vec3]) -> Vec<Vec3> {
        faces
            .iter()
            .map(|&[a, b, c]| (x[b] - x[a]).cross(&(x[c] - x[a])) * 0.5)
            .collect()
    }

    /// `f ← f + f_ext(x)`.
    pub fn add_force(&self, x: &[Vec3], mass: &[Real], f: &mut [Vec3]) {
        match self {
            Load::Force { nodes, per_node } => {
                for &i in nodes {
                    f[i] += per_node;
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
                    let share = an * (-pressure / 3.0);
                    f[a] += share;
                    f[b] += share;
                    f[c] += share;
                }
            }
            Load::Gravity { acceleration } => {
                for (fi, &m) in f.iter_mut().zip(mass) {
                    *fi += acceleration * m;
                }
            }
        }
    }
}
