//! Property tests of the wire's decoders (bounded: 512 cases each, in
//! CI): random bytes and mutated valid frames fed to the frame reader and
//! to every message decoder never panic — they give a value or an error —
//! and whatever decodes re-encodes to a frame that decodes to the same
//! value. `fuzz/` holds cargo-fuzz targets for longer runs.

use proptest::prelude::*;
use vesselsim_proto::codec::{decode, encode, FrameBuffer, DEFAULT_MAX_FRAME};
use vesselsim_proto::messages::*;
use vesselsim_proto::{MAGIC, PROTOCOL_VERSION};

fn samples() -> Vec<Vec<u8>> {
    let cmds = [
        Command::ServoCp(ServoCp {
            seq: 3,
            client_time_s: 0.5,
            position_m: [0.001, 0.0, 0.015],
            orientation: [1.0, 0.0, 0.0, 0.0],
        }),
        Command::ServoCf(ServoCf {
            seq: 4,
            force_n: [0.1, 0.0, 0.0],
            target: ForceTarget::Nodes(vec![1, 2, 3]),
        }),
        Command::Subscribe(Subscribe {
            displacements: Some(DisplacementStream {
                decimation: 5,
                nodes: NodeSet::List(vec![7, 8]),
            }),
            contact: true,
            state: true,
            stats: false,
        }),
        Command::Ping { seq: 9 },
    ];
    let mut out: Vec<Vec<u8>> = cmds
        .iter()
        .map(|c| encode(c, DEFAULT_MAX_FRAME).unwrap())
        .collect();
    out.push(
        encode(
            &Hello {
                magic: MAGIC,
                version: PROTOCOL_VERSION,
                role: Role::Master,
                token: Some("t".into()),
                client_name: "fuzz".into(),
            },
            DEFAULT_MAX_FRAME,
        )
        .unwrap(),
    );
    out
}

/// Feeds `bytes` through the frame reader and every decoder; panics are
/// the only failure.
fn exercise(bytes: &[u8], chunk: usize) {
    let mut fb = FrameBuffer::default();
    for part in bytes.chunks(chunk.max(1)) {
        fb.push(part);
        loop {
            match fb.next_body(64 * 1024) {
                Ok(Some(body)) => {
                    if let Ok(c) = decode::<Command>(&body) {
                        let again = encode(&c, DEFAULT_MAX_FRAME).unwrap();
                        assert_eq!(decode::<Command>(&again[4..]).unwrap(), c);
                    }
                    let _ = decode::<Output>(&body);
                    let _ = decode::<Hello>(&body);
                }
                Ok(None) => break,
                // An oversize length: the stream is unusable, as the
                // server treats it.
                Err(_) => return,
            }
        }
    }
    // Bodies decoded directly, without framing.
    let _ = decode::<Command>(bytes);
    let _ = decode::<Output>(bytes);
    let _ = decode::<Hello>(bytes);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048), chunk in 1usize..64) {
        exercise(&bytes, chunk);
    }

    #[test]
    fn mutated_frames_never_panic(which in 0usize..5, flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8), cut in any::<usize>(), chunk in 1usize..16) {
        let mut frame = samples()[which].clone();
        for (at, v) in flips {
            let k = at % frame.len();
            frame[k] ^= v;
        }
        let keep = 1 + cut % frame.len();
        frame.truncate(keep);
        exercise(&frame, chunk);
    }
}
