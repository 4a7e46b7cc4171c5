//! Tool contact: penalty force against indentation, force balance, the
//! sweep against tunnelling, stability at the stiffest contact a scene may
//! ask for, exact release, one contact per local minimum, the felt
//! stiffness against finite differences, and a mapped collision surface.
//!
//! The vessel is the reference tube (3 mm lumen, 30 mm long, ends
//! clamped); the tool works from inside the lumen, where a catheter is,
//! pushing the inner wall outward along +x at mid-length (z = 15 mm).

use std::path::Path;
use vesselsim::scene::build;
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};

const Z0: Real = 0.015;

fn scene(wall: Real, tool: &str, extra: &str) -> String {
    format!(
        r#"
[mesh]
generate = {{ kind = "tube-tet", inner_radius = 0.003, wall = {wall}, length = 0.03, around = 18, along = 12, through = 1 }}

[material]
young_modulus = 5.0e5
poisson_ratio = 0.45
density = 1060.0

[model]
kind = "tensor-mass"

[solver]
tolerance = 1e-10
max_iterations = 500
dt = 1e-3
rayleigh_mass = 20.0

[[fixed]]
select = {{ open_ends = true }}

[tool]
{tool}

{extra}
"#
    )
}

fn sphere(radius: Real, stiffness: Real, damping: Real) -> String {
    format!("shape = \"sphere\"\nradius = {radius}\nstiffness = {stiffness}\ndamping = {damping}")
}

