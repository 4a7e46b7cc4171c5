//! Issue 15: one command path. The same bad command is refused alike over
//! TCP and shared memory and logged alike; a shared-memory command controls
//! the tool only with the master's key; the master's death releases the
//! tool; subscriptions, slots, idle clients and unshaken hands are bounded.
//! Real `vesseld`, real sockets, real iceoryx2 services.

use crate::common;

use common::{unique_instance, Client, Server};
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};
use vesselsim_clients::connection::Connection;
use vesselsim_proto::messages::*;
use vesselsim_proto::shm::{kind, ServiceNames, ShmCommand, ShmContact};

fn pose(seq: u64, position_m: [f64; 3], orientation: [f64; 4]) -> Command {
    Command::ServoCp(ServoCp {
        seq,
        client_time_s: 0.0,
        position_m,
        orientation,
    })
}

const UNIT: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

/// Commands no scene can take, each with its own seq.
fn bad_commands() -> Vec<Command> {
    vec![
        pose(11, [5.0, 0.0, 0.0], UNIT),
        pose(12, [0.0, 0.0, 0.015], [2.0, 0.0, 0.0, 0.0]),
        pose(13, [f64::NAN, 0.0, 0.015], UNIT),
        Command::ServoCf(ServoCf {
            seq: 14,
            force_n: [1e300, 0.0, 0.0],
            target: ForceTarget::Node(0),
        }),
        Command::ServoCf(ServoCf {
            seq: 15,
            force_n: [0.1, 0.0, 0.0],
            target: ForceTarget::Nodes(vec![0, 9_999_999]),
        }),
    ]
}

/// Connects as the master once the server has let the previous one go
/// (its disconnect is handled on the server's own time).
fn master_when_free(url: &str) -> Connection {
    let t0 = Instant::now();
    loop {
        match Connection::connect(url, Role::Master, "master") {
            Ok(c) => return c,
            Err(e) if t0.elapsed() < Duration::from_secs(10) => {
                assert!(e.to_string().contains("holds the tool"), "{e}");
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => panic!("the master's place never came free: {e}"),
        }
    }
}

/// Every `Error` the connection receives within `wait`.
fn errors(conn: &mut Connection, wait: Duration) -> Vec<ErrorReport> {
    let mut out = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < wait {
        if let Some(Output::Error(e)) = conn.recv_timeout(Duration::from_millis(20)).unwrap() {
            out.push(e);
        }
    }
    out
}

fn log_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("vesselsim-{name}-{}.log", std::process::id()))
}

/// The message of every "command refused" line of `transport` in the log.
fn refusals_logged(log: &str, transport: &str) -> Vec<String> {
    log.lines()
        .filter(|l| l.contains("WARN") && l.contains(&format!("transport=\"{transport}\"")))
        .filter_map(|l| l.split("command refused: ").nth(1))
        .map(|m| {
            m.split(" transport=")
                .next()
                .unwrap_or(m)
                .trim()
                .to_string()
        })
        .collect()
}

#[test]
fn the_same_bad_command_is_refused_and_logged_alike_over_tcp_and_shared_memory() {
    let instance = unique_instance();
    let log = log_path("refusals");
    let server = Server::start_logged(&["--instance", &instance], &log);
    let mut refused = Vec::new();
    for url in [
        format!("tcp://{}", server.addr),
        format!("shm://{instance}@{}", server.addr),
    ] {
        let mut master = master_when_free(&url);
        for c in bad_commands() {
            master.send(&c).unwrap();
        }
        let got = errors(&mut master, Duration::from_secs(2));
        assert_eq!(got.len(), 5, "{url}: {got:?}");
        refused.push(got);
        drop(master);
    }
    assert_eq!(refused[0], refused[1], "TCP and shared memory disagree");
    let seqs: Vec<_> = refused[0].iter().map(|e| e.seq).collect();
    assert_eq!(seqs, [11, 12, 13, 14, 15].map(Some));
    assert!(refused[0]
        .iter()
        .all(|e| e.code == ErrorCode::InvalidCommand));
    for (e, needle) in refused[0].iter().zip([
        "outside the workspace",
        "quaternion norm 2",
        "non-finite pose",
        "force 1e300 N: expected at most max_force_n = 100 N",
        "node 9999999 out of range",
    ]) {
        assert!(e.message.contains(needle), "{e:?} lacks {needle:?}");
    }
    assert!(server.terminate().success());
    let text = std::fs::read_to_string(&log).unwrap();
    let (tcp, shm) = (refusals_logged(&text, "tcp"), refusals_logged(&text, "shm"));
    let told: Vec<String> = refused[0].iter().map(|e| e.message.clone()).collect();
    assert_eq!(tcp, told, "TCP refusals logged: {text}");
    assert_eq!(shm, told, "shared-memory refusals logged: {text}");
    std::fs::remove_file(&log).ok();
}

