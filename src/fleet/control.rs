//! Remote control through a bridge (`gearctl inject --remote`, `gearctl ack --remote`): one
//! Zenoh query on `gearwatch/<site>/<host>/<machine>/control` carrying a JSON request. A
//! bridge answers only when it runs with `allow_control` over mutually authenticated
//! TLS; otherwise it refuses, and the refusal comes back here as an error.

use super::session::{self, Role};
use super::{FleetError, MachineKey};
use crate::config::fleet::FleetConfig;
use crate::gear::CrackSpec;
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
