//! `[[load]] kind = "traction"`: a force per rest area on boundary faces,
//! integrated with the elements' shape functions. Checked against the
//! analytic uniaxial state (a uniform end traction on a prism is carried
//! by a uniform stress, which linear and quadratic tetrahedra both hold
//! exactly, so only an inconsistent load can miss it), and its bad input.

use std::path::Path;
use vesselsim::physics::linalg::CgSettings;
use vesselsim::physics::statics::solve_static;
use vesselsim::scene;
use vesselsim::{Real, Vec3};

const E: Real = 5.0e5;
const NU: Real = 0.3;
const LENGTH: Real = 0.02;
const INNER: Real = 0.003;

/// A tube standing on `z = 0` (held axially there, and pinned laterally
/// at three inner-rim nodes only so far as rigid motion needs: the
/// uniaxial state's lateral contraction stays free), loaded on its top
/// rim by `load`.
fn uniaxial_scene(order: u8, load: &str) -> String {
    let pin = |x: Real, y: Real, axis: &str| {
        format!(
            "[[fixed]]\nselect = {{ box = {{ min = [{}, {}, -1e-7], max = [{}, {}, 1e-7] }} }}\naxes = [\"{axis}\"]\n",
            x - 1e-7,
            y - 1e-7,
            x + 1e-7,
            y + 1e-7
        )
    };
    format!(
        "[mesh]\ngenerate = {{ kind = \"tube-tet\", inner_radius = {INNER}, wall = 0.0006, length = {LENGTH}, around = 12, along = 6, through = 1, order = {order} }}\n\n\
         [material]\nyoung_modulus = {E:e}\npoisson_ratio = {NU}\ndensity = 1060.0\n\n[model]\nkind = \"fem-linear\"\n\n[solver]\ndt = 1e-3\n\n\
         [[fixed]]\nselect = {{ box = {{ min = [-1, -1, -1e-7], max = [1, 1, 1e-7] }} }}\naxes = [\"z\"]\n{}{}{}\n{load}",
        pin(INNER, 0.0, "y"),
        pin(0.0, INNER, "x"),
        pin(-INNER, 0.0, "y"),
    )
}

const TOP: &str = "select = { box = { min = [-1, -1, 0.0199999], max = [1, 1, 0.0200001] } }";

/// The largest distance of a node's static displacement from the
/// uniaxial answer `u = (−ν t x / E, −ν t y / E, t z / E)`, relative to
/// the top's axial displacement.
fn uniaxial_error(order: u8, load: &str, t: Real) -> Real {
    let mut sim = scene::build(
        "uniaxial",
        &uniaxial_scene(order, load),
        &vesselsim_io::SceneDir::new(Path::new(".")),
    )
    .unwrap();
    let rest = sim.mesh.nodes().to_vec();
    let mut x = rest.clone();
    let cg = CgSettings {
        tolerance: 1e-13,
        max_iterations: 20_000,
    };
    let report = solve_static(&sim.system, &mut x, 1e-12, 3, cg);
    assert!(report.relative_residual < 1e-10, "{report:?}");
    sim.state.x.copy_from_slice(&x);
    let scale = t * LENGTH / E;
    rest.iter()
        .zip(&x)
        .map(|(p, q)| {
            let exact = Vec3::new(-NU * t * p.x / E, -NU * t * p.y / E, t * p.z / E);
            (q - p - exact).norm() / scale
        })
        .fold(0.0, Real::max)
}

#[test]
fn a_uniform_end_traction_gives_the_exact_uniaxial_state_on_linear_and_quadratic_tetrahedra() {
    let t = 2.0e3;
    let traction = format!("[[load]]\nkind = \"traction\"\nvalue = [0.0, 0.0, {t}]\n{TOP}\n");
    // Both element orders contain the linear field exactly; what is left
    // is the solve's tolerance and round-off (1e-13 relative CG).
    for order in [1, 2] {
        let err = uniaxial_error(order, &traction, t);
        assert!(err < 1e-8, "order {order}: {err:e}");
    }
    // The same total as a `force` on the top rim's nodes: on quadratic
    // faces it is shared by their shape functions, so it is the traction
    // and makes the same exact state. (Spread evenly, as it was, it put
    // the corners' share where a P2 face has none, and the state was over
    // 1e-2 off the uniaxial one.) The total is the traction's over the P2
    // faces' own area, which is the annulus' to 1.6e-4.
    let sim = scene::build(
        "uniaxial",
        &uniaxial_scene(2, &traction),
        &vesselsim_io::SceneDir::new(Path::new(".")),
    )
    .unwrap();
    let total: Real = match &sim.system.loads[0] {
        vesselsim::physics::load::Load::Nodal { forces, .. } => forces.iter().map(|f| f.z).sum(),
        other => panic!("a traction is nodal forces: {other:?}"),
    };
    let spread = format!("[[load]]\nkind = \"force\"\nvalue = [0.0, 0.0, {total}]\n{TOP}\n");
    let err = uniaxial_error(2, &spread, t);
    assert!(err < 1e-8, "a force on P2 faces: {err:e}");
}

