//! Issue 16, part 2: the non-linear reduced model — the fine St
//! Venant–Kirchhoff model projected exactly on a basis of modes, static
//! shapes and modal derivatives. Checked against the fine StVK force
//! fields (`StvkTet`, `StvkTet10`, written and tested on their own
//! against finite differences of their energy) evaluated at the basis'
//! displacements, and, in time, against the fine StVK model run in full.

use vesselsim::collision::BarycentricMapping;
use vesselsim::mesh::Mesh;
use vesselsim::physics::material::Material;
use vesselsim::physics::per_element::PerElement;
use vesselsim::physics::reduced::stvk::{self, ReducedStvk, StvkScratch};
use vesselsim::scene;
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};

const MATERIAL: Material = Material {
    young_modulus: 5.0e5,
    poisson_ratio: 0.3,
    density: 1060.0,
    thickness: None,
};

fn tube(around: usize, along: usize, through: usize, order: u8) -> String {
    format!("{{ kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = {around}, along = {along}, through = {through}, order = {order} }}")
}

fn stvk_scene(mesh: &str) -> String {
    format!("[mesh]\ngenerate = {mesh}\n\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.3\ndensity = 1060.0\n\n[model]\nkind = \"fem-stvk\"\n\n[solver]\nlinear = \"cholesky\"\ndt = 1e-3\nrayleigh_mass = 20.0\n\n[[fixed]]\nselect = {{ box = {{ min = [-1, -1, -1e-6], max = [1, 1, 1e-6] }} }}\n")
}

fn build(name: &str, text: &str) -> Simulation {
    let mut sim = scene::build(
        name,
        text,
        &vesselsim_io::SceneDir::new(std::path::Path::new(".")),
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"));
    sim.prepare();
    sim
}

/// A deterministic pseudo-random field (a fixed LCG), `scale` m at most.
fn field(n: usize, seed: u64, scale: Real) -> Vec<Real> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..3 * n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as Real / (1u64 << 53) as Real * 2.0 - 1.0) * scale
        })
        .collect()
}

/// A smooth field: a bend and a twist of the tube plus noise, so that the
/// basis holds large rotations as well as local strain.
fn smooth(rest: &[Vec3], k: usize) -> Vec<Real> {
    let noise = field(rest.len(), k as u64 + 7, 2e-5);
    let mut out = vec![0.0; 3 * rest.len()];
    for (i, p) in rest.iter().enumerate() {
        let s = p.z / 0.03;
        let u = match k % 3 {
            0 => Vec3::new(s * s * 2e-3, 0.0, -s * p.x * 0.1),
            1 => Vec3::new(-p.y, p.x, 0.0) * (s * 0.3),
            _ => p * (s * (1.0 - s) * 0.2),
        };
        for c in 0..3 {
            out[3 * i + c] = u[c] + noise[3 * i + c];
        }
    }
    out
}

fn basis(rest: &[Vec3], r: usize) -> nalgebra::DMatrix<Real> {
    let cols: Vec<Vec<Real>> = (0..r).map(|k| smooth(rest, k)).collect();
    nalgebra::DMatrix::from_fn(3 * rest.len(), r, |i, j| cols[j][i])
}

fn displaced(rest: &[Vec3], phi: &nalgebra::DMatrix<Real>, q: &[Real]) -> Vec<Vec3> {
    let u = phi * nalgebra::DVector::from_column_slice(q);
    rest.iter()
        .enumerate()
        .map(|(i, p)| p + Vec3::new(u[3 * i], u[3 * i + 1], u[3 * i + 2]))
        .collect()
}

/// `Φᵀ ∂W/∂u` of the fine model at `x` (the gradient: minus its force).
fn fine_gradient(sim: &Simulation, phi: &nalgebra::DMatrix<Real>, x: &[Vec3]) -> Vec<Real> {
    let mut f = vec![Vec3::zeros(); x.len()];
    sim.system.fields[0].add_force(x, &mut f);
    (0..phi.ncols())
        .map(|j| {
            -(0..x.len())
                .map(|i| (0..3).map(|c| phi[(3 * i + c, j)] * f[i][c]).sum::<Real>())
                .sum::<Real>()
        })
        .collect()
}

/// `W`, `∇W` and `∇²W` of the projection, with its own linear part.
fn reduced(w: &ReducedStvk, q: &[Real]) -> (Real, Vec<Real>, Vec<Real>) {
    let r = w.rank;
    let mut s = StvkScratch::new(r);
    let zero = vec![0.0; r];
    let (mut f, mut k) = (vec![0.0; r], vec![0.0; r * r]);
    w.evaluate(&zero, q, &mut f, &mut k, &mut s);
    let mut energy = w.energy_beyond_linear(q, &mut s);
    for m in 0..r {
        for n in 0..r {
            let l = w.linear[m * r + n];
            energy += 0.5 * q[m] * l * q[n];
            f[m] += l * q[n];
            k[m * r + n] += l;
        }
    }
    (energy, f, k)
}

