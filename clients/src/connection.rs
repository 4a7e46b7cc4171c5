//! `Connection`: one client API over both transports, picked by URL —
//! `tcp://127.0.0.1:7878` (the framed protocol of `proto/PROTOCOL.md`,
//! blocking std sockets: a client has no use for an async runtime) or
//! `shm://instance` (the server's iceoryx2 services on this host).
//!
//! Connect with a role, subscribe, send commands, receive outputs with a
//! timeout, and read the latest contact sample without blocking. Over
//! shared memory a subscription maps onto the services (displacement
//! frames of every node, the queued contact samples), and only the master
//! may send commands: `shm://instance@127.0.0.1:7878` takes the master role
//! over TCP at that address (token and one-master rule as for any TCP
//! client), keeps that connection as its lease, and sends its commands
//! over shared memory with the key the server gave it; the server's
//! refusals come back over the lease.

use crate::proto::codec::{decode, encode, CodecError, FrameBuffer, DEFAULT_MAX_FRAME};
use crate::proto::messages::{
    Command, ContactSample, DisplacementFrame, ErrorEstimateReading, ErrorReport, ForceTarget,
    Hello, JointSample, Output, Role, ServerState, StateReport, Subscribe, Welcome,
};
use crate::proto::shm::{
    kind, ServiceNames, ShmCommand, ShmContact, ShmDisplacement, ShmErrorEstimate, ShmFrameHeader,
    ShmJoints, COMMAND_BUFFER, COMMAND_PUBLISHERS, COMMAND_SUBSCRIBERS, CONTACT_QUEUE_DEPTH,
    ERROR_ESTIMATE_QUEUE_DEPTH, JOINTS_QUEUE_DEPTH, SHM_MAX_FORCE_NODES,
};
use crate::proto::{MAGIC, PROTOCOL_VERSION};
use iceoryx2::prelude::*;
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

/// Where the server is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    Tcp(SocketAddr),
    /// A server's shared-memory instance; `control` is its TCP address,
    /// through which a master takes the tool (`shm://INSTANCE@HOST:PORT`).
    Shm {
        instance: String,
        control: Option<SocketAddr>,
    },
}

