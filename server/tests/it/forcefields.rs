//! Force-field checks on randomly perturbed meshes: forces against central
//! finite differences of the energy, stiffness products against finite
//! differences of the forces, zero force at rest and under rigid motion,
//! the ghost force of linear strain under rotation, tensor-mass equal to
//! per-element FEM, and the patch test.

use crate::common;

use common::{box_tet, lame, patch_error, perturbed_tube, Rng};
use vesselsim::mesh::TetMesh;
use vesselsim::physics::forcefield::{FemLinearTet, ForceField, StvkTet, TensorMassTet};
use vesselsim::physics::linalg::BlockCsr;
use vesselsim::physics::material::Lame;
use vesselsim::{Mat3, Real, Vec3};

type Build = fn(&TetMesh, Lame, &BlockCsr) -> Box<dyn ForceField>;

fn fields() -> Vec<(&'static str, Build)> {
    vec![
        ("tensor-mass", |m, l, p| {
            Box::new(TensorMassTet::new(&m.nodes, &m.tets, l, p))
        }),
        ("fem-linear", |m, l, p| {
            Box::new(FemLinearTet::new(&m.nodes, &m.tets, l, p))
        }),
        ("tensor-mass-stvk", |m, l, p| {
            Box::new(StvkTet::new(&m.nodes, &m.tets, l, p))
        }),
    ]
}

fn norm(v: &[Vec3]) -> Real {
    v.iter().map(|x| x.norm_squared()).sum::<Real>().sqrt()
}

fn force(ff: &dyn ForceField, x: &[Vec3]) -> Vec<Vec3> {
    let mut f = vec![Vec3::zeros(); x.len()];
    ff.add_force(x, &mut f);
    f
}

/// Deformed configuration: rest + a random displacement of `amount` × the
/// wall cell size (0.4 mm) per node.
fn deformed(m: &TetMesh, seed: u64, amount: Real) -> Vec<Vec3> {
    let mut rng = Rng::new(seed);
    m.nodes
        .iter()
        .map(|p| p + rng.vec3() * (amount * 4e-4))
        .collect()
}

#[test]
fn force_is_minus_energy_gradient() {
    // Central differences, Richardson-extrapolated from steps of 1e-3 and
    // 5e-4 × the perturbation direction (4e-7 m per node, against
    // deformations of ~4e-5 m): truncation is O(step⁴) ~ 1e-12 and the
    // round-off of the large volumetric energy at ν = 0.49 stays ~1e-10;
    // 1e-6 leaves margin for both and still catches any wrong term.
    for (name, build) in fields() {
        for (seed, nu) in [(1, 0.3), (2, 0.45), (3, 0.49)] {
            let m = perturbed_tube(seed, 0.2);
            let pattern = BlockCsr::from_edges(m.nodes.len(), &m.edges());
            let ff = build(&m, lame(nu), &pattern);
            let x = deformed(&m, seed + 10, 0.1);
            let f = force(ff.as_ref(), &x);
            let mut rng = Rng::new(seed + 20);
            for _ in 0..3 {
                let d: Vec<Vec3> = x.iter().map(|_| rng.vec3() * 4e-4).collect();
                let central = |eps: Real| {
                    let xp: Vec<Vec3> = x.iter().zip(&d).map(|(a, b)| a + b * eps).collect();
                    let xm: Vec<Vec3> = x.iter().zip(&d).map(|(a, b)| a - b * eps).collect();
                    (ff.energy(&xp) - ff.energy(&xm)) / (2.0 * eps)
                };
                let fd = (4.0 * central(5e-4) - central(1e-3)) / 3.0;
                let analytic: Real = -f.iter().zip(&d).map(|(a, b)| a.dot(b)).sum::<Real>();
                let rel = (fd - analytic).abs() / analytic.abs().max(1e-300);
                assert!(
                    rel < 1e-6,
                    "{name} ν={nu}: dE/dd = {fd:e}, −f·d = {analytic:e}, rel {rel:e}"
                );
            }
        }
    }
}

