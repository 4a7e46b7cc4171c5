//! Instruments in a scene's deforming wall: `[[instrument]]` tables built
//! into the simulation, driven at their joints, stepped two ways with the
//! wall in every tick, and refused with the field named when a table is
//! wrong.

use std::path::{Path, PathBuf};

use vesselsim::batch::{run_replaying, JointReplay, RunLimits};
use vesselsim::instrument::{JointCommand, Joints};
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};
use vesselsim_io::scene::SceneDir;

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes")
}

/// The shipped guidewire scene, its text edited by `edit`.
fn carotid_wire(edit: impl Fn(String) -> String) -> Simulation {
    let path = scenes().join("carotid_guidewire.toml");
    let text = edit(std::fs::read_to_string(&path).unwrap());
    vesselsim::scene::build(&path.display().to_string(), &text, &SceneDir::of(&path)).unwrap()
}

/// The scene without its pulse: whatever moves the wall is the wire.
fn without_pulse(text: String) -> String {
    let start = text.find("[[load]]").unwrap();
    let end = text.find("[[probe]]").unwrap();
    format!("{}{}", &text[..start], &text[end..])
}

fn push(sim: &mut Simulation, to: Joints, steps: usize) {
    sim.command_instrument(0, JointCommand::Position(to));
    for s in 0..steps {
        if let Err(e) = sim.step() {
            panic!("step {s} refused: {e}");
        }
    }
}

#[test]
fn the_wire_enters_at_the_common_carotid_rim_and_grows_with_its_insertion() {
    let mut sim = carotid_wire(without_pulse);
    let inv = sim.instruments.as_deref().unwrap();
    let (tip, dir) = inv.deployed(0).tip();
    // rim_0's centre, by SOURCE.txt: (0.75, 0.77, -0.04) mm. The entry is
    // the mean of the rim's nodes, which a rim meshed unevenly moves off
    // the centre: within 0.3 mm, a tenth of the common carotid's 3 mm
    // radius. The tip 5 mm in from it.
    let entry = inv.deployed(0).rod().positions()[0];
    let centre = Vec3::new(0.75e-3, 0.77e-3, -0.04e-3);
    assert!((entry - centre).norm() < 0.3e-3, "entry {entry:?}");
    assert!(((tip - entry).norm() - 0.005).abs() < 1e-9);
    assert!((dir.norm() - 1.0).abs() < 1e-12);
    // 40 mm in at 0.2 m/s is 175 ticks; 2 mm elements: 20 or 21 nodes.
    push(
        &mut sim,
        Joints {
            insertion: 0.04,
            rotation: 0.0,
        },
        250,
    );
    let inv = sim.instruments.as_deref().unwrap();
    let s = inv.samples()[0];
    assert_eq!(s.joints.insertion, 0.04);
    let nodes = inv.deployed(0).rod().nodes();
    assert!((20..=22).contains(&nodes), "{nodes} nodes");
    // The tip went in along the vessel, not out of it: 35 mm further
    // from the entry than it started (less what a bend takes), and every
    // node inside the lumen by the wall's own surface.
    let (tip, _) = inv.deployed(0).tip();
    assert!((tip - entry).norm() > 0.03, "tip {tip:?}");
    assert_in_lumen(&sim, "the push");
}

/// Every node of the wire pressed against the wall, not through it: less
/// than half the 0.6 mm wall into it (the lumen's side read from the
/// wire's second node, in the lumen past the entry).
fn assert_in_lumen(sim: &Simulation, label: &str) {
    use vesselsim::instrument::Lumen;
    let inv = sim.instruments.as_deref().unwrap();
    let rod = inv.deployed(0).rod();
    let lumen =
        vesselsim::instrument::SurfaceLumen::new(inv.surface(), rod.positions()[1]).unwrap();
    for p in rod.positions() {
        if let Some(w) = lumen.wall_near(p, 0.4445e-3, 0.0) {
            assert!(
                w.depth < 0.3e-3,
                "{label}: a node {} mm into the wall",
                w.depth * 1e3
            );
        }
    }
}

#[test]
fn the_wall_gives_under_the_wire_and_carries_what_the_wire_feels() {
    wall_carries_what_the_wire_feels(carotid_wire(without_pulse));
}