impl std::str::FromStr for Endpoint {
    type Err = String;
    fn from_str(url: &str) -> Result<Self, String> {
        if let Some(addr) = url.strip_prefix("tcp://") {
            return addr.parse().map(Endpoint::Tcp).map_err(|e| {
                format!(
                    "{url}: `{addr}`: {e}; expected tcp://HOST_IP:PORT, e.g. tcp://127.0.0.1:7878"
                )
            });
        }
        if let Some(rest) = url.strip_prefix("shm://") {
            let (name, control) = match rest.split_once('@') {
                None => (rest, None),
                Some((name, addr)) => (
                    name,
                    Some(addr.parse::<SocketAddr>().map_err(|e| {
                        format!("{url}: `{addr}`: {e}; expected shm://INSTANCE@HOST_IP:PORT, e.g. shm://vesseld@127.0.0.1:7878")
                    })?),
                ),
            };
            if name.is_empty() || name.contains('/') {
                return Err(format!(
                    "{url}: expected shm://INSTANCE (the server's --instance, no '/'), or shm://INSTANCE@HOST:PORT for a master"
                ));
            }
            return Ok(Endpoint::Shm {
                instance: name.to_string(),
                control,
            });
        }
        Err(format!(
            "{url}: unknown scheme; expected tcp://127.0.0.1:7878 or shm://INSTANCE"
        ))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error("{0}")]
    Url(String),
    #[error("{endpoint}: {message}")]
    Connect { endpoint: String, message: String },
    #[error("refused by the server: {0}")]
    Refused(String),
    #[error("connection lost: {0}")]
    Lost(String),
    #[error("{0}: not carried over shared memory; use tcp://")]
    Unsupported(String),
    #[error("bad frame from the server: {0}")]
    Frame(#[from] CodecError),
}

struct TcpLink {
    stream: TcpStream,
    frames: FrameBuffer,
    latest_contact: Option<ContactSample>,
    latest_joints: Option<JointSample>,
    /// From the newest step statistics read (subscribe with `stats`).
    latest_estimate: Option<ErrorEstimateReading>,
    pending: std::collections::VecDeque<Output>,
    /// A master's: when it last wrote. The server releases the tool from
    /// a master it has not heard from for `master_silence_s` (0.5 s at
    /// least), so a master with nothing to say pings every [`HEARTBEAT`].
    last_write: Option<Instant>,
}

/// How often a master's connection says it is alive when it sends
/// nothing else: a fifth of the shortest `master_silence_s`.
const HEARTBEAT: Duration = Duration::from_millis(100);
/// The heartbeat's `Ping` number; its `Pong` is not handed out.
const HEARTBEAT_SEQ: u64 = u64::MAX;

struct ShmLink {
    _node: Node<ipc::Service>,
    /// The master's command port; none for anyone else (an observer's
    /// publisher would take one of the service's places for nothing, and
    /// sixteen of them locked the master out).
    commands: Option<iceoryx2::port::publisher::Publisher<ipc::Service, ShmCommand, ()>>,
    frames: iceoryx2::port::subscriber::Subscriber<ipc::Service, [ShmDisplacement], ShmFrameHeader>,
    contact: iceoryx2::port::subscriber::Subscriber<ipc::Service, ShmContact, ()>,
    joints: iceoryx2::port::subscriber::Subscriber<ipc::Service, ShmJoints, ()>,
    latest_joints: Option<JointSample>,
    estimate: iceoryx2::port::subscriber::Subscriber<ipc::Service, ShmErrorEstimate, ()>,
    latest_estimate: Option<ErrorEstimateReading>,
    /// Samples taken from the service by `latest_contact` and not yet
    /// handed out by `contact_samples` (at most a queue's depth).
    unread: std::collections::VecDeque<ContactSample>,
    latest: Option<ContactSample>,
    subscription: Option<Subscribe>,
    /// The tick of the last contact sample `recv_timeout` handed out.
    last_contact_tick: Option<u64>,
    /// The server state last reported (from the contact samples, for an
    /// observer without a lease).
    last_state: Option<ServerState>,
    /// A master's TCP connection: its hold on the tool, and where the
    /// server's refusals of its shared-memory commands arrive.
    lease: Option<Box<TcpLink>>,
    /// The key its commands carry (`Welcome::shm_key`; 0 without a lease).
    key: u64,
}

enum Link {
    Tcp(Box<TcpLink>),
    Shm(Box<ShmLink>),
}

/// A connected client.
pub struct Connection {
    link: Link,
    pub endpoint: Endpoint,
    /// The server's welcome (TCP); over shared memory, what the frames
    /// tell (nodes) once the first arrives.
    pub welcome: Option<Welcome>,
}

impl Connection {
    /// Connects to `url` as `role`, named `client_name` in the server's log.
    pub fn connect(url: &str, role: Role, client_name: &str) -> Result<Self, ClientError> {
        Self::connect_with_token(url, role, client_name, None)
    }

