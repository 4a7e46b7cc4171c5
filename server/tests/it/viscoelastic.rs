//! The viscoelastic wall (`[material] prony`), against the analytic
//! answers of linear viscoelasticity: a block held in uniaxial stress
//! relaxes as the hereditary integral of its Prony series says (exactly,
//! since the update is exact for strain piecewise linear in time), a
//! standard linear solid under a constant load creeps along its creep
//! compliance, and the field's pseudo-energy, forces and tangent agree by
//! finite differences with a memory in it. Bad terms are refused by name.

use crate::common;

use common::{gradient_error, stiffness_error, Rng};
use std::path::{Path, PathBuf};
use vesselsim::mesh::quadratic;
use vesselsim::mesh::TetMesh;
use vesselsim::physics::forcefield::tet10::FemCorotationalTet10;
use vesselsim::physics::forcefield::{
    relaxation, FemCorotationalTet, FemLinearTet, ForceField, PronyTerm, Viscoelastic,
};
use vesselsim::physics::linalg::{BlockCsr, CgSettings};
use vesselsim::physics::statics::solve_static;
use vesselsim::scene;
use vesselsim::{Real, Vec3};
use vesselsim_io::mesh::{write_vtu, CellsRef};

const E0: Real = 5.0e5;
const H: Real = 0.01;

const CG: CgSettings = CgSettings {
    max_iterations: 20_000,
    tolerance: 1e-12,
};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vesselsim-visco-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 10 mm cube of 3 × 3 × 3 Kuhn cells, linear or (order 2) quadratic,
/// written as a .vtu in `dir`.
fn block(dir: &Path, order: u8) -> (PathBuf, TetMesh) {
    let b = common::box_tet([3, 3, 3], [H, H, H]);
    let path = dir.join(format!("block{order}.vtu"));
    if order == 2 {
        let mut nodes = b.nodes.clone();
        let mids = quadratic::elevate(&mut nodes, &b.tets, |i, j| (b.nodes[i] + b.nodes[j]) * 0.5);
        let m = TetMesh::quadratic(nodes, &quadratic::elements10(&b.tets, &mids));
        write_vtu(&path, &m.nodes, CellsRef::Tets10(m.elements10()), &[]).unwrap();
        (path, m)
    } else {
        write_vtu(&path, &b.nodes, CellsRef::Tets(&b.tets), &[]).unwrap();
        (path, b)
    }
}

/// The block between two frictionless plates (z held at z = 0 and z = H),
/// the origin pinned and the node at (H, 0, 0) held in y, so the only
/// freedom left is the uniaxial state and its lateral contraction.
fn block_scene(file: &Path, kind: &str, prony: &str, extra: &str) -> String {
    format!(
        r#"
[mesh]
file = "{file}"
[material]
young_modulus = {E0}
poisson_ratio = 0.3
density = 1060.0
prony = {prony}
[model]
kind = "{kind}"
[solver]
dt = 1e-3
rayleigh_mass = 200.0
[[fixed]]
select = {{ box = {{ min = [-1, -1, -1e-9], max = [1, 1, 1e-9] }} }}
axes = ["z"]
[[fixed]]
select = {{ sphere = {{ center = [0, 0, 0], radius = 1e-9 }} }}
[[fixed]]
select = {{ sphere = {{ center = [{H}, 0, 0], radius = 1e-9 }} }}
axes = ["y"]
{extra}
"#,
        file = file.display()
    )
}

/// σ(t) of the series under a strain ramp of rate `rate` over `[0, ramp]`,
/// then held: `∫ E(t − s) ε̇(s) ds`.
fn ramp_stress(terms: &[PronyTerm], rate: Real, ramp: Real, t: Real) -> Real {
    let long = 1.0 - terms.iter().map(|k| k.fraction).sum::<Real>();
    let on = t.min(ramp);
    let memory: Real = terms
        .iter()
        .map(|k| k.fraction * k.tau * ((-(t - on) / k.tau).exp() - (-t / k.tau).exp()))
        .sum();
    E0 * rate * (long * on + memory)
}

