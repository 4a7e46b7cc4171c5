//! The shared-memory transport (iceoryx2 0.10). Its ports live on the
//! simulation thread, which created them (an `ipc::Service` port is not
//! `Send`): each tick the thread writes the displacements straight into a
//! loaned shared-memory slice, stores the latest contact sample in the
//! blackboard entry and takes the commands waiting in the command service.
//! None of that allocates or locks: iceoryx2's memory is set up here, at
//! start-up. Service names come from `vesselsim_proto::shm::ServiceNames`.

use crate::realtime::{SimCommand, MAX_FORCE_NODES};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::writer::EntryHandleMut;
use iceoryx2::prelude::*;
use vesselsim::sim::Simulation;
use vesselsim_proto::shm::{
    kind, ServiceNames, ShmCommand, ShmContact, ShmDisplacement, ShmFrameHeader, CONTACT_KEY,
};

type FramesService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    [ShmDisplacement],
    ShmFrameHeader,
>;
type ContactService = iceoryx2::service::port_factory::blackboard::PortFactory<ipc::Service, u64>;
type CommandService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, ShmCommand, ()>;

pub struct ShmPorts {
    frames: Publisher<ipc::Service, [ShmDisplacement], ShmFrameHeader>,
    contact: EntryHandleMut<ipc::Service, u64, ShmContact>,
    commands: Subscriber<ipc::Service, ShmCommand, ()>,
    nodes: usize,
    // Kept alive for the ports above.
    _writer: iceoryx2::port::writer::Writer<ipc::Service, u64>,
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
        let board = node
            .service_builder(&name(&names.contact)?)
            .blackboard_creator::<u64>()
            .add::<ShmContact>(CONTACT_KEY, ShmContact::default())
            .create()
            .map_err(|e| format!("{}: {e:?}", names.contact))?;
        let writer = board
            .writer_builder()
            .create()
            .map_err(|e| format!("{} writer: {e:?}", names.contact))?;
        let contact = writer
            .entry::<ShmContact>(&CONTACT_KEY)
            .map_err(|e| format!("{} entry: {e:?}", names.contact))?;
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
        Ok(ShmPorts {
            frames,
            contact,
            commands,
            nodes,
            _writer: writer,
            _services: (frames_service, board, command_service),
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

    pub fn update_contact(&self, c: ShmContact) {
        self.contact.update_with_copy(c);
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