    /// As [`Connection::connect`], presenting `token` to a server that
    /// requires one (TCP; shared memory is trusted as same-host, same-user).
    pub fn connect_with_token(
        url: &str,
        role: Role,
        client_name: &str,
        token: Option<&str>,
    ) -> Result<Self, ClientError> {
        let endpoint: Endpoint = url.parse().map_err(ClientError::Url)?;
        match &endpoint {
            Endpoint::Tcp(addr) => {
                let (link, welcome) = tcp_handshake(url, addr, role, client_name, token)?;
                Ok(Connection {
                    link: Link::Tcp(Box::new(link)),
                    endpoint,
                    welcome: Some(welcome),
                })
            }
            Endpoint::Shm { instance, control } => {
                let fail = |m: String| ClientError::Connect {
                    endpoint: url.to_string(),
                    message: m,
                };
                let lease = match (role, control) {
                    (Role::Master, Some(addr)) => {
                        Some(tcp_handshake(url, addr, role, client_name, token)?)
                    }
                    (Role::Master, None) => return Err(fail(format!(
                        "a shared-memory master takes the master role over TCP: use shm://{instance}@HOST:PORT (the server's TCP address)"
                    ))),
                    _ => None,
                };
                let names = ServiceNames::new(instance);
                if let crate::iox_config::IoxConfig::Unreadable(file, why) =
                    crate::iox_config::settle()
                {
                    eprintln!(
                        "warning: {}: iceoryx2 cannot read it ({why}); it runs on its defaults",
                        file.display()
                    );
                }
                let node = NodeBuilder::new()
                    .create::<ipc::Service>()
                    .map_err(|e| fail(format!("iceoryx2 node: {e:?}")))?;
                let svc = |s: &str| -> Result<ServiceName, ClientError> {
                    s.try_into()
                        .map_err(|e| fail(format!("service name {s}: {e:?}")))
                };
                let missing = |s: &str, e: &dyn std::fmt::Debug| {
                    fail(format!("{s}: cannot open ({e:?}); is vesseld serving instance `{instance}` with shared memory?"))
                };
                let commands = match &lease {
                    Some((_, w)) => {
                        let service = names.commands_of(w.shm_key);
                        Some(command_publisher(&node, &svc(&service)?, &service).map_err(fail)?)
                    }
                    None => None,
                };
                let frames = node
                    .service_builder(&svc(&names.displacements)?)
                    .publish_subscribe::<[ShmDisplacement]>()
                    .user_header::<ShmFrameHeader>()
                    .open()
                    .map_err(|e| missing(&names.displacements, &e))?
                    .subscriber_builder()
                    .create()
                    .map_err(|e| fail(format!("{}: subscriber: {e:?}", names.displacements)))?;
                let contact = queued_subscriber::<ShmContact>(
                    &node,
                    &svc(&names.contact)?,
                    CONTACT_QUEUE_DEPTH,
                )
                .map_err(|(opened, e)| match opened {
                    false => missing(&names.contact, &e),
                    true => fail(format!("{}: subscriber: {e}", names.contact)),
                })?;
                let joints =
                    queued_subscriber::<ShmJoints>(&node, &svc(&names.joints)?, JOINTS_QUEUE_DEPTH)
                        .map_err(|(opened, e)| match opened {
                            false => missing(&names.joints, &e),
                            true => fail(format!("{}: subscriber: {e}", names.joints)),
                        })?;
                let estimate = queued_subscriber::<ShmErrorEstimate>(
                    &node,
                    &svc(&names.error_estimate)?,
                    ERROR_ESTIMATE_QUEUE_DEPTH,
                )
                .map_err(|(opened, e)| match opened {
                    false => missing(&names.error_estimate, &e),
                    true => fail(format!("{}: subscriber: {e}", names.error_estimate)),
                })?;
                let key = lease.as_ref().map_or(0, |(_, w)| w.shm_key);
                let (lease, welcome) = match lease {
                    Some((link, w)) => (Some(Box::new(link)), Some(w)),
                    None => (None, None),
                };
                Ok(Connection {
                    link: Link::Shm(Box::new(ShmLink {
                        _node: node,
                        commands,
                        frames,
                        contact,
                        joints,
                        latest_joints: None,
                        estimate,
                        latest_estimate: None,
                        unread: Default::default(),
                        latest: None,
                        subscription: None,
                        last_contact_tick: None,
                        last_state: None,
                        lease,
                        key,
                    })),
                    endpoint,
                    welcome,
                })
            }
        }
    }

