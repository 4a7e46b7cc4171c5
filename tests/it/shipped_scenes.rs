//! Every scene shipped in `config/scenes/` builds from a clean checkout and
//! runs a few steps finitely: a newcomer's first command must work; and
//! every one with a tool bounds the tool's speed.

#[test]
fn every_shipped_scene_builds_and_steps() {
    let dir = vesselsim_tests::workspace_root().join("config/scenes");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let mut sim = vesselsim_io::load_scene(&path).unwrap_or_else(|e| panic!("{e}"));
        // A master's pose jump is followed at a hand's speed, not taken in
        // one tick (issue 33, item 7).
        let text = std::fs::read_to_string(&path).unwrap();
        let cfg = vesselsim::scene::build::parse(&path.display().to_string(), &text).unwrap();
        if let Some(t) = &cfg.tool {
            assert!(
                t.max_speed.is_some_and(|v| v <= 1.0),
                "{}: a shipped tool scene bounds the tool's speed ([tool] max_speed ≤ 1 m/s)",
                path.display()
            );
        }
        let steps = if sim.mesh.nodes().len() > 20_000 {
            1
        } else {
            3
        };
        for _ in 0..steps {
            sim.step().expect("step refused");
        }
        assert!(sim.is_finite(), "{}", path.display());
        assert!(
            sim.max_displacement() > 0.0,
            "{}: the load must move the wall",
            path.display()
        );
        n += 1;
    }
    assert!(
        n >= 7,
        "expected the reference and refinement scenes, found {n}"
    );
}
