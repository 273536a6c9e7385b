//! Beyond one host: a fleet of gearboxes over Zenoh. Frames stay on iceoryx2 inside a
//! host; what crosses hosts goes through Zenoh, under one key space:
//!
//! ```text
//! gearwatch/<site>/<host>/<machine>/alarm    every state change (the alarm log's JSON)
//! gearwatch/<site>/<host>/<machine>/trend    one record per judged revolution
//! gearwatch/<site>/<host>/<machine>/state    the detector's state, on change and every 5 s
//! gearwatch/<site>/<host>/<machine>/status   queryable: the detector's and simulator's status
//! gearwatch/<site>/<host>/<machine>/control  queryable: crack changes, acknowledgements
//! gearwatch/<site>/<host>/<machine>/frames   acceleration frames (only with --forward-frames)
//! gearwatch/<site>/<host>/<machine>          liveliness token while the bridge watches it
//! gearwatch/<site>/<host>/trend-batch        the host's records of each kind, up to 200
//! gearwatch/<site>/<host>/alarm-batch          per message (what a view of a whole
//! gearwatch/<site>/<host>/state-batch          fleet reads: see `daemon::bridge`)
//! ```
//!
//! Every published record keeps the detector's JSON shape and gains `site`, `host`,
//! `bridge_id` (one per bridge start) and `bridge_seq` (+1 per record, per machine and
//! kind), so a receiver tells a loss from a quiet machine.
//!
//! Files: `session.rs` (the gearwatch `[fleet]` settings onto a Zenoh session: endpoints,
//! scouting off, TLS), `records.rs` (the JSON records and the fleet view's entry),
//! `watched.rs` (one machine a bridge watches; the bridge daemon itself is
//! `daemon::bridge`), `view.rs` (what `gearctl fleet` reads), `control.rs` (remote
//! control requests), `frames.rs` (frames over Zenoh: the wire encoding, the bridge's
//! forwarder and the remote detector's frame source), `load.rs` (the scale test's load
//! generator and measuring subscriber).

pub mod control;
pub mod frames;
pub mod load;
pub mod records;
pub mod session;
pub mod view;
pub mod watched;

use gearwatch_config::fleet::key_chunk_ok;

/// First level of every gearwatch key.
pub const ROOT: &str = "gearwatch";

/// An error of the fleet layer; the message names what was being done.
#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    /// A setting (config key or flag) is wrong.
    #[error("{key}: {reason}")]
    Setting { key: String, reason: String },
    /// Zenoh refused an operation.
    #[error("{what}: {reason}")]
    Zenoh { what: String, reason: String },
    /// A bridge answered with a refusal (its words).
    #[error("{0}")]
    Refused(String),
    /// Nobody answered a query in time.
    #[error(
        "no bridge answered for {key} within {seconds} s (host unreachable, machine not \
         watched there, or the session was not accepted: check the endpoint and certificates)"
    )]
    Unanswered { key: String, seconds: f64 },
    #[error(transparent)]
    Ipc(#[from] gearwatch_ipc::IpcError),
    #[error(transparent)]
    Config(#[from] gearwatch_config::ConfigError),
}

impl FleetError {
    /// Wraps a Zenoh error (a boxed `dyn Error`) with what was being done.
    pub fn zenoh(what: impl Into<String>, e: impl std::fmt::Display) -> Self {
        Self::Zenoh {
            what: what.into(),
            reason: e.to_string(),
        }
    }
}

/// One machine's place in the fleet: `site/host/machine`.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct MachineKey {
    pub site: String,
    pub host: String,
    pub machine: String,
}

impl MachineKey {
    /// `gearwatch/<site>/<host>/<machine>`: the liveliness token, and the prefix of the
    /// machine's keys.
    pub fn base(&self) -> String {
        format!("{ROOT}/{}/{}/{}", self.site, self.host, self.machine)
    }

    /// One of the machine's keys (`alarm`, `trend`, `state`, `status`, `control`, `frames`).
    pub fn key(&self, leaf: &str) -> String {
        format!("{}/{leaf}", self.base())
    }

    /// Parses `SITE/HOST/MACHINE` (the command-line form).
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.split('/').collect::<Vec<_>>().as_slice() {
            [site, host, machine] if [site, host, machine].iter().all(|c| key_chunk_ok(c)) => {
                Ok(Self {
                    site: site.to_string(),
                    host: host.to_string(),
                    machine: machine.to_string(),
                })
            }
            _ => Err(format!(
                "{s:?}: expected SITE/HOST/MACHINE, each of letters, digits, '-', '_' or '.'"
            )),
        }
    }

    /// The machine of a key `gearwatch/<site>/<host>/<machine>[/<leaf>]`, and the leaf
    /// (empty for the token itself). `None` for any other key.
    pub fn from_key(key: &str) -> Option<(Self, String)> {
        let mut it = key.splitn(5, '/');
        if it.next()? != ROOT {
            return None;
        }
        let (site, host, machine) = (it.next()?, it.next()?, it.next()?);
        let leaf = it.next().unwrap_or("").to_string();
        Some((
            Self {
                site: site.into(),
                host: host.into(),
                machine: machine.into(),
            },
            leaf,
        ))
    }
}

impl std::fmt::Display for MachineKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}/{}", self.site, self.host, self.machine)
    }
}

/// This host's name for keys: the configured one, else the hostname reduced to the
/// characters a key level allows.
pub fn host_name(configured: &str) -> String {
    if !configured.is_empty() {
        return configured.to_string();
    }
    let raw = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .unwrap_or_default()
        .trim()
        .to_string();
    let clean: String = raw
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .take(64)
        .collect();
    if clean.is_empty() {
        "localhost".into()
    } else {
        clean
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn machine_keys_parse_and_round_trip() {
        let k = MachineKey::parse("plant/host-a/gb1").unwrap();
        assert_eq!(k.key("alarm"), "gearwatch/plant/host-a/gb1/alarm");
        assert_eq!(
            MachineKey::from_key("gearwatch/plant/host-a/gb1/alarm"),
            Some((k.clone(), "alarm".into()))
        );
        assert_eq!(MachineKey::from_key(&k.base()), Some((k, String::new())));
        assert!(MachineKey::parse("a/b").is_err());
        assert!(MachineKey::parse("a/*/c").is_err());
        assert!(MachineKey::from_key("other/a/b/c").is_none());
        assert!(key_chunk_ok(&host_name("")));
    }
}
