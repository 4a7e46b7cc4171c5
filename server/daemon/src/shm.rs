//! The shared-memory transport (iceoryx2 0.10). The output ports live on the
//! simulation thread, which created them (an `ipc::Service` port is not
//! `Send`): each tick the thread writes the displacements straight into a
//! loaned shared-memory slice and sends the contact sample, neither of
//! which allocates or locks. The command port lives on a thread of its own
//! ([`spawn_command_port`]), which hands every command to the same
//! [`CommandPath`] TCP uses: the simulation thread never sees an unchecked
//! command. It follows the lease: each master's command service is named
//! from its key and opened when its lease begins, with one publisher place
//! (the master's) and one subscriber place (this thread's), and closed when
//! the lease ends, so no process can fill a master's places before it
//! exists or keep them past it. Service names come from
//! `vesselsim_proto::shm::ServiceNames`.

use crate::command::{over_rate, Caller, CommandPath, Refusal, Transport};
use crate::publish::Registry;
use crate::rate::TokenBucket;
use crate::shared::Shared;
use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;
use vesselsim_proto::codec::encode;
use vesselsim_proto::messages::{ErrorCode, ErrorReport, Output, Role};
use vesselsim_proto::shm::{
    ServiceNames, ShmCommand, ShmContact, ShmDisplacement, ShmErrorEstimate, ShmFrameHeader,
    ShmJoints, COMMAND_BUFFER, COMMAND_PUBLISHERS, COMMAND_SUBSCRIBERS, CONTACT_QUEUE_DEPTH,
    ERROR_ESTIMATE_QUEUE_DEPTH, JOINTS_QUEUE_DEPTH,
};

type FramesService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    [ShmDisplacement],
    ShmFrameHeader,
>;
type ContactService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, ShmContact, ()>;
type JointsService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, ShmJoints, ()>;
type EstimateService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    ShmErrorEstimate,
    (),
>;

pub struct ShmPorts {
    frames: Publisher<ipc::Service, [ShmDisplacement], ShmFrameHeader>,
    contact: Publisher<ipc::Service, ShmContact, ()>,
    joints: Publisher<ipc::Service, ShmJoints, ()>,
    estimate: Publisher<ipc::Service, ShmErrorEstimate, ()>,
    nodes: usize,
    // Kept alive for the ports above.
    _services: (
        FramesService,
        ContactService,
        JointsService,
        EstimateService,
    ),
    _node: Node<ipc::Service>,
}

/// Local processes that may read the contact stream at once (haptic loops,
/// observers, the master): 64 observers and a master were the issue's
/// case, which 64 places did not hold.
const MAX_READERS: usize = 128;
/// Processes (iceoryx2 nodes) that may open one service: iceoryx2's
/// default of 20 turned the 21st observer away.
const MAX_NODES: usize = MAX_READERS + 32;
/// Shared memory the displacement service may reserve for its readers'
/// queues (each holds a few frames): the readers it admits are as many as
/// fit, between 16 and [`MAX_READERS`] (128 on the 468-node scene, 71 on
/// the 100k-node one).
const FRAME_MEMORY: usize = 512 << 20;

fn frame_subscribers(nodes: usize) -> usize {
    let frame = nodes.max(1) * std::mem::size_of::<ShmDisplacement>();
    (FRAME_MEMORY / (6 * frame)).clamp(16, MAX_READERS)
}

fn name(s: &str) -> Result<ServiceName, String> {
    s.try_into()
        .map_err(|e| format!("service name {s:?}: {e:?}"))
}

