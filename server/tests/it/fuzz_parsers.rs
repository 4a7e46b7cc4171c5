//! Property tests of the text parsers (bounded: 256 cases each, in CI):
//! random text and mutated shipped files fed to the scene parser and the
//! trace reader never panic — always a value or an error naming the file.
//! (The scene is parsed, not built: a mutation could ask for a mesh of a
//! billion cells, which is a valid request, not a parser bug.)

use proptest::prelude::*;
use std::path::Path;
use vesselsim::scene;

fn shipped(rel: &str) -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config")
            .join(rel),
    )
    .unwrap()
}

fn mutate(text: &str, edits: &[(usize, u8)], cut: usize) -> String {
    let mut b = text.as_bytes().to_vec();
    for &(at, v) in edits {
        let k = at % b.len();
        // Printable ASCII keeps most mutations near valid syntax.
        b[k] = 32 + v % 95;
    }
    b.truncate(1 + cut % b.len());
    String::from_utf8_lossy(&b).into_owned()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn scene_parser_never_panics_on_random_text(text in "\\PC{0,400}") {
        if let Err(e) = scene::build::parse("fuzz.toml", &text) {
            prop_assert!(e.to_string().contains("fuzz.toml"));
        }
    }

    #[test]
    fn scene_parser_never_panics_on_mutated_scenes(edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..6), cut in any::<usize>()) {
        let text = mutate(&shipped("scenes/tet_tensor_mass_468_tool.toml"), &edits, cut);
        if let Err(e) = scene::build::parse("fuzz.toml", &text) {
            prop_assert!(e.to_string().contains("fuzz.toml"));
        }
    }

    #[test]
    fn trace_reader_never_panics(text in "\\PC{0,300}", edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..6), cut in any::<usize>()) {
        let p = Path::new("fuzz.csv");
        if let Err(e) = vesselsim_io::trace::parse(p, &text) {
            prop_assert!(e.to_string().starts_with("fuzz.csv"));
        }
        let head: String = shipped("traces/catheter_probe_468.csv").lines().take(40).collect::<Vec<_>>().join("\n");
        let m = mutate(&head, &edits, cut);
        match vesselsim_io::trace::parse(p, &m) {
            Ok(t) => {
                // Whatever it accepted is usable: times increase from 0.
                prop_assert!(t.samples[0].t == 0.0);
                prop_assert!(t.samples.windows(2).all(|w| w[1].t > w[0].t));
                let mut h = 0;
                let (x, q) = t.pose_at(t.span().1 * 0.5, &mut h);
                prop_assert!(x.iter().all(|c| c.is_finite()) && q.coords.iter().all(|c| c.is_finite()));
            }
            Err(e) => prop_assert!(e.to_string().starts_with("fuzz.csv")),
        }
    }
}
