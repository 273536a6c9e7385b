//! Inter-process wiring on iceoryx2 0.10 shared memory: service names, node setup, and the
//! wire types every gearwatch process shares.
//!
//! Services per machine `<m>`:
//! - `gearwatch/<m>/accel`: publish-subscribe, payload `[f32]` (channels × samples,
//!   channel-major: channel c occupies `[c·samples, (c+1)·samples)`), user header
//!   [`FrameHeader`]. One publisher (the simulator); safe overflow, so a slow reader loses
//!   the oldest frames and sees the gap in the sequence numbers.
//! - `gearwatch/<m>/accel-event`: event service beside it; the publisher notifies after
//!   every frame so subscribers sleep in a WaitSet instead of spinning.
//!
//! Signal handling: every node and WaitSet is built with `SignalHandlingMode::Disabled`;
//! the daemons own SIGINT/SIGTERM with signal-hook (see the project's iceoryx2 notes).
//!
//! Test isolation: `GEARWATCH_IOX_PREFIX` sets iceoryx2's `global.prefix`, so parallel
//! tests (and several installations on one host) do not see each other's services.
//! API details verified from the 0.10 sources are in `NOTES-iceoryx2-0.10.md` here.
//!
//! Files: [`frame`] ([`FrameHeader`], the view a monitor takes of it), [`source`] (the
//! frame-source trait a detector reads through, gap counting), [`publish`]
//! ([`publish::FramePublisher`]), [`subscribe`] ([`subscribe::FrameSubscriber`]),
//! [`control`] and [`control_port`] (the simulator's control request/reply, its server
//! and one round trip), [`discovery`] (the machines running on this host), [`health`]
//! (whether a daemon's services still exist; clearing one removed underneath it),
//! [`removals`] (an inotify count of the prefix's removed service files, so that the
//! health checks run in full only when one may be lost), [`detector`] (status/ack, the alarm service, the typed
//! [`detector::DetectorStatus`]), [`stamps`] (per-frame timestamps for latency
//! benchmarks), [`trend`] (one fixed-size record per revolution, for the fleet
//! bridge), [`uds`] (frames over a Unix socket, the benchmark's comparison
//! transport), [`leftovers`] (the per-prefix file iceoryx2 leaves in /dev/shm, removed
//! once nothing of a short-lived prefix runs), [`scenario`] (crack-growth scenario files
//! as control requests), `errors.rs` (iceoryx2's open errors onto [`IpcError`]).

pub mod control;
pub mod control_port;
pub mod detector;
pub mod discovery;
mod errors;
pub mod frame;
pub mod health;
pub mod leftovers;
pub mod publish;
pub mod removals;
pub mod scenario;
pub mod source;
pub mod stamps;
pub mod subscribe;
pub mod trend;
pub mod uds;

use errors::OpenError;
pub use frame::{
    FLAG_ANGLES_FROM_KEY_PHASORS, FLAG_ONE_KEY_PHASOR, FORMAT_VERSION, FrameHeader, KNOWN_FLAGS,
};
use iceoryx2::prelude::*;
pub use leftovers::remove_leftovers;

/// Environment variable carrying the iceoryx2 resource prefix.
pub const PREFIX_ENV: &str = "GEARWATCH_IOX_PREFIX";

/// An iceoryx2 error, boxed as the source of an [`IpcError`].
pub type Source = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Error of an iceoryx2 operation. The message names the service or operation; the
/// iceoryx2 error, when there is one, is the source.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The single port of this kind is taken (a second simulator for a machine, a second
    /// detector for a machine).
    #[error("another {who} already {role} {service} (stop it first, or use another --machine)")]
    Occupied {
        who: &'static str,
        role: &'static str,
        service: String,
    },
    /// The service does not exist: nobody offers it (under this prefix).
    #[error("{service} does not exist (is its daemon running under this iceoryx2 prefix?)")]
    Missing { service: String },
    /// The service exists with other message types or settings: another gearwatch
    /// version, or another program using the name.
    #[error("{service} exists with other message types or settings (another gearwatch version?)")]
    Incompatible {
        service: String,
        #[source]
        source: Source,
    },
    /// A name or setting iceoryx2 refuses.
    #[error("{what}: {reason}")]
    Invalid { what: String, reason: String },
    /// No answer in time.
    #[error("{what} did not answer within {seconds} s")]
    Timeout { what: String, seconds: f64 },
    /// A message longer than its fixed-size slot.
    #[error("{what} is {len} bytes, more than the {max} its message holds")]
    TooLong {
        what: String,
        len: usize,
        max: usize,
    },
    /// Any other failure of an operation.
    #[error("{what} failed")]
    Failed {
        what: String,
        #[source]
        source: Source,
    },
}

impl IpcError {
    /// Wraps an iceoryx2 error as the source of a failed operation.
    pub fn failed(
        what: impl Into<String>,
        e: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        Self::Failed {
            what: what.into(),
            source: Box::new(e),
        }
    }
}

/// The whole chain of an error, "outer: inner: ...", for log lines (`tracing` prints
/// only the outer message of a `dyn Error`).
pub fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut cur = e.source();
    while let Some(s) = cur {
        out.push_str(": ");
        out.push_str(&s.to_string());
        cur = s.source();
    }
    out
}