impl ShmPorts {
    /// Creates the instance's services (or opens them, if a previous
    /// server with the same name left them behind).
    pub fn open(instance: &str, nodes: usize) -> Result<Self, String> {
        let names = ServiceNames::new(instance);
        // A previous server or client killed without cleaning up leaves its
        // node and ports behind; free them before opening anything.
        let freed = remove_dead_nodes();
        if freed > 0 {
            tracing::info!(
                freed,
                "removed the shared-memory resources of dead processes"
            );
        }
        let node = NodeBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| format!("iceoryx2 node: {e:?}"))?;
        let frames_service = node
            .service_builder(&name(&names.displacements)?)
            .publish_subscribe::<[ShmDisplacement]>()
            .user_header::<ShmFrameHeader>()
            .subscriber_max_buffer_size(4)
            .history_size(1)
            .max_subscribers(frame_subscribers(nodes))
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| format!("{}: {e:?}", names.displacements))?;
        let frames = frames_service
            .publisher_builder()
            .initial_max_slice_len(nodes)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| format!("{} publisher: {e:?}", names.displacements))?;
        let (contact_service, contact) =
            queued_stream::<ShmContact>(&node, &names.contact, CONTACT_QUEUE_DEPTH)?;
        let (joints_service, joints) =
            queued_stream::<ShmJoints>(&node, &names.joints, JOINTS_QUEUE_DEPTH)?;
        let (estimate_service, estimate) = queued_stream::<ShmErrorEstimate>(
            &node,
            &names.error_estimate,
            ERROR_ESTIMATE_QUEUE_DEPTH,
        )?;
        Ok(ShmPorts {
            frames,
            contact,
            joints,
            estimate,
            nodes,
            _services: (
                frames_service,
                contact_service,
                joints_service,
                estimate_service,
            ),
            _node: node,
        })
    }

    /// Publishes this tick's displacements (as streamed, f32); a failed
    /// loan (every buffer held by slow subscribers) drops the frame.
    pub fn publish(&self, frame: &[[f32; 3]], header: ShmFrameHeader) -> bool {
        let Ok(mut sample) = self.frames.loan_slice_uninit(self.nodes) else {
            return false;
        };
        *sample.user_header_mut() = header;
        let sample = sample.write_from_fn(|i| ShmDisplacement { u: frame[i] });
        sample.send().is_ok()
    }

    /// The tick's contact sample, queued for every contact subscriber (a
    /// full queue loses its oldest sample, never blocks).
    pub fn update_contact(&self, c: ShmContact) {
        let _ = self.contact.send_copy(c);
    }

    /// The tick's instrument readings, likewise.
    pub fn update_joints(&self, j: ShmJoints) {
        let _ = self.joints.send_copy(j);
    }

    /// A new error estimate, likewise.
    pub fn update_estimate(&self, e: ShmErrorEstimate) {
        let _ = self.estimate.send_copy(e);
    }
}

/// A stream of one fixed-size sample a tick: queued `depth` deep for each
/// of up to [`MAX_READERS`] subscribers with a history of one, its
/// publisher dropping the oldest for a full queue (never blocking).
#[allow(clippy::type_complexity)]
fn queued_stream<T: std::fmt::Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    service: &str,
    depth: usize,
) -> Result<
    (
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        Publisher<ipc::Service, T, ()>,
    ),
    String,
> {
    let factory = node
        .service_builder(&name(service)?)
        .publish_subscribe::<T>()
        .subscriber_max_buffer_size(depth)
        .history_size(1)
        .max_subscribers(MAX_READERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| format!("{service}: {e:?}"))?;
    let publisher = factory
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(|e| format!("{service} publisher: {e:?}"))?;
    Ok((factory, publisher))
}

/// Frees the iceoryx2 resources of every dead process (a client or server
/// killed with SIGKILL: its ports, loaned samples and its node); returns
/// how many dead nodes were cleaned. Cheap enough to run once a second.
pub fn remove_dead_nodes() -> usize {
    let mut freed = 0;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::<ipc::Service>::Dead(view) = state {
            if view.try_remove_stale_resources().is_ok() {
                freed += 1;
            }
        }
        CallbackProgression::Continue
    });
    freed
}

/// A thread that frees dead processes' shared-memory resources once a
/// second until `stop` is set: a killed subscriber no longer holds its
/// buffer slots, a killed publisher its loaned samples.
pub fn spawn_janitor(stop: Arc<Shared>, nice: i32) -> std::io::Result<std::thread::JoinHandle<()>> {
    std::thread::Builder::new()
        .name("vesseld-shm-janitor".into())
        .spawn(move || {
            crate::priority::lower_this_thread(nice);
            let mut last = std::time::Instant::now();
            while !stop.stop.load(std::sync::atomic::Ordering::Acquire) {
                std::thread::sleep(std::time::Duration::from_millis(50));
                if last.elapsed() >= std::time::Duration::from_secs(1) {
                    last = std::time::Instant::now();
                    let freed = remove_dead_nodes();
                    if freed > 0 {
                        tracing::info!(freed, "freed the shared memory of dead clients");
                    }
                }
            }
        })
}

