//! Whether a daemon's iceoryx2 services still exist, and clearing what is left of one
//! that was removed underneath it.
//!
//! Deleting a prefix's files in /dev/shm (systemd's `RemoveIPC=yes` when the user's last
//! session ends, or a cleanup script) leaves running processes connected: their mappings
//! outlive the unlinked files, so frames still flow between a simulator and a detector
//! that were already connected. But nobody else can open the services any more: the
//! static service description in iceoryx2's root directory (/tmp/iceoryx2) survives
//! without its dynamic part, and an open waits for the creation timeout and fails
//! (`HangsInCreation`). `gearctl status` and `inject` then answer "no simulator".
//!
//! A daemon therefore calls [`ServiceWatch::keep`] every few seconds. While no service
//! file of the process's prefix was removed since the last full check
//! ([`super::removals`]), nothing can have been lost and the call returns at once;
//! otherwise (and every [`FULL_EVERY`] check intervals in any case) it asks iceoryx2
//! for each of the daemon's services. A service counts as lost when it is gone, when
//! its dynamic part is gone, or when the daemon's node is no longer attached to it: the
//! service was recreated by another process. The daemon then drops its ports, clears a
//! stale description with [`clear_stale`], and opens its services again. Recreating in
//! place, rather than exiting for a supervisor to restart, keeps the detector's baseline
//! and alarm state and the simulator's machine state (docs/operations.md).

use super::{IpcError, service_name};
use iceoryx2::prelude::*;
use std::collections::BTreeSet;
use std::time::{Duration, Instant};

/// How often a daemon checks its services.
pub const CHECK_EVERY: Duration = Duration::from_secs(2);

/// How much longer each machine's check interval grows per machine its process
/// watches. A check asks iceoryx2 for each of a machine's services (their node lists and
/// static descriptions, read from files: about 0.25 ms a service on an AMD EPYC Zen 5),
/// so a detector of 400 machines checking each every 2 s spent a quarter of its core
/// there; at 25 ms per machine the process does at most 40 machines' checks a second.
pub const CHECK_PER_MACHINE: Duration = Duration::from_millis(25);

/// The check interval of each machine's loop in a process watching `machines` of them:
/// [`CHECK_EVERY`], or [`CHECK_PER_MACHINE`] per machine when that is longer (400
/// machines: 10 s). A service removed underneath is then noticed that much later.
pub fn check_every(machines: usize) -> Duration {
    CHECK_EVERY.max(CHECK_PER_MACHINE * machines.min(u32::MAX as usize) as u32)
}

/// The first point of the grid `due + k × every` (k ≥ 1) after `now`.
fn next_on_grid(due: Instant, every: Duration, now: Instant) -> Instant {
    let every_ns = every.as_nanos().max(1);
    let k = now.saturating_duration_since(due).as_nanos() / every_ns + 1;
    due + Duration::from_nanos((k * every_ns).min(u64::MAX as u128) as u64)
}

/// One service a daemon owns or reads.
#[derive(Debug, Clone)]
pub struct Watched {
    pub name: String,
    pub pattern: MessagingPattern,
}

impl Watched {
    pub fn new(name: impl Into<String>, pattern: MessagingPattern) -> Self {
        Self {
            name: name.into(),
            pattern,
        }
    }
}

/// What iceoryx2 knows of one service, seen from one node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Presence {
    /// The service exists and the node is attached to it.
    Attached,
    /// The service exists but the node is not attached (it was recreated by another
    /// process after this node's copy was removed).
    Detached,
    /// Only the static description is left; its dynamic part was removed.
    Stale,
    /// No trace of the service.
    Gone,
}

/// The presence of `svc` for the node with id `node` (`None`: no node, so never
/// attached).
pub fn presence(
    cfg: &Config,
    svc: &Watched,
    node: Option<&iceoryx2::identifiers::UniqueNodeId>,
) -> Result<Presence, IpcError> {
    let name = service_name(&svc.name)?;
    let details = ipc::Service::details(&name, cfg, svc.pattern)
        .map_err(|e| IpcError::failed(format!("looking up {}", svc.name), e))?;
    Ok(match details {
        None => Presence::Gone,
        Some(d) => match d.dynamic_details {
            None => Presence::Stale,
            Some(dd) => {
                let attached = node.is_some_and(|id| dd.nodes.iter().any(|n| n.node_id() == id));
                if attached {
                    Presence::Attached
                } else {
                    Presence::Detached
                }
            }
        },
    })
}

