//! A step allocates nothing once the simulation is prepared: the
//! real-time loop depends on it. A counting global allocator watches the
//! heap while each shipped reference scene steps.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use vesselsim::scene;

struct Counting;

thread_local! {
    static WATCH: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // try_with: the thread-locals may be gone while a thread exits.
        let _ = WATCH.try_with(|w| {
            if w.get() {
                let _ = COUNT.try_with(|c| c.set(c.get() + 1));
            }
        });
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// The allocations `f` makes on this thread.
fn allocations_in(f: impl FnOnce()) -> usize {
    COUNT.with(|c| c.set(0));
    WATCH.with(|w| w.set(true));
    f();
    WATCH.with(|w| w.set(false));
    COUNT.with(|c| c.get())
}

#[test]
fn stepping_a_prepared_simulation_never_allocates() {
    // The counter itself sees allocations.
    assert!(
        allocations_in(|| drop(std::hint::black_box(vec![1u8; 64]))) >= 1,
        "the counting allocator must count"
    );
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes");
    for name in [
        "tet_tensor_mass_468.toml",
        "tet_fem_linear_468.toml",
        "tet_fem_linear_p2_468.toml",
        "tet_stvk_468.toml",
        "tet_fem_corotational_468.toml",
        "tet_fem_corotational_p2_468.toml",
        "tet_mass_spring_468.toml",
        "tri_tensor_mass_bending_252.toml",
        "tri_stvk_252.toml",
    ] {
        for solver in [
            "linear = \"cg\"",
            "linear = \"cholesky\"",
            "preconditioner = \"ic0\"",
        ] {
            let text = std::fs::read_to_string(dir.join(name))
                .unwrap()
                .replace("linear = \"cg\"", solver);
            let mut sim = scene::build(name, &text, &vesselsim_io::SceneDir::new(&dir)).unwrap();
            sim.prepare();
            // A few steps first: a frozen preconditioner refreshes in place.
            for _ in 0..3 {
                sim.step().expect("step refused");
            }
            let n = allocations_in(|| {
                for _ in 0..30 {
                    sim.step().expect("step refused");
                }
            });
            assert_eq!(n, 0, "{name} with {solver}: {n} allocations in 30 steps");
            assert!(sim.is_finite());
        }
    }
    // Multigrid on a generated tube big enough for a hierarchy (2.7k
    // nodes: a V-cycle over two levels, not just the coarsest factor),
    // linear and non-linear; halfway the step changes, which makes the
    // non-linear model refresh its hierarchy in place.
    for model in ["tensor-mass", "tensor-mass-stvk"] {
        let text = format!("[mesh]\ngenerate = {{ kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = 36, along = 24, through = 2 }}\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.45\ndensity = 1060.0\n[model]\nkind = \"{model}\"\n[solver]\npreconditioner = \"multigrid\"\n[[fixed]]\nselect = {{ open_ends = true }}\n[[load]]\nkind = \"pressure\"\nvalue = 2.0e3\n");
        let mut sim = scene::build(
            "multigrid.toml",
            &text,
            &vesselsim_io::SceneDir::new(Path::new(".")),
        )
        .unwrap();
        sim.prepare();
        sim.step().expect("step refused");
        let setup = sim.integrator.solver_stats().multigrid_setup_s;
        let n = allocations_in(|| {
            for k in 0..10 {
                if k == 5 {
                    let half = 0.5 * sim.dt();
                    sim.set_dt(half).unwrap();
                }
                sim.step().expect("step refused");
            }
        });
        assert_eq!(n, 0, "{model} with multigrid: {n} allocations in 10 steps");
        assert!(sim.is_finite());
        let stats = sim.integrator.solver_stats();
        assert_eq!(stats.preconditioner, "multigrid");
        if model != "tensor-mass" {
            // The hierarchy was refreshed (a new setup time), in place.
            assert_ne!(stats.multigrid_setup_s, setup, "{model}: no refresh");
        }
    }
    // A viscoelastic wall: its memory is advanced in place after each step.
    for name in [
        "tet_fem_linear_468.toml",
        "tet_fem_linear_p2_468.toml",
        "tri_tensor_mass_bending_252.toml",
        "tet_fem_corotational_468.toml",
        "tet_fem_corotational_p2_468.toml",
        "tri_fem_corotational_252.toml",
    ] {
        let text = std::fs::read_to_string(dir.join(name)).unwrap().replacen(
            "[material]",
            "[material]\nprony = [{ fraction = 0.3, tau = 0.01 }, { fraction = 0.2, tau = 1.0 }]",
            1,
        );
        let mut sim = scene::build(name, &text, &vesselsim_io::SceneDir::new(&dir)).unwrap();
        sim.prepare();
        sim.step().expect("step refused");
        let n = allocations_in(|| {
            for _ in 0..30 {
                sim.step().expect("step refused");
            }
        });
        assert_eq!(n, 0, "{name}, viscoelastic: {n} allocations in 30 steps");
        assert!(sim.is_finite());
    }
}

#[test]
fn stepping_with_the_tool_in_contact_never_allocates() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes");
    for name in [
        "tet_tensor_mass_468_tool.toml",
        "tri_tensor_mass_252_capsule.toml",
    ] {
        for solver in [
            "linear = \"cg\"",
            "linear = \"cholesky\"",
            "preconditioner = \"multigrid\"",
        ] {
            // Multigrid needs a generated tube with a hierarchy (2.7k
            // nodes); the capsule scene is a surface.
            if solver.contains("multigrid") && name.starts_with("tri") {
                continue;
            }
            let text = std::fs::read_to_string(dir.join(name))
                .unwrap()
                .replace("linear = \"cg\"", solver)
                .replace(
                    "around = 18, along = 12, through = 1",
                    if solver.contains("multigrid") {
                        "around = 36, along = 24, through = 2"
                    } else {
                        "around = 18, along = 12, through = 1"
                    },
                );
            let mut sim = scene::build(name, &text, &vesselsim_io::SceneDir::new(&dir)).unwrap();
            sim.prepare();
            // Into the wall (x: 2.3 mm puts the 1 mm tool 0.3 mm past the
            // lumen surface), then sliding along it.
            let pose = |sim: &mut vesselsim::sim::Simulation, k: usize| {
                let x = (0.0023 * k as f64 / 40.0).min(0.0023);
                let z = 0.015 + 1e-5 * k as f64;
                sim.set_tool_pose([x, 0.0, z], [1.0, 0.0, 0.0, 0.0]);
            };
            for k in 0..60 {
                pose(&mut sim, k);
                sim.step().expect("step refused");
            }
            assert!(sim.tool_sample().in_contact, "{name}: not in contact");
            if solver.contains("multigrid") {
                assert_eq!(sim.integrator.solver_stats().preconditioner, "multigrid");
            }
            let n = allocations_in(|| {
                for k in 60..100 {
                    pose(&mut sim, k);
                    sim.step().expect("step refused");
                }
            });
            assert_eq!(
                n, 0,
                "{name} with {solver}: {n} allocations in 40 contact steps"
            );
            assert!(sim.tool_sample().in_contact && sim.is_finite());
        }
    }
}

