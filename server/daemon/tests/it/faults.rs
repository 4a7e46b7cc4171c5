//! Fault tests with real processes killed by SIGKILL: a TCP client killed
//! in the middle of a frame, a shared-memory client killed while it holds
//! a loaned sample, and the server itself killed and started again on the
//! same instance name. Each checks that what the dead process held is
//! freed and that the next client is served within one second.
//!
//! The clients that get killed are this test binary run again as a child
//! (`child_process`, ignored unless `VESSELSIM_CHILD` says what to be), so
//! the kill is of a real, separate process.

use crate::common;

use common::{unique_instance, Server};
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, Command as Process, Stdio};
use std::time::{Duration, Instant};
use vesselsim_clients::connection::Connection;
use vesselsim_proto::messages::*;
use vesselsim_proto::{MAGIC, PROTOCOL_VERSION};

/// What the issue allows between a kill and the next client being served.
const WITHIN: Duration = Duration::from_secs(1);

/// Runs this test binary's `child_process` as `what`, and waits for it to
/// say it is in position.
fn child(what: &str) -> Child {
    let mut c = Process::new(std::env::current_exe().unwrap())
        .args([
            "faults::child_process",
            "--exact",
            "--ignored",
            "--nocapture",
        ])
        .env("VESSELSIM_CHILD", what)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(c.stdout.take().unwrap());
    let mut line = String::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    while !line.contains("CHILD READY") {
        line.clear();
        assert!(
            out.read_line(&mut line).unwrap() > 0,
            "the child ended before it was ready"
        );
        assert!(Instant::now() < deadline, "the child never got ready");
    }
    // Keep the pipe open while the child lives (it prints nothing more).
    std::mem::forget(out);
    c
}

#[test]
#[ignore = "run as a child process by the fault tests"]
fn child_process() {
    let Ok(what) = std::env::var("VESSELSIM_CHILD") else {
        return;
    };
    if let Some(addr) = what.strip_prefix("tcp-master:") {
        // The master seat, then half a frame: a header announcing 1000
        // bytes and 10 of them.
        let (mut c, _) = common::Client::hello(addr, Role::Master);
        let mut partial = 1000u32.to_le_bytes().to_vec();
        partial.extend_from_slice(&[7u8; 10]);
        c.stream.write_all(&partial).unwrap();
        c.stream.flush().unwrap();
        println!("CHILD READY");
        std::thread::sleep(Duration::from_secs(60));
    } else if let Some(at) = what.strip_prefix("shm-client:") {
        use iceoryx2::prelude::*;
        use vesselsim_proto::shm::{ServiceNames, ShmDisplacement, ShmFrameHeader};
        // A shared-memory master: its lease over TCP, its commands on the
        // service named from its key.
        let (instance, addr) = at.split_once('@').unwrap();
        let (_lease, welcome) = common::Client::hello(addr, Role::Master);
        let names = ServiceNames::new(instance);
        // Named, so that the test counts its own node only.
        let node = NodeBuilder::new()
            .name(&NodeName::new(&killed_node(instance)).unwrap())
            .create::<ipc::Service>()
            .unwrap();
        let commands = common::shm_command_publisher(&node, instance, welcome.shm_key);
        let frames = node
            .service_builder(&names.displacements.as_str().try_into().unwrap())
            .publish_subscribe::<[ShmDisplacement]>()
            .user_header::<ShmFrameHeader>()
            .open()
            .unwrap()
            .subscriber_builder()
            .create()
            .unwrap();
        // Hold a received frame and a loaned, unsent command: killed
        // mid-frame on both directions.
        let deadline = Instant::now() + Duration::from_secs(10);
        let held = loop {
            if let Ok(Some(s)) = frames.receive() {
                break s;
            }
            assert!(Instant::now() < deadline, "no frame from the server");
            std::thread::sleep(Duration::from_millis(1));
        };
        let loaned = commands.loan_uninit().unwrap();
        println!("CHILD READY");
        std::thread::sleep(Duration::from_secs(60));
        drop((held, loaned));
    }
}

/// Hello as a master until welcomed; the time it took.
fn master_welcomed(addr: &str, limit: Duration) -> Duration {
    let t0 = Instant::now();
    loop {
        let mut c = common::Client::connect(addr);
        c.send(&Hello {
            magic: MAGIC,
            version: PROTOCOL_VERSION,
            role: Role::Master,
            token: None,
            client_name: "next".into(),
        });
        if let Some(Output::Welcome(_)) = c.recv() {
            return t0.elapsed();
        }
        assert!(
            t0.elapsed() < limit,
            "the master seat was not freed within {limit:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_tcp_master_killed_mid_frame_frees_its_seat_at_once() {
    let server = Server::start_with(&["--no-shm"]);
    // The seat is held: a second master is refused while the child lives.
    let mut held = child(&format!("tcp-master:{}", server.addr));
    let mut c = common::Client::connect(&server.addr);
    c.send(&Hello {
        magic: MAGIC,
        version: PROTOCOL_VERSION,
        role: Role::Master,
        token: None,
        client_name: "second".into(),
    });
    match c.recv() {
        Some(Output::Refused(e)) => assert_eq!(e.code, ErrorCode::MasterTaken, "{e:?}"),
        other => panic!("expected MasterTaken while the child holds the seat, got {other:?}"),
    }
    held.kill().unwrap(); // SIGKILL, half a frame in the server's buffer
    held.wait().unwrap();
    let took = master_welcomed(&server.addr, WITHIN);
    eprintln!("master seat free {took:?} after the kill");
    // The server is still stepping and answers.
    let (mut obs, _) = common::Client::hello(&server.addr, Role::Observer);
    obs.send(&Command::Ping { seq: 7 });
    obs.until(2000, |o| matches!(o, Output::Pong { seq: 7 }).then_some(()));
}

/// The name of the killed shared-memory client's node.
fn killed_node(instance: &str) -> String {
    format!("killed-{instance}")
}

/// The iceoryx2 nodes named `name`, alive and dead: not every node of the
/// machine (another test's, or a leftover of an earlier run, would count).
fn nodes_named(name: &str) -> (usize, usize) {
    use iceoryx2::node::NodeView as _;
    use iceoryx2::prelude::*;
    let (mut alive, mut dead) = (0, 0);
    let named = |d: &Option<iceoryx2::node::NodeDetails>| {
        d.as_ref().is_some_and(|d| d.name().as_str() == name)
    };
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        match state {
            NodeState::<ipc::Service>::Alive(v) if named(v.details()) => alive += 1,
            NodeState::<ipc::Service>::Dead(v) if named(v.details()) => dead += 1,
            _ => {}
        }
        CallbackProgression::Continue
    })
    .unwrap();
    (alive, dead)
}