/// The tool position of every contact sample, in order, up to and
/// including the first at `target` (within 5 s).
fn positions_until(
    sub: &iceoryx2::port::subscriber::Subscriber<ipc::Service, ShmContact, ()>,
    target: [f64; 3],
) -> Vec<[f64; 3]> {
    positions_while(sub, &format!("the tool reaching {target:?}"), |s| {
        s.tool_position_m != target
    })
}

/// The tool position of every contact sample while the server steps
/// `ticks` more times (within 5 s): time for a command already sent to
/// show, counted in the server's own steps.
fn positions_over_ticks(
    sub: &iceoryx2::port::subscriber::Subscriber<ipc::Service, ShmContact, ()>,
    ticks: u64,
) -> Vec<[f64; 3]> {
    let mut first = None;
    positions_while(sub, &format!("{ticks} steps of the server"), |s| {
        s.tick < *first.get_or_insert(s.tick) + ticks
    })
}

/// The tool position of every contact sample, in order, up to and
/// including the first for which `going_on` is false, within 5 s.
fn positions_while(
    sub: &iceoryx2::port::subscriber::Subscriber<ipc::Service, ShmContact, ()>,
    what: &str,
    mut going_on: impl FnMut(&ShmContact) -> bool,
) -> Vec<[f64; 3]> {
    let t0 = Instant::now();
    let mut seen = Vec::new();
    loop {
        while let Some(s) = sub.receive().unwrap() {
            seen.push(s.payload().tool_position_m);
            if !going_on(s.payload()) {
                return seen;
            }
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "not seen within 5 s: {what} (last position {:?})",
            seen.last()
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn latest_contact(
    sub: &iceoryx2::port::subscriber::Subscriber<ipc::Service, ShmContact, ()>,
    last: &mut ShmContact,
) -> ShmContact {
    while let Some(s) = sub.receive().unwrap() {
        *last = *s.payload();
    }
    *last
}

/// Before, any local process could take the tool over shared memory,
/// silently overriding the TCP master. Now a command without the master's
/// key — none, a guessed one, or the key of a master that has left — moves
/// nothing and is logged; nobody else can subscribe to read the key.
#[test]
fn shared_memory_without_the_masters_key_moves_nothing() {
    let instance = unique_instance();
    let log = log_path("keyless");
    let server = Server::start_logged(&["--instance", &instance], &log);
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let names = ServiceNames::new(&instance);
    let contacts = common::shm_contact_subscriber(&node, &instance);
    // The TCP master places the tool on the axis and holds it there.
    let (mut lease, welcome) = Client::hello(&server.addr, Role::Master);
    lease.send(&pose(1, [0.0, 0.0, 0.015], UNIT));
    let stale = welcome.shm_key;
    // A publisher on the master's own service (its one place: this raw
    // master opened none), sending without the key or with a wrong one.
    let intruder = common::shm_command_publisher(&node, &instance, stale);
    let mut last = ShmContact::default();
    let placed = Instant::now();
    while latest_contact(&contacts, &mut last).tool_position_m != [0.0, 0.0, 0.015] {
        assert!(
            placed.elapsed() < Duration::from_secs(5),
            "tool not placed: {last:?}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    for key in [0, stale ^ 0x5555] {
        for k in 0..20 {
            intruder
                .send_copy(ShmCommand {
                    key,
                    kind: kind::SERVO_CP,
                    seq: k,
                    position_m: [0.0023, 0.0, 0.015],
                    ..ShmCommand::default()
                })
                .unwrap();
        }
    }
    // Then the master itself, over shared memory with its key, 1 mm along
    // y, off the intruders' way along x: once that shows, every sample
    // before it was seen, and none may have left the axis along x
    // (commands apply in arrival order; 50 ticks give an accepted
    // intrusion steps of its own to show in).
    let mut seen = positions_over_ticks(&contacts, 50);
    intruder
        .send_copy(ShmCommand {
            key: stale,
            kind: kind::SERVO_CP,
            seq: 50,
            position_m: [0.0, 0.001, 0.015],
            ..ShmCommand::default()
        })
        .unwrap();
    seen.extend(positions_until(&contacts, [0.0, 0.001, 0.015]));
    assert!(
        seen.iter().all(|p| p[0] == 0.0),
        "an intruder moved the tool: {seen:?}"
    );
    // The master leaves: its key ends with it (a new master, once the
    // server has let the old one go, proves it has).
    drop(lease);
    // Over shared memory: it holds its own service's one publisher place.
    let mut next = master_when_free(&format!("shm://{instance}@{}", server.addr));
    intruder
        .send_copy(ShmCommand {
            key: stale,
            kind: kind::SERVO_CP,
            seq: 99,
            position_m: [0.0023, 0.0, 0.015],
            ..ShmCommand::default()
        })
        .unwrap();
    // 50 ticks for the stale key's command to show, were it accepted.
    let mut seen = positions_over_ticks(&contacts, 50);
    // The new master places the released tool 0.5 mm along y: nothing
    // before that may have gone the stale key's way along x.
    next.send(&pose(100, [0.0, 0.0005, 0.015], UNIT)).unwrap();
    seen.extend(positions_until(&contacts, [0.0, 0.0005, 0.015]));
    assert!(
        seen.iter().all(|p| p[0] == 0.0),
        "a departed master's key still moved the tool: {seen:?}"
    );
    // Nobody else may subscribe to the new master's commands (and read its
    // key), nor publish beside it.
    let theirs = names.commands_of(next.welcome.as_ref().unwrap().shm_key);
    let service = node
        .service_builder(&theirs.as_str().try_into().unwrap())
        .publish_subscribe::<ShmCommand>()
        .open()
        .unwrap();
    assert!(
        service.subscriber_builder().create().is_err(),
        "a second subscriber could read the commands"
    );
    assert!(
        service.publisher_builder().create().is_err(),
        "a second publisher could send beside the master"
    );
    assert!(server.terminate().success());
    let text = std::fs::read_to_string(&log).unwrap();
    let shm = refusals_logged(&text, "shm");
    assert!(
        shm.iter().any(|m| m.contains("without the master's key")),
        "{text}"
    );
    std::fs::remove_file(&log).ok();
}

/// Before, a master that died left the tool pressed into the wall. Now
/// the tool is released: the force goes to zero and the log says why.
#[test]
fn the_masters_death_releases_the_tool() {
    let log = log_path("master-death");
    let server = Server::start_logged(&["--no-shm"], &log);
    let (mut watcher, _) = Client::hello(&server.addr, Role::Haptic);
    watcher.send(&common::contact_only());
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    for k in 0..=40 {
        master.send(&pose(k, [0.0023 * k as f64 / 40.0, 0.0, 0.015], UNIT));
        std::thread::sleep(Duration::from_millis(2));
    }
    let pressing = watcher.until(5000, |o| match o {
        Output::MeasuredCf(c) if c.in_contact && c.force_n[0] < -0.01 => Some(c),
        _ => None,
    });
    drop(master);
    let released = watcher.until(5000, |o| match o {
        Output::MeasuredCf(c) if c.tick > pressing.tick && !c.in_contact => Some(c),
        _ => None,
    });
    assert_eq!(released.force_n, [0.0; 3]);
    // And it stays released: nothing presses any more.
    for _ in 0..200 {
        if let Some(Output::MeasuredCf(c)) = watcher.recv() {
            assert!(!c.in_contact && c.force_n == [0.0; 3], "{c:?}");
        }
    }
    drop(watcher);
    assert!(server.terminate().success());
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("the master is gone: tool released"), "{text}");
    std::fs::remove_file(&log).ok();
}

fn subscribe_list(nodes: Vec<u32>) -> Command {
    Command::Subscribe(Subscribe {
        displacements: Some(DisplacementStream {
            decimation: 1,
            nodes: NodeSet::List(nodes),
        }),
        contact: false,
        state: false,
        stats: false,
    })
}

/// The next `Error` the client is sent.
fn next_error(c: &mut Client) -> ErrorReport {
    c.until(100, |o| match o {
        Output::Error(e) => Some(e),
        _ => None,
    })
}

/// Before, a renderer could subscribe to 1.2M duplicate indices and grow
/// the server to a gigabyte. Duplicates and lists longer than the mesh
/// are refused.
#[test]
fn subscriptions_with_repeated_or_too_many_nodes_are_refused() {
    let server = Server::start_with(&["--no-shm"]);
    let (mut r, welcome) = Client::hello(&server.addr, Role::Renderer);
    let n = welcome.nodes;
    r.send(&subscribe_list(vec![3, 4, 3]));
    let e = next_error(&mut r);
    assert!(e.message.contains("node 3 listed twice"), "{e:?}");
    r.send(&subscribe_list((0..n).chain(0..1).collect()));
    let e = next_error(&mut r);
    assert!(
        e.message
            .contains(&format!("{} nodes listed; the mesh has {n}", n + 1)),
        "{e:?}"
    );
    // A list beyond what any subscription can need is refused at the
    // frame, before it is decoded or held: the server answers and closes
    // while the client is still writing (a broken pipe is expected).
    {
        use std::io::Write;
        let frame =
            vesselsim_proto::codec::encode(&subscribe_list(vec![0; 1_200_000]), 64 << 20).unwrap();
        let _ = r.stream.write_all(&frame);
    }
    let e = next_error(&mut r);
    assert_eq!(e.code, ErrorCode::FrameTooLarge, "{e:?}");
    assert!(server.terminate().success());
}

fn config_file(name: &str, text: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("vesselsim-{name}-{}.toml", std::process::id()));
    std::fs::write(&p, text).unwrap();
    p
}

/// Before, 64 idle observers took every slot and the master was refused.
/// Observers now leave the last two slots to a master and a haptic loop,
/// and an observer that neither subscribes nor sends is closed.
#[test]
fn observers_leave_room_for_the_master_and_idle_ones_are_closed() {
    let cfg = config_file(
        "slots",
        "max_clients = 6\nidle_timeout_s = 1.0\nshm = false\n",
    );
    let server = Server::start_with(&["--no-shm", "--config", cfg.to_str().unwrap()]);
    let mut observers: Vec<_> = (0..4)
        .map(|_| Client::hello(&server.addr, Role::Observer).0)
        .collect();
    let mut fifth = Client::connect(&server.addr);
    fifth.send(&Hello {
        magic: vesselsim_proto::MAGIC,
        version: vesselsim_proto::PROTOCOL_VERSION,
        role: Role::Observer,
        token: None,
        client_name: "fifth".into(),
    });
    match fifth.recv() {
        Some(Output::Refused(e)) => assert_eq!(e.code, ErrorCode::Busy, "{e:?}"),
        other => panic!("a fifth observer got {other:?}"),
    }
    let (_haptic, _) = Client::hello(&server.addr, Role::Haptic);
    let (_master, _) = Client::hello(&server.addr, Role::Master);
    // The idle observers are told and closed within about a second.
    for o in &mut observers {
        let told = o.until(10, |out| match out {
            Output::Error(e) => Some(e),
            _ => None,
        });
        assert!(told.message.contains("idle"), "{told:?}");
        assert!(o.recv().is_none(), "an idle observer stayed connected");
    }
    assert!(server.terminate().success());
    std::fs::remove_file(&cfg).ok();
}

/// Before, 48 connections each announcing a 16 MiB first frame held
/// 436 MB. A Hello is at most a few KiB: more is refused before it is read.
#[test]
fn a_first_frame_larger_than_a_hello_is_refused_before_it_is_read() {
    use std::io::Write;
    let server = Server::start_with(&["--no-shm"]);
    let mut c = Client::connect(&server.addr);
    c.stream.write_all(&(16u32 << 20).to_le_bytes()).unwrap();
    c.stream.write_all(&[0u8; 1000]).unwrap();
    match c.recv() {
        Some(Output::Refused(e)) => {
            assert_eq!(e.code, ErrorCode::FrameTooLarge, "{e:?}");
            assert!(e.message.contains("4096"), "{e:?}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    assert!(c.recv().is_none(), "the connection stayed open");
    assert!(server.terminate().success());
}

/// Before, `vessel-console --role renderer` had every command refused and
/// exited 0. Its report now ends as "refused" (exit status 3), and a
/// console whose server went away ends as "gone" (status 4).
#[test]
fn a_console_ends_with_the_status_of_what_happened() {
    use vesselsim_clients::cli::Ending;
    use vesselsim_clients::console::{self, Pacing, ReplayOptions};
    let opts = ReplayOptions {
        pacing: Pacing::RealTime,
        repeat: false,
        duration_s: Some(0.2),
        dt: 1e-3,
    };
    let trace = console::scripted("poke").unwrap();
    let mut server = Server::start_with(&["--no-shm"]);
    let url = format!("tcp://{}", server.addr);
    let mut renderer = Connection::connect(&url, Role::Renderer, "console").unwrap();
    let report = console::replay(&mut renderer, &trace, &opts, |_| {}).unwrap();
    let ending = report.ending().unwrap_err();
    assert_eq!(ending.status(), 3, "{ending:?}");
    assert!(
        matches!(&ending, Ending::Refused(m) if m.contains("Renderer client may not send control")),
        "{ending:?}"
    );
    let mut master = Connection::connect(&url, Role::Master, "console").unwrap();
    let report = console::replay(&mut master, &trace, &opts, |_| {}).unwrap();
    assert_eq!(report.ending(), Ok(()), "{report:?}");
    let pid = server.child.id();
    common::unsafe_kill(pid, 9);
    // Until the kernel has reaped it: the console then meets a dead server.
    server.wait_exit(Duration::from_secs(5));
    let gone = console::replay(&mut master, &trace, &opts, |_| {}).unwrap_err();
    let ending = Ending::from(gone);
    assert_eq!(ending.status(), 4, "{ending:?}");
}

/// Before, `handshake_timeout_s = inf` and `command_queue = 1e12` panicked
/// or aborted the server, `max_frame_bytes` near u64::MAX was accepted and
/// `rate_hz = 0.001` ignored SIGTERM for minutes. Each is now refused at
/// start, naming the setting, its value and the range that can run.
#[test]
fn daemon_settings_beyond_what_can_run_are_refused_at_start() {
    for (line, needle) in [
        (
            "handshake_timeout_s = inf",
            "handshake_timeout_s = inf: expected 0.01 to 60 s",
        ),
        (
            "command_queue = 1000000000000",
            "command_queue = 1000000000000: expected 1 to 65536",
        ),
        (
            "max_frame_bytes = 9223372036854775807",
            "max_frame_bytes = 9223372036854775807: expected 1024 to 268435456 bytes",
        ),
        (
            "rate_hz = 0.001",
            "rate_hz = 0.001: expected 1 to 100000 Hz",
        ),
        (
            "idle_timeout_s = nan",
            "idle_timeout_s = NaN: expected 1 to 3600 s",
        ),
        ("max_clients = 2", "max_clients = 2: expected 3 to 10000"),
        (
            "max_force_n = 1e300",
            "max_force_n = 1e300: expected 0.001 to 10000 N",
        ),
    ] {
        let cfg = config_file("bounds", &format!("{line}\n"));
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_vesseld"))
            .args(["serve", "--no-shm", "--listen", "127.0.0.1:0", "--config"])
            .arg(&cfg)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{line}: the server started");
        assert!(err.contains(needle), "{line}: {err}");
        assert!(
            err.contains(cfg.to_str().unwrap()),
            "{line}: no file named: {err}"
        );
    }
}

/// Before, `vessel-haptic --trace` whose every pose was refused (here: out
/// of the workspace) exited 0. The haptic loop now counts the refusals the
/// server sent back, over TCP and over the master's shared-memory lease,
/// and `vessel-haptic` ends as "refused" (status 3) on them. Poses inside
/// the workspace are not counted (the control).
#[test]
fn a_haptic_loop_whose_poses_are_refused_counts_them() {
    use vesselsim_clients::haptic::DeviceConfig;
    use vesselsim_clients::haptic_loop::{self, LoopOptions};
    let device = DeviceConfig {
        max_force_n: 3.0,
        rate_hz: 1000.0,
        stale_after_ms: 50.0,
    };
    let opts = LoopOptions {
        rate_hz: 1000.0,
        duration_s: 0.3,
        physics_hz: 200.0,
        instrument: None,
    };
    let instance = unique_instance();
    let server = Server::start_with(&["--instance", &instance]);
    for url in [
        format!("tcp://{}", server.addr),
        format!("shm://{instance}@{}", server.addr),
    ] {
        for (x, refused) in [(5.0, true), (0.0, false)] {
            let mut conn = master_when_free(&url);
            let mut at = |_t: f64| ([x, 0.0, 0.015], UNIT);
            let report =
                haptic_loop::run(&mut conn, &device, &opts, Some(&mut at), |_| {}).unwrap();
            assert!(report.poses_sent > 10, "{url}: {report:?}");
            if refused {
                // Every pose is refused; the last ones' refusals may still
                // be in flight when the loop stops.
                assert!(report.refused >= report.poses_sent / 2, "{url}: {report:?}");
                let first = report.first_refusal.as_deref().unwrap_or("");
                assert!(first.contains("workspace"), "{url}: {first}");
            } else {
                assert_eq!(report.refused, 0, "{url}: {report:?}");
            }
            drop(conn);
        }
    }
    assert!(server.terminate().success());
}

/// A shared-memory reader that falls behind (here it sleeps 30 ms between
/// reads, as a loaded machine or a debug build does) still gets every
/// tick's contact sample from `recv_timeout`, oldest first, as over TCP:
/// before, it got only the newest and a lockstep replay undercounted the
/// steps in contact.
#[test]
fn a_slow_shared_memory_reader_gets_every_contact_sample_in_order() {
    let instance = unique_instance();
    let server = Server::start_with(&["--instance", &instance]);
    let url = format!("shm://{instance}");
    let mut conn = Connection::connect(&url, Role::Observer, "slow-reader").unwrap();
    conn.send(&Command::Subscribe(Subscribe {
        displacements: None,
        contact: true,
        state: false,
        stats: false,
    }))
    .unwrap();
    let mut ticks = Vec::new();
    // Reading every 30 ms until 300 samples have come (300 ms at 1 kHz;
    // longer on a loaded machine, where the server skips ticks but must
    // still hand over every one it steps), within 10 s.
    let until = Instant::now() + Duration::from_secs(10);
    while ticks.len() < 300 && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(30));
        while let Some(out) = conn.recv_timeout(Duration::ZERO).unwrap() {
            if let Output::MeasuredCf(c) = out {
                ticks.push(c.tick);
            }
        }
    }
    // Not one tick skipped or repeated among them.
    assert!(ticks.len() >= 300, "{} samples in 10 s", ticks.len());
    for w in ticks.windows(2) {
        assert_eq!(w[1], w[0] + 1, "a gap or repeat in {ticks:?}");
    }
    assert!(server.terminate().success());
}