fn relative(a: &[Real], b: &[Real]) -> Real {
    let d: Real = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let n: Real = b.iter().map(|y| y * y).sum();
    (d / n).sqrt()
}

/// On linear and quadratic tetrahedra, for displacements large enough
/// that the energy's higher-order part is a third of it or more, the
/// projection's energy and force are the fine StVK's at `X + Φ q`. Both
/// are the same quadrature of the same polynomial, summed in different
/// orders: 1e-9 is round-off with room, and a missing or wrong term (a
/// factor in `T` or `Q`, a pair's weight) moves them by tens of percents.
/// The tangent is checked against central differences of the force
/// (truncation `O(ε²)` of a cubic: 1e-6 at ε = 1e-4 of `q`).
#[test]
fn the_projection_is_the_fine_stvk_in_the_basis() {
    for (mesh, order) in [(tube(8, 4, 1, 1), 1), (tube(8, 3, 1, 2), 2)] {
        let sim = build("fine", &stvk_scene(&mesh));
        let Mesh::Tet(t) = &sim.mesh else {
            unreachable!()
        };
        assert_eq!(t.order(), order);
        let rest = t.nodes.clone();
        let phi = basis(&rest, 5);
        let points = stvk::strain_points(t, &PerElement::All(1.0));
        let w = ReducedStvk::project(&points, MATERIAL.lame(), &phi, |_| {});
        let q = [0.9, -0.7, 0.5, 0.8, -0.6];
        let x = displaced(&rest, &phi, &q);
        let (energy, grad, tangent) = reduced(&w, &q);
        let fine_energy = sim.system.elastic_energy(&x);
        let mut s = StvkScratch::new(5);
        let beyond = w.energy_beyond_linear(&q, &mut s);
        assert!(
            beyond.abs() > 0.3 * fine_energy,
            "P{order}: the test's displacement is non-linear enough ({beyond:e} of {fine_energy:e})"
        );
        assert!(
            ((energy - fine_energy) / fine_energy).abs() < 1e-9,
            "P{order}: energy {energy:e} against the fine model's {fine_energy:e}"
        );
        let e = relative(&grad, &fine_gradient(&sim, &phi, &x));
        assert!(e < 1e-9, "P{order}: force off by {e:e}");
        let r = 5;
        let eps = 1e-4;
        for n in 0..r {
            let (mut qp, mut qm) = (q, q);
            qp[n] += eps;
            qm[n] -= eps;
            let (_, gp, _) = reduced(&w, &qp);
            let (_, gm, _) = reduced(&w, &qm);
            let fd: Vec<Real> = gp
                .iter()
                .zip(&gm)
                .map(|(a, b)| (a - b) / (2.0 * eps))
                .collect();
            let col: Vec<Real> = (0..r).map(|m| tangent[m * r + n]).collect();
            let e = relative(&col, &fd);
            assert!(e < 1e-6, "P{order}: tangent column {n} off by {e:e}");
        }
    }
}

/// `hessian_load` is the mixed second derivative of the fine StVK's
/// gradient: its force is cubic in the displacement, so the four-point
/// mixed difference is exact up to round-off (1e-7 relative with the
/// displacement's size of 10 µm: the differences lose about 8 digits).
#[test]
fn the_hessian_load_is_the_second_derivative_of_the_fine_force() {
    for (mesh, order) in [(tube(8, 4, 1, 1), 1), (tube(8, 3, 1, 2), 2)] {
        let sim = build("fine", &stvk_scene(&mesh));
        let Mesh::Tet(t) = &sim.mesh else {
            unreachable!()
        };
        let rest = t.nodes.clone();
        let (a, b) = (field(rest.len(), 1, 1e-5), field(rest.len(), 2, 1e-5));
        let h = stvk::hessian_load(
            &stvk::strain_points(t, &PerElement::All(1.0)),
            MATERIAL.lame(),
            &a,
            &b,
        );
        let gradient = |sa: Real, sb: Real| {
            let x: Vec<Vec3> = rest
                .iter()
                .enumerate()
                .map(|(i, p)| p + Vec3::from_fn(|c, _| sa * a[3 * i + c] + sb * b[3 * i + c]))
                .collect();
            let mut f = vec![Vec3::zeros(); x.len()];
            sim.system.fields[0].add_force(&x, &mut f);
            f.iter()
                .flat_map(|v| [-v.x, -v.y, -v.z])
                .collect::<Vec<Real>>()
        };
        let (pp, pm, mp, mm) = (
            gradient(1.0, 1.0),
            gradient(1.0, -1.0),
            gradient(-1.0, 1.0),
            gradient(-1.0, -1.0),
        );
        let fd: Vec<Real> = (0..h.len())
            .map(|k| (pp[k] - pm[k] - mp[k] + mm[k]) / 4.0)
            .collect();
        let e = relative(&h, &fd);
        assert!(e < 1e-7, "P{order}: H[a, b] off by {e:e}");
    }
}