/// Pulled to 1 % strain in 10 ms and held for 0.4 s, solved to rest at
/// every 1 ms step, the plate's stress is the hereditary integral of the
/// two-term series at every step, on linear and quadratic tetrahedra and
/// tensor-mass and corotational FEM (linear and quadratic): the recursive update is exact for
/// strain that is linear within each step, so what is left is the static
/// solve's round-off.
#[test]
fn a_held_block_relaxes_as_its_prony_series_says() {
    let terms = [
        PronyTerm {
            fraction: 0.3,
            tau: 0.02,
        },
        PronyTerm {
            fraction: 0.2,
            tau: 0.2,
        },
    ];
    let prony = "[{ fraction = 0.3, tau = 0.02 }, { fraction = 0.2, tau = 0.2 }]";
    let dir = temp_dir("relax");
    let (eps, ramp, h) = (0.01, 0.01, 1e-3);
    // The corotational model under a pure stretch has R = I and S = F:
    // the linear model's strain, so the same answer.
    for (order, kind) in [
        (1, "fem-linear"),
        (1, "tensor-mass"),
        (2, "fem-linear"),
        (1, "fem-corotational"),
        (2, "fem-corotational"),
    ] {
        let (file, _) = block(&dir, order);
        let extra = format!(
            "[[fixed]]\nselect = {{ box = {{ min = [-1, -1, {}], max = [1, 1, 1] }} }}\naxes = [\"z\"]\n",
            H - 1e-9
        );
        let mut sim = scene::build(
            "relax.toml",
            &block_scene(&file, kind, prony, &extra),
            &vesselsim_io::SceneDir::new(&dir),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let rest = sim.mesh.nodes().to_vec();
        let top: Vec<usize> = (0..rest.len())
            .filter(|&i| (rest[i].z - H).abs() < 1e-9)
            .collect();
        let mut x = rest.clone();
        let mut worst: Real = 0.0;
        let mut f = vec![Vec3::zeros(); rest.len()];
        for n in 1..=400 {
            let t = n as Real * h;
            let strain = eps * (t / ramp).min(1.0);
            sim.system.begin_step(h);
            for &i in &top {
                x[i].z = rest[i].z * (1.0 + strain);
            }
            solve_static(&sim.system, &mut x, 1e-12, 4, CG);
            // At rest: the free components' force is round-off next to the
            // plates' (E₀ ε H² = 0.5 N). While the strain is held, the
            // lateral contraction does not change (λ and μ relax alike),
            // so the solve starts at rest and a relative residual says
            // nothing; this absolute one does.
            sim.system.forces(&x, &mut f);
            sim.system.fixed.project(&mut f);
            let unbalanced = f.iter().map(|v| v.norm()).fold(0.0, Real::max);
            assert!(
                unbalanced < 1e-10 * E0 * eps * H * H,
                "{kind} P{order}: {unbalanced:e} N"
            );
            // The plates' pull at the step's end: minus the wall's force
            // on the top nodes (before the memory moves on to the next step).
            sim.system.forces(&x, &mut f);
            let stress = -top.iter().map(|&i| f[i].z).sum::<Real>() / (H * H);
            sim.system.commit(&x);
            let want = ramp_stress(&terms, eps / ramp, ramp, t);
            worst = worst.max((stress - want).abs() / (E0 * eps));
        }
        assert!(
            worst < 1e-9,
            "{kind} P{order}: stress off the hereditary integral by {worst:e} of E₀ε"
        );
    }
    // The series relaxes to its long-term half: a check of the fixture.
    assert!((relaxation(&terms, 1e3) - 0.5).abs() < 1e-12);
}

/// A standard linear solid (one term, g = 0.5, τ = 50 ms) under a constant
/// traction creeps along its creep compliance
/// `J(t) = 1/E∞ − (1/E∞ − 1/E₀) e^{−t/τ_c}`, `E∞ = (1 − g) E₀`,
/// `τ_c = τ E₀ / E∞`, through the dynamic implicit step: the strain
/// doubles from its instantaneous value over ~0.1 s. After the first
/// 30 ms (the load's ringing, damped at 200/s) the top's displacement is
/// within 0.5 % of the analytic creep: the step's inertia and the
/// update's O(h²/τ²) are far below that; an update off by a factor, or no
/// memory at all, is off by tens of percent.
#[test]
fn a_standard_linear_solid_creeps_along_its_compliance() {
    let dir = temp_dir("creep");
    let (file, _) = block(&dir, 1);
    let sigma = 1.0e3;
    let load = format!(
        "[[load]]\nkind = \"traction\"\nvalue = [0, 0, {sigma}]\nselect = {{ box = {{ min = [-1, -1, {}], max = [1, 1, 1] }} }}\n",
        H - 1e-9
    );
    let (e_inf, tau_c) = (0.5 * E0, 0.05 / 0.5);
    let creep = |t: Real| sigma * (1.0 / e_inf - (1.0 / e_inf - 1.0 / E0) * (-t / tau_c).exp());
    for kind in ["fem-linear", "fem-corotational"] {
        let text = block_scene(&file, kind, "[{ fraction = 0.5, tau = 0.05 }]", &load);
        let mut sim =
            scene::build("creep.toml", &text, &vesselsim_io::SceneDir::new(&dir)).unwrap();
        let rest = sim.mesh.nodes().to_vec();
        let top: Vec<usize> = (0..rest.len())
            .filter(|&i| (rest[i].z - H).abs() < 1e-9)
            .collect();
        let mut worst: Real = 0.0;
        for n in 1..=500 {
            sim.step().unwrap();
            let t = n as Real * 1e-3;
            if t < 0.03 {
                continue;
            }
            let u = top
                .iter()
                .map(|&i| sim.state.x[i].z - rest[i].z)
                .sum::<Real>()
                / top.len() as Real;
            worst = worst.max((u / H - creep(t)).abs() / creep(t));
        }
        // The corotational model adds the strain's square (0.4 %: 1e-5).
        assert!(
            worst < 5e-3,
            "{kind}: creep off the SLS compliance by {worst:e}"
        );
    }
}

/// With a memory in it (a few committed states), each viscoelastic field's
/// forces are minus the gradient of its step's pseudo-energy, and its
/// tangent the forces' derivative, by Richardson central differences
/// (1e-6): linear FEM wrapped, and the corotational model on linear and
/// quadratic tetrahedra, also after a large rigid rotation (its memory's stress is applied through the step's
/// start rotation, a constant within the step).
#[test]
fn the_viscoelastic_fields_match_finite_differences_with_a_memory() {
    let m = common::perturbed_tube(11, 0.2);
    let p = BlockCsr::from_edges(m.nodes.len(), &m.edges());
    let lame = common::lame(0.45);
    let terms = [PronyTerm {
        fraction: 0.4,
        tau: 0.01,
    }];
    let fields: Vec<Box<dyn ForceField>> = vec![
        Box::new(Viscoelastic::new(
            Box::new(FemLinearTet::new(&m.nodes, &m.tets, lame, &p)),
            &terms,
            &m.nodes,
            1e-3,
        )),
        Box::new(
            FemCorotationalTet::new(&m.nodes, &m.tets, lame, &p, false).with_prony(&terms, 1e-3),
        ),
    ];
    // The quadratic corotational model on the same tube elevated to P2.
    let mut nodes = m.nodes.clone();
    let mids = quadratic::elevate(&mut nodes, &m.tets, |i, j| (m.nodes[i] + m.nodes[j]) * 0.5);
    let m2 = TetMesh::quadratic(nodes, &quadratic::elements10(&m.tets, &mids));
    let p2 = BlockCsr::from_edges(m2.nodes.len(), &m2.edges());
    let quadratic_field = FemCorotationalTet10::new(&m2.nodes, &m2.elements10(), lame, &p2, false)
        .unwrap()
        .with_prony(&terms, 1e-3);
    let cases: Vec<(Box<dyn ForceField>, &TetMesh, &BlockCsr)> = fields
        .into_iter()
        .map(|f| (f, &m, &p))
        .chain(std::iter::once((
            Box::new(quadratic_field) as Box<dyn ForceField>,
            &m2,
            &p2,
        )))
        .collect();
    let turn = common::rotation(Vec3::new(0.3, -1.0, 0.5), 0.7);
    for (mut v, m, p) in cases {
        let mut rng = Rng::new(5);
        let mut x = m.nodes.clone();
        for step in 0..4 {
            for q in x.iter_mut() {
                *q += rng.vec3() * 1e-4;
            }
            if step == 3 && v.name() == "fem-corotational" {
                x = x.iter().map(|q| turn * q).collect();
            }
            v.begin_step(1e-3);
            v.commit(&x);
        }
        v.begin_step(1e-3);
        let d: Vec<Vec3> = x.iter().map(|_| rng.vec3() * 1e-4).collect();
        let e = gradient_error(v.as_ref(), &x, &d);
        assert!(e < 1e-6, "{}: gradient error {e:e}", v.name());
        let s = stiffness_error(v.as_ref(), p, &x, &d);
        assert!(s < 1e-6, "{}: stiffness error {s:e}", v.name());
        // The memory is real: the same state without it has other forces.
        let mut with = common::force(v.as_ref(), &x);
        v.reset_memory();
        let without = common::force(v.as_ref(), &x);
        for (a, b) in with.iter_mut().zip(&without) {
            *a -= b;
        }
        assert!(
            common::norm(&with) > 1e-3 * common::norm(&without),
            "{}: no memory",
            v.name()
        );
    }
}

#[test]
fn bad_prony_terms_are_refused_by_name() {
    let dir = temp_dir("bad");
    let (file, _) = block(&dir, 1);
    for (kind, prony, field) in [
        (
            "fem-linear",
            "[{ fraction = 1.2, tau = 0.1 }]",
            "material.prony[0].fraction",
        ),
        (
            "fem-linear",
            "[{ fraction = 0.2, tau = 0.0 }]",
            "material.prony[0].tau",
        ),
        (
            "fem-linear",
            "[{ fraction = 0.6, tau = 0.1 }, { fraction = 0.5, tau = 1.0 }]",
            "sum to 1.1",
        ),
        ("fem-stvk", "[{ fraction = 0.2, tau = 0.1 }]", "fem-stvk"),
        ("fem-linear", "[{ fraction = 0.2, time = 0.1 }]", "time"),
    ] {
        let text = block_scene(&file, kind, prony, "");
        match scene::build("bad.toml", &text, &vesselsim_io::SceneDir::new(&dir)) {
            Ok(_) => panic!("{prony} with {kind} was accepted"),
            Err(e) => assert!(e.to_string().contains(field), "{e}"),
        }
    }
}
