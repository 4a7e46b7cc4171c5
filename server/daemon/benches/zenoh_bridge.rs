//! `cargo bench -p vesselsim-daemon --bench zenoh_bridge`: the Zenoh
//! bridge against the real `vesseld` binary on loopback — step-end to
//! subscriber latency (p50, p99) of displacement frames and contact
//! samples, and frames a second each subscriber receives, with 1 and with
//! 8 subscribers (each its own Zenoh session, in client mode, as remote
//! renderers are); and the simulation thread's step time with the bridge
//! off and on, from the server's own statistics. Frames are published at
//! the loop's rate (zenoh_frame_hz = 1000) to load the bridge the most.
//! Bridge off and on alternate twice; about a minute, loopback only. `VESSELD=path` runs another server binary.

mod common;

use common::{pct, unix_ns};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command as Process, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vesselsim_proto::bridge::{decode_contact, decode_displacements, BridgeKeys};
use vesselsim_proto::codec::{decode, encode, FrameBuffer, DEFAULT_MAX_FRAME};
use vesselsim_proto::messages::*;
use vesselsim_proto::{MAGIC, PROTOCOL_VERSION};
use zenoh::Wait;

/// A server, the TCP address it printed, and its stdout kept open.
struct Server {
    child: Child,
    addr: String,
    _out: BufReader<std::process::ChildStdout>,
}

impl Server {
    fn start(instance: &str, config: Option<&std::path::Path>) -> Server {
        let bin =
            std::env::var("VESSELD").unwrap_or_else(|_| env!("CARGO_BIN_EXE_vesseld").to_string());
        let mut cmd = Process::new(bin);
        cmd.args([
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--no-shm",
            "--instance",
            instance,
        ]);
        if let Some(c) = config {
            cmd.arg("--config").arg(c);
        }
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        let addr = line
            .split_whitespace()
            .find(|w| w.starts_with("127.0.0.1:"))
            .unwrap_or_else(|| panic!("no address in {line:?}"))
            .to_string();
        if config.is_some() {
            // The bridge's banner: it is up.
            let mut l = String::new();
            while !l.contains("Zenoh bridge on") {
                l.clear();
                assert!(out.read_line(&mut l).unwrap() > 0, "no bridge banner");
            }
        }
        Server {
            child,
            addr,
            _out: out,
        }
    }

    /// The median over `seconds` of the loop's per-second step p50 and
    /// p99 (µs), and the overruns in that time.
    fn step_time(&self, seconds: usize) -> (f64, f64, u64) {
        let stream = TcpStream::connect(&self.addr).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let mut c = (stream, FrameBuffer::default());
        let hello = Hello {
            magic: MAGIC,
            version: PROTOCOL_VERSION,
            role: Role::Observer,
            token: None,
            client_name: "bench".into(),
        };
        let subscribe = Command::Subscribe(Subscribe {
            displacements: None,
            contact: false,
            state: false,
            stats: true,
        });
        c.0.write_all(&encode(&hello, DEFAULT_MAX_FRAME).unwrap())
            .unwrap();
        c.0.write_all(&encode(&subscribe, DEFAULT_MAX_FRAME).unwrap())
            .unwrap();
        let mut stats = Vec::new();
        let mut buf = [0u8; 65536];
        // The first report may cover a second before the load began.
        while stats.len() < seconds + 1 {
            if let Some(b) = c.1.next_body(DEFAULT_MAX_FRAME).unwrap() {
                if let Output::Stats(s) = decode(&b).unwrap() {
                    stats.push(s);
                }
                continue;
            }
            let n = c.0.read(&mut buf).expect("server alive");
            assert!(n > 0, "server closed");
            c.1.push(&buf[..n]);
        }
        let kept = &stats[1..];
        let mut p50: Vec<f64> = kept.iter().map(|s| s.step_us_p50).collect();
        let mut p99: Vec<f64> = kept.iter().map(|s| s.step_us_p99).collect();
        let overruns = kept.last().unwrap().overruns - stats[0].overruns;
        (pct(&mut p50, 0.5), pct(&mut p99, 0.5), overruns)
    }

    fn stop(mut self) {
        let _ = Process::new("kill")
            .arg(self.child.id().to_string())
            .status();
        let _ = self.child.wait();
    }
}

/// What one subscriber saw.
#[derive(Default)]
struct Seen {
    frame_latency_us: Vec<f64>,
    contact_latency_us: Vec<f64>,
}

