//! Helpers shared by the engine's integration tests: a small deterministic
//! random generator (so tests need no extra crate and never flake) and
//! mesh fixtures.
#![allow(dead_code)]

use vesselsim::mesh::generate::{kuhn_cell, tube_tet, TubeSpec};
use vesselsim::mesh::TetMesh;
use vesselsim::physics::constraint::FixedNodes;
use vesselsim::physics::forcefield::ForceField;
use vesselsim::physics::linalg::{BlockCsr, CgSettings};
use vesselsim::physics::material::{Lame, Material};
use vesselsim::physics::statics::solve_static;
use vesselsim::physics::system::MechanicalSystem;
use vesselsim::Mat3;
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
        order: 1,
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
    let mut tets = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                tets.extend(kuhn_cell(&nodes, |d| idx(i + d[0], j + d[1], k + d[2])));
            }
        }
    }
    TetMesh::new(nodes, tets)
}

use vesselsim::mesh::generate::tube_tri;
use vesselsim::mesh::TriMesh;

pub fn norm(v: &[Vec3]) -> Real {
    v.iter().map(|x| x.norm_squared()).sum::<Real>().sqrt()
}

pub fn force(ff: &dyn ForceField, x: &[Vec3]) -> Vec<Vec3> {
    let mut f = vec![Vec3::zeros(); x.len()];
    ff.add_force(x, &mut f);
    f
}

/// A small triangular tube (8 × 4 quads), rest nodes randomly moved by up
/// to `amount` of the 2.4 mm cell size.
pub fn perturbed_tri_tube(seed: u64, amount: Real) -> TriMesh {
    let mut spec = small_tube_spec();
    spec.along = 4;
    let mut m = tube_tri(&spec);
    let mut rng = Rng::new(seed);
    for p in m.nodes.iter_mut() {
        *p += rng.vec3() * (amount * 2.4e-3);
    }
    m
}

/// `−f · d` against the Richardson-extrapolated central difference of the
/// energy along `d`, relative. Steps of 1e-3 and 5e-4 × `d`: truncation
/// O(step⁴), round-off ~1e-10 of the energy's scale.
pub fn gradient_error(ff: &dyn ForceField, x: &[Vec3], d: &[Vec3]) -> Real {
    let f = force(ff, x);
    let central = |eps: Real| {
        let xp: Vec<Vec3> = x.iter().zip(d).map(|(a, b)| a + b * eps).collect();
        let xm: Vec<Vec3> = x.iter().zip(d).map(|(a, b)| a - b * eps).collect();
        (ff.energy(&xp) - ff.energy(&xm)) / (2.0 * eps)
    };
    let fd = (4.0 * central(5e-4) - central(1e-3)) / 3.0;
    let analytic: Real = -f.iter().zip(d).map(|(a, b)| a.dot(b)).sum::<Real>();
    (fd - analytic).abs() / analytic.abs().max(1e-300)
}

/// `‖K v − (−∂f/∂x · v)‖ / ‖K v‖` with the same Richardson central
/// differences of the forces.
pub fn stiffness_error(ff: &dyn ForceField, pattern: &BlockCsr, x: &[Vec3], v: &[Vec3]) -> Real {
    let mut k = pattern.clone();
    k.set_zero();
    ff.add_stiffness(x, &mut k, 1.0);
    let mut kv = vec![Vec3::zeros(); x.len()];
    k.mul(v, &mut kv);
    let central = |eps: Real| -> Vec<Vec3> {
        let xp: Vec<Vec3> = x.iter().zip(v).map(|(a, b)| a + b * eps).collect();
        let xm: Vec<Vec3> = x.iter().zip(v).map(|(a, b)| a - b * eps).collect();
        let (fp, fm) = (force(ff, &xp), force(ff, &xm));
        fp.iter()
            .zip(&fm)
            .map(|(a, b)| -(a - b) / (2.0 * eps))
            .collect()
    };
    let (c1, c2) = (central(1e-3), central(5e-4));
    let diff: Vec<Vec3> = c1
        .iter()
        .zip(&c2)
        .zip(&kv)
        .map(|((a, b), k)| (b * 4.0 - a) / 3.0 - k)
        .collect();
    norm(&diff) / norm(&kv)
}

pub fn rotation(axis: Vec3, angle: Real) -> vesselsim::Mat3 {
    *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).matrix()
}

/// The Lamé pair of the tests' vessel wall (E = 500 kPa) at Poisson
/// ratio `nu`.
pub fn lame(nu: Real) -> Lame {
    Material {
        young_modulus: 5.0e5,
        poisson_ratio: nu,
        density: 1060.0,
        thickness: None,
    }
    .lame()
}

/// A static system of one field with the `boundary` nodes held (unit
/// masses, no loads, no damping).
pub fn held_system(
    ff: Box<dyn ForceField>,
    pattern: BlockCsr,
    boundary: &[usize],
    n: usize,
) -> MechanicalSystem {
    let mut fixed = FixedNodes::none(n);
    fixed.fix(boundary, [true; 3]);
    MechanicalSystem {
        mass: vec![1.0; n],
        fields: vec![ff],
        loads: vec![],
        load_scale: Vec::new(),
        fixed,
        rayleigh_mass: 0.0,
        rayleigh_stiffness: 0.0,
        pattern,
        applied: vec![Vec3::zeros(); n],
    }
}

/// The patch test: the `boundary` nodes of `rest` given `u = G X + c`,
/// the interior solved for equilibrium (CG at 1e-13); returns how far
/// (m) the worst node is from that linear field.
pub fn patch_error(
    ff: Box<dyn ForceField>,
    pattern: BlockCsr,
    rest: &[Vec3],
    boundary: &[usize],
    (g, c): (Mat3, Vec3),
) -> Real {
    let sys = held_system(ff, pattern, boundary, rest.len());
    let mut x = rest.to_vec();
    for &i in boundary {
        x[i] += g * rest[i] + c;
    }
    let settings = CgSettings {
        max_iterations: 20_000,
        tolerance: 1e-13,
    };
    solve_static(&sys, &mut x, 1e-12, 3, settings);
    x.iter()
        .zip(rest)
        .map(|(xi, p)| (xi - p - (g * p + c)).norm())
        .fold(0.0, Real::max)
}

/// A straight solid wire of `diameter` (m) in `material`, with no distal
/// segment, of Coulomb friction `friction` against the wall.
pub fn solid_wire(
    length: Real,
    diameter: Real,
    material: vesselsim::instrument::RodMaterial,
    friction: Real,
) -> vesselsim::instrument::InstrumentSpec {
    vesselsim::instrument::InstrumentSpec {
        length,
        section: vesselsim::instrument::Section {
            outer_diameter: diameter,
            inner_diameter: 0.0,
        },
        body: material,
        tip: None,
        shape: vesselsim::instrument::PreShape::Straight,
        friction,
    }
}

/// A 0.035 in (0.889 mm) nitinol guidewire (E 60 GPa, ν 0.33, 6,450
/// kg/m³), frictionless.
pub fn nitinol_wire(length: Real) -> vesselsim::instrument::InstrumentSpec {
    let nitinol = vesselsim::instrument::RodMaterial::from_poisson(60e9, 0.33, 6450.0);
    solid_wire(length, 0.889e-3, nitinol, 0.0)
}

/// The instruments' wall contact in these tests: 10⁴ N/m a node, normal
/// and in stick, coming on over 50 µm.
pub fn wall_contact() -> vesselsim::instrument::ContactStiffness {
    vesselsim::instrument::ContactStiffness {
        normal: 1e4,
        tangential: 1e4,
        onset: 5e-5,
    }
}
