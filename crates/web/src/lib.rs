//! The live view (`gearwatch-web`): every machine's state, trend and alarms in the
//! browser, the JSON API behind the page, and Prometheus metrics. It reads this host's
//! detectors over iceoryx2, or a fleet over Zenoh (`--fleet`), into one bounded
//! in-memory store and serves it on loopback unless told otherwise.
//!
//! Files: [`store`] (machines, their views, alarms and the event hub), [`trend`] (a
//! machine's bounded trend in one-second and one-minute buckets), [`local`] (this
//! host's machines over iceoryx2), [`fleet_source`] (a fleet's batch keys and
//! liveliness over Zenoh), [`http`] (the page, the API, the event streams, `/metrics`),
//! [`metrics`] (the Prometheus registry), `assets/` (the page: HTML, JS, CSS, embedded
//! in the binary; no external fonts, scripts or CDNs).

pub mod fleet_source;
pub mod http;
pub mod local;
pub mod metrics;
pub mod store;
pub mod trend;

use gearwatch_config::fleet::FleetConfig;
use gearwatch_fleet::MachineKey;
use gearwatch_fleet::control::RemoteAction;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;
use store::Store;

/// An error of the live view; the message names what was being done.
#[derive(Debug, thiserror::Error)]
pub enum WebError {
    #[error("listening on {0}: {1}")]
    Listen(String, String),
    #[error("{0}: {1}")]
    Io(String, #[source] std::io::Error),
    /// Not allowed (acknowledgement without `--allow-ack`, or from off the host).
    #[error("{0}")]
    Forbidden(String),
    /// The daemon refused (its reply).
    #[error("refused: {0}")]
    Refused(String),
    #[error(transparent)]
    Ipc(#[from] gearwatch_ipc::IpcError),
    #[error(transparent)]
    Fleet(#[from] gearwatch_fleet::FleetError),
}

/// Where the machines come from.
#[derive(Debug, Clone)]
pub enum Source {
    /// This host's detectors over iceoryx2, under `site`/`host` in the ids.
    Local(local::Place),
    /// Every host of a fleet over Zenoh.
    Fleet(Box<FleetConfig>),
    /// Nothing: the caller feeds [`Web::store`] itself (a program embedding the view,
    /// the API's tests).
    Fed,
}

/// Who may acknowledge alarms from the page, and how an acknowledgement is sent.
#[derive(Debug, Clone)]
pub struct Acker {
    pub allow: bool,
    pub source: Source,
}

impl Acker {
    /// `local` or `fleet`.
    pub fn source(&self) -> &'static str {
        match self.source {
            Source::Local(_) => "local",
            Source::Fleet(_) => "fleet",
            Source::Fed => "fed",
        }
    }

    /// Whether a request from `peer` may acknowledge: only with `--allow-ack`; for this
    /// host's machines only from loopback; over a fleet only where its sessions are
    /// TLS with client certificates (the bridges refuse control otherwise).
    pub fn allowed_for(&self, peer: Option<SocketAddr>) -> bool {
        self.why_not(peer).is_none()
    }

    fn why_not(&self, peer: Option<SocketAddr>) -> Option<String> {
        if !self.allow {
            return Some("acknowledging from the page needs gearwatch-web --allow-ack".into());
        }
        if !peer.is_some_and(|p| p.ip().is_loopback()) {
            return Some(format!(
                "acknowledgements are taken from this host only (loopback), not from {}",
                peer.map_or("an unknown peer".into(), |p| p.ip().to_string())
            ));
        }
        if let Source::Fleet(f) = &self.source
            && !f.mutually_authenticated()
        {
            return Some(
                "acknowledging over the fleet needs TLS with client certificates \
                 (fleet.tls.enable_mtls and tls/ endpoints), as the bridges' remote control does"
                    .into(),
            );
        }
        None
    }

    /// Acknowledges machine `k`'s latched alarms.
    pub fn acknowledge(
        &self,
        k: &MachineKey,
        peer: Option<SocketAddr>,
    ) -> Result<serde_json::Value, WebError> {
        if let Some(why) = self.why_not(peer) {
            return Err(WebError::Forbidden(why));
        }
        match &self.source {
            Source::Local(_) => local::acknowledge(&k.machine),
            Source::Fleet(f) => Ok(gearwatch_fleet::control::request(
                f,
                k,
                &RemoteAction::Ack,
                Duration::from_secs(3),
            )?),
            Source::Fed => Err(WebError::Forbidden(
                "this view has no daemons to acknowledge on".into(),
            )),
        }
    }
}

/// A running live view.
pub struct Web {
    pub store: Arc<Store>,
    pub addr: SocketAddr,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Web {
    /// Starts the source and the server on `listen` (`127.0.0.1:0` picks a free port:
    /// see [`Web::addr`]). Everything stops when `stop` is set; [`Web::join`] waits.
    pub fn start(
        listen: &str,
        source: Source,
        allow_ack: bool,
        stop: Arc<AtomicBool>,
    ) -> Result<Self, WebError> {
        let store = Arc::new(Store::new());
        let mut threads = match &source {
            Source::Local(place) => {
                local::spawn(Arc::clone(&store), place.clone(), Arc::clone(&stop))?
            }
            Source::Fleet(f) => vec![fleet_source::spawn(
                Arc::clone(&store),
                f,
                Arc::clone(&stop),
            )?],
            Source::Fed => Vec::new(),
        };
        let acker = Acker {
            allow: allow_ack,
            source,
        };
        let h = http::serve(listen, Arc::clone(&store), acker, stop)?;
        threads.extend(h.threads);
        Ok(Self {
            store,
            addr: h.addr,
            threads,
        })
    }

    /// The page's address.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// Waits for every thread (after the stop flag was set).
    pub fn join(self) {
        for t in self.threads {
            let _ = t.join();
        }
    }
}