/// `n` subscriber sessions on the bridge for `seconds`: their latencies,
/// and frames a second per subscriber (median over subscribers).
fn subscribe(endpoint: &str, instance: &str, n: usize, seconds: f64) -> (Seen, f64) {
    let keys = BridgeKeys::new(instance);
    let seen: Vec<Arc<Mutex<Seen>>> = (0..n).map(|_| Arc::default()).collect();
    let mut held = Vec::new();
    for s in &seen {
        let mut c = zenoh::Config::default();
        c.insert_json5("mode", "\"client\"").unwrap();
        c.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
            .unwrap();
        c.insert_json5("scouting/multicast/enabled", "false")
            .unwrap();
        let session = zenoh::open(c).wait().unwrap();
        let (a, b) = (s.clone(), s.clone());
        let frames = session
            .declare_subscriber(keys.displacements.clone())
            .callback(move |sample| {
                let now = unix_ns();
                let (h, _) = decode_displacements(&sample.payload().to_bytes()).unwrap();
                let us = now.saturating_sub(h.step_end_unix_ns) as f64 / 1e3;
                a.lock().unwrap().frame_latency_us.push(us);
            })
            .wait()
            .unwrap();
        let contact = session
            .declare_subscriber(keys.contact.clone())
            .callback(move |sample| {
                let now = unix_ns();
                let c = decode_contact(&sample.payload().to_bytes()).unwrap();
                let us = now.saturating_sub(c.step_end_unix_ns) as f64 / 1e3;
                b.lock().unwrap().contact_latency_us.push(us);
            })
            .wait()
            .unwrap();
        held.push((session, frames, contact));
    }
    // Settle, then count afresh.
    std::thread::sleep(Duration::from_secs(1));
    for s in &seen {
        *s.lock().unwrap() = Seen::default();
    }
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_secs_f64(seconds));
    let elapsed = t0.elapsed().as_secs_f64();
    let mut all = Seen::default();
    let mut rates = Vec::new();
    for s in &seen {
        let s = std::mem::take(&mut *s.lock().unwrap());
        rates.push(s.frame_latency_us.len() as f64 / elapsed);
        all.frame_latency_us.extend(s.frame_latency_us);
        all.contact_latency_us.extend(s.contact_latency_us);
    }
    for (session, f, c) in held {
        drop((f, c));
        let _ = session.close().wait();
    }
    (all, pct(&mut rates, 0.5))
}

fn main() {
    let instance = format!("zbench-{}", std::process::id());
    let dir = std::env::temp_dir().join(&instance);
    std::fs::create_dir_all(&dir).unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let config = dir.join("vesseld.toml");
    std::fs::write(
        &config,
        format!("zenoh = true\nzenoh_listen = \"{endpoint}\"\nzenoh_frame_hz = 1000.0\n"),
    )
    .unwrap();

    // Off and on alternate, twice: the machine's noise moves both alike.
    for round in 1..=2 {
        let off = Server::start(&instance, None);
        let (off50, off99, off_over) = off.step_time(5);
        off.stop();
        let on = Server::start(&instance, Some(&config));
        let (idle50, idle99, idle_over) = on.step_time(5);
        let mut rows = Vec::new();
        for n in [1usize, 8] {
            let step = std::thread::scope(|s| {
                let probe = s.spawn(|| on.step_time(4));
                let seen = subscribe(&endpoint, &instance, n, 5.0);
                (seen, probe.join().unwrap())
            });
            rows.push((n, step));
        }
        on.stop();
        println!("zenoh bridge, round {round} (vesseld serve, default scene, 468 nodes, 1 kHz, frames at 1 kHz, loopback):");
        println!(
            "  loop, bridge off:               step p50 {off50:.1} us, p99 {off99:.1} us, overruns {off_over}"
        );
        println!(
            "  loop, bridge on, 0 subscribers: step p50 {idle50:.1} us, p99 {idle99:.1} us, overruns {idle_over}"
        );
        for (n, ((mut seen, rate), (s50, s99, over))) in rows {
            let (f50, f99) = (
                pct(&mut seen.frame_latency_us, 0.5),
                pct(&mut seen.frame_latency_us, 0.99),
            );
            let (c50, c99) = (
                pct(&mut seen.contact_latency_us, 0.5),
                pct(&mut seen.contact_latency_us, 0.99),
            );
            println!("  {n} subscriber(s): frames {rate:.0}/s each; step-end -> subscriber: frame p50 {f50:.0} us p99 {f99:.0} us, contact p50 {c50:.0} us p99 {c99:.0} us; loop step p50 {s50:.1} us p99 {s99:.1} us, overruns {over}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
