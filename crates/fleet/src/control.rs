//! Remote control through a bridge (`gearctl inject --remote`, `gearctl ack --remote`): one
//! Zenoh query on `gearwatch/<site>/<host>/<machine>/control` carrying a
//! [`RemoteAction`] as JSON ([`request`], the client's side), applied to the local daemons by [`apply`] (the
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

/// One remote control request, as it crosses Zenoh (JSON, `{"action": "inject" | "clear" |
/// "ack", ...}`; mm and degrees, as the CLI): the type both ends use.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, tag = "action", rename_all = "lowercase")]
pub enum RemoteAction {
    /// Sets a whole crack state.
    Inject {
        depth_mm: f64,
        direction_deg: f64,
        position_deg: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        crack_width_mm: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        end_depth_mm: Option<f64>,
    },
    /// Clears the crack.
    Clear,
    /// Acknowledges the detector's latched alarms.
    Ack,
}

impl RemoteAction {
    /// The request that sets crack `c` (SI) remotely.
    pub fn inject(c: &CrackSpec) -> Self {
        RemoteAction::Inject {
            depth_mm: c.depth * 1e3,
            direction_deg: c.direction.to_degrees(),
            position_deg: c.position.to_degrees(),
            crack_width_mm: c.width.map(|w| w * 1e3),
            end_depth_mm: c.end_depth.map(|d| d * 1e3),
        }
    }
}

/// Sends `request` to the bridge watching `key` and returns its reply's JSON. A refusal
/// (read-only bridge, rejected change) is [`FleetError::Refused`] with the bridge's words;
/// no answer at all (host unreachable, machine not watched, or a session the bridge did
/// not accept) is [`FleetError::Unanswered`].
pub fn request(
    f: &FleetConfig,
    key: &MachineKey,
    request: &RemoteAction,
    timeout: Duration,
) -> Result<serde_json::Value, FleetError> {
    let request = serde_json::to_string(request).map_err(|e| FleetError::Zenoh {
        what: format!("the request for {key}"),
        reason: e.to_string(),
    })?;
    let s = session::open(f, Role::Viewer { retry: false })?;
    let replies = s
        .get(key.key("control"))
        .payload(request)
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
    use RemoteAction as Action;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The request as the bridge reads it: absent optional fields omitted, an unknown
    /// action or field refused.
    #[test]
    fn remote_actions_cross_as_the_bridge_reads_them() {
        let c = CrackSpec::uniform(1.28e-3, 45f64.to_radians(), 35f64.to_radians());
        let text = serde_json::to_string(&RemoteAction::inject(&c)).unwrap();
        assert!(
            text.starts_with("{\"action\":\"inject\",\"depth_mm\":1.28"),
            "{text}"
        );
        assert!(!text.contains("crack_width_mm"), "{text}");
        let back: RemoteAction = serde_json::from_str(&text).unwrap();
        assert_eq!(back, RemoteAction::inject(&c));
        assert_eq!(
            serde_json::to_string(&RemoteAction::Ack).unwrap(),
            "{\"action\":\"ack\"}"
        );
        assert!(serde_json::from_str::<RemoteAction>("{\"action\":\"explode\"}").is_err());
        let stray = "{\"action\":\"inject\",\"depth_mm\":1,\"direction_deg\":45,\"position_deg\":35,\"x\":1}";
        assert!(serde_json::from_str::<RemoteAction>(stray).is_err());
    }
}
