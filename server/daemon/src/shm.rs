//! The shared-memory transport (iceoryx2 0.10). Its ports live on the
//! simulation thread, which created them (an `ipc::Service` port is not
//! `Send`): each tick the thread writes the displacements straight into a
//! loaned shared-memory slice, sends the contact sample and takes the commands waiting in the command service.
//! None of that allocates or locks: iceoryx2's memory is set up here, at
//! start-up. Service names come from `vesselsim_proto::shm::ServiceNames`.

use crate::realtime::{SimCommand, MAX_FORCE_NODES};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use vesselsim::sim::Simulation;
use vesselsim_proto::shm::{
    kind, ServiceNames, ShmCommand, ShmContact, ShmDisplacement, ShmFrameHeader,
    CONTACT_QUEUE_DEPTH,
};

type FramesService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    [ShmDisplacement],
    ShmFrameHeader,
>;
type CommandService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, ShmCommand, ()>;
type ContactService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, ShmContact, ()>;

pub struct ShmPorts {
    frames: Publisher<ipc::Service, [ShmDisplacement], ShmFrameHeader>,
    contact: Publisher<ipc::Service, ShmContact, ()>,
    commands: Subscriber<ipc::Service, ShmCommand, ()>,
    nodes: usize,
    // Kept alive for the ports above.
    _services: (FramesService, ContactService, CommandService),
    _node: Node<ipc::Service>,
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
            .max_subscribers(64)
            .open_or_create()
            .map_err(|e| format!("{}: {e:?}", names.displacements))?;
        let frames = frames_service
            .publisher_builder()
            .initial_max_slice_len(nodes)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| format!("{} publisher: {e:?}", names.displacements))?;
        let command_service = node
            .service_builder(&name(&names.commands)?)
            .publish_subscribe::<ShmCommand>()
            .subscriber_max_buffer_size(256)
            .max_publishers(16)
            .open_or_create()
            .map_err(|e| format!("{}: {e:?}", names.commands))?;
        let commands = command_service
            .subscriber_builder()
            .buffer_size(256)
            .create()
            .map_err(|e| format!("{} subscriber: {e:?}", names.commands))?;
        let contact_service = node
            .service_builder(&name(&names.contact)?)
            .publish_subscribe::<ShmContact>()
            .subscriber_max_buffer_size(CONTACT_QUEUE_DEPTH)
            .history_size(1)
            .max_subscribers(64)
            .open_or_create()
            .map_err(|e| format!("{}: {e:?}", names.contact))?;
        let contact = contact_service
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| format!("{} publisher: {e:?}", names.contact))?;
        Ok(ShmPorts {
            frames,
            contact,
            commands,
            nodes,
            _services: (frames_service, contact_service, command_service),
            _node: node,
        })
    }

    /// Publishes this tick's displacements; a failed loan (every buffer
    /// held by slow subscribers) drops the frame.
    pub fn publish(&self, sim: &Simulation, header: ShmFrameHeader) -> bool {
        let Ok(mut sample) = self.frames.loan_slice_uninit(self.nodes) else {
            return false;
        };
        *sample.user_header_mut() = header;
        let (x, rest) = (&sim.state.x, sim.mesh.nodes());
        let sample = sample.write_from_fn(|i| {
            let u = x[i] - rest[i];
            ShmDisplacement {
                u: [u.x as f32, u.y as f32, u.z as f32],
            }
        });
        sample.send().is_ok()
    }

    /// The tick's contact sample, queued for every contact subscriber (a
    /// full queue loses its oldest sample, never blocks).
    pub fn update_contact(&self, c: ShmContact) {
        let _ = self.contact.send_copy(c);
    }

    /// Takes up to `limit` waiting commands, validated (finite values,
    /// unit quaternion, nodes in range); returns how many were rejected.
    /// The rest stay in the service's buffer for the next tick.
    pub fn drain_commands(&self, limit: usize, mut apply: impl FnMut(SimCommand)) -> u64 {
        let mut rejected = 0;
        let mut taken = 0;
        while taken < limit {
            let Ok(Some(sample)) = self.commands.receive() else {
                break;
            };
            taken += 1;
            match validate(sample.payload(), self.nodes) {
                Some(cmd) => apply(cmd),
                None => rejected += 1,
            }
        }
        rejected
    }
}

fn validate(c: &ShmCommand, nodes: usize) -> Option<SimCommand> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    Some(match c.kind {
        kind::SERVO_CP => {
            let qn = c.orientation.iter().map(|q| q * q).sum::<f64>().sqrt();
            if !finite(&c.position_m) || !finite(&c.orientation) || (qn - 1.0).abs() > 1e-3 {
                return None;
            }
            SimCommand::Pose {
                position: c.position_m,
                orientation: c.orientation,
            }
        }
        kind::SERVO_CF => {
            let count = c.node_count as usize;
            if !finite(&c.force_n) || count == 0 || count > MAX_FORCE_NODES {
                return None;
            }
            if c.nodes[..count].iter().any(|&i| i as usize >= nodes) {
                return None;
            }
            let mut list = [0u32; MAX_FORCE_NODES];
            list[..count].copy_from_slice(&c.nodes[..count]);
            SimCommand::Force {
                nodes: list,
                count,
                total: c.force_n,
            }
        }
        kind::SERVO_CF_AT => {
            if !finite(&c.force_n) || !finite(&c.position_m) {
                return None;
            }
            SimCommand::ForceAt {
                point: c.position_m,
                total: c.force_n,
            }
        }
        kind::CLEAR_FORCES => SimCommand::ClearForces,
        kind::PAUSE => SimCommand::Pause,
        kind::RESUME => SimCommand::Resume,
        kind::RESET => SimCommand::Reset,
        _ => return None,
    })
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
pub fn spawn_janitor(
    stop: std::sync::Arc<crate::realtime::Shared>,
    nice: i32,
) -> std::io::Result<std::thread::JoinHandle<()>> {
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
