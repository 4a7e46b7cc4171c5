//! `cargo bench -p vesselsim-daemon --bench transport`: latencies of the
//! TCP transport against the real `vesseld` binary on loopback, and the
//! loop's step time and jitter with 0 and with 8 renderer subscribers.
//! Prints medians and p99 (this machine is shared and noisy); bounded in
//! time (about 20 s) and traffic (loopback only). `VESSELD=path` runs it
//! against another server binary.

mod common;

use common::{pct, unix_ns};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Command as Process, Stdio};
use std::time::{Duration, Instant};
use vesselsim_proto::codec::{decode, encode, FrameBuffer, DEFAULT_MAX_FRAME};
use vesselsim_proto::messages::*;
use vesselsim_proto::{MAGIC, PROTOCOL_VERSION};

struct Client {
    stream: TcpStream,
    frames: FrameBuffer,
}

impl Client {
    fn connect(addr: &str, role: Role) -> Client {
        let stream = TcpStream::connect(addr).unwrap();
        stream.set_nodelay(true).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let mut c = Client {
            stream,
            frames: FrameBuffer::default(),
        };
        c.send(&Hello {
            magic: MAGIC,
            version: PROTOCOL_VERSION,
            role,
            token: None,
            client_name: "bench".into(),
        });
        assert!(matches!(c.recv(), Output::Welcome(_)));
        c
    }
    fn send<T: serde::Serialize>(&mut self, m: &T) {
        self.stream
            .write_all(&encode(m, DEFAULT_MAX_FRAME).unwrap())
            .unwrap();
    }
    fn recv(&mut self) -> Output {
        let mut buf = [0u8; 65536];
        loop {
            if let Some(b) = self.frames.next_body(DEFAULT_MAX_FRAME).unwrap() {
                return decode(&b).unwrap();
            }
            let n = self.stream.read(&mut buf).expect("server alive");
            assert!(n > 0, "server closed");
            self.frames.push(&buf[..n]);
        }
    }
    fn subscribe(&mut self, decimation: u32, stats: bool) {
        self.send(&Command::Subscribe(Subscribe {
            displacements: Some(DisplacementStream {
                decimation,
                nodes: NodeSet::All,
            }),
            contact: false,
            state: false,
            stats,
        }));
    }
}

fn stats_after(c: &mut Client, wait: Duration) -> StepStats {
    let t0 = Instant::now();
    let mut last = None;
    while t0.elapsed() < wait || last.is_none() {
        if let Output::Stats(s) = c.recv() {
            last = Some(s);
        }
    }
    last.unwrap()
}

