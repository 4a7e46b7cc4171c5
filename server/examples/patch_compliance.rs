//! The felt compliance of the carotid tube under a point contact and
//! under contact patches, on P1 and P2 meshes of increasing resolution:
//! the table of BENCHMARKS.md, "The contact patch".
//!
//!     cargo run --release -p vesselsim-server --example patch_compliance
//!
//! The tube of the shipped tool scenes (3 mm lumen, 0.6 mm wall, 30 mm,
//! ends clamped, E = 0.5 MPa, ν = 0.45), linear FEM; the contact on the
//! lumen nearest to (2.9, 0, 15) mm, pushing the wall along +x; the
//! compliance `nᵀ J K⁻¹ Jᵀ n` by Newton–CG to 1e-10. The 55k-node P2
//! solves take minutes.

use vesselsim::collision::{contact_nearest, CollisionSurface};
use vesselsim::physics::statics::contact_compliance;
use vesselsim::{scene, Vec3};

fn main() {
    let meshes = [
        (18, 12, 1, 1),
        (36, 24, 2, 1),
        (72, 48, 4, 1),
        (18, 12, 1, 2),
        (36, 24, 2, 2),
        (54, 36, 3, 2),
    ];
    println!("| mesh | nodes | point | patch 0.5 mm | patch 1 mm |");
    println!("|---|---:|---:|---:|---:|");
    for (around, along, through, order) in meshes {
        let text = format!("[mesh]\ngenerate = {{ kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = {around}, along = {along}, through = {through}, order = {order} }}\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.45\ndensity = 1060.0\n[model]\nkind = \"fem-linear\"\n[solver]\ndt = 1e-3\n[[fixed]]\nselect = {{ open_ends = true }}\n");
        let mut sim = match scene::build(
            "patch_compliance",
            &text,
            &vesselsim_io::SceneDir::new(std::path::Path::new(".")),
        ) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        };
        let surface = CollisionSurface::of_mesh(&sim.mesh, 0.0);
        let rest = sim.mesh.nodes().to_vec();
        let mut row = format!("| P{order} {around}×{along}×{through} | {} |", rest.len());
        for a in [0.0, 0.0005, 0.001] {
            let Some(c) = contact_nearest(&surface, Vec3::new(0.0029, 0.0, 0.015), a) else {
                eprintln!("no contact spread for patch {a} m");
                std::process::exit(1);
            };
            match contact_compliance(&mut sim.system, &rest, &c, Vec3::x(), 1e-10) {
                Ok(m) => row.push_str(&format!(" {:.2} mm/N |", m * 1e3)),
                Err(r) => {
                    eprintln!("the static solve did not converge: {r:?}");
                    std::process::exit(1);
                }
            }
        }
        println!("{row}");
    }
}