#[test]
fn a_bell_traction_carries_its_total_on_a_curved_quadratic_wall() {
    // A bell of radius 1.2 mm centred on the outer wall of the tube: its
    // total on the cylinder, by a fine quadrature in (θ, z) of the exact
    // surface, is what the 6-node faces (on the true geometry) must give.
    let (outer, radius, peak) = (INNER + 0.0006, 0.0012, 3.0e4);
    let center = Vec3::new(outer, 0.0, 0.01);
    let exact = {
        let (n, mut sum) = (4000, 0.0);
        let (half_angle, dz) = (
            2.0 * (radius / (2.0 * outer)).asin(),
            2.0 * radius / n as Real,
        );
        let da = 2.0 * half_angle / n as Real;
        for i in 0..n {
            let a = -half_angle + (i as Real + 0.5) * da;
            for j in 0..n {
                let z = 0.01 - radius + (j as Real + 0.5) * dz;
                let p = Vec3::new(outer * a.cos(), outer * a.sin(), z);
                let s = (p - center).norm_squared() / (radius * radius);
                if s < 1.0 {
                    sum += (1.0 - s).powi(2) * outer * da * dz;
                }
            }
        }
        peak * sum
    };
    let text = |around: usize, along: usize| {
        format!(
            "[mesh]\ngenerate = {{ kind = \"tube-tet\", inner_radius = {INNER}, wall = 0.0006, length = {LENGTH}, around = {around}, along = {along}, through = 1, order = 2 }}\n\n\
             [material]\nyoung_modulus = {E:e}\npoisson_ratio = {NU}\ndensity = 1060.0\n\n[model]\nkind = \"fem-linear\"\n\n[solver]\ndt = 1e-3\n\n\
             [[fixed]]\nselect = {{ open_ends = true }}\n\n\
             [[load]]\nkind = \"traction\"\nvalue = [{}, 0.0, 0.0]\nbell = {{ center = [{outer}, 0.0, 0.01], radius = {radius} }}\n\
             select = {{ cylinder = {{ point = [0, 0, 0], axis = [0, 0, 1], r_min = {}, r_max = 1.0 }} }}\n",
            -peak,
            outer - 1e-7
        )
    };
    let mut errors = Vec::new();
    for (around, along) in [(24, 8), (48, 16), (96, 32)] {
        let sim = scene::build(
            "bell",
            &text(around, along),
            &vesselsim_io::SceneDir::new(Path::new(".")),
        )
        .unwrap();
        let mut f = vec![Vec3::zeros(); sim.mesh.nodes().len()];
        sim.system.loads[0].add_force(sim.mesh.nodes(), &sim.system.mass, 1.0, &mut f);
        let total: Vec3 = f.iter().sum();
        // A fixed −x traction: its x total is the bell's integral (y
        // cancels by symmetry).
        errors.push(((-total.x - exact) / exact).abs());
        assert!(total.y.abs() < 1e-9 * exact, "{total:?}");
    }
    // On the finest mesh (0.2 mm faces under a 1.2 mm bell) within 0.5 %;
    // and the error falls as the faces resolve the bell.
    assert!(errors[2] < 5e-3, "{errors:?}");
    assert!(errors[2] < errors[0], "{errors:?}");
}

#[test]
fn bad_tractions_are_refused_naming_the_field() {
    let base = uniaxial_scene(1, "");
    for (load, field, needle) in [
        (
            format!("[[load]]\nkind = \"traction\"\nvalue = [0.0, 0.0, 1e9]\n{TOP}\n"),
            "load[0].value",
            "1000000000",
        ),
        (
            format!("[[load]]\nkind = \"traction\"\nvalue = [0.0, 0.0, 1.0]\nbell = {{ center = [0.0036, 0, 0.01], radius = -0.001 }}\n{TOP}\n"),
            "load[0].bell.radius",
            "-0.001",
        ),
        (
            format!("[[load]]\nkind = \"traction\"\nvalue = [0.0, 0.0, 1.0]\nbell = {{ center = [0.5, 0, 0.01], radius = 0.001 }}\n{TOP}\n"),
            "load[0].bell",
            "meets none",
        ),
        (
            "[[load]]\nkind = \"traction\"\nvalue = [0.0, 0.0, 1.0]\nselect = { nodes = [0] }\n".to_string(),
            "load[0].select",
            "no whole boundary face",
        ),
    ] {
        let e = scene::build("bad", &format!("{base}{load}"), &vesselsim_io::SceneDir::new(Path::new(".")))
            .err()
            .unwrap_or_else(|| panic!("{load}: accepted"))
            .to_string();
        assert!(e.contains(field) && e.contains(needle), "{e}");
    }
}
