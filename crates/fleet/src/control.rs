//! Remote control through a bridge (`gearctl inject --remote`, `gearctl ack --remote`): one
//! Zenoh query on `gearwatch/<site>/<host>/<machine>/control` carrying a JSON request
//! ([`request`], the client's side), applied to the local daemons by [`apply`] (the
//! bridge's side). A bridge applies it only when it runs with `allow_control` over
//! mutually authenticated TLS; otherwise it refuses, and the refusal comes back to the
//! client as an error.

use super::session::{self, Role};
use super::{FleetError, MachineKey};
use gearwatch_config::fleet::FleetConfig;
use gearwatch_ipc::control::{ControlRequest, kind as control_kind};
use gearwatch_ipc::control_port;
use gearwatch_ipc::detector::{self, DetectorRequest, kind as detector_kind};
use gearwatch_ipc::error_chain;
use gearwatch_model::gear::CrackSpec;
use iceoryx2::prelude::{Node, ipc};
use std::time::Duration;
use zenoh::Wait;
use zenoh::query::QueryTarget;

/// The request that sets a whole crack state (mm and degrees on the wire, as the CLI).
pub fn inject_request(c: &CrackSpec) -> serde_json::Value {
    serde_json::json!({
        "action": "inject",
        "depth_mm": c.depth * 1e3,
        "direction_deg": c.direction.to_degrees(),
        "position_deg": c.position.to_degrees(),
        "crack_width_mm": c.width.map(|w| w * 1e3),
        "end_depth_mm": c.end_depth.map(|d| d * 1e3),
    })
}

/// Sends `request` to the bridge watching `key` and returns its reply's JSON. A refusal
/// (read-only bridge, rejected change) is [`FleetError::Refused`] with the bridge's words;
/// no answer at all (host unreachable, machine not watched, or a session the bridge did
/// not accept) is [`FleetError::Unanswered`].
pub fn request(
    f: &FleetConfig,
    key: &MachineKey,
    request: &serde_json::Value,
    timeout: Duration,
) -> Result<serde_json::Value, FleetError> {
    let s = session::open(f, Role::Viewer { retry: false })?;
    let replies = s
        .get(key.key("control"))
        .payload(request.to_string())
        .target(QueryTarget::All)
        .timeout(timeout)
        .wait()
        .map_err(|e| FleetError::zenoh(format!("querying {}", key.key("control")), e))?;
    match replies.recv() {
        Ok(reply) => match reply.result() {
            Ok(sample) => {
                let text = sample.payload().try_to_string().unwrap_or_default();
                serde_json::from_str(&text).map_err(|e| FleetError::Zenoh {
                    what: format!("the reply of {key}"),
                    reason: format!("not JSON ({e}): {text}"),
                })
            }
            Err(err) => Err(FleetError::Refused(
                err.payload()
                    .try_to_string()
                    .map(|s| s.to_string())
                    .unwrap_or_else(|_| "(a refusal that is not text)".into()),
            )),
        },
        Err(_) => Err(FleetError::Unanswered {
            key: key.to_string(),
            seconds: timeout.as_secs_f64(),
        }),
    }
}

/// The bridge's side: one remote control request (JSON: `{"action": "inject", "depth_mm": ..,
/// "direction_deg": .., "position_deg": .., "crack_width_mm"?: .., "end_depth_mm"?: ..}`,
/// `{"action": "clear"}` or `{"action": "ack"}`) applied to the local daemons; the reply's
/// JSON, or why not.
pub fn apply(
    node: &Node<ipc::Service>,
    machine: &str,
    body: &str,
) -> Result<serde_json::Value, String> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields, tag = "action", rename_all = "lowercase")]
    enum Action {
        Inject {
            depth_mm: f64,
            direction_deg: f64,
            position_deg: f64,
            crack_width_mm: Option<f64>,
            end_depth_mm: Option<f64>,
        },
        Clear,
        Ack,
    }
    let a: Action = serde_json::from_str(body).map_err(|e| format!("request {body:?}: {e}"))?;
    let timeout = Duration::from_secs(5);
    let req = match a {
        Action::Ack => {
            let req = DetectorRequest {
                kind: detector_kind::ACK,
                reserved: 0,
            };
            let m = detector::request(node, machine, req, timeout).map_err(|e| error_chain(&e))?;
            return serde_json::from_str(m.text()).map_err(|e| e.to_string());
        }
        Action::Clear => ControlRequest {
            kind: control_kind::CLEAR_CRACK,
            ..Default::default()
        },
        Action::Inject {
            depth_mm,
            direction_deg,
            position_deg,
            crack_width_mm,
            end_depth_mm,
        } => ControlRequest::set_crack(&CrackSpec {
            depth: depth_mm * 1e-3,
            direction: direction_deg.to_radians(),
            position: position_deg.to_radians(),
            width: crack_width_mm.map(|w| w * 1e-3),
            end_depth: end_depth_mm.map(|d| d * 1e-3),
        }),
    };
    let r = control_port::request(node, machine, req, timeout).map_err(|e| error_chain(&e))?;
    if r.ok == 0 {
        return Err(format!("rejected by the simulator: {}", r.error_text()));
    }
    Ok(r.to_json(machine))
}
