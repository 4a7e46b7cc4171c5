//! A load tool: `N` renderers that subscribe to every node's displacement
//! at every tick and never read a byte, held for `S` seconds — the stalled
//! clients of issue 15, to measure what they cost the master and the
//! haptic loop (BENCHMARKS.md). Loopback only, bounded in time.
//!
//! `cargo run --release -p vesselsim-clients --example stalled_renderers -- tcp://127.0.0.1:7878 8 20`

use std::time::Duration;
use vesselsim_clients::connection::Connection;
use vesselsim_proto::messages::{Command, DisplacementStream, NodeSet, Role, Subscribe};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [url, n, secs] = args.as_slice() else {
        return Err("usage: stalled_renderers URL N SECONDS".into());
    };
    let n: usize = n.parse().map_err(|e| format!("N {n}: {e}"))?;
    let secs: f64 = secs.parse().map_err(|e| format!("SECONDS {secs}: {e}"))?;
    if !url.starts_with("tcp://127.0.0.1:") {
        return Err(format!(
            "{url}: a load test stays on loopback (tcp://127.0.0.1:PORT)"
        ));
    }
    let mut held = Vec::new();
    for i in 0..n {
        let mut c = Connection::connect(url, Role::Renderer, &format!("stalled-{i}"))
            .map_err(|e| e.to_string())?;
        c.send(&Command::Subscribe(Subscribe {
            displacements: Some(DisplacementStream {
                decimation: 1,
                nodes: NodeSet::All,
            }),
            contact: true,
            state: true,
            stats: true,
        }))
        .map_err(|e| e.to_string())?;
        held.push(c);
    }
    eprintln!("{n} renderers subscribed and stalled for {secs} s");
    std::thread::sleep(Duration::from_secs_f64(secs));
    drop(held);
    Ok(())
}
