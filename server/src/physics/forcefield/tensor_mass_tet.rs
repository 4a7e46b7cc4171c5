//! `TensorMassTet`: the linear tensor-mass model (Cotin, Delingette, Ayache)
//! on tetrahedra. The element stiffness blocks are summed once, at build
//! time, into vertex tensors `K_ii` and edge tensors `K_ij` stored on the
//! edge graph; the elastic force is then a walk over vertices and edges,
//!
//! ```text
//! f_i = −( K_ii u_i + Σ_{j ∈ N(i)} K_ij u_j )
//! ```
//!
//! which costs what a spring network costs. Both `K_ij` and `K_ji = K_ijᵀ`
//! are stored so that the walk reads memory in order. The walk uses the
//! displacement `u = x − X`, not `K X − K x`: the latter cancels two large
//! numbers and loses `|x| / |u|` of the forces' precision (1e-7 relative for
//! a 0.4 mm deflection of a 10 cm beam). Linear strain is not rotation invariant: a rigidly rotated mesh
//! feels ghost forces (see the tests).

use super::{FemLinearTet, ForceField, TetShape};
use crate::physics::linalg::BlockCsr;
use crate::physics::material::Lame;
use crate::{Real, Vec3};

pub struct TensorMassTet {
    /// Vertex and edge tensors, on the mesh's edge-graph pattern.
    tensors: BlockCsr,
    rest: Vec<Vec3>,
}

impl TensorMassTet {
    pub fn new(rest: &[Vec3], tets: &[[usize; 4]], lame: Lame, pattern: &BlockCsr) -> Self {
        let mut tensors = pattern.clone();
        tensors.set_zero();
        for &t in tets {
            let shape = TetShape::new(t.map(|i| rest[i]));
            for a in 0..4 {
                for b in 0..4 {
                    let slot = tensors
                        .slot(t[a], t[b])
                        .expect("the pattern holds every edge of every tetrahedron");
                    tensors.values[slot] += FemLinearTet::element_block(&shape, lame, a, b);
                }
            }
        }
        TensorMassTet {
            tensors,
            rest: rest.to_vec(),
        }
    }

    /// The stored tensors (vertex tensors on the diagonal, edge tensors off it).
    pub fn tensors(&self) -> &BlockCsr {
        &self.tensors
    }
}

impl ForceField for TensorMassTet {
    fn name(&self) -> &'static str {
        "tensor-mass"
    }

    fn energy(&self, x: &[Vec3]) -> Real {
        // ½ uᵀ K u, row by row.
        let k = &self.tensors;
        let mut e = 0.0;
        for i in 0..k.n() {
            let ui = x[i] - self.rest[i];
            let mut ku = Vec3::zeros();
            for s in k.row(i) {
                let j = k.col(s);
                ku += k.values[s] * (x[j] - self.rest[j]);
            }
            e += ui.dot(&ku);
        }
        0.5 * e
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        let k = &self.tensors;
        for (i, fi) in f.iter_mut().enumerate() {
            let mut ku = Vec3::zeros();
            for s in k.row(i) {
                let j = k.col(s);
                ku += k.values[s] * (x[j] - self.rest[j]);
            }
            *fi -= ku;
        }
    }

    fn add_stiffness(&self, _x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        for (kv, tv) in k.values.iter_mut().zip(&self.tensors.values) {
            *kv += tv * scale;
        }
    }

    fn is_linear(&self) -> bool {
        true
    }
}