/// Removes the static description of `svc` when its dynamic part is gone, so that the
/// service can be created again. Returns whether a file was removed. Looks again just
/// before removing, so a service that was recreated meanwhile is left alone.
pub fn clear_stale(cfg: &Config, svc: &Watched) -> Result<bool, IpcError> {
    let name = service_name(&svc.name)?;
    let Some(d) = ipc::Service::details(&name, cfg, svc.pattern)
        .map_err(|e| IpcError::failed(format!("looking up {}", svc.name), e))?
    else {
        return Ok(false);
    };
    if d.dynamic_details.is_some() {
        return Ok(false);
    }
    let g = &cfg.global;
    let file = format!(
        "{}/{}{}{}",
        text(g.service_dir().as_bytes()),
        text(g.prefix.as_bytes()),
        d.static_details.service_hash(),
        text(g.service.static_config_storage_suffix.as_bytes()),
    );
    match std::fs::remove_file(&file) {
        Ok(()) => {
            tracing::warn!(service = %svc.name, "removed the stale service description {file}");
            Ok(true)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(IpcError::failed(
            format!("removing the stale description of {} ({file})", svc.name),
            e,
        )),
    }
}

fn text(b: &[u8]) -> std::borrow::Cow<'_, str> {
    String::from_utf8_lossy(b)
}

/// A daemon's periodic check of its services.
#[derive(Debug)]
pub struct ServiceWatch {
    services: Vec<Watched>,
    every: Duration,
    next: Instant,
    /// Services seen stale at the previous check: a description without its dynamic
    /// part for a whole check interval is not a creation in progress (that takes at
    /// most iceoryx2's creation timeout, 1 s), so it is cleared at the next check.
    stale: BTreeSet<String>,
    /// The process's removal counter ([`super::removals`]) when the last full check
    /// found every service attached (`None`: no such check yet, or not watched).
    removals_seen: Option<u64>,
    /// When a full check is due even though no removal was seen.
    full_due: Instant,
}

/// Grid points between two full checks while no service file of the process's prefix
/// was removed (with 2 s grid points, one a minute; at 400 machines' 10 s, one every
/// 5 min): a fallback only, the removals are what a lost service shows.
pub const FULL_EVERY: u32 = 30;

impl ServiceWatch {
    pub fn new(services: Vec<Watched>) -> Self {
        Self::staggered(services, CHECK_EVERY, CHECK_EVERY)
    }

    /// Checks every `every`, the first after `first`: the loops of one process start
    /// together, and each starting at its own offset keeps their checks from coming in
    /// one burst each interval.
    pub fn staggered(services: Vec<Watched>, every: Duration, first: Duration) -> Self {
        Self {
            services,
            every,
            next: Instant::now() + first,
            stale: BTreeSet::new(),
            removals_seen: None,
            full_due: Instant::now() + first,
        }
    }

    /// Whether a check is due; moves the next one on when it is, on the loop's own
    /// grid (first + k × every), not from when the check ran: a check that ran late
    /// (its loop busy) does not push the next one later. Loops sharing a thread would
    /// otherwise drift together, each late check landing beside the others, until
    /// hundreds ran back to back and stalled every machine of the thread.
    pub fn due(&mut self) -> bool {
        let now = Instant::now();
        if now < self.next {
            return false;
        }
        self.next = next_on_grid(self.next, self.every, now);
        true
    }

    /// The services `node` has lost (empty: all attached). `node` is `None` while the
    /// daemon has no ports open.
    pub fn lost(&self, node: Option<&Node<ipc::Service>>) -> Result<Vec<String>, IpcError> {
        let cfg = super::config()?;
        let id = node.map(|n| n.id());
        let mut lost = Vec::new();
        for s in &self.services {
            if presence(&cfg, s, id)? != Presence::Attached {
                lost.push(s.name.clone());
            }
        }
        Ok(lost)
    }

