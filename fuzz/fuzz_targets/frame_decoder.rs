//! Bytes from a client: the frame reader and every message decoder must
//! return a value or an error, never panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use vesselsim_proto::codec::{decode, FrameBuffer};
use vesselsim_proto::messages::{Command, Hello, Output};

fuzz_target!(|data: &[u8]| {
    let mut fb = FrameBuffer::default();
    fb.push(data);
    while let Ok(Some(body)) = fb.next_body(1 << 20) {
        let _ = decode::<Command>(&body);
        let _ = decode::<Hello>(&body);
        let _ = decode::<Output>(&body);
    }
});