/// The drag of the sweep (a cantilever tube sheared sideways at its free
/// rim, 20 mN: a tip deflection of about a sixth of its length), run in
/// full on the fine P2 StVK model and by its reduced model on a coarse
/// display mesh: the reduced history of the rim's mean displacement
/// stays within [`DRAG_TOLERANCE`] of the full one, and the linear
/// reduced model of the same fine mesh, modes and load — what the
/// derivatives and snapshots add to — is at least five times as far off.
#[test]
fn the_reduced_stvk_follows_the_fine_stvk_through_a_large_drag() {
    let fine_mesh = tube(12, 8, 2, 2);
    let drag = format!(
        "\n[[load]]\nkind = \"traction\"\nvalue = [{:e}, 0.0, 0.0]\nselect = {{ box = {{ min = [-1, -1, 0.029999], max = [1, 1, 0.030001] }} }}\n",
        0.02 / (std::f64::consts::PI * (0.0036 * 0.0036 - 0.003 * 0.003))
    );
    let full_text = stvk_scene(&fine_mesh) + &drag;
    let reduced_text = |kind: &str, derivatives: &str| {
        stvk_scene(&tube(6, 4, 1, 1)).replace("fem-stvk", kind)
            + &drag
            + &format!(
                "\n[reduced]\nmodes = 12\n{derivatives}\n[reduced.fine]\ngenerate = {fine_mesh}\n"
            )
    };
    let mut full = build("full", &full_text);
    let mut nonlinear = build("reduced-stvk", &reduced_text("fem-stvk", "derivatives = 4"));
    let mut linear = build("reduced-linear", &reduced_text("fem-linear", ""));
    let rim: Vec<Vec3> = (0..8)
        .map(|k| {
            let a = k as Real * std::f64::consts::PI / 4.0;
            Vec3::new(0.0033 * a.cos(), 0.0033 * a.sin(), 0.0299)
        })
        .collect();
    let map = |sim: &Simulation| {
        let Mesh::Tet(t) = &sim.mesh else {
            unreachable!()
        };
        BarycentricMapping::onto_tets(&rim, t)
    };
    let mean = |sim: &Simulation, m: &BarycentricMapping| -> Vec3 {
        let mut sum = Vec3::zeros();
        for i in 0..m.len() {
            for (n, w) in m.entries(i) {
                sum += (sim.state.x[n as usize] - sim.mesh.nodes()[n as usize]) * w;
            }
        }
        sum / m.len() as Real
    };
    let (mf, mn, ml) = (map(&full), map(&nonlinear), map(&linear));
    let (mut hf, mut hn, mut hl) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..100 {
        full.step().unwrap();
        nonlinear.step().unwrap();
        linear.step().unwrap();
        hf.push(mean(&full, &mf));
        hn.push(mean(&nonlinear, &mn));
        hl.push(mean(&linear, &ml));
    }
    let error = |h: &[Vec3]| -> Real {
        let scale = hf.iter().map(|u| u.norm()).fold(0.0, Real::max);
        let sum: Real = h.iter().zip(&hf).map(|(a, b)| (a - b).norm_squared()).sum();
        (sum / h.len() as Real).sqrt() / scale
    };
    let (en, el) = (error(&hn), error(&hl));
    let tip = hf.iter().map(|u| u.norm()).fold(0.0, Real::max);
    assert!(tip > 3e-3, "the drag is large: {tip:e} m");
    assert!(
        en < DRAG_TOLERANCE,
        "reduced StVK against the full StVK: {en:e} (linear reduced: {el:e})"
    );
    assert!(el > 5.0 * en, "linear {el:e} against non-linear {en:e}");
}

/// Relative RMS of the rim's history. Measured 0.38 % with the default
/// basis (12 modes, the derivatives of four and of the load, three static
/// snapshots: Newton stops at ~1.6× the load, where the tube starts to
/// kink), 2.1 % without the snapshots, 8.6 % for the linear reduced model;
/// 2 % is five times what it is and fails if the snapshots, the
/// derivatives or the projection go.
const DRAG_TOLERANCE: Real = 0.02;
