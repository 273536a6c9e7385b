//! `[fleet]`: how this host joins the fleet over Zenoh (the bridge, `gearctl fleet`, and a
//! detector reading frames from another host). Optional: a file without the section gets
//! the defaults, which reach nothing (no endpoint, no scouting). Checked here so that a
//! bad endpoint or a missing certificate is named by its key before any session opens.

use serde::Deserialize;

/// Zenoh's session mode.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum FleetMode {
    /// Connects to and accepts other peers directly (the bridge's default).
    #[default]
    Peer,
    /// Connects to one router or peer only.
    Client,
    /// Routes for others (a site's hub).
    Router,
}

impl FleetMode {
    pub fn as_str(self) -> &'static str {
        match self {
            FleetMode::Peer => "peer",
            FleetMode::Client => "client",
            FleetMode::Router => "router",
        }
    }
}

/// `[fleet.tls]`: Zenoh's TLS transport. Paths to PEM files; empty means not set.
#[derive(Debug, Clone, Default, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields, default)]
pub struct FleetTls {
    /// The certificate authority that signs every host's and client's certificate.
    pub root_ca_certificate: String,
    /// This host's certificate and key when it listens on `tls/` endpoints.
    pub listen_certificate: String,
    pub listen_private_key: String,
    /// This host's certificate and key when it connects to `tls/` endpoints.
    pub connect_certificate: String,
    pub connect_private_key: String,
    /// Require a client certificate signed by the CA (mutual authentication).
    pub enable_mtls: bool,
    /// Check that the listener's certificate names the host connected to.
    pub verify_name_on_connect: bool,
}

impl FleetTls {
    /// The file settings by key (empty: not set), in the order Zenoh takes them.
    pub fn files(&self) -> [(&'static str, &str); 5] {
        [
            ("root_ca_certificate", &self.root_ca_certificate),
            ("listen_certificate", &self.listen_certificate),
            ("listen_private_key", &self.listen_private_key),
            ("connect_certificate", &self.connect_certificate),
            ("connect_private_key", &self.connect_private_key),
        ]
    }
}

/// `[fleet]`.
#[derive(Debug, Clone, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields, default)]
pub struct FleetConfig {
    /// The site this host belongs to (first level of every key).
    pub site: String,
    /// This host's name in keys; empty: the machine's hostname.
    pub host: String,
    pub mode: FleetMode,
    /// Endpoints to listen on, `tcp/ADDR:PORT` or `tls/ADDR:PORT`.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Zenoh's multicast scouting (off: nothing leaves this host unless configured).
    pub multicast_scouting: bool,
    /// Zenoh's gossip scouting.
    pub gossip_scouting: bool,
    /// Let remote clients inject crack changes and acknowledge alarms (needs TLS with
    /// client certificates on every listen endpoint).
    pub allow_control: bool,
    /// Machines whose acceleration frames the bridge also publishes (remote detectors).
    pub forward_frames: Vec<String>,
    pub tls: FleetTls,
}

impl Default for FleetConfig {
    fn default() -> Self {
        Self {
            site: "site".into(),
            host: String::new(),
            mode: FleetMode::Peer,
            listen: Vec::new(),
            connect: Vec::new(),
            multicast_scouting: false,
            gossip_scouting: false,
            allow_control: false,
            forward_frames: Vec::new(),
            tls: FleetTls {
                verify_name_on_connect: true,
                ..FleetTls::default()
            },
        }
    }
}

/// A name usable as one level of a Zenoh key: letters, digits, `-`, `_`, `.`.
pub fn key_chunk_ok(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 64
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

/// Checks one endpoint: `tcp/` or `tls/`, then `HOST:PORT` with a numeric port.
pub fn check_endpoint(e: &str) -> Result<(), String> {
    let Some((proto, addr)) = e.split_once('/') else {
        return Err(format!(
            "{e:?}: expected PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447"
        ));
    };
    if !matches!(proto, "tcp" | "tls") {
        return Err(format!(
            "{e:?}: protocol {proto:?} not built in (tcp and tls are)"
        ));
    }
    let addr = addr.split(['#', '?']).next().unwrap_or("");
    let Some((host, port)) = addr.rsplit_once(':') else {
        return Err(format!("{e:?}: no port (HOST:PORT)"));
    };
    if host.is_empty() {
        return Err(format!("{e:?}: no host before the port"));
    }
    port.parse::<u16>()
        .map(|_| ())
        .map_err(|_| format!("{e:?}: port {port:?} is not a number from 0 to 65535"))
}

impl FleetConfig {
    /// Value checks: (dotted key, reason) of the first problem.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if !key_chunk_ok(&self.site) {
            return Err((
                "fleet.site".into(),
                format!(
                    "{:?}: 1-64 letters, digits, '-', '_' or '.' (one level of a key)",
                    self.site
                ),
            ));
        }
        if !self.host.is_empty() && !key_chunk_ok(&self.host) {
            return Err((
                "fleet.host".into(),
                format!(
                    "{:?}: 1-64 letters, digits, '-', '_' or '.', or empty for the hostname",
                    self.host
                ),
            ));
        }
        for (key, list) in [
            ("fleet.listen", &self.listen),
            ("fleet.connect", &self.connect),
        ] {
            for e in list {
                check_endpoint(e).map_err(|r| (key.to_string(), r))?;
            }
        }
        for m in &self.forward_frames {
            if !key_chunk_ok(m) {
                return Err((
                    "fleet.forward_frames".into(),
                    format!("{m:?}: not a machine name"),
                ));
            }
        }
        let t = &self.tls;
        let uses_tls = self
            .listen
            .iter()
            .chain(&self.connect)
            .any(|e| e.starts_with("tls/"));
        if uses_tls && t.root_ca_certificate.is_empty() {
            return Err((
                "fleet.tls.root_ca_certificate".into(),
                "a tls/ endpoint needs the certificate authority's PEM file".into(),
            ));
        }
        let pair = |cert: &str, key: &str, which: &str| -> Result<(), (String, String)> {
            if cert.is_empty() != key.is_empty() {
                return Err((
                    format!("fleet.tls.{which}_certificate"),
                    format!("{which}_certificate and {which}_private_key go together"),
                ));
            }
            Ok(())
        };
        pair(&t.listen_certificate, &t.listen_private_key, "listen")?;
        pair(&t.connect_certificate, &t.connect_private_key, "connect")?;
        if self.listen.iter().any(|e| e.starts_with("tls/")) && t.listen_certificate.is_empty() {
            return Err((
                "fleet.tls.listen_certificate".into(),
                "listening on a tls/ endpoint needs this host's certificate and key".into(),
            ));
        }
        Ok(())
    }

