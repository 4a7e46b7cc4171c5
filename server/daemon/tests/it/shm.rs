//! `vesseld serve` over real iceoryx2 services (a unique instance name per
//! test): a subscriber sees displacement frames with increasing ticks, a
//! force sent on the command service moves the wall, contact samples
//! arrive every tick, bad commands change nothing, and
//! the server still shuts down cleanly.

use crate::common;

use common::{unique_instance, Client, Server};
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};
use vesselsim_proto::messages::Role;
use vesselsim_proto::shm::{
    kind, ServiceNames, ShmCommand, ShmContact, ShmDisplacement, ShmFrameHeader,
};

#[test]
fn frames_commands_and_contact_over_shared_memory() {
    let instance = unique_instance();
    let server = Server::start_with(&["--instance", &instance]);
    // Commands over shared memory are the master's: its key comes from
    // its TCP Welcome.
    let (_lease, welcome) = Client::hello(&server.addr, Role::Master);
    let key = welcome.shm_key;
    assert!(
        server.banner[0].contains(&format!("vesselsim/{instance}/displacements")),
        "{:?}",
        server.banner
    );
    let names = ServiceNames::new(&instance);
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let frames = node
        .service_builder(&names.displacements.as_str().try_into().unwrap())
        .publish_subscribe::<[ShmDisplacement]>()
        .user_header::<ShmFrameHeader>()
        .open()
        .expect("the server created the displacement service");
    let sub = frames.subscriber_builder().create().unwrap();
    // The master's own command service, named from its key.
    let publisher = common::shm_command_publisher(&node, &instance, key);
    let contacts = node
        .service_builder(&names.contact.as_str().try_into().unwrap())
        .publish_subscribe::<ShmContact>()
        .open()
        .expect("the server created the contact service")
        .subscriber_builder()
        .create()
        .unwrap();
    // The newest queued sample (the history of one gives one at once).
    let latest_contact = || {
        let t0 = Instant::now();
        let mut last = None;
        while last.is_none() {
            while let Some(s) = contacts.receive().unwrap() {
                last = Some(*s.payload());
            }
            assert!(t0.elapsed() < Duration::from_secs(5), "no contact sample");
            std::thread::sleep(Duration::from_millis(1));
        }
        last.unwrap()
    };

    // Frames arrive with increasing ticks and one entry per node.
    let next_frame = |min_tick: u64| -> (ShmFrameHeader, Vec<[f32; 3]>) {
        let t0 = Instant::now();
        loop {
            if let Some(s) = sub.receive().unwrap() {
                let h = *s.user_header();
                if h.tick > min_tick {
                    return (h, s.payload().iter().map(|d| d.u).collect());
                }
            }
            assert!(
                t0.elapsed() < Duration::from_secs(5),
                "no frame after tick {min_tick}"
            );
            std::thread::sleep(Duration::from_micros(200));
        }
    };
    let (h1, u1) = next_frame(0);
    assert_eq!(u1.len(), 468);
    assert_eq!(h1.node_count, 468);
    assert_eq!(h1.state, 1, "enabled");
    let (h2, _) = next_frame(h1.tick);
    assert!(h2.tick > h1.tick && h2.sim_time_s > h1.sim_time_s);

    // A contact sample comes every tick (no tool yet: no contact).
    let c1 = latest_contact();
    let t0 = Instant::now();
    let mut c2 = latest_contact();
    while c2.tick <= c1.tick && t0.elapsed() < Duration::from_secs(5) {
        c2 = latest_contact();
    }
    assert!(
        c2.tick > c1.tick,
        "contact samples advance: {} → {}",
        c1.tick,
        c2.tick
    );
    assert_eq!(c2.in_contact, 0);

    // A bad command (NaN force, node out of range) changes nothing; a good
    // 50 mN push on a mid-length node (index 234 is in the middle ring of
    // the generated tube, away from the clamped rims) moves it.
    let target = 468 / 2;
    let mut bad = ShmCommand {
        key,
        kind: kind::SERVO_CF,
        node_count: 1,
        force_n: [f64::NAN, 0.0, 0.0],
        ..ShmCommand::default()
    };
    bad.nodes[0] = target;
    publisher.send_copy(bad).unwrap();
    bad.force_n = [0.05, 0.0, 0.0];
    bad.nodes[0] = 1_000_000;
    publisher.send_copy(bad).unwrap();
    let (h3, before) = next_frame(h2.tick + 20);
    assert_eq!(
        h3.commands_applied, h1.commands_applied,
        "refused commands are not applied"
    );
    let mut push = ShmCommand {
        key,
        kind: kind::SERVO_CF,
        node_count: 1,
        ..ShmCommand::default()
    };
    push.nodes[0] = target;
    push.force_n = [0.05, 0.0, 0.0];
    publisher.send_copy(push).unwrap();
    let t0 = Instant::now();
    let mut tick = h3.tick;
    loop {
        let (h, u) = next_frame(tick);
        tick = h.tick;
        if h.commands_applied > h3.commands_applied
            && (u[target as usize][0] - before[target as usize][0]).abs() > 1e-6
        {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "the push never showed"
        );
    }
    drop(publisher);
    drop(sub);
    let status = server.terminate();
    assert!(status.success(), "{status:?}");
}