fn main() {
    let instance = format!("bench-{}", std::process::id());
    // VESSELD names another server binary (an earlier build, for a before
    // and after in the same hour); this build's by default.
    let server =
        std::env::var("VESSELD").unwrap_or_else(|_| env!("CARGO_BIN_EXE_vesseld").to_string());
    let mut child = Process::new(server)
        .args(["serve", "--listen", "127.0.0.1:0", "--instance", &instance])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    // Kept open until the end: a closed pipe would break the server's output.
    let mut out = BufReader::new(child.stdout.take().unwrap());
    out.read_line(&mut line).unwrap();
    let mut shm_line = String::new();
    out.read_line(&mut shm_line).unwrap();
    let addr = line
        .split_whitespace()
        .find(|w| w.starts_with("127.0.0.1:"))
        .unwrap()
        .to_string();

    // Step-end to client, one renderer at full rate.
    let mut r = Client::connect(&addr, Role::Renderer);
    r.subscribe(1, false);
    let mut lat = Vec::new();
    while lat.len() < 3000 {
        if let Output::Displacements(f) = r.recv() {
            lat.push((unix_ns().saturating_sub(f.step_end_unix_ns)) as f64 / 1e3);
        }
    }
    let (l50, l99) = (pct(&mut lat, 0.5), pct(&mut lat, 0.99));
    drop(r);

    // Step-end to client over shared memory (busy-polling subscriber).
    let (s50, s99) = {
        use iceoryx2::prelude::*;
        use vesselsim_proto::shm::{ServiceNames, ShmDisplacement, ShmFrameHeader};
        let names = ServiceNames::new(&instance);
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        let service = node
            .service_builder(&names.displacements.as_str().try_into().unwrap())
            .publish_subscribe::<[ShmDisplacement]>()
            .user_header::<ShmFrameHeader>()
            .open()
            .unwrap();
        let sub = service.subscriber_builder().create().unwrap();
        let mut lat = Vec::new();
        let mut last = 0;
        while lat.len() < 3000 {
            if let Some(sample) = sub.receive().unwrap() {
                let h = *sample.user_header();
                if h.tick > last {
                    last = h.tick;
                    lat.push(unix_ns().saturating_sub(h.step_end_unix_ns) as f64 / 1e3);
                }
            } else {
                std::hint::spin_loop();
            }
        }
        (pct(&mut lat, 0.5), pct(&mut lat, 0.99))
    };

    // Round trip: Ping → Pong.
    let mut m = Client::connect(&addr, Role::Master);
    let mut rtt = Vec::new();
    for seq in 0..2000u64 {
        let t0 = Instant::now();
        m.send(&Command::Ping { seq });
        loop {
            if let Output::Pong { seq: s } = m.recv() {
                assert_eq!(s, seq);
                break;
            }
        }
        rtt.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    let (r50, r99) = (pct(&mut rtt, 0.5), pct(&mut rtt, 0.99));

    // Command to effect: a servo_cf until a frame shows it applied.
    m.subscribe(1, false);
    let mut applied;
    loop {
        if let Output::Displacements(f) = m.recv() {
            applied = f.commands_applied;
            break;
        }
    }
    let mut cte = Vec::new();
    for seq in 0..300u64 {
        let t0 = Instant::now();
        m.send(&Command::ServoCf(ServoCf {
            seq,
            force_n: [1e-6, 0.0, 0.0],
            target: ForceTarget::Node(0),
        }));
        applied += 1;
        loop {
            if let Output::Displacements(f) = m.recv() {
                if f.commands_applied >= applied {
                    break;
                }
            }
        }
        cte.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    let (c50, c99) = (pct(&mut cte, 0.5), pct(&mut cte, 0.99));
    m.send(&Command::ClearForces);
    drop(m);

    // Loop step time and jitter, 0 then 8 renderers at full rate.
    let mut obs = Client::connect(&addr, Role::Observer);
    obs.send(&Command::Subscribe(Subscribe {
        displacements: None,
        contact: false,
        state: false,
        stats: true,
    }));
    let quiet = stats_after(&mut obs, Duration::from_secs(3));
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let readers: Vec<_> = (0..8)
        .map(|_| {
            let (addr, stop) = (addr.clone(), stop.clone());
            std::thread::spawn(move || {
                let mut c = Client::connect(&addr, Role::Renderer);
                c.subscribe(1, false);
                let mut n = 0u64;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    c.recv();
                    n += 1;
                }
                n
            })
        })
        .collect();
    let busy = stats_after(&mut obs, Duration::from_secs(4));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let frames: u64 = readers.into_iter().map(|h| h.join().unwrap()).sum();
    let _ = Process::new("kill").arg(child.id().to_string()).status();
    let _ = child.wait();

    println!("transport (vesseld serve, default scene, 1 kHz, loopback TCP):");
    println!("  step-end -> client (1 renderer, 468 nodes): p50 {l50:.1} us, p99 {l99:.1} us");
    println!(
        "  step-end -> client over shared memory (busy poll): p50 {s50:.1} us, p99 {s99:.1} us"
    );
    println!("  round trip Ping -> Pong:                    p50 {r50:.1} us, p99 {r99:.1} us");
    println!("  servo_cf -> first frame showing it:         p50 {c50:.1} us, p99 {c99:.1} us");
    println!(
        "  loop, 0 renderers: step p50 {:.1} us p99 {:.1} us, wake late p50 {:.1} us p99 {:.1} us, overruns {}",
        quiet.step_us_p50, quiet.step_us_p99, quiet.wake_late_us_p50, quiet.wake_late_us_p99, quiet.overruns
    );
    println!(
        "  loop, 8 renderers: step p50 {:.1} us p99 {:.1} us, wake late p50 {:.1} us p99 {:.1} us, overruns {} ({frames} frames read)",
        busy.step_us_p50, busy.step_us_p99, busy.wake_late_us_p50, busy.wake_late_us_p99, busy.overruns
    );
}