/// How often the command port asks whose lease it is (a new master's
/// service opens within this of its claim; its client retries meanwhile).
const LEASE_CHECK: Duration = Duration::from_millis(1);
/// How often the command port looks for commands while a master is
/// sending: a tenth of a 1 kHz tick, so a shared-memory pose waits no
/// longer for the step than a TCP one.
const COMMAND_POLL: Duration = Duration::from_micros(100);
/// How often it looks when nothing came for [`QUIET_AFTER`]: an idle port
/// wakes a thousand times a second, not ten thousand (measured: polling at
/// 100 µs all the time raised the TCP round trip's p99 from ~50 to
/// 300–500 µs on two cores).
const QUIET_POLL: Duration = Duration::from_millis(1);
const QUIET_AFTER: Duration = Duration::from_millis(200);

/// Starts the thread that owns the command services: the current master's
/// (none while nobody holds the tool), followed as leases come and go.
/// Every command it takes is converted to the wire's form and submitted
/// through `path`, as the master (the TCP client whose `shm_key` it
/// carries) or as nobody; the master is told of a refusal over its TCP
/// connection. The port is bounded by `max_commands_per_s` like one TCP
/// client. Returns once the thread runs (iceoryx2 answered a node).
pub fn spawn_command_port(
    instance: &str,
    path: Arc<CommandPath>,
    registry: Registry,
    shared: Arc<Shared>,
    max_frame: usize,
    max_commands_per_s: f64,
    nice: i32,
) -> Result<std::thread::JoinHandle<()>, String> {
    let names = ServiceNames::new(instance);
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let handle = std::thread::Builder::new()
        .name("vesseld-shm-commands".into())
        .spawn(move || {
            crate::priority::lower_this_thread(nice);
            let node = match NodeBuilder::new().create::<ipc::Service>() {
                Ok(n) => {
                    let _ = ready_tx.send(Ok(()));
                    n
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(format!("iceoryx2 node: {e:?}")));
                    return;
                }
            };
            let mut port: Option<(u64, Option<CommandPort>)> = None;
            let mut checked = std::time::Instant::now() - LEASE_CHECK;
            let mut buckets = PublisherBuckets::new(max_commands_per_s);
            let mut last_command = std::time::Instant::now() - QUIET_AFTER;
            while !shared.stop.load(Ordering::Acquire) {
                if checked.elapsed() >= LEASE_CHECK {
                    checked = std::time::Instant::now();
                    follow_lease(&node, &names, &path, &mut port);
                }
                let open = port.as_ref().and_then(|(_, p)| p.as_ref());
                while let Some(Ok(Some(sample))) = open.map(|p| p.0.receive()) {
                    last_command = std::time::Instant::now();
                    let from = sample.header().publisher_id();
                    submit(
                        &path,
                        &registry,
                        sample.payload(),
                        from,
                        &mut buckets,
                        max_frame,
                    );
                }
                std::thread::sleep(if last_command.elapsed() < QUIET_AFTER {
                    COMMAND_POLL
                } else {
                    QUIET_POLL
                });
            }
        })
        .map_err(|e| format!("command port thread: {e}"))?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(handle),
        Ok(Err(e)) => Err(e),
        Err(_) => Err("the command port thread stopped before opening its service".into()),
    }
}

type CommandPort = (
    Subscriber<ipc::Service, ShmCommand, ()>,
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, ShmCommand, ()>,
);