/// The reduced models (`[reduced]`, issue 16 part 2) in contact, linear
/// and St Venant–Kirchhoff (whose tangent is evaluated and factored
/// every step): their fine model here linear tetrahedra, to keep the
/// offline stage to seconds.
#[test]
fn stepping_the_reduced_model_in_contact_never_allocates() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes");
    let name = "tet_reduced_p2_468_tool.toml";
    let linear = std::fs::read_to_string(dir.join(name))
        .unwrap()
        .replace("through = 2, order = 2", "through = 2, order = 1");
    let stvk = linear
        .replace("kind = \"fem-linear\"", "kind = \"fem-stvk\"")
        .replace("modes = 48", "modes = 12");
    assert_ne!(stvk, linear);
    for text in [linear, stvk] {
        let mut sim = scene::build(name, &text, &vesselsim_io::SceneDir::new(&dir)).unwrap();
        sim.prepare();
        assert_eq!(sim.info.integrator, "modal-euler");
        let pose = |sim: &mut vesselsim::sim::Simulation, k: usize| {
            let x = (0.0023 * k as f64 / 40.0).min(0.0023);
            sim.set_tool_pose([x, 0.0, 0.015 + 1e-5 * k as f64], [1.0, 0.0, 0.0, 0.0]);
        };
        for k in 0..60 {
            pose(&mut sim, k);
            sim.step().expect("step refused");
        }
        assert!(sim.tool_sample().in_contact, "not in contact");
        let n = allocations_in(|| {
            for k in 60..100 {
                pose(&mut sim, k);
                sim.step().expect("step refused");
            }
        });
        assert_eq!(n, 0, "{n} allocations in 40 contact steps");
        assert!(sim.tool_sample().in_contact && sim.is_finite());
    }
}