/// Issue 31: sixteen observers locked the master out of shared memory
/// (each opened a command publisher on the one command service, which
/// admitted sixteen; sixteen deliberate publishers did the same), the 21st
/// could not open the streams at all (iceoryx2's 20 nodes a service), and
/// one token bucket for the whole port, taken before the key was checked,
/// let a key-less flood crowd the master's commands out. Now each master
/// has a command service of its own, named from its key, with one
/// publisher place: 64 observers and another process that watches the
/// service list and tries, as fast as it can, to publish key-less
/// commands on every command service it finds, beside a master commanding
/// at 1 kHz. Every one of its attempts is refused, and the server's own
/// recording shows every one of the master's poses applied.
#[test]
fn sixty_four_observers_and_a_keyless_flood_lose_none_of_the_masters_commands() {
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
    use std::sync::Arc;
    use vesselsim_clients::connection::Connection;
    use vesselsim_proto::messages::{Command, ServoCp};
    use vesselsim_proto::session::{SessionCommand, SessionReader, SessionRecord};

    let instance = unique_instance();
    let record = std::env::temp_dir().join(format!("vesselsim-shm-flood-{instance}.vsession"));
    let server = Server::start_with(&[
        "--instance",
        &instance,
        "--record",
        record.to_str().unwrap(),
    ]);
    let observers: Vec<Connection> = (0..64)
        .map(|i| {
            Connection::connect(
                &format!("shm://{instance}"),
                Role::Observer,
                &format!("observer-{i}"),
            )
            .unwrap_or_else(|e| panic!("observer {i} could not connect: {e}"))
        })
        .collect();
    let mut master = Connection::connect(
        &format!("shm://{instance}@{}", server.addr),
        Role::Master,
        "master",
    )
    .expect("the master connects beside 64 observers");
    // The flood: another local process that finds the command services in
    // iceoryx2's list and tries to publish on each, no key, no pause.
    let stop = Arc::new(AtomicBool::new(false));
    let flooded = Arc::new(AtomicU64::new(0));
    let admitted = Arc::new(AtomicU64::new(0));
    let flood = {
        let (stop, flooded, admitted) = (stop.clone(), flooded.clone(), admitted.clone());
        // Every command service of the instance: the one of old, or each
        // master's own.
        let prefix = format!("vesselsim/{instance}/commands");
        std::thread::spawn(move || {
            let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
            let mut seq = 0;
            while !stop.load(Ordering::Relaxed) {
                let mut found = Vec::new();
                let _ = ipc::Service::list(Config::global_config(), |s| {
                    let name = s.static_details.name().to_string();
                    if name.starts_with(&prefix) {
                        found.push(name);
                    }
                    CallbackProgression::Continue
                });
                for name in found {
                    flooded.fetch_add(1, Ordering::Relaxed);
                    let Ok(service) = node
                        .service_builder(&name.as_str().try_into().unwrap())
                        .publish_subscribe::<ShmCommand>()
                        .open()
                    else {
                        continue;
                    };
                    let Ok(publisher) = service.publisher_builder().create() else {
                        continue;
                    };
                    admitted.fetch_add(1, Ordering::Relaxed);
                    for _ in 0..1000 {
                        seq += 1;
                        let _ = publisher.send_copy(ShmCommand {
                            key: 0,
                            kind: kind::SERVO_CP,
                            seq,
                            position_m: [0.0, 0.0, 0.015],
                            orientation: [1.0, 0.0, 0.0, 0.0],
                            ..ShmCommand::default()
                        });
                    }
                }
            }
        })
    };
    // The master: 2000 poses at 1 kHz, each at its own point.
    let poses = 2000u64;
    let at = |k: u64| [1e-7 * k as f64, 0.0, 0.015];
    let start = Instant::now();
    for k in 1..=poses {
        master
            .send(&Command::ServoCp(ServoCp {
                seq: k,
                client_time_s: 0.0,
                position_m: at(k),
                orientation: [1.0, 0.0, 0.0, 0.0],
            }))
            .unwrap();
        let due = start + Duration::from_micros(1000 * k);
        while Instant::now() < due {
            std::hint::spin_loop();
        }
    }
    // Let the last poses reach a tick before the flood stops.
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Relaxed);
    flood.join().unwrap();
    drop(master);
    drop(observers);
    assert!(server.terminate().success());
    let flood_sent = flooded.load(Ordering::Relaxed);
    // Each try lists every service on the machine (tens of milliseconds
    // when other tests run beside): tens of tries in the master's two
    // seconds, each one a chance to be admitted.
    assert!(
        flood_sent >= 10,
        "the flood tried the master's service only {flood_sent} times"
    );
    assert_eq!(
        admitted.load(Ordering::Relaxed),
        0,
        "a publisher beside the master's was admitted on its command service"
    );
    let mut applied = std::collections::BTreeSet::new();
    for rec in SessionReader::open(&record).expect("the recording opens") {
        if let SessionRecord::Tick(t) = rec {
            for c in &t.commands {
                if let SessionCommand::Pose { position_m, .. } = c {
                    applied.insert((position_m[0] * 1e7).round() as u64);
                }
            }
        }
    }
    let lost: Vec<u64> = (1..=poses).filter(|k| !applied.contains(k)).collect();
    assert!(
        lost.is_empty(),
        "{} of the master's {poses} poses were not applied beside {flood_sent} attempts to publish (first {:?})",
        lost.len(),
        &lost[..lost.len().min(10)]
    );
    assert!(!applied.contains(&0), "a key-less pose was applied");
    let _ = std::fs::remove_file(&record);
}