    /// Sends a command. Over shared memory only `ServoCp`, `ServoCf`,
    /// `ClearForces`, `Pause`, `Resume`, `Reset` and `Subscribe` exist.
    pub fn send(&mut self, cmd: &Command) -> Result<(), ClientError> {
        match &mut self.link {
            Link::Tcp(t) => t.write(cmd),
            Link::Shm(s) => {
                let c = match cmd {
                    Command::Subscribe(sub) => {
                        s.subscription = Some(sub.clone());
                        // A master hears the state reports (with the
                        // fault's reason) and the statistics over its
                        // lease; the streams stay on shared memory.
                        if let Some(l) = s.lease.as_mut() {
                            if sub.state || sub.stats {
                                l.write(&Command::Subscribe(Subscribe {
                                    displacements: None,
                                    contact: false,
                                    state: sub.state,
                                    stats: sub.stats,
                                }))?;
                            }
                        }
                        return Ok(());
                    }
                    _ if s.lease.is_none() || s.commands.is_none() => {
                        return Err(ClientError::Refused(
                            "over shared memory only the master may send commands: connect to shm://INSTANCE@HOST:PORT as a master".into(),
                        ))
                    }
                    Command::ServoCp(p) => ShmCommand {
                        kind: kind::SERVO_CP,
                        seq: p.seq,
                        client_time_s: p.client_time_s,
                        position_m: p.position_m,
                        orientation: p.orientation,
                        ..ShmCommand::default()
                    },
                    Command::ServoCf(f) => {
                        let mut c = ShmCommand {
                            seq: f.seq,
                            force_n: f.force_n,
                            ..ShmCommand::default()
                        };
                        match &f.target {
                            ForceTarget::SurfacePoint(p) => {
                                c.kind = kind::SERVO_CF_AT;
                                c.position_m = *p;
                            }
                            ForceTarget::Node(i) => {
                                c.kind = kind::SERVO_CF;
                                c.node_count = 1;
                                c.nodes[0] = *i;
                            }
                            ForceTarget::Nodes(v) if v.len() <= SHM_MAX_FORCE_NODES => {
                                c.kind = kind::SERVO_CF;
                                c.node_count = v.len() as u32;
                                c.nodes[..v.len()].copy_from_slice(v);
                            }
                            other => {
                                return Err(ClientError::Unsupported(format!("servo_cf {other:?}")))
                            }
                        }
                        c
                    }
                    Command::ServoJp(j) | Command::ServoJv(j) => ShmCommand {
                        kind: if matches!(cmd, Command::ServoJp(_)) {
                            kind::SERVO_JP
                        } else {
                            kind::SERVO_JV
                        },
                        node_count: j.instrument,
                        seq: j.seq,
                        client_time_s: j.client_time_s,
                        position_m: [j.insertion, j.rotation, 0.0],
                        ..ShmCommand::default()
                    },
                    Command::ClearForces => simple(kind::CLEAR_FORCES),
                    Command::Pause => simple(kind::PAUSE),
                    Command::Resume => simple(kind::RESUME),
                    Command::Reset => simple(kind::RESET),
                    other => return Err(ClientError::Unsupported(format!("{other:?}"))),
                };
                let Some(port) = s.commands.as_ref() else {
                    return Err(ClientError::Refused("no command port: not a master".into()));
                };
                port.send_copy(ShmCommand { key: s.key, ..c })
                    .map(|_| ())
                    .map_err(|e| ClientError::Lost(format!("{e:?}")))
            }
        }
    }

    /// The next output within `timeout` (`None` if none came). Over shared
    /// memory: displacement frames (all nodes) when subscribed, and a
    /// `MeasuredCf` whenever the contact entry has a new tick, if subscribed
    /// (and with it each `MeasuredJs` the joints service queued).
    pub fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Output>, ClientError> {
        match &mut self.link {
            Link::Tcp(t) => t.read(Some(timeout)),
            Link::Shm(s) => {
                let deadline = Instant::now() + timeout;
                loop {
                    s.keep_alive();
                    if let Some(out) = s.lease_output()? {
                        return Ok(Some(out));
                    }
                    let sub = s.subscription.clone().unwrap_or(Subscribe {
                        displacements: None,
                        contact: false,
                        state: false,
                        stats: false,
                    });
                    if sub.state && s.lease.is_none() {
                        if let Some(report) = s.state_change()? {
                            return Ok(Some(Output::State(report)));
                        }
                    }
                    if sub.contact {
                        s.take_contacts()?;
                        if let Some(c) = s.next_contact() {
                            return Ok(Some(Output::MeasuredCf(c)));
                        }
                        // The instruments' samples ride with the contact
                        // stream, as over TCP.
                        if let Some(sample) = s
                            .joints
                            .receive()
                            .map_err(|e| ClientError::Lost(format!("joint samples: {e:?}")))?
                        {
                            let j = JointSample::from(sample.payload());
                            s.latest_joints = Some(j.clone());
                            return Ok(Some(Output::MeasuredJs(j)));
                        }
                    }
                    if sub.displacements.is_some() {
                        if let Some(sample) = s
                            .frames
                            .receive()
                            .map_err(|e| ClientError::Lost(format!("{e:?}")))?
                        {
                            let h = *sample.user_header();
                            let u: Vec<[f32; 3]> = sample.payload().iter().map(|d| d.u).collect();
                            return Ok(Some(Output::Displacements(DisplacementFrame {
                                tick: h.tick,
                                sim_time_s: h.sim_time_s,
                                dropped_before: 0,
                                step_end_unix_ns: h.step_end_unix_ns,
                                commands_applied: h.commands_applied,
                                nodes: (0..u.len() as u32).collect(),
                                displacements_m: u,
                            })));
                        }
                    }
                    if Instant::now() >= deadline {
                        return Ok(None);
                    }
                    std::thread::sleep(Duration::from_micros(100));
                }
            }
        }
    }