fn sim(text: &str) -> Simulation {
    build(
        "contact-test",
        text,
        &vesselsim_io::SceneDir::new(Path::new(".")),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

fn pose(sim: &mut Simulation, x: Real, y: Real, z: Real) {
    sim.set_tool_pose([x, y, z], [1.0, 0.0, 0.0, 0.0]);
}

/// Sphere of radius 1 mm centred on the axis side so that its surface
/// reaches `indent` past the undeformed inner wall (radius 3 mm at a node
/// angle) along +x.
fn centre_for(indent: Real) -> Real {
    0.003 - 0.001 + indent
}

#[test]
fn force_grows_with_indentation_and_points_out_of_the_wall() {
    let mut last = 0.0;
    for k in 1..=6 {
        let indent = 0.1e-3 * k as Real;
        let mut s = sim(&scene(0.0006, &sphere(0.001, 2000.0, 0.0), ""));
        pose(&mut s, centre_for(indent), 0.0, Z0);
        for _ in 0..400 {
            s.step().expect("step refused");
        }
        let sample = s.tool_sample();
        assert!(sample.in_contact, "indent {indent}: no contact");
        let f = sample.force;
        // Out of the wall: the inner wall's outward normal is −x here.
        assert!(
            f.x < 0.0 && f.x.abs() > 0.95 * f.norm(),
            "indent {indent}: force {f} not along −x"
        );
        assert!(
            f.norm() > last,
            "indent {indent}: |F| = {} did not grow from {last}",
            f.norm()
        );
        last = f.norm();
        // The haptic stiffness is negative semi-definite and strongest
        // along the normal.
        let kx = sample.stiffness[(0, 0)];
        assert!(kx < 0.0, "felt stiffness {kx}");
        let eig = sample.stiffness.symmetric_eigenvalues();
        assert!(eig.iter().all(|&e| e <= 1e-9 * kx.abs()), "{eig}");
    }
}

#[test]
fn forces_on_the_vessel_sum_to_minus_the_force_on_the_tool() {
    // With damping and friction, the tool sliding along the wall.
    let tool =
        "shape = \"sphere\"\nradius = 0.001\nstiffness = 3000.0\ndamping = 0.2\nfriction = 0.4";
    let mut s = sim(&scene(0.0006, tool, ""));
    for step in 0..300 {
        let t = step as Real * 1e-3;
        pose(&mut s, centre_for(0.3e-3), 0.0, Z0 - 0.004 + 0.03 * t);
        s.step().expect("step refused");
        let tc = s.contact.as_mut().unwrap();
        if tc.contacts.is_empty() {
            continue;
        }
        let sample = tc.sample;
        let mut f = vec![Vec3::zeros(); s.state.x.len()];
        tc.contacts.add_forces(&s.state.x, &s.state.v, &mut f);
        let total: Vec3 = f.iter().sum();
        let scale = sample.force.norm().max(1e-12);
        // Round-off only: both are sums of the same terms.
        assert!(
            (total + sample.force).norm() <= 1e-12 * scale,
            "step {step}: vessel {total} vs tool {}",
            sample.force
        );
    }
    // Sliding along +z with friction: the wall drags the tool back (−z).
    let f = s.tool_sample().force;
    assert!(f.z < -0.05 * f.norm(), "no friction drag: {f}");
}

/// Issue 33, item 7: a `servo_cp` 52 mm from the last pose used to move
/// the tool there in one tick (52 m/s) wherever the way was clear. With
/// `[tool] max_speed` it follows at that speed: `max_speed · dt` a step,
/// exactly, until it arrives.
#[test]
fn a_pose_jump_is_followed_at_the_scenes_max_speed() {
    let jump = |extra: &str| {
        let tool = format!("{}\n{extra}", sphere(0.0005, 5000.0, 0.0));
        let mut s = sim(&scene(0.0006, &tool, ""));
        pose(&mut s, 0.0, 0.0, Z0);
        s.step().expect("step refused");
        // 52 mm along the axis: through the free lumen and out of the tube.
        pose(&mut s, 0.0, 0.0, Z0 + 0.052);
        let mut z = Vec::new();
        for _ in 0..10 {
            s.step().expect("step refused");
            z.push(s.contact.as_ref().unwrap().tool.pose.position.z - Z0);
        }
        z
    };
    // Without a bound the clear way is taken at once: the jump the issue
    // reports.
    let free = jump("");
    assert!((free[0] - 0.052).abs() < 1e-12, "{free:?}");
    // At 0.05 m/s and dt = 1 ms: 50 µm a step (to rounding).
    let bounded = jump("max_speed = 0.05");
    for (k, z) in bounded.iter().enumerate() {
        let want = 0.05 * 1e-3 * (k + 1) as Real;
        assert!((z - want).abs() < 1e-12, "step {k}: {z} m, expected {want}");
    }
    // A bound outside what a hand can do is refused by name.
    let tool = format!("{}\nmax_speed = 0.0", sphere(0.0005, 5000.0, 0.0));
    let err = build(
        "contact-test",
        &scene(0.0006, &tool, ""),
        &vesselsim_io::SceneDir::new("."),
    )
    .err()
    .expect("max_speed = 0 refused")
    .to_string();
    assert!(
        err.contains("tool.max_speed") && err.contains("m/s"),
        "{err}"
    );
}

#[test]
fn a_fast_small_tool_does_not_tunnel_through_a_thin_wall() {
    // 0.2 mm sphere at 0.5 m/s: 0.5 mm per 1 ms step, more than its
    // diameter and as much as the 0.5 mm wall. Without the sweep it would
    // pass through the wall between two steps.
    // The commanded pose runs ahead at 0.5 mm a step; the tool follows at
    // most half its radius (0.1 mm) a step, and reaches the last pose
    // (6.5 mm out, 3 mm past the undeformed outer wall) 52 steps after it
    // was sent, pushing the wall ahead of it all the way.
    let mut s = sim(&scene(0.0005, &sphere(0.0002, 5000.0, 0.0), ""));
    let speed = 0.5;
    let mut touched = false;
    let x_end = speed * 1e-3 * 13.0;
    let mut x = 0.0;
    for step in 0..80 {
        let commanded = (speed * 1e-3 * step as Real).min(x_end);
        pose(&mut s, commanded, 0.0, Z0);
        s.step().expect("step refused");
        let before = x;
        x = s.contact.as_ref().unwrap().tool.pose.position.x;
        // Near the wall (within two tool widths of it), at most half a
        // radius a step; in the free lumen the tool goes at once.
        if x + 0.0002 + 0.0008 >= 0.003 {
            assert!(
                x - before <= 0.0001 * (1.0 + 1e-12),
                "step {step}: the tool moved {} m near the wall, more than half its radius",
                x - before
            );
        }
        let sample = s.tool_sample();
        if x + 0.0002 >= 0.003 {
            touched |= sample.in_contact;
        }
        if touched {
            assert!(sample.in_contact, "step {step}: contact lost at x = {x}");
            assert!(sample.force.x < 0.0, "step {step}: force {}", sample.force);
        }
    }
    assert!((x - x_end).abs() < 1e-12, "the tool arrived: {x} m");
    assert!(touched);
    // The tool ended 3.5 mm beyond the inner wall: the wall was carried
    // ahead of it (the outer surface node on the tool's path is beyond the
    // tool's centre minus its radius and the contact's give).
    let outer = s
        .mesh
        .nodes()
        .iter()
        .enumerate()
        .filter(|(_, p)| {
            (p.x - 0.0035).abs() < 1e-6 && p.y.abs() < 1e-6 && (p.z - Z0).abs() < 1.5e-3
        })
        .map(|(i, _)| i)
        .next()
        .expect("an outer node on the path");
    let xo = s.state.x[outer].x;
    assert!(
        xo > x - 0.0005,
        "outer wall at {xo} while the tool is at {x}: it tunnelled"
    );
}

#[test]
fn the_stiffest_allowed_contact_is_stable_at_one_millisecond() {
    let kmax = vesselsim::scene::config::MAX_CONTACT_STIFFNESS;
    let mut s = sim(&scene(0.0006, &sphere(0.001, kmax, 0.0), ""));
    // Reference: the energy of the deepest indentation held still.
    let mut r = sim(&scene(0.0006, &sphere(0.001, kmax, 0.0), ""));
    pose(&mut r, centre_for(0.6e-3), 0.0, Z0);
    for _ in 0..500 {
        r.step().expect("step refused");
    }
    let e_ref = r.elastic_energy();
    assert!(e_ref > 0.0);
    // A tool shaken in and out of the wall at 40 Hz, 0.6 mm deep, with
    // steps of contact and release.
    let mut e_max: Real = 0.0;
    for step in 0..2000 {
        let t = step as Real * 1e-3;
        let indent = 0.3e-3 + 0.3e-3 * (2.0 * std::f64::consts::PI * 40.0 * t).sin();
        pose(&mut s, centre_for(indent), 0.0, Z0);
        s.step().expect("step refused");
        assert!(s.is_finite(), "non-finite at step {step}");
        e_max = e_max.max(s.elastic_energy() + s.kinetic_energy());
    }
    // Bounded: the shaken wall never holds more than a few times the
    // energy of the deepest static indentation (it is driven, so some
    // overshoot is physical; a blow-up is orders of magnitude).
    assert!(e_max < 3.0 * e_ref, "energy {e_max} vs static {e_ref}");
}

#[test]
fn a_tool_that_leaves_contact_yields_exactly_zero_force() {
    let mut s = sim(&scene(0.0006, &sphere(0.001, 2000.0, 0.05), ""));
    pose(&mut s, centre_for(0.4e-3), 0.0, Z0);
    for _ in 0..100 {
        s.step().expect("step refused");
    }
    assert!(s.tool_sample().in_contact);
    pose(&mut s, 0.0, 0.0, Z0);
    s.step().expect("step refused");
    let sample = s.tool_sample();
    assert!(!sample.in_contact);
    assert_eq!(sample.force, Vec3::zeros());
    assert_eq!(sample.torque, Vec3::zeros());
    assert_eq!(sample.stiffness, vesselsim::Mat3::zeros());
    assert!(s.contact.as_ref().unwrap().contacts.is_empty());
}

#[test]
fn a_sphere_on_the_wall_makes_one_contact_per_local_minimum() {
    // Touching the convex outer wall (radius 3.6 mm) lightly from outside:
    // the distance has one local minimum, so one contact, although
    // several triangles are within reach — wherever the sphere is over a
    // face, an edge or a node.
    for (deg, z) in [
        (0.0, Z0),
        (4.0, Z0 + 0.0007),
        (-7.0, Z0 - 0.0011),
        (10.0, Z0 + 0.0012),
    ] {
        let mut s = sim(&scene(0.0006, &sphere(0.001, 2000.0, 0.0), ""));
        let tc = s.contact.as_mut().unwrap();
        // Centre 0.9 mm off the node radius: 0.1 mm deep at a node, 45 µm
        // at mid-face (the 18-gon's faces lie up to 55 µm inside).
        let (a, r) = ((deg as Real).to_radians(), 0.0036 + 0.0009);
        tc.set_pose(vesselsim::collision::Pose::identity_at(Vec3::new(
            r * a.cos(),
            r * a.sin(),
            z,
        )));
        let x = s.state.x.clone();
        tc.detect(&x, 1e-3);
        assert_eq!(tc.contacts.len(), 1, "at {deg}°, z = {z}");
        assert!(tc.contacts.contacts()[0].normal.x > 0.9);
    }
    // From inside the lumen (a concave 18-gon), a sphere over a ridge
    // between two faces touches both: two local minima.
    let mut s = sim(&scene(0.0006, &sphere(0.001, 2000.0, 0.0), ""));
    let tc = s.contact.as_mut().unwrap();
    tc.set_pose(vesselsim::collision::Pose::identity_at(Vec3::new(
        centre_for(0.1e-3),
        0.0,
        Z0,
    )));
    let x = s.state.x.clone();
    tc.detect(&x, 1e-3);
    assert_eq!(tc.contacts.len(), 2);
}

#[test]
fn felt_stiffness_matches_finite_differences_of_the_tool_force() {
    // Two identical runs; in the last step the second tool is 1 µm further
    // in. The tool-force difference over the step is the felt stiffness
    // times the offset (no damping or friction: position only).
    let text = scene(0.0006, &sphere(0.001, 4000.0, 0.0), "");
    let dx = 1e-6;
    for (axis, e) in [(0, Vec3::x()), (1, Vec3::y())] {
        let (mut a, mut b) = (sim(&text), sim(&text));
        for _ in 0..50 {
            pose(&mut a, centre_for(0.3e-3), 0.0, Z0);
            pose(&mut b, centre_for(0.3e-3), 0.0, Z0);
            a.step().expect("step refused");
            b.step().expect("step refused");
        }
        let p = Vec3::new(centre_for(0.3e-3), 0.0, Z0);
        let q = p + e * dx;
        pose(&mut a, p.x, p.y, p.z);
        pose(&mut b, q.x, q.y, q.z);
        a.step().expect("step refused");
        b.step().expect("step refused");
        let (sa, sb) = (a.tool_sample(), b.tool_sample());
        assert_eq!(sa.contacts, sb.contacts);
        let fd = (sb.force - sa.force) / dx;
        let k = sa.stiffness * e;
        // The sample's K is exact for this linear step up to what it leaves
        // out: under tangential motion the contact points slide along the
        // faces and move the load (first order, a few per cent here), and
        // edge normals turn with the tool. 5 % of the normal stiffness.
        let scale = sa.stiffness[(0, 0)].abs();
        assert!(
            (fd - k).norm() <= 0.05 * scale,
            "axis {axis}: finite difference {fd} vs K e {k} (scale {scale})"
        );
    }
}

#[test]
fn a_mapped_collision_mesh_pushes_like_the_own_surface() {
    // A finer triangulated cylinder on the inner wall (radius 3 mm), as an
    // OBJ file, mapped into the tetrahedra.
    let dir = std::env::temp_dir().join(format!("vesselsim-contact-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut obj = String::new();
    let (around, along) = (36usize, 24usize);
    for j in 0..=along {
        for i in 0..around {
            let a = 2.0 * std::f64::consts::PI * i as Real / around as Real;
            let z = 0.03 * j as Real / along as Real;
            obj += &format!("v {} {} {}\n", 0.003 * a.cos(), 0.003 * a.sin(), z);
        }
    }
    let id = |i: usize, j: usize| j * around + (i % around) + 1;
    for j in 0..along {
        for i in 0..around {
            // Wound so the normals point into the lumen (out of the wall).
            obj += &format!("f {} {} {}\n", id(i, j), id(i, j + 1), id(i + 1, j));
            obj += &format!("f {} {} {}\n", id(i + 1, j), id(i, j + 1), id(i + 1, j + 1));
        }
    }
    std::fs::write(dir.join("inner.obj"), obj).unwrap();
    let tool_own = sphere(0.001, 2000.0, 0.0);
    let tool_mapped = format!("{tool_own}\ncollision_mesh = \"inner.obj\"");
    let force = |tool: &str| {
        let text = scene(0.0006, tool, "");
        let mut s = build("contact-test", &text, &vesselsim_io::SceneDir::new(&dir))
            .unwrap_or_else(|e| panic!("{e}"));
        pose(&mut s, centre_for(0.4e-3), 0.0, Z0);
        for _ in 0..400 {
            s.step().expect("step refused");
        }
        s.tool_sample().force
    };
    let (own, mapped) = (force(&tool_own), force(&tool_mapped));
    std::fs::remove_dir_all(&dir).ok();
    assert!(mapped.x < 0.0 && own.x < 0.0);
    // Same wall, two discretisations of its surface (the mapped one is
    // the true circle, the own one an 18-gon): within 25 %.
    let ratio = mapped.norm() / own.norm();
    assert!(
        (0.75..1.33).contains(&ratio),
        "mapped {mapped} vs own {own}"
    );
}

#[test]
fn bad_tool_tables_are_refused_with_the_field_and_value() {
    let cases = [
        (
            "shape = \"sphere\"\nradius = -1.0\nstiffness = 100.0",
            "tool.radius",
        ),
        (
            "shape = \"capsule\"\nradius = 0.001\nstiffness = 100.0",
            "tool.length",
        ),
        (
            "shape = \"sphere\"\nradius = 0.001\nlength = 0.01\nstiffness = 100.0",
            "tool.length",
        ),
        (
            "shape = \"sphere\"\nradius = 0.001\nstiffness = 1e9",
            "tool.stiffness",
        ),
        (
            "shape = \"sphere\"\nradius = 0.001\nstiffness = 100.0\nfriction = -0.1",
            "tool.friction",
        ),
        (
            "shape = \"sphere\"\nradius = 0.001\nstiffness = 100.0\ncollision_mesh = \"nope.obj\"",
            "tool.collision_mesh",
        ),
        (
            "shape = \"cube\"\nradius = 0.001\nstiffness = 100.0",
            "shape",
        ),
        (
            "shape = \"sphere\"\nradius = 0.001\nstiffness = 100.0\npatch_radius = -0.0005",
            "tool.patch_radius",
        ),
        (
            "shape = \"sphere\"\nradius = 0.001\nstiffness = 100.0\npatch_radius = 0.005",
            "tool.patch_radius",
        ),
    ];
    for (tool, field) in cases {
        let err = build(
            "contact-test",
            &scene(0.0006, tool, ""),
            &vesselsim_io::SceneDir::new(Path::new(".")),
        )
        .err()
        .unwrap_or_else(|| panic!("accepted: {tool}"))
        .to_string();
        assert!(err.contains(field), "{err} does not name {field}");
    }
}

#[test]
fn a_capsule_reports_the_torque_of_a_side_contact() {
    // A 10 mm capsule along z, tip at z = 20 mm, its body pressed
    // sideways into the wall: the contact lies along the body, so the
    // torque about the tip is r × F with a lever of up to 10 mm.
    let tool = "shape = \"capsule\"\nradius = 0.0008\nlength = 0.01\nstiffness = 3000.0";
    let mut s = sim(&scene(0.0006, tool, ""));
    for _ in 0..300 {
        s.set_tool_pose([0.003 - 0.0008 + 0.3e-3, 0.0, 0.020], [1.0, 0.0, 0.0, 0.0]);
        s.step().expect("step refused");
    }
    let sample = s.tool_sample();
    assert!(sample.in_contact);
    let (f, t) = (sample.force, sample.torque);
    assert!(f.x < 0.0);
    // Contacts behind the tip (z < 20 mm) with force −x: torque about the
    // tip is (Δz ẑ) × (F_x x̂) = Δz F_x ŷ with Δz < 0 and F_x < 0: +y.
    assert!(t.y > 0.0, "torque {t}");
    assert!(
        t.y < 0.0105 * f.norm(),
        "lever beyond the capsule: {t} for {f}"
    );
    // Nearly parallel contact forces: the torque is nearly normal to F.
    assert!(t.dot(&f).abs() < 0.1 * t.norm() * f.norm(), "{t} vs {f}");
}

#[test]
fn multigrid_feels_the_wall_as_the_factor_does() {
    // A 2.7k-node tube (multigrid: a V-cycle over two levels), the tool
    // pressed 0.3 mm in for 100 steps, once with each preconditioner.
    let run = |preconditioner: &str| {
        let text = scene(0.0006, &sphere(0.001, 3000.0, 0.0), "")
            .replace(
                "around = 18, along = 12, through = 1",
                "around = 36, along = 24, through = 2",
            )
            .replace(
                "[solver]\n",
                &format!("[solver]\npreconditioner = \"{preconditioner}\"\n"),
            );
        let mut s = sim(&text);
        for _ in 0..100 {
            pose(&mut s, centre_for(0.3e-3), 0.0, Z0);
            s.step().expect("step refused");
        }
        assert_eq!(
            s.integrator.solver_stats().preconditioner,
            preconditioner,
            "the preconditioner asked for is the one used"
        );
        s.tool_sample()
    };
    let (ch, mg) = (run("cholesky"), run("multigrid"));
    assert!(ch.in_contact && mg.in_contact);
    // The force is the solution of the same system to CG's 1e-10: equal
    // to 1e-6 of itself (the condition number, ~1e4, times that).
    let f = ch.force.norm();
    assert!(
        (ch.force - mg.force).norm() <= 1e-6 * f,
        "force {} vs {}",
        ch.force,
        mg.force
    );
    // The felt stiffness needs the wall's compliance along the contact
    // normals: exact with the factor; with multigrid one V-cycle's is
    // ~13 % stiffer here, so its columns are solved to 1e-4 first. What
    // the haptic loop is handed agrees to 1e-3 (the columns' 1e-4 times
    // the condition of the small contact system).
    let (kc, km) = (ch.stiffness, mg.stiffness);
    eprintln!(
        "felt normal stiffness: factor {:.2} N/m, multigrid {:.2} N/m",
        kc[(0, 0)],
        km[(0, 0)]
    );
    assert!(
        (kc - km).norm() <= 1e-3 * kc.norm(),
        "felt stiffness {kc} vs {km}"
    );
}

/// Issue 14's reproduction on the shipped tool scene: one 7.7 mm pose jump
/// inside the workspace, from the axis out past the outer wall (3.6 mm).
/// Before the tool travelled at a bounded pace, the jump passed through the
/// wall with no contact.
#[test]
fn a_pose_jump_pushes_the_wall_and_the_release_leaves_no_force() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/scenes/tet_tensor_mass_468_tool.toml");
    let mut s = vesselsim_io::load_scene(&path).unwrap();
    let outer = s
        .mesh
        .nodes()
        .iter()
        .enumerate()
        .min_by(|a, b| {
            let d = |p: &Vec3| (p - Vec3::new(0.0036, 0.0, Z0)).norm();
            d(a.1).total_cmp(&d(b.1))
        })
        .map(|(i, _)| i)
        .unwrap();
    pose(&mut s, 0.0, 0.0, Z0);
    for _ in 0..10 {
        s.step().expect("step refused");
    }
    pose(&mut s, 0.0077, 0.0, Z0);
    let mut pushed = 0.0_f64;
    for _ in 0..100 {
        s.step().expect("step refused");
        pushed = pushed.max(-s.tool_sample().force.x);
    }
    // The tool (1 mm radius) arrived 7.7 mm out, carrying the outer wall
    // ahead of it: past its centre (measured 9.34 mm).
    let tool_x = s.contact.as_ref().unwrap().tool.pose.position.x;
    assert!((tool_x - 0.0077).abs() < 1e-12, "tool at {tool_x}");
    assert!(
        s.state.x[outer].x > 0.0077,
        "outer wall at {} m with the tool at 7.7 mm: it tunnelled",
        s.state.x[outer].x
    );
    assert!(pushed > 0.1, "the wall pushed back {pushed} N at most");
    // Back to the axis. The stretched wall springs back as the tool
    // leaves; it must not pass through the tool (it did, in one implicit
    // step, and then wrapped it from outside: 0.43 N left at the axis).
    pose(&mut s, 0.0, 0.0, Z0);
    for _ in 0..300 {
        s.step().expect("step refused");
    }
    let sample = s.tool_sample();
    assert!(
        !sample.in_contact && sample.force == Vec3::zeros(),
        "force left behind at the axis: {sample:?}"
    );
    // And the wall is back near its rest place, on the outside.
    let xo = s.state.x[outer].x;
    assert!((xo - 0.0036).abs() < 2e-4, "outer wall at {xo} m");
}

/// A pose far outside any workspace (1e200 m: shared memory had no bound)
/// gave one "in contact" sample of infinite force (an inf − inf in the
/// in-plane test). Now: no step refused, nothing non-finite in any sample,
/// and a tool commanded on from there (its way clear of the vessel) goes
/// there at once, while one commanded across the vessel crawls.
#[test]
fn a_pose_at_the_edge_of_floating_point_gives_no_infinite_force() {
    let mut s = sim(&scene(0.0006, &sphere(0.001, 2000.0, 0.05), ""));
    let finite = |s: &Simulation| {
        let f = s.tool_sample();
        f.force
            .iter()
            .chain(f.torque.iter())
            .chain(f.stiffness.iter())
            .all(|c| c.is_finite())
    };
    let at = |s: &Simulation| s.contact.as_ref().unwrap().tool.pose.position;
    pose(&mut s, 1e200, 0.0, Z0);
    s.step().expect("step refused");
    assert!(finite(&s) && !s.tool_sample().in_contact);
    // On to another far point, nothing of the vessel near the way: at once.
    pose(&mut s, 1e200, 1e200, Z0);
    s.step().expect("step refused");
    assert_eq!(at(&s), Vec3::new(1e200, 1e200, Z0));
    assert!(finite(&s) && !s.tool_sample().in_contact);
    // Across the vessel to the far side: half a radius a step, and every
    // sample finite on the way.
    pose(&mut s, -1e200, -1e200, Z0);
    for _ in 0..20 {
        s.step().expect("step refused");
        assert!(finite(&s));
    }
    let moved = (at(&s) - Vec3::new(1e200, 1e200, Z0)).norm();
    assert!(moved <= 20.0 * 0.0005 * (1.0 + 1e-9), "moved {moved:e} m");
}

/// Newton's third law over whole steps, through a press and a release:
/// on a linear model the momentum the vessel's free nodes gained in a step,
/// less what their elastic forces and mass damping gave them, is the impulse
/// of the contacts; it must be minus the force the tool was told it felt.
/// When the stretched wall springs back into a retracting tool, the step is
/// solved again with the contacts it ran into: those used to act as springs
/// anchored at the step's start (slowing the recoil before any touch) while
/// the sample said zero force — a force the vessel got and the hand never
/// felt.
#[test]
fn the_release_recoil_is_felt_as_the_wall_receives_it() {
    let tool = "shape = \"sphere\"\nradius = 0.001\nstiffness = 2000.0\ndamping = 0.0";
    let mut s = sim(&scene(0.0006, tool, ""));
    let h = s.dt();
    let alpha = s.system.rayleigh_mass;
    let n = s.state.x.len();
    let mut f = vec![Vec3::zeros(); n];
    let mut worst: Real = 0.0;
    let mut recoil_felt: Real = 0.0;
    pose(&mut s, 0.0, 0.0, Z0);
    s.step().expect("step refused");
    let mut targets = vec![0.0077; 60];
    targets.extend(std::iter::repeat_n(0.0, 80));
    for (k, target) in targets.into_iter().enumerate() {
        pose(&mut s, target, 0.0, Z0);
        let v0 = s.state.v.clone();
        s.step().expect("step refused");
        s.system.forces(&s.state.x, &mut f);
        let free = s.system.fixed.free();
        let mut vessel = Vec3::zeros();
        for i in 0..n {
            let m = s.system.mass[i];
            let g = (s.state.v[i] - v0[i]) * (m / h) - f[i] + s.state.v[i] * (alpha * m);
            vessel += g.component_mul(&free[i]);
        }
        let tool_force = s.tool_sample().force;
        let miss = (vessel + tool_force).norm();
        worst = worst.max(miss);
        if target == 0.0 && tool_force.norm() > 0.0 {
            recoil_felt = recoil_felt.max(tool_force.norm());
        }
        // 1e-8 N: the solve's relative tolerance (1e-10) on momentum terms
        // of ~1 N per step, with a margin of 100 (measured: 1.2e-11 N);
        // the forces here are 0.1–1 N, the old miss 0.45 N.
        assert!(
            miss < 1e-8,
            "step {k} (target {target}): vessel got {:?} N, tool told {:?} N",
            vessel.as_slice(),
            tool_force.as_slice()
        );
    }
    // The wall, stretched 6 mm by the tool, springs back onto the
    // retracting tool: the hand feels it.
    assert!(
        recoil_felt > 0.01,
        "no recoil felt: {recoil_felt} N (worst miss {worst})"
    );
}

#[test]
fn a_step_in_contact_with_the_kept_compliance_is_the_exact_solve() {
    // The linear wall with its complete factor keeps the columns of A⁻¹ at
    // every surface node, so a step in contact — the tool pressed in and
    // sliding with friction, its contacts changing weights, normals and
    // count — is preconditioned by the exact inverse: one CG iteration.
    // The same steps solved by CG on IC(0) (no kept columns: the
    // per-contact update) to the same 1e-10 must give the same wall.
    let tool = format!("{}\nfriction = 0.3", sphere(0.001, 2000.0, 0.05));
    let exact_text = scene(0.0006, &tool, "").replace(
        "tolerance = 1e-10",
        "preconditioner = \"cholesky\"\ntolerance = 1e-10",
    );
    let ic0_text = scene(0.0006, &tool, "").replace(
        "tolerance = 1e-10",
        "preconditioner = \"ic0\"\ntolerance = 1e-10",
    );
    let (mut a, mut b) = (sim(&exact_text), sim(&ic0_text));
    a.prepare();
    b.prepare();
    let cache = match &a.integrator {
        vesselsim::physics::integrate::Integrator::Implicit(ie) => {
            ie.compliance().map(|c| c.holds_all())
        }
        _ => None,
    };
    assert_eq!(cache, Some(true), "every surface node's columns are kept");
    let mut max_iterations = 0;
    let mut in_contact = 0;
    for k in 0..160 {
        let z = Z0 + 0.004 * ((k as Real - 60.0).max(0.0) / 100.0);
        let x = centre_for(0.3e-3 * (k as Real / 60.0).min(1.0));
        pose(&mut a, x, 0.0, z);
        pose(&mut b, x, 0.0, z);
        let ra = a.step().expect("step refused");
        b.step().expect("step refused");
        if a.tool_sample().in_contact {
            in_contact += 1;
            max_iterations = max_iterations.max(ra.cg_iterations);
            let used = match &a.integrator {
                vesselsim::physics::integrate::Integrator::Implicit(ie) => ie.exact_contact_used(),
                _ => false,
            };
            assert!(used, "step {k}: the exact update was not used");
        }
    }
    assert!(in_contact > 100, "only {in_contact} steps in contact");
    // Exact preconditioner: the first iteration already meets 1e-10 (the
    // residual is round-off), where the per-contact update needs several.
    assert!(
        max_iterations <= 1,
        "{max_iterations} CG iterations in contact"
    );
    // Both solved to 1e-10 relative; the wall's displacement agrees to
    // 1e-6 of its largest value (the two tolerances over 160 steps).
    let scale = a.max_displacement();
    let diff = a
        .state
        .x
        .iter()
        .zip(&b.state.x)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, Real::max);
    assert!(
        diff <= 1e-6 * scale,
        "walls differ by {diff} m (scale {scale} m)"
    );
    let (fa, fb) = (a.tool_sample().force, b.tool_sample().force);
    assert!((fa - fb).norm() <= 1e-6 * fa.norm(), "{fa} vs {fb}");
}

#[test]
fn a_wall_following_the_retracting_tool_does_not_chatter_at_a_slower_physics() {
    // The shipped probe: press 0.3 mm into the wall, slide, retract. As the
    // tool withdraws, the wall springs after it and reaches it a few µm
    // within a step; left to the next step's detection, that penetration
    // threw the wall off again and the force jumped 0 ↔ 48 mN from step to
    // step at dt = 2 ms. Solved in the step it happens, the force falls as
    // the tool withdraws: never back above the hold's force, and never a
    // zero between two pushes.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let file = root.join("config/scenes/tet_tensor_mass_468_tool.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    let trace =
        vesselsim_io::trace::read(&root.join("config/traces/catheter_probe_468.csv")).unwrap();
    for dt in [1e-3, 2e-3, 5e-3] {
        let mut s = build(
            "probe",
            &text,
            &vesselsim_io::SceneDir::new(file.parent().unwrap()),
        )
        .unwrap();
        s.set_dt(dt).unwrap();
        let mut hint = 0;
        let (mut held, mut release) = (0.0f64, Vec::new());
        for k in 1..=(2.0 / dt).round() as usize {
            let t = k as Real * dt;
            let (p, _) = trace.pose_at(t, &mut hint);
            pose(&mut s, p.x, p.y, p.z);
            s.step().expect("step refused");
            let f = s.tool_sample().force.norm();
            if (1.2..1.5).contains(&t) {
                held = held.max(f);
            } else if t >= 1.5 {
                release.push(f);
            }
        }
        assert!(held > 0.01, "dt {dt}: the hold pushes ({held} N)");
        let peak = release.iter().copied().fold(0.0, Real::max);
        // 5 %: the release starts slowly (a smooth step), the wall may push
        // a little harder for a step while it turns, not twice as hard.
        assert!(
            peak <= 1.05 * held,
            "dt {dt}: release peak {peak} N against the hold's {held} N"
        );
        let gaps = release
            .windows(3)
            .filter(|w| w[1] == 0.0 && w[0] > 0.1 * held && w[2] > 0.1 * held)
            .count();
        assert_eq!(
            gaps, 0,
            "dt {dt}: the force dropped to zero between two pushes {gaps} times"
        );
    }
}