    /// The whole check of a daemon whose ports are `ports` (`None` while they are being
    /// recreated): when services are lost, logs it, drops the ports (after `dropped`,
    /// given the lost names, on first sight), clears stale descriptions and, once none
    /// is stale, opens the ports again with `open`. Returns true when they were reopened
    /// by this call. Failures are logged and retried at the next check.
    pub fn keep<P, E: std::error::Error + 'static>(
        &mut self,
        machine: &str,
        ports: &mut Option<P>,
        node: impl Fn(&P) -> &Node<ipc::Service>,
        dropped: impl FnOnce(&[String]),
        open: impl FnOnce() -> Result<P, E>,
    ) -> bool {
        // Nothing can have been lost while no service file of the prefix was removed
        // since a full check found everything attached (see `super::removals`).
        let counter = super::removals::process().and_then(|r| r.counter());
        let now = Instant::now();
        if ports.is_some()
            && counter.is_some()
            && counter == self.removals_seen
            && now < self.full_due
        {
            return false;
        }
        self.removals_seen = None;
        let lost = match self.lost(ports.as_ref().map(node)) {
            Ok(l) => l,
            Err(e) => {
                let e = super::error_chain(&e);
                tracing::error!(machine, "checking the iceoryx2 services failed: {e}");
                return false;
            }
        };
        if lost.is_empty() {
            if ports.is_some() {
                self.removals_seen = counter;
                self.full_due = now + self.every * FULL_EVERY;
            }
            return false;
        }
        if ports.is_some() {
            tracing::error!(
                machine, lost = ?lost,
                "iceoryx2 services removed underneath (files deleted from /dev/shm?); recreating them"
            );
            dropped(&lost);
            *ports = None;
        }
        match self.prepare_reopen() {
            Ok(true) => {}
            Ok(false) => return false, // a stale description is cleared at the next check
            Err(e) => {
                let e = super::error_chain(&e);
                tracing::error!(machine, "preparing to recreate the services failed: {e}");
                return false;
            }
        }
        match open() {
            Ok(p) => {
                *ports = Some(p);
                true
            }
            Err(e) => {
                let e = super::error_chain(&e);
                tracing::error!(
                    machine,
                    "recreating the iceoryx2 services failed (retrying): {e}"
                );
                false
            }
        }
    }

    /// Before reopening: clears the descriptions that were stale at the previous check
    /// too; returns whether every service can now be opened or created without waiting
    /// for iceoryx2's creation timeout (none is stale).
    pub fn prepare_reopen(&mut self) -> Result<bool, IpcError> {
        let cfg = super::config()?;
        let mut stale_now = BTreeSet::new();
        for s in &self.services {
            if presence(&cfg, s, None)? == Presence::Stale {
                if self.stale.contains(&s.name) && clear_stale(&cfg, s)? {
                    continue;
                }
                stale_now.insert(s.name.clone());
            }
        }
        let ready = stale_now.is_empty();
        self.stale = stale_now;
        Ok(ready)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Up to 80 machines a loop checks every 2 s; beyond, 25 ms per machine, so that a
    /// process does at most 40 machines' checks a second; a staggered watch is first due
    /// after its offset, not after the whole interval.
    #[test]
    fn the_check_interval_grows_with_the_machines_of_a_process() {
        assert_eq!(check_every(0), CHECK_EVERY);
        assert_eq!(check_every(1), CHECK_EVERY);
        assert_eq!(check_every(80), CHECK_EVERY);
        assert_eq!(check_every(400), Duration::from_secs(10));
        for n in [1, 80, 81, 400, 1000] {
            let per_second = n as f64 / check_every(n).as_secs_f64();
            assert!(
                per_second <= 40.0 + 1e-9,
                "{n} machines: {per_second} a second"
            );
        }
        let mut w = ServiceWatch::staggered(Vec::new(), Duration::from_secs(3600), Duration::ZERO);
        assert!(w.due(), "due at once with no offset");
        assert!(!w.due(), "then not before the interval");
        let mut w = ServiceWatch::new(Vec::new());
        assert!(!w.due(), "a plain watch waits a whole interval first");
    }

    /// A check that ran late keeps the loop's grid: the next one is at the first grid
    /// point after it, not a whole interval after it.
    #[test]
    fn late_checks_keep_their_grid() {
        let t = Instant::now();
        let ms = Duration::from_millis;
        assert_eq!(next_on_grid(t, ms(100), t), t + ms(100), "on time");
        assert_eq!(
            next_on_grid(t, ms(100), t + ms(30)),
            t + ms(100),
            "a little late"
        );
        assert_eq!(
            next_on_grid(t, ms(100), t + ms(100)),
            t + ms(200),
            "a period late"
        );
        assert_eq!(
            next_on_grid(t, ms(100), t + ms(250)),
            t + ms(300),
            "periods behind"
        );
    }
}
