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
    Pressure {
        faces: Vec<[usize; 3]>,
        pressure: Real,
    },
    /// Uniform acceleration (m/s²) times the lumped mass.
    Gravity { acceleration: Vec3 },
}

impl Load {
    /// `f ← f + f_ext(x)`.
    pub fn add_force(&self, x: &[Vec3], mass: &[Real], f: &mut [Vec3]) {
        match self {
            Load::Force { nodes, per_node } => {
                for &i in nodes {
                    f[i] += per_node;
                }
            }
            Load::Pressure { faces, pressure } => {
                for &[a, b, c] in faces {
                    // ½ (b − a) × (c − a) is A n.
                    let an = (x[b] - x[a]).cross(&(x[c] - x[a])) * 0.5;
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
