//! The shipped anatomy scenes: the reduced twin of the aortic bifurcation
//! carries the quadratic wall's answer through the pulse. The reference is
//! the full P2 model on the same 10-node wall (the same scene with the P2
//! file as its mesh), stepped alike.

use std::path::Path;
use vesselsim::scene;

/// At the pulse's systolic peak (t = 0.146 s of a 72/min beat whose
/// systole is 35 %) both store the same elastic energy. The reduced model
/// holds the pressure's static shape and 24 modes; at 1 ms the modes above
/// it answer quasi-statically, so the two agree to 1e-6 (measured); 1e-4
/// fails if a load's scale, the projection or the basis is wrong, and the
/// P1 wall is 36 % off.
#[test]
fn the_reduced_aorta_carries_the_quadratic_walls_energy_through_the_pulse() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes");
    let reduced_file = dir.join("aorta_bifurcation_reduced.toml");
    let mut reduced = vesselsim_io::load_scene(&reduced_file).unwrap();
    let full_text = std::fs::read_to_string(dir.join("aorta_bifurcation.toml"))
        .unwrap()
        .replace("aorta_wall.msh", "aorta_wall_p2.msh");
    let mut full =
        scene::build("aorta_p2", &full_text, &vesselsim_io::SceneDir::new(&dir)).unwrap();
    let mut linear = vesselsim_io::load_scene(&dir.join("aorta_bifurcation.toml")).unwrap();
    for _ in 0..146 {
        reduced.step().unwrap();
        full.step().unwrap();
        linear.step().unwrap();
    }
    let (er, ef, el) = (
        reduced.elastic_energy(),
        full.elastic_energy(),
        linear.elastic_energy(),
    );
    assert!(
        (er - ef).abs() < 1e-4 * ef,
        "reduced {er:e} J against P2 {ef:e} J"
    );
    assert!(
        el < 0.8 * ef,
        "the P1 wall stores {el:e} J against P2's {ef:e} J"
    );
}