#[test]
fn stiffness_is_minus_force_derivative() {
    // Same step argument as above; the forces are cubic in x for StVK.
    for (name, build) in fields() {
        for (seed, nu) in [(4, 0.3), (5, 0.45)] {
            let m = perturbed_tube(seed, 0.2);
            let pattern = BlockCsr::from_edges(m.nodes.len(), &m.edges());
            let ff = build(&m, lame(nu), &pattern);
            let x = deformed(&m, seed + 10, 0.2);
            let mut k = pattern.clone();
            k.set_zero();
            ff.add_stiffness(&x, &mut k, 1.0);
            let mut rng = Rng::new(seed + 30);
            let v: Vec<Vec3> = x.iter().map(|_| rng.vec3() * 4e-4).collect();
            let mut kv = vec![Vec3::zeros(); x.len()];
            k.mul(&v, &mut kv);
            let eps = 1e-4;
            let xp: Vec<Vec3> = x.iter().zip(&v).map(|(a, b)| a + b * eps).collect();
            let xm: Vec<Vec3> = x.iter().zip(&v).map(|(a, b)| a - b * eps).collect();
            let (fp, fm) = (force(ff.as_ref(), &xp), force(ff.as_ref(), &xm));
            let fd: Vec<Vec3> = fp
                .iter()
                .zip(&fm)
                .map(|(a, b)| -(a - b) / (2.0 * eps))
                .collect();
            let diff: Vec<Vec3> = fd.iter().zip(&kv).map(|(a, b)| a - b).collect();
            let rel = norm(&diff) / norm(&kv);
            assert!(rel < 1e-6, "{name} ν={nu}: ‖Kv − FD‖/‖Kv‖ = {rel:e}");
            // K is symmetric: vᵀ K w = wᵀ K v.
            let w: Vec<Vec3> = x.iter().map(|_| rng.vec3()).collect();
            let mut kw = vec![Vec3::zeros(); x.len()];
            k.mul(&w, &mut kw);
            let a: Real = v.iter().zip(&kw).map(|(p, q)| p.dot(q)).sum();
            let b: Real = w.iter().zip(&kv).map(|(p, q)| p.dot(q)).sum();
            assert!(
                (a - b).abs() <= 1e-10 * a.abs().max(b.abs()),
                "{name}: asymmetric K"
            );
        }
    }
}

#[test]
fn zero_force_at_rest_and_under_rigid_translation() {
    for (name, build) in fields() {
        let m = perturbed_tube(6, 0.2);
        let pattern = BlockCsr::from_edges(m.nodes.len(), &m.edges());
        let ff = build(&m, lame(0.45), &pattern);
        // Reference scale: the force of a 1 % random deformation.
        let scale = norm(&force(ff.as_ref(), &deformed(&m, 7, 0.01)));
        let at_rest = norm(&force(ff.as_ref(), &m.nodes));
        let t = Vec3::new(0.01, -0.02, 0.005);
        let moved: Vec<Vec3> = m.nodes.iter().map(|p| p + t).collect();
        let translated = norm(&force(ff.as_ref(), &moved));
        // Round-off: forces are sums of terms ~scale/ε_strain; 1e-9 of
        // the 1 % force is far above f64 noise and far below any real force.
        assert!(
            at_rest < 1e-9 * scale,
            "{name}: {at_rest:e} at rest vs {scale:e}"
        );
        assert!(
            translated < 1e-9 * scale,
            "{name}: {translated:e} translated vs {scale:e}"
        );
        assert!(ff.energy(&m.nodes).abs() < 1e-20);
    }
}

fn rotation(axis: Vec3, angle: Real) -> Mat3 {
    *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).matrix()
}