    /// The latest contact sample, without blocking: over shared memory the
    /// newest queued sample; over TCP the newest `MeasuredCf` read so far
    /// (other outputs read on the way are kept for `recv_timeout`).
    pub fn latest_contact(&mut self) -> Result<Option<ContactSample>, ClientError> {
        match &mut self.link {
            Link::Shm(s) => {
                s.keep_alive();
                s.take_contacts()?;
                Ok(s.latest.clone())
            }
            Link::Tcp(t) => {
                t.read_what_is_there()?;
                Ok(t.latest_contact.clone())
            }
        }
    }
}

impl Connection {
    /// The instruments' latest joints and efforts (measured_js,
    /// measured_jf), without blocking: over shared memory the newest of
    /// the joints service; over TCP the newest `MeasuredJs` read so far,
    /// for a client subscribed to the contact stream.
    pub fn latest_joints(&mut self) -> Result<Option<JointSample>, ClientError> {
        match &mut self.link {
            Link::Shm(s) => {
                s.keep_alive();
                loop {
                    match s.joints.receive() {
                        Ok(Some(sample)) => {
                            s.latest_joints = Some(JointSample::from(sample.payload()))
                        }
                        Ok(None) => break,
                        Err(e) => return Err(ClientError::Lost(format!("joint samples: {e:?}"))),
                    }
                }
                Ok(s.latest_joints.clone())
            }
            Link::Tcp(t) => {
                t.read_what_is_there()?;
                Ok(t.latest_joints.clone())
            }
        }
    }

    /// The model's latest error estimate, without blocking: over shared
    /// memory the newest of the `error_estimate` service (told at start and
    /// after each check); over TCP the one in the newest step statistics
    /// read so far, for a client subscribed with `stats`.
    pub fn latest_error_estimate(&mut self) -> Result<Option<ErrorEstimateReading>, ClientError> {
        match &mut self.link {
            Link::Shm(s) => {
                s.keep_alive();
                loop {
                    match s.estimate.receive() {
                        Ok(Some(sample)) => {
                            s.latest_estimate = Some(ErrorEstimateReading::from(sample.payload()))
                        }
                        Ok(None) => break,
                        Err(e) => return Err(ClientError::Lost(format!("error estimates: {e:?}"))),
                    }
                }
                Ok(s.latest_estimate)
            }
            Link::Tcp(t) => {
                t.read_what_is_there()?;
                Ok(t.latest_estimate)
            }
        }
    }

    /// The errors the server sent since the last call (refused commands),
    /// without blocking; other outputs stay queued for `recv_timeout`.
    /// Over shared memory they come over the master's lease.
    pub fn take_errors(&mut self) -> Result<Vec<ErrorReport>, ClientError> {
        let pending = match &mut self.link {
            Link::Tcp(t) => {
                t.stream.set_nonblocking(true).ok();
                let r = t.drain();
                t.stream.set_nonblocking(false).ok();
                r?;
                &mut t.pending
            }
            Link::Shm(s) => match s.lease.as_mut() {
                None => return Ok(Vec::new()),
                Some(l) => {
                    l.stream.set_nonblocking(true).ok();
                    let r = l.drain();
                    l.stream.set_nonblocking(false).ok();
                    r?;
                    &mut l.pending
                }
            },
        };
        let mut errors = Vec::new();
        pending.retain(|o| match o {
            Output::Error(e) => {
                errors.push(e.clone());
                false
            }
            _ => true,
        });
        Ok(errors)
    }