/// The same in the reduced wall, whose contacts with the tool carry the
/// dent its basis misses in series: the wire's must not (the wire met the
/// wall as the basis holds it), or the wall takes a tenth of the force
/// the wire feels, and a guidewire in a catheter pushed along the
/// carotid set the wall ringing until the guard refused it.
#[test]
fn the_reduced_wall_carries_what_the_wire_feels() {
    let path = scenes().join("carotid_guidewire_reduced.toml");
    let text = without_pulse(std::fs::read_to_string(&path).unwrap());
    let sim =
        vesselsim::scene::build(&path.display().to_string(), &text, &SceneDir::of(&path)).unwrap();
    assert_eq!(sim.info.integrator, "modal-euler");
    wall_carries_what_the_wire_feels(sim);
}

fn wall_carries_what_the_wire_feels(mut sim: Simulation) {
    // In far enough to lie on the wall past the bifurcation's turn, then
    // held until the exchange settles.
    push(
        &mut sim,
        Joints {
            insertion: 0.07,
            rotation: 0.0,
        },
        800,
    );
    let inv = sim.instruments.as_deref().unwrap();
    let rod_normal: Real = inv.deployed(0).contact().normal_forces().iter().sum();
    assert!(
        rod_normal > 1e-3,
        "the wire does not press the wall ({rod_normal} N)"
    );
    // The wall moved, and only by the wire (no pulse, no other load).
    assert!(sim.max_displacement() > 1e-6, "{}", sim.max_displacement());
    // Action and reaction after the hold: the wall's penalty forces at
    // the end of its step against the wire's normal forces. The staggered
    // exchange contracts each tick; after 0.6 s of hold they agree to 5 %
    // (what is left is the last tick's relief, and the forces on nodes
    // whose wall point the step's linearisation moved).
    let wall = inv.wall_contacts();
    let wall_normal: Real = (0..wall.len())
        .map(|i| {
            wall.stiffness_of(&wall.contacts()[i]) * wall.penetration_now(i, &sim.state.x).max(0.0)
        })
        .sum();
    assert!(
        (wall_normal / rod_normal - 1.0).abs() < 0.05,
        "wall {wall_normal} N against the wire's {rod_normal} N"
    );
    // And the drive feels the wall: held pushed in, it pushes (> 0).
    let push = inv.samples()[0].effort.force;
    assert!(push > 0.0, "the drive's axial force {push} N");
}