#[test]
fn stvk_is_rotation_invariant_and_linear_strain_has_ghost_forces() {
    let m = perturbed_tube(8, 0.2);
    let pattern = BlockCsr::from_edges(m.nodes.len(), &m.edges());
    let r = rotation(Vec3::new(0.3, -1.0, 0.5), 0.7);
    let t = Vec3::new(0.002, 0.0, -0.001);
    let rotated: Vec<Vec3> = m.nodes.iter().map(|p| r * p + t).collect();
    let stvk = StvkTet::new(&m.nodes, &m.tets, lame(0.45), &pattern);
    let scale = norm(&force(&stvk, &deformed(&m, 9, 0.01)));
    let f_rot = norm(&force(&stvk, &rotated));
    assert!(
        f_rot < 1e-9 * scale,
        "StVK under rotation: {f_rot:e} vs {scale:e}"
    );
    // Deformation plus rotation: forces rotate with the body.
    let x = deformed(&m, 10, 0.1);
    let xr: Vec<Vec3> = x.iter().map(|p| r * p + t).collect();
    let (f, fr) = (force(&stvk, &x), force(&stvk, &xr));
    let diff: Vec<Vec3> = f.iter().zip(&fr).map(|(a, b)| r * a - b).collect();
    assert!(norm(&diff) < 1e-9 * norm(&f));
    assert!((stvk.energy(&x) - stvk.energy(&xr)).abs() < 1e-9 * stvk.energy(&x));

    // The documented ghost force: linear strain sees a 0.7 rad rotation as
    // deformation, f = −K (R X + t − X), as large as a big real strain.
    let tm = TensorMassTet::new(&m.nodes, &m.tets, lame(0.45), &pattern);
    let ghost = force(&tm, &rotated);
    let u: Vec<Vec3> = rotated.iter().zip(&m.nodes).map(|(a, b)| a - b).collect();
    let mut ku = vec![Vec3::zeros(); u.len()];
    tm.tensors().mul(&u, &mut ku);
    let diff: Vec<Vec3> = ghost.iter().zip(&ku).map(|(g, k)| g + k).collect();
    assert!(norm(&diff) < 1e-9 * norm(&ku));
    assert!(
        norm(&ghost) > 10.0 * scale,
        "ghost force {:e} vs 1 % strain force {scale:e}",
        norm(&ghost)
    );
}

#[test]
fn tensor_mass_equals_linear_fem_to_round_off() {
    let m = perturbed_tube(11, 0.25);
    let pattern = BlockCsr::from_edges(m.nodes.len(), &m.edges());
    let tm = TensorMassTet::new(&m.nodes, &m.tets, lame(0.45), &pattern);
    let fem = FemLinearTet::new(&m.nodes, &m.tets, lame(0.45), &pattern);
    for seed in 12..15 {
        let x = deformed(&m, seed, 0.3);
        let (a, b) = (force(&tm, &x), force(&fem, &x));
        let diff: Vec<Vec3> = a.iter().zip(&b).map(|(p, q)| p - q).collect();
        // Both sum the same products in a different order: 1e-12 relative
        // is a few hundred ulps of the largest term.
        assert!(
            norm(&diff) < 1e-12 * norm(&b),
            "forces differ by {:e}",
            norm(&diff) / norm(&b)
        );
        assert!((tm.energy(&x) - fem.energy(&x)).abs() < 1e-12 * fem.energy(&x));
    }
    let (mut ka, mut kb) = (pattern.clone(), pattern.clone());
    ka.set_zero();
    kb.set_zero();
    tm.add_stiffness(&m.nodes, &mut ka, 1.0);
    fem.add_stiffness(&m.nodes, &mut kb, 1.0);
    let kmax = kb.values.iter().map(|b| b.amax()).fold(0.0, Real::max);
    let dmax = ka
        .values
        .iter()
        .zip(&kb.values)
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, Real::max);
    assert!(
        dmax < 1e-12 * kmax,
        "matrices differ by {dmax:e} of {kmax:e}"
    );
}

#[test]
fn patch_test_reproduces_a_linear_field() {
    // A 3×3×3-cell box with randomly moved interior nodes; the boundary
    // nodes get u = G X + c, the interior is solved for equilibrium. Linear
    // elements reproduce the linear field exactly; the tolerance 1e-8 of
    // the imposed displacement is what CG at 1e-13 leaves after round-off.
    let mut m = box_tet([3, 3, 3], [0.01, 0.01, 0.01]);
    let mut rng = Rng::new(21);
    let on_boundary = |p: &Vec3| (0..3).any(|c| p[c] < 1e-9 || p[c] > 0.01 - 1e-9);
    for p in m.nodes.iter_mut() {
        if !on_boundary(p) {
            *p += rng.vec3() * 0.0008;
        }
    }
    let g = Mat3::new(0.01, -0.004, 0.002, 0.003, -0.006, 0.001, 0.0, 0.002, 0.008);
    let c = Vec3::new(1e-4, -2e-4, 5e-5);
    for (name, build) in &fields()[..2] {
        let pattern = BlockCsr::from_edges(m.nodes.len(), &m.edges());
        let ff = build(&m, lame(0.4), &pattern);
        let boundary: Vec<usize> = (0..m.nodes.len())
            .filter(|&i| on_boundary(&m.nodes[i]))
            .collect();
        let worst = patch_error(ff, pattern, &m.nodes, &boundary, (g, c));
        assert!(
            worst < 1e-8 * 1e-4,
            "{name}: interior off the linear field by {worst:e} m"
        );
    }
}