    /// Every contact sample queued since the last call, oldest first
    /// (shared memory only: the server queues one per tick, up to
    /// `CONTACT_QUEUE_DEPTH` per reader). For a loop that must see every
    /// sample, not just the latest.
    pub fn contact_samples(&mut self, out: &mut Vec<ContactSample>) -> Result<usize, ClientError> {
        match &mut self.link {
            Link::Shm(s) => {
                s.keep_alive();
                s.take_contacts()?;
                let n = s.unread.len();
                out.extend(s.unread.drain(..));
                Ok(n)
            }
            Link::Tcp(_) => Err(ClientError::Lost(
                "the queued contact samples are a shared-memory service; over TCP read MeasuredCf outputs".into(),
            )),
        }
    }
}

impl ShmLink {
    /// The master's heartbeat over its lease (its shared-memory commands
    /// count too, but a master holding still sends none). A lease that
    /// cannot be written to is a server gone: the shared-memory streams
    /// say so by falling silent (a haptic loop drops its force then), so
    /// reading them goes on.
    fn keep_alive(&mut self) {
        if let Some(l) = self.lease.as_mut() {
            let _ = l.keep_alive();
        }
    }

    /// What the server said over the master's lease (a refusal of one of
    /// its commands, a take-over), without blocking.
    fn lease_output(&mut self) -> Result<Option<Output>, ClientError> {
        let Some(l) = self.lease.as_mut() else {
            return Ok(None);
        };
        l.stream.set_nonblocking(true).ok();
        let r = l.drain();
        l.stream.set_nonblocking(false).ok();
        r?;
        Ok(l.pending.pop_front())
    }

    /// A change of the server's state as the contact samples carry it
    /// (every tick's sample says the state it was published in). The
    /// fault's reason is told over TCP only.
    fn state_change(&mut self) -> Result<Option<StateReport>, ClientError> {
        self.take_contacts()?;
        let Some(c) = &self.latest else {
            return Ok(None);
        };
        if self.last_state == Some(c.state) {
            return Ok(None);
        }
        self.last_state = Some(c.state);
        Ok(Some(StateReport {
            state: c.state,
            tick: c.tick,
            sim_time_s: c.sim_time_s,
            reason: if c.state == ServerState::Fault {
                format!(
                    "the contact sample of tick {} is in FAULT (the reason is reported over TCP)",
                    c.tick
                )
            } else {
                String::new()
            },
        }))
    }

    /// The oldest contact sample not yet handed out by `recv_timeout`:
    /// every queued tick in order, as TCP delivers them, so a reader that
    /// fell a few ticks behind (a busy machine, a debug build) still counts
    /// every step; the latest sample when `contact_samples` took the queue.
    fn next_contact(&mut self) -> Option<ContactSample> {
        let after = self.last_contact_tick;
        let newer = |c: &&ContactSample| after.is_none_or(|t| c.tick > t);
        let c = self
            .unread
            .iter()
            .find(newer)
            .or(self.latest.as_ref().filter(newer))?
            .clone();
        self.last_contact_tick = Some(c.tick);
        Some(c)
    }

    /// Moves what the contact service queued into `unread` and `latest`.
    fn take_contacts(&mut self) -> Result<(), ClientError> {
        loop {
            match self.contact.receive() {
                Ok(Some(sample)) => {
                    let c = ContactSample::from(sample.payload());
                    if self.unread.len() == CONTACT_QUEUE_DEPTH {
                        self.unread.pop_front();
                    }
                    self.unread.push_back(c.clone());
                    self.latest = Some(c);
                }
                Ok(None) => return Ok(()),
                Err(e) => return Err(ClientError::Lost(format!("contact samples: {e:?}"))),
            }
        }
    }
}

/// A subscriber queueing `depth` samples on a service the server made;
/// the error says whether the service was there (`true`: the subscriber
/// failed) and why.
fn queued_subscriber<T: std::fmt::Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    depth: usize,
) -> Result<iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>, (bool, String)> {
    node.service_builder(name)
        .publish_subscribe::<T>()
        .open()
        .map_err(|e| (false, format!("{e:?}")))?
        .subscriber_builder()
        .buffer_size(depth)
        .create()
        .map_err(|e| (true, format!("{e:?}")))
}