#[test]
fn a_recorded_push_and_turn_replays_bit_identically_with_every_value_finite() {
    let trace = vesselsim_io::joint_trace::read(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/traces/carotid_wire_push_turn.csv"),
    )
    .unwrap();
    let run = || {
        let mut sim = carotid_wire(|t| t);
        let report = replay_whole(&mut sim, &trace, "carotid_guidewire");
        (report, sim.instruments.as_deref().unwrap().samples()[0])
    };
    let (a, sa) = run();
    let (b, sb) = run();
    assert!(a.finite, "{:?}", a.failure);
    let ia = &a.instruments.as_ref().unwrap()[0];
    // The trace ends 60 mm in, turned back to −90°.
    assert!((ia.insertion_m - 0.06).abs() < 1e-12);
    assert!((ia.rotation_rad + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert!(ia.max_contacts > 0);
    assert_eq!(sa, sb, "two runs of one trace differ");
    assert_eq!(ia, &b.instruments.as_ref().unwrap()[0]);
}

#[test]
fn a_joint_trace_naming_an_instrument_the_scene_lacks_is_refused_by_name() {
    let sim = carotid_wire(|t| t);
    let text = "t,catheter.insertion,catheter.rotation\n0,0.01,0\n1,0.02,0\n";
    let trace = vesselsim_io::joint_trace::parse(Path::new("j.csv"), text).unwrap();
    let e = JointReplay::new(&trace, &sim).unwrap_err();
    assert!(e.contains("\"catheter\"") && e.contains("wire"), "{e}");
    // Beyond the travel (the scene's 1.5 m wire from a quarter element):
    // refused as the served servo_jp is, not clamped.
    let text = "t,wire.insertion,wire.rotation\n0,0.01,0\n1,1.6,0\n";
    let trace = vesselsim_io::joint_trace::parse(Path::new("j.csv"), text).unwrap();
    let e = JointReplay::new(&trace, &sim).unwrap_err();
    assert!(
        e.contains("t = 1 s") && e.contains("the joint's travel"),
        "{e}"
    );
}

/// A scene's error for one edit of the guidewire table.
fn error_for(find: &str, replace: &str) -> String {
    let path = scenes().join("carotid_guidewire.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains(find), "{find}");
    let text = text.replacen(find, replace, 1);
    match vesselsim::scene::build("s.toml", &text, &SceneDir::of(&path)) {
        Ok(_) => panic!("{replace}: accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_wrong_instrument_table_is_refused_with_its_field_and_value() {
    let cases = [
        (
            "entry = { group = \"rim_0\" }",
            "entry = { group = \"rim_9\" }",
            "instrument[0].entry.group: \"rim_9\"",
        ),
        (
            "poisson_ratio = 0.33\n",
            "poisson_ratio = 0.33\nshear_modulus = 2e10\n",
            "instrument[0].shear_modulus",
        ),
        (
            "outer_diameter = 0.889e-3",
            "outer_diameter = 0.0",
            "instrument[0].outer_diameter: 0: expected",
        ),
        (
            "insertion = 0.005",
            "insertion = 2.0",
            "instrument[0].insertion: 2: expected within the travel",
        ),
        (
            "angle_deg = 45.0",
            "angle_deg = 270.0",
            "instrument[0].shape.angle_deg: 270",
        ),
        (
            "max_speed = 0.2 ",
            "max_speed = 50.0 ",
            "instrument[0].max_speed: 50",
        ),
        (
            "kind = \"guidewire\"",
            "kind = \"guidewire\"\ninside = \"cath\"",
            "instrument[0].entry: given with inside",
        ),
        (
            "friction = 0.1 ",
            "friction = -1.0 ",
            "instrument[0].friction: -1",
        ),
        (
            "[[instrument]]",
            "[tool]\nshape = \"sphere\"\nradius = 0.001\nstiffness = 1000.0\n\n[[instrument]]",
            "instrument: given with [tool]",
        ),
    ];
    for (find, replace, expected) in cases {
        let e = error_for(find, replace);
        assert!(e.contains(expected), "{replace}: {e}");
    }
}

#[test]
fn a_guidewire_inside_a_catheter_rides_in_its_bore_and_each_is_driven_on_its_own() {
    let catheter = r#"
[[instrument]]
name = "cath"
kind = "catheter"
length = 1.0
outer_diameter = 1.67e-3
inner_diameter = 0.97e-3
young_modulus = 2e9
poisson_ratio = 0.4
density = 1200.0
friction = 0.1
entry = { group = "rim_0" }
insertion = 0.02
element_length = 0.002
"#;
    let mut sim = carotid_wire(|t| {
        let t = without_pulse(t).replace(
            "entry = { group = \"rim_0\" }\ninsertion = 0.005",
            "inside = \"cath\"\ninsertion = 0.03",
        );
        format!("{t}{catheter}")
    });
    let inv = sim.instruments.as_deref().unwrap();
    let (wire, cath) = (inv.index_of("wire").unwrap(), inv.index_of("cath").unwrap());
    sim.command_instrument(
        cath,
        JointCommand::Velocity(Joints {
            insertion: 0.02,
            rotation: 0.0,
        }),
    );
    sim.command_instrument(
        wire,
        JointCommand::Position(Joints {
            insertion: 0.05,
            rotation: 1.0,
        }),
    );
    for s in 0..300 {
        sim.step().unwrap_or_else(|e| panic!("step {s}: {e}"));
    }
    let inv = sim.instruments.as_deref().unwrap();
    let (sw, sc) = (inv.samples()[wire], inv.samples()[cath]);
    // The catheter at 20 mm/s for 0.3 s: 26 mm; the wire where it was told.
    assert!(
        (sc.joints.insertion - 0.026).abs() < 1e-9,
        "{:?}",
        sc.joints
    );
    assert!((sc.rates.insertion - 0.02).abs() < 1e-9);
    assert_eq!(sw.joints.insertion, 0.05);
    assert_eq!(sw.joints.rotation, 1.0);
    assert_eq!(sc.joints.rotation, 0.0);
    // The wire's nodes within the catheter's length stay in its bore:
    // off its axis by at most the clearance (the bore's radius less the
    // wire's), the penalty's give and 10 µm for the chord of a 2 mm
    // element on a bend of 50 mm radius (l²/8R).
    let c = inv.deployed(cath).rod();
    let w = inv.deployed(wire).rod();
    let centreline = c.positions();
    let bore = 0.5 * 0.97e-3 - 0.5 * 0.889e-3;
    // The bore's penalty gives N / k under the largest bore force.
    let pressed = inv
        .deployed(wire)
        .bore_contact()
        .normal_forces()
        .iter()
        .fold(0.0, |a: Real, b| a.max(*b));
    let give = pressed / 1e4;
    for p in w.positions().iter().take(10) {
        let off = centreline
            .windows(2)
            .map(|s| {
                let (a, b) = (s[0], s[1]);
                let t = ((p - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
                (p - (a + (b - a) * t)).norm()
            })
            .fold(Real::INFINITY, Real::min);
        assert!(
            off < bore + give + 10e-6,
            "a wire node {} mm off the bore's axis ({} mm clearance, {} mm give)",
            off * 1e3,
            bore * 1e3,
            give * 1e3
        );
    }
}

/// The batch run of `sim` over the whole of `trace`, its joints replayed.
fn replay_whole(
    sim: &mut Simulation,
    trace: &vesselsim::joint_trace::JointTrace,
    name: &str,
) -> vesselsim::batch::BatchReport {
    let replay = JointReplay::new(trace, sim).unwrap();
    let steps = (trace.duration() / sim.dt()).round() as u64;
    run_replaying(
        name,
        sim,
        RunLimits {
            steps,
            until_static: None,
        },
        None,
        Some(&replay),
        None,
        |_| {},
    )
}

/// The centres of the carotid wall's two branch rims (rim_1, rim_2).
fn branch_rims() -> [Vec3; 2] {
    let sim = carotid_wire(|t| t);
    let file = vesselsim_io::mesh::read_mesh_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/meshes/walls/carotid_wall.msh"),
    )
    .unwrap();
    let groups = vesselsim::mesh::groups::named_groups(&sim.mesh, &file.groups);
    let centre = |name: &str| {
        let g = groups.iter().find(|g| g.name == name).unwrap();
        g.nodes.iter().map(|&i| sim.mesh.nodes()[i]).sum::<Vec3>() / g.nodes.len() as Real
    };
    [centre("rim_1"), centre("rim_2")]
}

/// Replays `file` (config/traces) into `sim` and checks the wire ends in
/// branch `branch` (0: rim_1's, 1: rim_2's), every value finite, the wall
/// moved, every node inside the lumen.
fn navigate(mut sim: Simulation, file: &str, branch: usize, rims: &[Vec3; 2]) {
    let trace = vesselsim_io::joint_trace::read(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config/traces")
            .join(file),
    )
    .unwrap();
    let report = replay_whole(&mut sim, &trace, file);
    assert!(report.finite, "{file}: {:?}", report.failure);
    assert!(
        report.max_displacement_m > 1e-4,
        "{file}: the wall did not move"
    );
    let inv = sim.instruments.as_deref().unwrap();
    let (tip, _) = inv.deployed(0).tip();
    let (near, far) = ((tip - rims[branch]).norm(), (tip - rims[1 - branch]).norm());
    // In the branch: at least twice as near its rim as the other's
    // (the two rims' centres are 30 mm apart; the tips end 11–15 mm
    // from their own and 35–37 mm from the other).
    assert!(
        2.0 * near < far,
        "{file}: the tip {} mm from rim_{} and {} mm from rim_{}",
        near * 1e3,
        branch + 1,
        far * 1e3,
        2 - branch
    );
    assert_in_lumen(&sim, file);
}

/// Item 5's navigation check: in the shipped carotid bifurcation, the
/// angled guidewire pushed from the common carotid takes one branch or
/// the other depending only on the turn it was given at rest (two traces
/// that differ in nothing else), with the wall deforming under the pulse
/// and the wire, every value finite, and every node inside the lumen.
#[test]
fn the_turn_alone_chooses_the_branch_the_angled_wire_takes_at_the_bifurcation() {
    let rims = branch_rims();
    navigate(carotid_wire(|t| t), "carotid_wire_to_rim_1.csv", 0, &rims);
    navigate(carotid_wire(|t| t), "carotid_wire_to_rim_2.csv", 1, &rims);
}

/// The same wire in the reduced carotid wall (24 modes of the 10-node
/// wall stepped on the linear wall's nodes): the wall's model is the
/// scene's, and the wire takes the same branch.
#[test]
fn in_the_reduced_carotid_wall_the_wire_takes_the_branch_it_was_turned_to() {
    let path = scenes().join("carotid_guidewire_reduced.toml");
    let sim = vesselsim_io::load_scene(&path).unwrap();
    assert_eq!(sim.info.integrator, "modal-euler");
    navigate(sim, "carotid_wire_to_rim_1.csv", 0, &branch_rims());
}