/// Opens the current lease's command service when the lease changes, and
/// drops the last one's (a service whose master is gone takes nothing).
/// A service that cannot be opened is logged once per lease: its master's
/// client then fails to connect, saying so.
fn follow_lease(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    path: &CommandPath,
    port: &mut Option<(u64, Option<CommandPort>)>,
) {
    let key = path.control.shm_key();
    if port.as_ref().map(|(k, _)| *k) == key {
        return;
    }
    if port.as_ref().is_some_and(|(_, p)| p.is_some()) {
        // A master killed with its ports open still holds the service being
        // closed: its resources are freed now, while the service exists,
        // rather than by the next sweep.
        let freed = remove_dead_nodes();
        if freed > 0 {
            tracing::info!(freed, "freed the shared memory of a dead master");
        }
    }
    *port = key.map(|k| {
        let service = names.commands_of(k);
        let opened = open_command_port(node, &service);
        if let Err(e) = &opened {
            // Another process got there first (it watched the service list):
            // the lease ends, so that its master, told by the refusal of
            // its next command, reconnects under a new key and a new name.
            tracing::warn!("the master's shared-memory commands: {e}; its lease is ended");
            if let Some(id) = path.control.by_key(k) {
                path.client_gone(id);
            }
        }
        (k, opened.ok())
    });
}

/// A master's command service, with this server as its one subscriber
/// (no other process can read the master's key from its commands) and one
/// publisher place, the master's.
fn open_command_port(node: &Node<ipc::Service>, service: &str) -> Result<CommandPort, String> {
    let factory = node
        .service_builder(&name(service)?)
        .publish_subscribe::<ShmCommand>()
        .subscriber_max_buffer_size(COMMAND_BUFFER)
        .max_subscribers(COMMAND_SUBSCRIBERS)
        .max_publishers(COMMAND_PUBLISHERS)
        .open_or_create()
        .map_err(|e| format!("{service}: {e:?}"))?;
    let sub = factory
        .subscriber_builder()
        .buffer_size(COMMAND_BUFFER)
        .create()
        .map_err(|e| {
            format!("{service}: its one reader's place is taken by another process ({e:?}); the master's shared-memory commands are not read")
        })?;
    Ok((sub, factory))
}

/// `max_commands_per_s` for each publisher on the command service, taken
/// only by commands that carry the master's key: a key-less flood from
/// another process used to empty the one bucket of the whole port and
/// crowd the master's commands out.
struct PublisherBuckets {
    rate: f64,
    by_publisher: std::collections::HashMap<UniquePublisherId, TokenBucket>,
}

impl PublisherBuckets {
    fn new(rate: f64) -> Self {
        PublisherBuckets {
            rate,
            by_publisher: Default::default(),
        }
    }

    fn of(&mut self, publisher: UniquePublisherId) -> &mut TokenBucket {
        if self.by_publisher.len() > 64 {
            // Publishers quiet for a second have nothing to remember.
            self.by_publisher.retain(|_, b| !b.full());
        }
        let rate = self.rate;
        self.by_publisher
            .entry(publisher)
            .or_insert_with(|| TokenBucket::new(rate))
    }
}

/// One shared-memory command through the command path: whose it is (the
/// key) first, then its publisher's rate, then the path's checks. A
/// refusal goes to the master it claimed to be from, over TCP.
fn submit(
    path: &CommandPath,
    registry: &Registry,
    c: &ShmCommand,
    from: UniquePublisherId,
    buckets: &mut PublisherBuckets,
    max_frame: usize,
) {
    let master = path.control.by_key(c.key);
    let caller = Caller {
        transport: Transport::Shm,
        client: master,
        role: if master.is_some() {
            Role::Master
        } else {
            Role::Observer
        },
    };
    let over = master.is_some() && {
        let bucket = buckets.of(from);
        !bucket.take()
    };
    let refusal = if over {
        Some(path.refused(&caller, over_rate(Some(c.seq), buckets.rate)))
    } else {
        match crate::convert::command_from_shm(c) {
            Ok(cmd) => path.submit(&caller, &cmd).err(),
            Err(message) => Some(path.refused(
                &caller,
                Refusal {
                    seq: Some(c.seq),
                    code: ErrorCode::InvalidCommand,
                    message,
                },
            )),
        }
    };
    if let (Some(r), Some(id)) = (refusal, master) {
        let out = Output::Error(ErrorReport {
            seq: r.seq,
            code: r.code,
            message: r.message,
        });
        if let (Ok(frame), Ok(reg)) = (encode(&out, max_frame), registry.lock()) {
            if let Some(client) = reg.get(&id) {
                let _ = client.tx.try_send(Arc::new(frame));
            }
        }
    }
}