/// Service name of the acceleration frames of a machine.
pub fn accel_service(machine: &str) -> String {
    format!("gearwatch/{machine}/accel")
}

/// Service name of the frame event of a machine.
pub fn accel_event_service(machine: &str) -> String {
    format!("gearwatch/{machine}/accel-event")
}

/// This process's prefix when set by a flag or a config key (see [`set_prefix`]).
static PREFIX: std::sync::RwLock<Option<String>> = std::sync::RwLock::new(None);

/// Sets this process's iceoryx2 prefix from a flag or the config's `ipc.prefix`; it
/// overrides [`PREFIX_ENV`] for every node and lookup made afterwards. `None` leaves the
/// environment variable (or iceoryx2's default) in force. Called by the daemons and
/// gearctl at start, before any node exists.
pub fn set_prefix(p: Option<&str>, what: &str) -> Result<(), IpcError> {
    if let Some(p) = p {
        gearwatch_config::check_iox_prefix(p).map_err(|reason| IpcError::Invalid {
            what: what.into(),
            reason,
        })?;
    }
    if let Some(p) = p {
        *PREFIX.write().unwrap_or_else(|e| e.into_inner()) = Some(p.to_string());
    }
    Ok(())
}

/// The prefix in use: [`set_prefix`]'s, else [`PREFIX_ENV`]'s, else `None` (iceoryx2's
/// default, `iox2_`).
pub fn prefix() -> Option<String> {
    let set = PREFIX.read().unwrap_or_else(|e| e.into_inner()).clone();
    set.or_else(|| std::env::var(PREFIX_ENV).ok())
}

/// Whether a node, as it is dropped, also sweeps every other node for dead ones
/// (iceoryx2's `cleanup_dead_nodes_on_destruction`; on by default).
static SWEEP_ON_EXIT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

