//! The `[fleet]` settings onto a Zenoh session. Everything that could reach beyond the
//! endpoints given is off unless the config turns it on: multicast and gossip scouting,
//! Zenoh's default listener on every interface (a viewer listens nowhere), the admin
//! space. TLS files go to Zenoh's TLS transport; they are checked to exist first so that
//! a missing file is named by its key.

use super::FleetError;
use gearwatch_config::fleet::FleetConfig;
use zenoh::Wait;

/// What the session is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A bridge: listens on the configured endpoints, connects to the configured ones
    /// and keeps retrying those that are down.
    Bridge,
    /// A viewer (`gearctl fleet`, a remote detector): listens nowhere; connects to every
    /// endpoint. `retry`: keep trying the endpoints that are down (following); without
    /// it, each is tried once and those that are down are skipped (a snapshot).
    Viewer { retry: bool },
}

/// The Zenoh configuration for `f` in `role`.
pub fn zenoh_config(f: &FleetConfig, role: Role) -> Result<zenoh::Config, FleetError> {
    f.validate()
        .and_then(|()| f.check_files())
        .map_err(|(key, reason)| FleetError::Setting { key, reason })?;
    let mut c = zenoh::Config::default();
    let json = |v: &serde_json::Value| v.to_string();
    let listen: &[String] = match role {
        Role::Bridge => &f.listen,
        Role::Viewer { .. } => &[],
    };
    let retry = match role {
        Role::Bridge | Role::Viewer { retry: true } => -1,
        Role::Viewer { retry: false } => 0,
    };
    let mut set = |key: &str, value: String| {
        c.insert_json5(key, &value)
            .map_err(|e| FleetError::zenoh(format!("zenoh setting {key} = {value}"), e))
    };
    set("mode", json(&f.mode.as_str().into()))?;
    set("listen/endpoints", json(&serde_json::json!(listen)))?;
    set("connect/endpoints", json(&serde_json::json!(f.connect)))?;
    // One host down must not stop the others from being reached.
    set("connect/exit_on_failure", "false".into())?;
    set("connect/timeout_ms", retry.to_string())?;
    set(
        "scouting/multicast/enabled",
        f.multicast_scouting.to_string(),
    )?;
    set("scouting/gossip/enabled", f.gossip_scouting.to_string())?;
    set("adminspace/enabled", "false".into())?;
    let t = &f.tls;
    for (key, path) in t.files() {
        if !path.is_empty() {
            set(&format!("transport/link/tls/{key}"), json(&path.into()))?;
        }
    }
    set("transport/link/tls/enable_mtls", t.enable_mtls.to_string())?;
    set(
        "transport/link/tls/verify_name_on_connect",
        t.verify_name_on_connect.to_string(),
    )?;
    Ok(c)
}

/// Opens a session for `f` in `role`.
pub fn open(f: &FleetConfig, role: Role) -> Result<zenoh::Session, FleetError> {
    let c = zenoh_config(f, role)?;
    zenoh::open(c).wait().map_err(|e| {
        FleetError::zenoh(
            format!(
                "opening the Zenoh session (listen {:?}, connect {:?})",
                if role == Role::Bridge {
                    &f.listen[..]
                } else {
                    &[]
                },
                f.connect
            ),
            e,
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_viewer_listens_nowhere_and_scouting_is_off() {
        let f = FleetConfig {
            listen: vec!["tcp/127.0.0.1:7447".into()],
            connect: vec!["tcp/127.0.0.1:7448".into()],
            ..FleetConfig::default()
        };
        let c = zenoh_config(&f, Role::Viewer { retry: false }).unwrap();
        assert_eq!(c.get_json("listen/endpoints").unwrap(), "[]");
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(c.get_json("scouting/gossip/enabled").unwrap(), "false");
        let c = zenoh_config(&f, Role::Bridge).unwrap();
        assert!(
            c.get_json("listen/endpoints")
                .unwrap()
                .contains("127.0.0.1:7447")
        );
        let bad = FleetConfig {
            connect: vec!["udp/1.2.3.4:5".into()],
            ..FleetConfig::default()
        };
        let e = zenoh_config(&bad, Role::Bridge).unwrap_err().to_string();
        assert!(e.starts_with("fleet.connect"), "{e}");
    }
}