#[test]
fn a_shared_memory_client_killed_mid_frame_is_freed_and_the_next_served() {
    let instance = unique_instance();
    let server = Server::start_with(&["--instance", &instance]);
    let mut held = child(&format!("shm-client:{instance}@{}", server.addr));
    let name = killed_node(&instance);
    assert_eq!(
        nodes_named(&name),
        (1, 0),
        "the client's node is not seen alive"
    );
    held.kill().unwrap();
    held.wait().unwrap();
    let killed = Instant::now();
    // The server frees the dead node's ports and samples with no new
    // client needed to trigger it: when the killed master's lease ends, or
    // by its once-a-second sweep. (Counted by the node's name: dead nodes
    // of other tests, or left by an earlier run, made this fail before.)
    while nodes_named(&name) != (0, 0) {
        assert!(
            killed.elapsed() < WITHIN + Duration::from_millis(500),
            "the dead client's shared memory was not freed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    eprintln!("dead client freed {:?} after the kill", killed.elapsed());
    // A new client is served: frames flow to it.
    let t0 = Instant::now();
    let mut conn = Connection::connect(&format!("shm://{instance}"), Role::Renderer, "next")
        .expect("a new shared-memory client connects");
    conn.send(&Command::Subscribe(common::every_frame()))
        .unwrap();
    let frame = conn.recv_timeout(WITHIN).unwrap();
    assert!(
        matches!(frame, Some(Output::Displacements(_))),
        "no frame within {WITHIN:?}: {frame:?}"
    );
    eprintln!("new client's first frame after {:?}", t0.elapsed());
    // And a new master's command service opens: the dead one's lease went
    // with its connection.
    Connection::connect(
        &format!("shm://{instance}@{}", server.addr),
        Role::Master,
        "next master",
    )
    .expect("a new shared-memory master connects");
    drop(server);
}

#[test]
fn a_killed_server_starts_again_on_the_same_instance_with_a_client_still_attached() {
    let instance = unique_instance();
    let mut first = Server::start_with(&["--instance", &instance]);
    // A client that outlives the server: it keeps the services open.
    let mut lingering = Connection::connect(&format!("shm://{instance}"), Role::Haptic, "stays")
        .expect("connects to the first server");
    let tick_of = |c: &mut Connection| {
        let t0 = Instant::now();
        loop {
            if let Some(s) = c.latest_contact().unwrap() {
                return s.tick;
            }
            assert!(t0.elapsed() < WITHIN, "no contact sample");
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    tick_of(&mut lingering);
    first.child.kill().unwrap(); // SIGKILL: no clean-up at all
    first.child.wait().unwrap();

    let second = Server::start_with(&["--instance", &instance]);
    assert!(
        second.banner[0].contains(&format!("vesselsim/{instance}/displacements")),
        "the second server did not get its shared memory: {:?}",
        second.banner
    );
    // A new client is served by the new server (its ticks start again).
    let mut conn = Connection::connect(&format!("shm://{instance}"), Role::Renderer, "new")
        .expect("a client connects to the second server");
    conn.send(&Command::Subscribe(common::every_frame()))
        .unwrap();
    let t0 = Instant::now();
    let tick = loop {
        match conn.recv_timeout(WITHIN).unwrap() {
            Some(Output::Displacements(f)) => break f.tick,
            Some(_) => {}
            None => panic!("no frame from the second server within {WITHIN:?}"),
        }
        assert!(t0.elapsed() < WITHIN * 2);
    };
    assert!(tick < 100_000, "tick {tick}");
    // The new server publishes contact samples to the lingering client
    // too (a blackboard could not be written again: iceoryx2 #2008).
    let mut samples = Vec::new();
    lingering.contact_samples(&mut samples).unwrap();
    samples.clear();
    std::thread::sleep(Duration::from_millis(100));
    lingering.contact_samples(&mut samples).unwrap();
    // ~100 at 1 kHz; 10 leaves room for a loaded machine.
    assert!(
        samples.len() >= 10,
        "{} contact samples in 100 ms after the restart",
        samples.len()
    );
    // And TCP serves as well.
    master_welcomed(&second.addr, WITHIN);
}
