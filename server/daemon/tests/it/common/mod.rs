//! Helpers shared by the daemon's end-to-end tests: the real `vesseld`
//! binary started on a free loopback port, and a blocking TCP client.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command as Process, Stdio};
use std::time::{Duration, Instant};
use vesselsim_proto::codec::{decode, encode, FrameBuffer, DEFAULT_MAX_FRAME};
use vesselsim_proto::messages::*;
use vesselsim_proto::{MAGIC, PROTOCOL_VERSION};

pub struct Server {
    pub child: Child,
    pub addr: String,
    /// Lines vesseld printed after the listening line (shared memory).
    pub banner: Vec<String>,
    _stdout: BufReader<std::process::ChildStdout>,
}

impl Server {
    pub fn start() -> Server {
        Server::start_with(&["--instance", &unique_instance()])
    }

    pub fn start_with(extra: &[&str]) -> Server {
        Server::spawn(extra, Stdio::null())
    }

    /// As [`Server::start_with`], its log (stderr) written to `log`.
    pub fn start_logged(extra: &[&str], log: &std::path::Path) -> Server {
        Server::spawn(extra, std::fs::File::create(log).expect("log file").into())
    }

    fn spawn(extra: &[&str], stderr: Stdio) -> Server {
        let mut child = Process::new(env!("CARGO_BIN_EXE_vesseld"))
            .args(["serve", "--listen", "127.0.0.1:0"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(stderr)
            .spawn()
            .expect("vesseld starts");
        // The reader stays open for the server's lifetime: closing it would
        // turn the server's next println into a broken pipe.
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        let mut banner = Vec::new();
        if extra.iter().all(|a| *a != "--no-shm") {
            let mut shm_line = String::new();
            out.read_line(&mut shm_line).unwrap();
            banner.push(shm_line);
        }
        let addr = line
            .split_whitespace()
            .find(|w| w.starts_with("127.0.0.1:"))
            .unwrap_or_else(|| panic!("no address in {line:?}"))
            .to_string();
        Server {
            child,
            addr,
            banner,
            _stdout: out,
        }
    }

    /// The next line vesseld prints (after the banner).
    pub fn read_line(&mut self) -> String {
        let mut line = String::new();
        self._stdout.read_line(&mut line).unwrap();
        line
    }

    /// The lines vesseld prints up to and with the first holding `marker`,
    /// at most `limit` of them (the test fails past it, naming what came).
    pub fn lines_until(&mut self, marker: &str, limit: usize) -> Vec<String> {
        let mut lines: Vec<String> = Vec::new();
        while !lines.last().is_some_and(|l| l.contains(marker)) {
            assert!(
                lines.len() < limit,
                "vesseld did not print {marker:?}: {lines:?}"
            );
            lines.push(self.read_line());
        }
        lines
    }

    /// Waits at most `limit` for the process to end (a signal sent to it,
    /// a crash), reaps it and returns how it ended.
    pub fn wait_exit(&mut self, limit: Duration) -> std::process::ExitStatus {
        let deadline = Instant::now() + limit;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(
                Instant::now() < deadline,
                "vesseld still running after {limit:?}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// SIGTERM, and how the server ended (within 10 s).
    pub fn terminate(mut self) -> std::process::ExitStatus {
        unsafe_kill(self.child.id(), 15);
        self.wait_exit(Duration::from_secs(10))
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// SIGTERM through the `kill` command (no libc dependency for one call).
pub fn unsafe_kill(pid: u32, sig: i32) {
    let status = Process::new("kill")
        .arg(format!("-{sig}"))
        .arg(pid.to_string())
        .status()
        .unwrap();
    assert!(status.success());
}

pub struct Client {
    pub stream: TcpStream,
    pub frames: FrameBuffer,
}

impl Client {
    pub fn connect(addr: &str) -> Client {
        let stream = TcpStream::connect(addr).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        Client {
            stream,
            frames: FrameBuffer::default(),
        }
    }

    pub fn hello(addr: &str, role: Role) -> (Client, Welcome) {
        let mut c = Client::connect(addr);
        c.send(&Hello {
            magic: MAGIC,
            version: PROTOCOL_VERSION,
            role,
            token: None,
            client_name: "test".into(),
        });
        match c.recv() {
            Some(Output::Welcome(w)) => (c, w),
            other => panic!("expected Welcome, got {other:?}"),
        }
    }

    pub fn send<T: serde::Serialize>(&mut self, msg: &T) {
        self.stream
            .write_all(&encode(msg, DEFAULT_MAX_FRAME).unwrap())
            .unwrap();
    }

    /// The next output, or None when the server closed the connection.
    pub fn recv(&mut self) -> Option<Output> {
        let mut buf = [0u8; 65536];
        loop {
            if let Some(body) = self.frames.next_body(DEFAULT_MAX_FRAME).unwrap() {
                return Some(decode(&body).expect("server frames decode"));
            }
            match self.stream.read(&mut buf) {
                Ok(0) | Err(_) => return None,
                Ok(n) => self.frames.push(&buf[..n]),
            }
        }
    }

    /// Reads until `pick` returns Some, within `limit` outputs.
    pub fn until<T>(&mut self, limit: usize, mut pick: impl FnMut(Output) -> Option<T>) -> T {
        for _ in 0..limit {
            match self.recv() {
                Some(o) => {
                    if let Some(t) = pick(o) {
                        return t;
                    }
                }
                None => panic!("connection closed"),
            }
        }
        panic!("not found within {limit} outputs");
    }
}

/// A pose of the tool `x` along the x axis from the tube's axis at
/// z = 15 mm, unrotated: the wall is pressed from x ≈ 2 mm.
pub fn pose_along_x(seq: u64, x: f64) -> Command {
    Command::ServoCp(ServoCp {
        seq,
        client_time_s: 0.0,
        position_m: [x, 0.0, 0.015],
        orientation: [1.0, 0.0, 0.0, 0.0],
    })
}

/// A subscription to every node's displacement at every tick, nothing else.
pub fn every_frame() -> Subscribe {
    Subscribe {
        displacements: Some(DisplacementStream {
            decimation: 1,
            nodes: NodeSet::All,
        }),
        contact: false,
        state: false,
        stats: false,
    }
}

/// A subscription to the contact samples alone.
pub fn contact_only() -> Command {
    Command::Subscribe(Subscribe {
        displacements: None,
        contact: true,
        state: false,
        stats: false,
    })
}

/// A service prefix no other test (or earlier run) uses.
pub fn unique_instance() -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    format!(
        "t{}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed),
        nanos
    )
}

/// The CPUs a thread may run on, from its `/proc/…/status`
/// (`Cpus_allowed_list`, e.g. `0-3,6`): the kernel's view, not ours.
pub fn cpus_allowed(status_file: &str) -> Vec<usize> {
    let status = std::fs::read_to_string(status_file).unwrap_or_default();
    let Some(list) = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
    else {
        return Vec::new();
    };
    let mut cpus = Vec::new();
    for part in list.trim().split(',') {
        match part.split_once('-') {
            Some((a, b)) => cpus.extend(a.parse::<usize>().unwrap()..=b.parse().unwrap()),
            None => cpus.push(part.parse().unwrap()),
        }
    }
    cpus
}

/// A raw iceoryx2 publisher on the command service of the master whose
/// key is `key`, as a local process that knows the key could open one
/// (the server opens the service within a millisecond of the claim).
pub fn shm_command_publisher(
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    instance: &str,
    key: u64,
) -> iceoryx2::port::publisher::Publisher<
    iceoryx2::prelude::ipc::Service,
    vesselsim_proto::shm::ShmCommand,
    (),
> {
    let names = vesselsim_proto::shm::ServiceNames::new(instance);
    let service = names.commands_of(key);
    let t0 = std::time::Instant::now();
    let factory = loop {
        match node
            .service_builder(&service.as_str().try_into().unwrap())
            .publish_subscribe::<vesselsim_proto::shm::ShmCommand>()
            .open()
        {
            Ok(f) => break f,
            Err(e) => {
                assert!(t0.elapsed() < Duration::from_secs(5), "{service}: {e:?}");
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    };
    let publisher = factory.publisher_builder().create().unwrap();
    // The server opens the service and then its reader: a command sent in
    // between reaches nobody (seen beside a busy core), so wait for it, as
    // the client library does.
    use iceoryx2::service::port_factory::PortFactory as _;
    while factory.dynamic_config().number_of_subscribers() == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "{service}: the server never read it"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    publisher
}

/// A subscriber to `instance`'s contact samples.
pub fn shm_contact_subscriber(
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    instance: &str,
) -> iceoryx2::port::subscriber::Subscriber<
    iceoryx2::prelude::ipc::Service,
    vesselsim_proto::shm::ShmContact,
    (),
> {
    let names = vesselsim_proto::shm::ServiceNames::new(instance);
    node.service_builder(&names.contact.as_str().try_into().unwrap())
        .publish_subscribe::<vesselsim_proto::shm::ShmContact>()
        .open()
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap()
}

/// A scene that blows up: the 468-node tube by explicit Euler at ten times
/// its stable step, written into `dir`. The server catches the divergence,
/// reports FAULT with the reason and recovers.
pub fn unstable_scene(dir: &std::path::Path) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let scene = dir.join("unstable.toml");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../config/scenes/tet_tensor_mass_468.toml"),
    )
    .unwrap()
    .replace(
        "integrator = \"implicit-euler\"",
        "integrator = \"explicit-euler\"",
    )
    .replace("dt = 1e-3", "dt = 1e-4");
    std::fs::write(&scene, text).unwrap();
    scene
}

/// Runs `tests/python/SCRIPT ARGS` (a client of another ecosystem); fails
/// the test, with its output, if it fails.
pub fn python(script: &str, args: &[&str]) {
    let run = Process::new("python3")
        .arg(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../tests/python")
                .join(script),
        )
        .args(args)
        .output()
        .expect("python3 runs");
    assert!(
        run.status.success(),
        "{script} failed (pip install -r tests/requirements.txt):\n{}\n{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
}