    /// The TLS files named exist (checked when a session opens, not when the config
    /// loads: a simulator sharing the file needs no certificate).
    pub fn check_files(&self) -> Result<(), (String, String)> {
        for (key, path) in self.tls.files() {
            if !path.is_empty() && !std::path::Path::new(path).is_file() {
                return Err((
                    format!("fleet.tls.{key}"),
                    format!("{path:?}: no such file"),
                ));
            }
        }
        Ok(())
    }

    /// Whether this configuration is mutually authenticated on every way in: at least
    /// one listen endpoint, all of them `tls/`, with client certificates required.
    /// Remote control is allowed only then.
    pub fn mutually_authenticated(&self) -> bool {
        !self.listen.is_empty()
            && self.listen.iter().all(|e| e.starts_with("tls/"))
            && self.connect.iter().all(|e| e.starts_with("tls/"))
            && self.tls.enable_mtls
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked_by_protocol_host_and_port() {
        assert!(check_endpoint("tcp/127.0.0.1:7447").is_ok());
        assert!(check_endpoint("tls/localhost:7447").is_ok());
        assert!(check_endpoint("tcp/[::1]:7447").is_ok());
        for bad in [
            "127.0.0.1:7447",
            "udp/127.0.0.1:1",
            "tcp/127.0.0.1",
            "tcp/:1",
            "tcp/h:x",
        ] {
            assert!(check_endpoint(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn tls_needs_its_files_and_a_bad_name_is_named() {
        let c = FleetConfig {
            listen: vec!["tls/127.0.0.1:7447".into()],
            ..FleetConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().0, "fleet.tls.root_ca_certificate");
        let c = FleetConfig {
            site: "a/b".into(),
            ..FleetConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().0, "fleet.site");
        assert!(FleetConfig::default().validate().is_ok());
        assert!(!FleetConfig::default().mutually_authenticated());
    }
}