/// The master's publisher on its own command service (named from its
/// key: [`ServiceNames::commands_of`]), once the server reads it. The
/// server opens the service within a millisecond of the claim; whichever
/// side comes first creates it, with the same places: one publisher, the
/// master's, one subscriber, the server's.
fn command_publisher(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    service: &str,
) -> Result<iceoryx2::port::publisher::Publisher<ipc::Service, ShmCommand, ()>, String> {
    use iceoryx2::service::port_factory::PortFactory as _;
    let factory = node
        .service_builder(name)
        .publish_subscribe::<ShmCommand>()
        .subscriber_max_buffer_size(COMMAND_BUFFER)
        .max_subscribers(COMMAND_SUBSCRIBERS)
        .max_publishers(COMMAND_PUBLISHERS)
        .open_or_create()
        .map_err(|e| format!("{service}: cannot open the master's command service ({e:?})"))?;
    let publisher = factory.publisher_builder().create().map_err(|e| {
        format!("{service}: the master's one publisher place is taken by another process ({e:?}); reconnect for a new key")
    })?;
    // A command sent before the server reads the service would reach nobody.
    let t0 = Instant::now();
    while factory.dynamic_config().number_of_subscribers() == 0 {
        if t0.elapsed() > Duration::from_secs(2) {
            return Err(format!(
                "{service}: the server did not open the master's command service within 2 s"
            ));
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    Ok(publisher)
}

fn simple(k: u32) -> ShmCommand {
    ShmCommand {
        kind: k,
        ..ShmCommand::default()
    }
}

/// Connects over TCP and shakes hands as `role`.
fn tcp_handshake(
    url: &str,
    addr: &SocketAddr,
    role: Role,
    client_name: &str,
    token: Option<&str>,
) -> Result<(TcpLink, Welcome), ClientError> {
    let fail = |m: String| ClientError::Connect {
        endpoint: url.to_string(),
        message: m,
    };
    let stream = TcpStream::connect_timeout(addr, Duration::from_secs(3)).map_err(|e| {
        fail(format!(
            "cannot connect to {addr}: {e} (is vesseld serving there?)"
        ))
    })?;
    stream.set_nodelay(true).ok();
    let mut link = TcpLink {
        stream,
        frames: FrameBuffer::default(),
        latest_contact: None,
        latest_joints: None,
        latest_estimate: None,
        pending: Default::default(),
        last_write: (role == Role::Master).then(Instant::now),
    };
    link.write(&Hello {
        magic: MAGIC,
        version: PROTOCOL_VERSION,
        role,
        token: token.map(str::to_string),
        client_name: client_name.to_string(),
    })?;
    match link.read(Some(Duration::from_secs(5)))? {
        Some(Output::Welcome(w)) => Ok((link, w)),
        Some(Output::Refused(e)) => Err(ClientError::Refused(e.message)),
        Some(other) => Err(fail(format!("expected Welcome, got {other:?}"))),
        None => Err(fail("no Welcome within 5 s".into())),
    }
}

impl TcpLink {
    fn write<T: serde::Serialize>(&mut self, msg: &T) -> Result<(), ClientError> {
        let bytes = encode(msg, DEFAULT_MAX_FRAME)?;
        self.stream
            .write_all(&bytes)
            .map_err(|e| ClientError::Lost(e.to_string()))?;
        if let Some(at) = self.last_write.as_mut() {
            *at = Instant::now();
        }
        Ok(())
    }

    /// A master that wrote nothing for [`HEARTBEAT`] pings.
    fn keep_alive(&mut self) -> Result<(), ClientError> {
        match self.last_write {
            Some(at) if at.elapsed() >= HEARTBEAT => {
                self.write(&Command::Ping { seq: HEARTBEAT_SEQ })
            }
            _ => Ok(()),
        }
    }

    fn decode_one(&mut self) -> Result<Option<Output>, ClientError> {
        while let Some(body) = self.frames.next_body(DEFAULT_MAX_FRAME)? {
            let out: Output = decode(&body)?;
            match &out {
                Output::Pong { seq } if *seq == HEARTBEAT_SEQ => continue,
                Output::MeasuredCf(c) => self.latest_contact = Some(c.clone()),
                Output::MeasuredJs(j) => self.latest_joints = Some(j.clone()),
                Output::Stats(st) => self.latest_estimate = Some(st.error_estimate),
                _ => {}
            }
            return Ok(Some(out));
        }
        Ok(None)
    }

    /// A master's heartbeat if due, then whatever the server sent, without
    /// blocking.
    fn read_what_is_there(&mut self) -> Result<(), ClientError> {
        // Lost, the drain below says so.
        let _ = self.keep_alive();
        self.stream.set_nonblocking(true).ok();
        let r = self.drain();
        self.stream.set_nonblocking(false).ok();
        r
    }

    /// Reads whatever is there without blocking (socket non-blocking).
    fn drain(&mut self) -> Result<(), ClientError> {
        let mut buf = [0u8; 65536];
        loop {
            while let Some(out) = self.decode_one()? {
                if !matches!(out, Output::MeasuredCf(_) | Output::MeasuredJs(_)) {
                    self.pending.push_back(out);
                }
            }
            match self.stream.read(&mut buf) {
                Ok(0) => return Err(ClientError::Lost("the server closed the connection".into())),
                Ok(n) => self.frames.push(&buf[..n]),
                Err(e) if e.kind() == ErrorKind::WouldBlock => return Ok(()),
                Err(e) => return Err(ClientError::Lost(e.to_string())),
            }
        }
    }

    fn read(&mut self, timeout: Option<Duration>) -> Result<Option<Output>, ClientError> {
        // A failed heartbeat is the connection lost, which the read below
        // reports with what the server said last.
        let _ = self.keep_alive();
        if let Some(o) = self.pending.pop_front() {
            return Ok(Some(o));
        }
        let deadline = timeout.map(|t| Instant::now() + t);
        let mut buf = [0u8; 65536];
        loop {
            if let Some(o) = self.decode_one()? {
                return Ok(Some(o));
            }
            let left = match deadline {
                Some(d) => {
                    let now = Instant::now();
                    if now >= d {
                        return Ok(None);
                    }
                    Some(d - now)
                }
                None => None,
            };
            // A master waits in heartbeats, so that a long wait does not
            // cost it the tool.
            let wait = match (left, self.last_write) {
                (Some(l), Some(_)) => Some(l.min(HEARTBEAT)),
                (None, Some(_)) => Some(HEARTBEAT),
                (l, None) => l,
            };
            self.stream.set_read_timeout(wait).ok();
            match self.stream.read(&mut buf) {
                Ok(0) => return Err(ClientError::Lost("the server closed the connection".into())),
                Ok(n) => self.frames.push(&buf[..n]),
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    if self.last_write.is_none() || deadline.is_some_and(|d| Instant::now() >= d) {
                        return Ok(None);
                    }
                    let _ = self.keep_alive();
                }
                Err(e) => return Err(ClientError::Lost(e.to_string())),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_pick_the_transport_or_say_what_was_expected() {
        assert_eq!(
            "tcp://127.0.0.1:7878".parse::<Endpoint>(),
            Ok(Endpoint::Tcp("127.0.0.1:7878".parse().unwrap()))
        );
        assert_eq!(
            "shm://lab".parse::<Endpoint>(),
            Ok(Endpoint::Shm {
                instance: "lab".into(),
                control: None
            })
        );
        assert_eq!(
            "shm://lab@127.0.0.1:7878".parse::<Endpoint>(),
            Ok(Endpoint::Shm {
                instance: "lab".into(),
                control: Some("127.0.0.1:7878".parse().unwrap())
            })
        );
        for (bad, needle) in [
            ("http://x", "unknown scheme"),
            ("tcp://localhost", "expected tcp://"),
            ("shm://", "expected shm://INSTANCE"),
            ("shm://lab@nowhere", "expected shm://INSTANCE@HOST_IP:PORT"),
        ] {
            let e = bad.parse::<Endpoint>().unwrap_err();
            assert!(e.contains(needle) && e.contains(bad), "{e}");
        }
    }
}
