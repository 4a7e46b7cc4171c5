//! `proto/PROTOCOL.md`'s *Byte layouts* section is the one
//! `vesselsim_proto::layout` generates: the document and the types that
//! the encoders and the `#[repr(C)]` payloads are tested against cannot
//! drift apart. On a mismatch the failure prints the section to paste.

use vesselsim_proto::layout::{protocol_section, LAYOUTS};

#[test]
fn protocol_md_carries_the_generated_byte_layouts() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/PROTOCOL.md")).unwrap();
    let want = protocol_section();
    let start = doc
        .find("## Byte layouts")
        .expect("PROTOCOL.md has a `## Byte layouts` section");
    let end = doc[start + 3..]
        .find("\n## ")
        .map_or(doc.len(), |i| start + 3 + i + 1);
    let have = &doc[start..end];
    assert!(
        have.trim_end() == want.trim_end(),
        "PROTOCOL.md's byte layouts differ from proto/src/layout.rs; the section should read:\n\n{want}"
    );
    // Each layout's table is there, under its name and size.
    for l in LAYOUTS {
        assert!(have.contains(&format!("### {} ({} bytes)", l.name, l.size())));
    }
}
