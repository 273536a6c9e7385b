//! Many machines' loops on one thread: the detector's shared-memory machines are
//! spread over a few worker threads (one per CPU the daemon may run on), and each
//! worker sleeps on all its machines' frame wake-ups at once (`epoll` over their
//! listeners' descriptors), turning the machines whose frames arrived and, every
//! [`SWEEP`], every machine that had none (deadlines, status requests, service
//! checks).
//!
//! Why not a thread per machine: with hundreds of machines on a core, every frame
//! woke its own thread, and the switches between them cost as much as a fifth of the
//! core; and a thread's work buffers were its own, so each machine's revolution found
//! them cold. A worker turns machine after machine with the same warm buffers.
//!
//! A machine whose turn fails or panics is reported and started again after a pause,
//! alone: the other machines of its worker go on.

use super::DaemonError;
use super::Signals;
use super::error_chain;
use super::watch::Watch;
use super::worker::panic_message;
use gearwatch_config::Config;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Every machine is turned at least this often, frames or not (the blocking loop's
/// frame deadline).
pub const SWEEP: Duration = Duration::from_millis(100);

/// Pause before a failed machine is started again.
pub const RESTART_PAUSE: Duration = Duration::from_secs(1);

/// Makes one machine's [`Watch`] with the given settings (on the worker's thread: the
/// iceoryx2 ports stay on the thread that opened them).
pub type MakeWatch = Box<dyn Fn(Config) -> Result<Watch, DaemonError> + Send>;

/// One machine of a worker.
pub struct Machine {
    pub name: String,
    pub make: MakeWatch,
}

/// A machine's loop inside the worker.
struct Slot {
    name: String,
    make: MakeWatch,
    watch: Option<Watch>,
    /// What is registered with epoll: (descriptor, the source's open count).
    registered: Option<(i32, u64)>,
    last_turn: Instant,
    /// When a failed machine is started again.
    restart_at: Option<Instant>,
}

/// The epoll set (closed when dropped).
struct Epoll(i32);

impl Epoll {
    fn new() -> Result<Self, DaemonError> {
        // SAFETY: plain system call; the descriptor is owned by the returned value.
        let fd = unsafe { libc::epoll_create1(libc::EPOLL_CLOEXEC) };
        if fd < 0 {
            return Err(DaemonError::io(
                "creating the frame wake-up set (epoll)",
                std::io::Error::last_os_error(),
            ));
        }
        Ok(Self(fd))
    }

    /// Registers `fd` for readability with `token`; an already registered one is
    /// modified instead.
    fn add(&self, fd: i32, token: u64) -> std::io::Result<()> {
        let mut ev = libc::epoll_event {
            events: libc::EPOLLIN as u32,
            u64: token,
        };
        // SAFETY: `ev` outlives the call; the kernel copies it.
        let r = unsafe { libc::epoll_ctl(self.0, libc::EPOLL_CTL_ADD, fd, &mut ev) };
        if r == 0 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() != Some(libc::EEXIST) {
            return Err(e);
        }
        // SAFETY: as above.
        let r = unsafe { libc::epoll_ctl(self.0, libc::EPOLL_CTL_MOD, fd, &mut ev) };
        if r == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }

    /// Unregisters `fd` (one closed already was removed by the kernel: not an error).
    fn remove(&self, fd: i32) {
        // SAFETY: plain system call; failure (ENOENT, EBADF) means nothing is left.
        unsafe {
            libc::epoll_ctl(self.0, libc::EPOLL_CTL_DEL, fd, std::ptr::null_mut());
        }
    }

    /// Waits up to `timeout` for ready descriptors; their tokens into `out`. A signal
    /// ends the wait with none.
    fn wait(&self, timeout: Duration, events: &mut [libc::epoll_event], out: &mut Vec<u64>) {
        out.clear();
        let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: `events` is a valid buffer of its length for the kernel to fill.
        let n = unsafe { libc::epoll_wait(self.0, events.as_mut_ptr(), events.len() as i32, ms) };
        for e in events.iter().take(n.max(0) as usize) {
            out.push(e.u64);
        }
    }
}

impl Drop for Epoll {
    fn drop(&mut self) {
        // SAFETY: the descriptor is ours and closed once.
        unsafe {
            libc::close(self.0);
        }
    }
}

/// A worker's whole life: starts its machines (the first failure is sent on `ready`
/// and ends the worker), sends `Ok` on `ready`, then serves them until a stop is
/// requested, taking new settings from `reload`.
pub fn run(
    machines: Vec<Machine>,
    mut cfg: Config,
    stop: Signals,
    reload: mpsc::Receiver<Config>,
    ready: mpsc::Sender<Result<(), DaemonError>>,
) {
    let ep = match Epoll::new() {
        Ok(e) => e,
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    let mut slots = Vec::with_capacity(machines.len());
    for m in machines {
        match (m.make)(cfg.clone()) {
            Ok(w) => slots.push(Slot {
                name: m.name,
                make: m.make,
                watch: Some(w),
                registered: None,
                last_turn: Instant::now(),
                restart_at: None,
            }),
            Err(e) => {
                let _ = ready.send(Err(e));
                return;
            }
        }
    }
    for (i, s) in slots.iter_mut().enumerate() {
        s.register(&ep, i);
    }
    let _ = ready.send(Ok(()));
    let mut events = vec![libc::epoll_event { events: 0, u64: 0 }; slots.len().clamp(1, 256)];
    let mut woken = Vec::new();
    let mut next_sweep = Instant::now() + SWEEP;
    while !stop.stopping() {
        let now = Instant::now();
        ep.wait(
            next_sweep.saturating_duration_since(now),
            &mut events,
            &mut woken,
        );
        for &i in &woken {
            if stop.stopping() {
                break;
            }
            if let Some(s) = slots.get_mut(i as usize) {
                s.turn(&ep, i as usize);
            }
        }
        let now = Instant::now();
        if now >= next_sweep {
            next_sweep = now + SWEEP;
            for (i, s) in slots.iter_mut().enumerate() {
                if stop.stopping() {
                    break;
                }
                if s.watch.is_none() {
                    s.restart(&ep, i, &cfg);
                } else if now.duration_since(s.last_turn) >= SWEEP {
                    s.turn(&ep, i);
                }
            }
        }
        if let Ok(new) = reload.try_recv() {
            for w in slots.iter_mut().filter_map(|s| s.watch.as_mut()) {
                w.reload(new.clone());
            }
            cfg = new;
        }
    }
}

impl Slot {
    /// One turn of the machine, without waiting; a failure or a panic drops its loop
    /// (started again after [`RESTART_PAUSE`]).
    fn turn(&mut self, ep: &Epoll, token: usize) {
        let Some(w) = self.watch.as_mut() else {
            return;
        };
        self.last_turn = Instant::now();
        let why = match catch_unwind(AssertUnwindSafe(|| w.turn_ready())) {
            Ok(Ok(())) => {
                self.register(ep, token);
                return;
            }
            Ok(Err(e)) => format!("loop failed: {}", error_chain(&e)),
            Err(p) => format!("loop panicked: {}", panic_message(p.as_ref())),
        };
        tracing::error!(machine = %self.name, "{why}; starting it again");
        if let Some((fd, _)) = self.registered.take() {
            ep.remove(fd);
        }
        // Its ports close with it; a panic in dropping it is reported, not spread.
        if let Err(p) = catch_unwind(AssertUnwindSafe(|| drop(self.watch.take()))) {
            tracing::error!(machine = %self.name, "dropping the failed loop panicked: {}", panic_message(p.as_ref()));
        }
        self.restart_at = Some(Instant::now() + RESTART_PAUSE);
    }

    /// Starts a failed machine again once its pause is over (a failed start is
    /// retried after another pause).
    fn restart(&mut self, ep: &Epoll, token: usize, cfg: &Config) {
        if self.restart_at.is_some_and(|t| Instant::now() < t) {
            return;
        }
        match catch_unwind(AssertUnwindSafe(|| (self.make)(cfg.clone()))) {
            Ok(Ok(w)) => {
                self.watch = Some(w);
                self.restart_at = None;
                self.last_turn = Instant::now();
                self.register(ep, token);
            }
            Ok(Err(e)) => {
                tracing::error!(machine = %self.name, "restart failed: {}", error_chain(&e));
                self.restart_at = Some(Instant::now() + RESTART_PAUSE);
            }
            Err(p) => {
                tracing::error!(machine = %self.name, "restart panicked: {}", panic_message(p.as_ref()));
                self.restart_at = Some(Instant::now() + RESTART_PAUSE);
            }
        }
    }

    /// Keeps the epoll registration on the machine's current frame source (a source
    /// reopened after its services were recreated has a new descriptor).
    fn register(&mut self, ep: &Epoll, token: usize) {
        let now = self.watch.as_ref().and_then(Watch::wake);
        if now == self.registered {
            return;
        }
        if let Some((fd, _)) = self.registered.take() {
            ep.remove(fd);
        }
        if let Some((fd, opened)) = now {
            // Not woken by frames when it fails: the sweep still turns it every SWEEP
            // (kept as registered, so that the warning comes once per source).
            if let Err(e) = ep.add(fd, token as u64) {
                tracing::warn!(machine = %self.name, "frame wake-ups not registered ({e}); reading its frames every {} ms", SWEEP.as_millis());
            }
            self.registered = Some((fd, opened));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pipe() -> (i32, i32) {
        let mut fds = [0i32; 2];
        // SAFETY: `fds` is a valid two-element buffer.
        assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
        (fds[0], fds[1])
    }

    /// A readable descriptor wakes the wait with its token, a silent one does not, a
    /// second registration of the same descriptor replaces the first, and a removed
    /// one no longer wakes.
    #[test]
    fn the_wake_up_set_reports_ready_descriptors_by_token() {
        let ep = Epoll::new().unwrap();
        let (r1, w1) = pipe();
        let (r2, w2) = pipe();
        ep.add(r1, 7).unwrap();
        ep.add(r2, 9).unwrap();
        let mut events = vec![libc::epoll_event { events: 0, u64: 0 }; 4];
        let mut out = Vec::new();
        ep.wait(Duration::from_millis(10), &mut events, &mut out);
        assert!(out.is_empty(), "nothing written yet: {out:?}");
        // SAFETY: writing one byte from a valid buffer to our pipe.
        assert_eq!(unsafe { libc::write(w2, [1u8].as_ptr().cast(), 1) }, 1);
        ep.wait(Duration::from_secs(5), &mut events, &mut out);
        assert_eq!(out, vec![9]);
        ep.add(r2, 11).unwrap();
        ep.wait(Duration::from_secs(5), &mut events, &mut out);
        assert_eq!(out, vec![11], "the token of the latest registration");
        ep.remove(r2);
        ep.wait(Duration::from_millis(10), &mut events, &mut out);
        assert!(
            out.is_empty(),
            "a removed descriptor woke the wait: {out:?}"
        );
        for fd in [r1, w1, r2, w2] {
            // SAFETY: closing the pipes this test opened, once each.
            unsafe { libc::close(fd) };
        }
    }
}
