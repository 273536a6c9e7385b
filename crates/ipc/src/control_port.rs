//! Opening the control service from either side: the simulator's server, and one
//! request-reply round trip for `gearctl`.

use super::control::{ControlReply, ControlRequest, control_service};
use super::errors::{OpenError, OpenKind};
use super::{IpcError, service_name};
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::server::ServerCreateError;
use std::time::{Duration, Instant};

/// The simulator's control server.
pub fn server(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<Server<ipc::Service, ControlRequest, (), ControlReply, ()>, IpcError> {
    let name = control_service(machine);
    let svc = node
        .service_builder(&service_name(&name)?)
        .request_response::<ControlRequest, ControlReply>()
        .max_servers(1)
        .max_clients(16)
        .open_or_create()
        .map_err(|e| e.into_ipc(&name))?;
    svc.server_builder().create().map_err(|e| match e {
        ServerCreateError::ExceedsMaxSupportedServers => IpcError::Occupied {
            who: "simulator",
            role: "serves",
            service: name.clone(),
        },
        e => IpcError::failed(format!("serving {name}"), e),
    })
}

/// Why a request got no reply.
#[derive(Debug, thiserror::Error)]
pub enum RequestError {
    /// No simulator serves this machine.
    #[error(
        "no simulator serves machine {0:?} (is gearwatch-sim running with this --machine and prefix?)"
    )]
    NoSimulator(String),
    /// It did not answer in time.
    #[error("the simulator of machine {machine:?} did not answer within {seconds} s")]
    Timeout { machine: String, seconds: f64 },
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

/// Sends one request and waits for its reply (and, within `timeout`, for the service to
/// appear).
pub fn request(
    node: &Node<ipc::Service>,
    machine: &str,
    req: ControlRequest,
    timeout: Duration,
) -> Result<ControlReply, RequestError> {
    let name = control_service(machine);
    let sname = service_name(&name)?;
    let t0 = Instant::now();
    // A simulator that was just started may not serve yet: retry until the timeout. Any
    // other failure (a service of another gearwatch version, permissions) is reported
    // as it is, not as "no simulator".
    let svc = loop {
        match node
            .service_builder(&sname)
            .request_response::<ControlRequest, ControlReply>()
            .open()
        {
            Ok(s) => break s,
            Err(e) if e.kind() == OpenKind::Missing => {
                if t0.elapsed() >= timeout {
                    return Err(RequestError::NoSimulator(machine.to_string()));
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => return Err(e.into_ipc(&name).into()),
        }
    };
    match super::round_trip(&svc, req, &name, t0 + timeout)? {
        Some(reply) => Ok(reply),
        None => Err(RequestError::Timeout {
            machine: machine.to_string(),
            seconds: timeout.as_secs_f64(),
        }),
    }
}
