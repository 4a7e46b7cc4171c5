//! The reduced models' cache (`server/io/src/cache.rs`): keyed by what
//! the model's content depends on, and versioned by what computes it.
//!
//! - The same fine mesh generated, or read from a file we wrote of it,
//!   is one cache entry (the key is the mesh, not how it was described);
//!   a file with one node moved by a micrometre is another.
//! - The offline stage's output on a small scene matches the fingerprint
//!   recorded with the cache's format version (`reduced_fingerprint.json`
//!   beside this file): a change to what the offline stage computes fails
//!   here until `cache::MAGIC` is bumped (so that files of the old output
//!   are rebuilt, not read) and the fingerprint recorded again
//!   (`VESSELSIM_BLESS=1`).

use serde_json::Value;
use vesselsim::mesh::generate::{tube_tet, TubeSpec};
use vesselsim::mesh::Mesh;
use vesselsim::physics::integrate::Integrator;
use vesselsim::scene;
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};
use vesselsim_io::mesh::{write_vtu, CellsRef};

const FINE: &str = "{ kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = 24, along = 8, through = 1 }";

fn scene_text(fine: &str) -> String {
    format!(
        "[mesh]\ngenerate = {{ kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = 12, along = 4, through = 1 }}\n\
         [material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.3\ndensity = 1060.0\n\
         [model]\nkind = \"fem-linear\"\n[solver]\ndt = 1e-3\nrayleigh_mass = 20.0\n\
         [[fixed]]\nselect = {{ open_ends = true }}\n\
         [[load]]\nkind = \"pressure\"\nvalue = 1.0e3\nselect = {{ cylinder = {{ point = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 1.0], r_max = 0.00301 }} }}\n\
         [tool]\nshape = \"sphere\"\nradius = 0.001\nstiffness = 2000.0\n\
         [reduced]\nmodes = 6\n[reduced.fine]\n{fine}\n"
    )
}

/// The scene built, and the cache file its notes name (kept in, or read
/// from).
fn build(name: &str, text: &str) -> (Simulation, String) {
    let sim = scene::build(
        name,
        text,
        &vesselsim_io::SceneDir::new(std::path::Path::new(".")),
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"));
    let file = sim
        .info
        .warnings
        .iter()
        .find_map(|w| {
            w.split_once(" kept in ")
                .or_else(|| w.split_once(" read from "))
                .map(|(_, p)| p.trim().to_string())
        })
        .unwrap_or_else(|| panic!("{name}: no cache file named in {:#?}", sim.info.warnings));
    (sim, file)
}

#[test]
fn the_key_is_the_fine_meshs_content_not_how_it_was_described() {
    let (generated, entry) = build("generated", &scene_text(&format!("generate = {FINE}")));
    // The same fine mesh written to a file (binary float64: exact) and
    // read back: the same entry, read, not rebuilt.
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("reduced-cache-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fine = Mesh::Tet(tube_tet(&TubeSpec {
        inner_radius: 0.003,
        wall: 0.0006,
        length: 0.03,
        around: 24,
        along: 8,
        through: 1,
        bend_radius: None,
        order: 1,
    }));
    let nodes = fine.nodes().to_vec();
    let same = dir.join("fine.vtu");
    write_vtu(&same, &nodes, CellsRef::of(&fine), &[]).unwrap();
    let (_, from_file) = build(
        "from file",
        &scene_text(&format!("file = \"{}\"", same.display())),
    );
    assert_eq!(
        from_file, entry,
        "the same mesh from a file is the same model"
    );
    // One node moved by 1 µm: a different mesh, so a different model.
    let mut moved = nodes.clone();
    let inner = (0..moved.len())
        .find(|&i| (moved[i].z - 0.015).abs() < 1e-3)
        .unwrap();
    moved[inner] += Vec3::new(1e-6, 0.0, 0.0);
    let other = dir.join("moved.vtu");
    write_vtu(&other, &moved, CellsRef::of(&fine), &[]).unwrap();
    let (_, moved_entry) = build(
        "moved",
        &scene_text(&format!("file = \"{}\"", other.display())),
    );
    assert_ne!(moved_entry, entry, "a moved node is another model");
    assert!(generated.is_finite());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_offline_stage_matches_the_fingerprint_of_this_cache_version() {
    let (sim, _) = build("fingerprint", &scene_text(&format!("generate = {FINE}")));
    let Integrator::Modal(m) = &sim.integrator else {
        panic!("not a reduced scene: {}", sim.info.integrator)
    };
    let model = m.model();
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/it/reduced_fingerprint.json");
    let magic = String::from_utf8_lossy(vesselsim_io::cache::MAGIC).to_string();
    // Sign-free summaries of everything the offline stage computes: the
    // eigenvalues, each load's static compliance in the basis (Σ gᵢ²/λᵢ),
    // and the residual compliance's trace.
    let rank = model.eigenvalues.len();
    let compliance: Real = model
        .load
        .iter()
        .zip(&model.eigenvalues)
        .map(|(g, l)| g * g / l)
        .sum();
    let t3 = 3 * model.touchable.len();
    let residual_trace: Real = (0..t3).map(|i| model.residual[i * t3 + i]).sum();
    let now = serde_json::json!({
        "magic": magic,
        "eigenvalues": model.eigenvalues,
        "load_compliance": compliance,
        "residual_trace": residual_trace,
        "rank": rank,
    });
    // `VESSELSIM_BLESS=1 cargo test -p vesselsim-server --test it
    // reduced_cache` records the fingerprint again, after a deliberate
    // change to the offline stage and a bump of `cache::MAGIC`.
    if std::env::var_os("VESSELSIM_BLESS").is_some() {
        std::fs::write(&path, serde_json::to_string_pretty(&now).unwrap() + "\n").unwrap();
    }
    let recorded: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let fail = |what: &str| -> ! {
        panic!(
            "{what}: the offline stage's output is not the one recorded for cache format {} \
             (recorded {recorded}, now {now}). If the change is meant, bump cache::MAGIC and \
             write the new values to {}",
            recorded["magic"],
            path.display()
        )
    };
    if recorded["magic"] != now["magic"] {
        fail("the cache's version changed but its fingerprint was not recorded again");
    }
    if recorded["rank"] != now["rank"] {
        fail("rank");
    }
    // 1e-8 relative: far above the rounding of the solves (the kernels
    // vary with the processor's vector width), far below any change to
    // what is computed (the eigenvalues converge to 1e-10).
    let close = |a: Real, b: Real| (a - b).abs() <= 1e-8 * a.abs().max(b.abs());
    let eig = recorded["eigenvalues"].as_array().unwrap();
    for (i, (r, n)) in eig.iter().zip(&model.eigenvalues).enumerate() {
        if !close(r.as_f64().unwrap(), *n) {
            fail(&format!("eigenvalue {i}"));
        }
    }
    for key in ["load_compliance", "residual_trace"] {
        if !close(recorded[key].as_f64().unwrap(), now[key].as_f64().unwrap()) {
            fail(key);
        }
    }
}