/// Turns the sweep for dead nodes off for the nodes this process drops from now on. A
/// detector watching hundreds of machines has a node per machine, and each sweep reads
/// every node's description: stopping N machines cost O(N²) reads (10 s for 300). A node
/// still removes its own resources when dropped, and dead nodes of other processes are
/// still swept when any node is created or a service opened.
pub fn set_dead_node_sweep_on_exit(on: bool) {
    SWEEP_ON_EXIT.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// The iceoryx2 configuration in use: the global one, with [`prefix`].
pub fn config() -> Result<Config, IpcError> {
    // iceoryx2 warns on every start that it found no config file; gearwatch ships none on
    // purpose (its defaults are what we want), so only errors are worth printing.
    set_log_level(LogLevel::Error);
    let mut cfg = Config::global_config().clone();
    cfg.global.node.cleanup_dead_nodes_on_destruction =
        SWEEP_ON_EXIT.load(std::sync::atomic::Ordering::Relaxed);
    if let Some(p) = prefix() {
        cfg.global.prefix = FileName::new(p.as_bytes()).map_err(|_| IpcError::Invalid {
            what: format!("iceoryx2 prefix {p:?} (flag, ipc.prefix or {PREFIX_ENV})"),
            reason: "not a valid file name prefix (letters, digits, '-', '_', '.')".into(),
        })?;
    }
    Ok(cfg)
}

/// The wall clock as a monitor [`gearwatch_detect::state::Clock`]: UTC now, RFC 3339
/// with milliseconds (the arguments, the stream's position, are not needed).
pub fn wall_clock(_sample_index: u64, _sample_rate_hz: f64) -> String {
    humantime::format_rfc3339_millis(std::time::SystemTime::now()).to_string()
}

/// A node with iceoryx2's signal handling disabled.
pub fn node(name: &str) -> Result<Node<ipc::Service>, IpcError> {
    let cfg = config()?;
    let node_name: NodeName = name.try_into().map_err(|_| IpcError::Invalid {
        what: format!("node name {name:?}"),
        reason: "not a valid iceoryx2 node name".into(),
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .config(&cfg)
        .create::<ipc::Service>()
        .map_err(|e| IpcError::failed("creating the iceoryx2 node", e))
}

/// The frame services of a machine, opened or created with the one set of QoS values
/// both sides must agree on (one publisher, safe overflow, 16-frame buffers).
/// Factory of a machine's frame service.
pub(crate) type FrameFactory = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    [f32],
    FrameHeader,
>;
/// Factory of a machine's frame event service.
pub(crate) type EventFactory = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

pub(crate) fn open_accel(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<(FrameFactory, EventFactory), IpcError> {
    let name = accel_service(machine);
    let frames = node
        .service_builder(&service_name(&name)?)
        .publish_subscribe::<[f32]>()
        .user_header::<FrameHeader>()
        .max_publishers(1)
        .max_subscribers(publish::MAX_SUBSCRIBERS)
        .subscriber_max_buffer_size(publish::SUBSCRIBER_BUFFER)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| e.into_ipc(&name))?;
    let ev = accel_event_service(machine);
    let event = node
        .service_builder(&service_name(&ev)?)
        .event()
        .open_or_create()
        .map_err(|e| e.into_ipc(&ev))?;
    Ok((frames, event))
}

/// A service name, checked.
pub fn service_name(s: &str) -> Result<ServiceName, IpcError> {
    s.try_into().map_err(|_| IpcError::Invalid {
        what: format!("service name {s:?}"),
        reason: "not a valid iceoryx2 service name".into(),
    })
}

/// Monotonic clock (CLOCK_MONOTONIC) in nanoseconds: comparable across processes on one
/// host, which is what frame latency is measured with.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// A request-response client kept open for repeated requests (the bridge's poller asks
/// every machine's daemons once a second; opening the service and a client per request
/// would cost more than the request).
pub struct Asker<
    Req: std::fmt::Debug + ZeroCopySend + Copy,
    Resp: std::fmt::Debug + ZeroCopySend + Copy,
> {
    client: iceoryx2::port::client::Client<ipc::Service, Req, (), Resp, ()>,
    what: String,
    // Kept last: the client drops before its service.
    _svc: iceoryx2::service::port_factory::request_response::PortFactory<
        ipc::Service,
        Req,
        (),
        Resp,
        (),
    >,
}

impl<Req, Resp> Asker<Req, Resp>
where
    Req: std::fmt::Debug + ZeroCopySend + Copy,
    Resp: std::fmt::Debug + ZeroCopySend + Copy,
{
    /// Opens the existing service `name` (never creates it) and a client on it.
    pub fn open(node: &Node<ipc::Service>, name: &str) -> Result<Self, IpcError> {
        let svc = node
            .service_builder(&service_name(name)?)
            .request_response::<Req, Resp>()
            .open()
            .map_err(|e| e.into_ipc(name))?;
        let client = svc
            .client_builder()
            .create()
            .map_err(|e| IpcError::failed(format!("client of {name}"), e))?;
        Ok(Self {
            client,
            what: name.to_string(),
            _svc: svc,
        })
    }

    /// Sends one request without waiting: the caller collects the reply with
    /// [`Pending::take`], so that many requests can be out at once (the bridge's poller
    /// asks every machine before waiting on any, and a hung daemon delays only itself).
    /// At most four requests of one client may be pending at a time.
    pub fn send(&self, req: Req) -> Result<Pending<Req, Resp>, IpcError> {
        let pending = self
            .client
            .send_copy(req)
            .map_err(|e| IpcError::failed(format!("sending to {}", self.what), e))?;
        Ok(Pending { pending })
    }
}

/// A request sent by [`Asker::send`] whose reply has not been taken yet; dropping it
/// abandons the request.
pub struct Pending<
    Req: std::fmt::Debug + ZeroCopySend + Copy,
    Resp: std::fmt::Debug + ZeroCopySend + Copy,
> {
    pending: iceoryx2::pending_response::PendingResponse<ipc::Service, Req, (), Resp, ()>,
}

impl<Req, Resp> Pending<Req, Resp>
where
    Req: std::fmt::Debug + ZeroCopySend + Copy,
    Resp: std::fmt::Debug + ZeroCopySend + Copy,
{
    /// The reply if it has come, without waiting.
    pub fn take(&self) -> Result<Option<Resp>, IpcError> {
        Ok(self
            .pending
            .receive()
            .map_err(|e| IpcError::failed("receiving a reply", e))?
            .map(|r| *r.payload()))
    }
}

/// Polls a pending request every 2 ms until its reply or `deadline`.
fn await_reply<Req, Resp>(
    pending: &iceoryx2::pending_response::PendingResponse<ipc::Service, Req, (), Resp, ()>,
    what: &str,
    deadline: std::time::Instant,
) -> Result<Option<Resp>, IpcError>
where
    Req: std::fmt::Debug + ZeroCopySend + Copy,
    Resp: std::fmt::Debug + ZeroCopySend + Copy,
{
    loop {
        if let Some(resp) = pending
            .receive()
            .map_err(|e| IpcError::failed(format!("reply from {what}"), e))?
        {
            return Ok(Some(*resp.payload()));
        }
        if std::time::Instant::now() >= deadline {
            return Ok(None);
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}

/// One request-response round trip on an opened service: a client, the request sent by
/// copy, replies polled every 2 ms until `deadline`. `Ok(None)` means no reply in time
/// (each caller words that for its own service). Shared by the control and the detector
/// requests.
pub fn round_trip<Req, Resp>(
    svc: &iceoryx2::service::port_factory::request_response::PortFactory<
        ipc::Service,
        Req,
        (),
        Resp,
        (),
    >,
    req: Req,
    what: &str,
    deadline: std::time::Instant,
) -> Result<Option<Resp>, IpcError>
where
    Req: std::fmt::Debug + ZeroCopySend + Copy,
    Resp: std::fmt::Debug + ZeroCopySend + Copy,
{
    let client = svc
        .client_builder()
        .create()
        .map_err(|e| IpcError::failed(format!("client of {what}"), e))?;
    let pending = client
        .send_copy(req)
        .map_err(|e| IpcError::failed(format!("sending to {what}"), e))?;
    await_reply(&pending, what, deadline)
}
