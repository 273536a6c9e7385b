//! A fleet over Zenoh: the hosts' batch keys (`gearwatch/*/*/{trend,alarm,state}-batch`,
//! each message up to 200 records of one kind, as the bridges publish them) and the
//! machines' liveliness tokens, into the [`Store`]. Records are parsed on one thread
//! (Zenoh's callbacks only queue them), so a burst from a large host does not block
//! Zenoh's own threads.

use crate::WebError;
use crate::store::Store;
use gearwatch_config::fleet::FleetConfig;
use gearwatch_fleet::records::{StateRecord, TrendJson};
use gearwatch_fleet::session::{self, Role};
use gearwatch_fleet::{MachineKey, ROOT};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;
use zenoh::Wait;
use zenoh::sample::SampleKind;

/// What the callbacks queue.
enum Incoming {
    /// A liveliness token came (true) or went.
    Live(String, bool),
    /// A batch message of one kind (`trend`, `alarm`, `state`).
    Batch(&'static str, String),
}

/// Opens the session and subscriptions and starts the parsing thread; both live until
/// `stop` is set.
pub fn spawn(
    store: Arc<Store>,
    fleet: &FleetConfig,
    stop: Arc<AtomicBool>,
) -> Result<JoinHandle<()>, WebError> {
    let s = session::open(fleet, Role::Viewer { retry: true })?;
    let (tx, rx) = mpsc::channel::<Incoming>();
    let mut subs: Vec<Box<dyn std::any::Any + Send>> = Vec::new();
    for (leaf, kind) in [
        ("trend-batch", "trend"),
        ("alarm-batch", "alarm"),
        ("state-batch", "state"),
    ] {
        let tx = tx.clone();
        let sub = s
            .declare_subscriber(format!("{ROOT}/*/*/{leaf}"))
            .callback(move |x| {
                if let Ok(text) = x.payload().try_to_string() {
                    let _ = tx.send(Incoming::Batch(kind, text.into_owned()));
                }
            })
            .wait()
            .map_err(|e| gearwatch_fleet::FleetError::zenoh(format!("subscribing to {leaf}"), e))?;
        subs.push(Box::new(sub));
    }
    let live = s
        .liveliness()
        .declare_subscriber(format!("{ROOT}/*/*/*"))
        .history(true)
        .callback(move |x| {
            let up = x.kind() == SampleKind::Put;
            let _ = tx.send(Incoming::Live(x.key_expr().as_str().to_string(), up));
        })
        .wait()
        .map_err(|e| gearwatch_fleet::FleetError::zenoh("subscribing to liveliness", e))?;
    subs.push(Box::new(live));
    std::thread::Builder::new()
        .name("web-fleet".into())
        .spawn(move || {
            // The session and subscribers live as long as this thread.
            let _keep = (s, subs);
            while !stop.load(Ordering::Relaxed) {
                match rx.recv_timeout(Duration::from_millis(100)) {
                    Ok(Incoming::Live(key, up)) => {
                        if let Some((k, leaf)) = MachineKey::from_key(&key)
                            && leaf.is_empty()
                        {
                            store.reachable(&k, up);
                        }
                    }
                    Ok(Incoming::Batch(kind, text)) => batch(&store, kind, &text),
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                    Err(mpsc::RecvTimeoutError::Disconnected) => break,
                }
            }
        })
        .map_err(|e| WebError::Io("starting the fleet thread".into(), e))
}

/// One batch message: `{"records": [...]}`, each record stamped with its site, host and
/// machine. Records that do not parse are skipped (another version's bridge).
pub fn batch(store: &Store, kind: &str, text: &str) {
    let Ok(mut v) = serde_json::from_str::<serde_json::Value>(text) else {
        tracing::debug!("a {kind} batch that is not JSON skipped");
        return;
    };
    let Some(serde_json::Value::Array(records)) = v.get_mut("records").map(|r| r.take()) else {
        return;
    };
    for r in records {
        let part = |f: &str| {
            r.get(f)
                .and_then(|x| x.as_str())
                .unwrap_or_default()
                .to_string()
        };
        let k = MachineKey {
            site: part("site"),
            host: part("host"),
            machine: part("machine"),
        };
        if k.machine.is_empty() {
            continue;
        }
        match kind {
            "trend" => {
                if let Ok(t) = serde_json::from_value::<TrendJson>(r) {
                    store.trend(&k, &t);
                }
            }
            "state" => {
                if let Ok(s) = serde_json::from_value::<StateRecord>(r) {
                    store.state(&k, &s, true);
                }
            }
            _ => store.alarm(&k, r),
        }
    }
}
