//! Helpers shared by the engine's integration tests: a small deterministic
//! random generator (so tests need no extra crate and never flake) and
//! mesh fixtures.
#![allow(dead_code)]

use vesselsim::mesh::generate::{tube_tet, TubeSpec};
use vesselsim::mesh::TetMesh;
use vesselsim::{Real, Vec3};

/// xorshift64*: deterministic, good enough to perturb meshes.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in [-1, 1).
    pub fn uniform(&mut self) -> Real {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (r >> 11) as Real / (1u64 << 53) as Real * 2.0 - 1.0
    }
    pub fn vec3(&mut self) -> Vec3 {
        Vec3::new(self.uniform(), self.uniform(), self.uniform())
    }
}

pub fn small_tube_spec() -> TubeSpec {
    TubeSpec {
        inner_radius: 0.003,
        wall: 0.0008,
        length: 0.006,
        around: 8,
        along: 3,
        through: 2,
        bend_radius: None,
    }
}

/// A small tube whose rest nodes are randomly moved by up to `amount` of
/// the wall cell size, so no test passes by the symmetry of a structured mesh.
pub fn perturbed_tube(seed: u64, amount: Real) -> TetMesh {
    let spec = small_tube_spec();
    let mut m = tube_tet(&spec);
    let h = spec.wall / spec.through as Real;
    let mut rng = Rng::new(seed);
    for p in m.nodes.iter_mut() {
        *p += rng.vec3() * (amount * h);
    }
    m
}

/// A structured box of tetrahedra (Kuhn split of `nx × ny × nz` cells)
/// spanning `[0, size]`.
pub fn box_tet(n: [usize; 3], size: [Real; 3]) -> TetMesh {
    let idx = |i: usize, j: usize, k: usize| (k * (n[1] + 1) + j) * (n[0] + 1) + i;
    let mut nodes = Vec::new();
    for k in 0..=n[2] {
        for j in 0..=n[1] {
            for i in 0..=n[0] {
                nodes.push(Vec3::new(
                    size[0] * i as Real / n[0] as Real,
                    size[1] * j as Real / n[1] as Real,
                    size[2] * k as Real / n[2] as Real,
                ));
            }
        }
    }
    const PERMS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut tets = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                for p in PERMS {
                    let mut d = [0usize; 3];
                    let mut t = [idx(i, j, k); 4];
                    for (s, &ax) in p.iter().enumerate() {
                        d[ax] = 1;
                        t[s + 1] = idx(i + d[0], j + d[1], k + d[2]);
                    }
                    let [a, b, c, e] = t.map(|q| nodes[q]);
                    if (b - a).cross(&(c - a)).dot(&(e - a)) < 0.0 {
                        t.swap(2, 3);
                    }
                    tets.push(t);
                }
            }
        }
    }
    TetMesh::new(nodes, tets)
}
