//! Child processes and what /proc says of a process, for every program that starts the
//! daemons (the demo, the benchmarks, the tests): a child guard that always stops its
//! child, and the memory and CPU readings the soak, the benches and the tests print.

use std::process::Child;
use std::time::{Duration, Instant};

/// A child process stopped when dropped: SIGTERM (so that it releases its shared memory
/// and writes what it holds), then SIGKILL if it has not exited within the grace time.
pub struct ChildGuard {
    pub child: Child,
    /// What the child is, for the one line printed if it has to be killed.
    pub name: String,
    grace: Duration,
}

impl ChildGuard {
    /// Guards `child` with a grace of 5 s between SIGTERM and SIGKILL.
    pub fn new(child: Child, name: impl Into<String>) -> Self {
        Self::with_grace(child, name, Duration::from_secs(5))
    }

    pub fn with_grace(child: Child, name: impl Into<String>, grace: Duration) -> Self {
        Self {
            child,
            name: name.into(),
            grace,
        }
    }

    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// Sends `sig` to the child (if it still runs).
    pub fn signal(&mut self, sig: i32) {
        if let Ok(None) = self.child.try_wait() {
            // SAFETY: kill(2) on our own child's pid, which has not been reaped yet.
            unsafe { libc::kill(self.child.id() as i32, sig) };
        }
    }

    /// Stops the child now (SIGTERM, the grace, SIGKILL) and reaps it. True when it
    /// exited on SIGTERM (or had already exited).
    pub fn stop(&mut self) -> bool {
        stop_child(&mut self.child, self.grace, &self.name)
    }
}

/// Stops `child` (SIGTERM, up to `grace` for it to exit, then SIGKILL) and reaps it; the
/// one way every guard here stops a child. True when it exited on SIGTERM (or had
/// already exited); `name` goes in the one line printed when it has to be killed.
pub fn stop_child(child: &mut Child, grace: Duration, name: &str) -> bool {
    if let Ok(None) = child.try_wait() {
        // SAFETY: kill(2) on our own child's pid, which has not been reaped yet.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let t = Instant::now();
        while t.elapsed() < grace {
            if let Ok(Some(_)) = child.try_wait() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        eprintln!("{name} did not stop on SIGTERM: killing it");
        let _ = child.kill();
        let _ = child.wait();
        return false;
    }
    let _ = child.wait();
    true
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.stop();
    }
}

/// A field of `/proc/<pid>/status` in KiB (`"VmRSS"`, `"VmHWM"`); `None` when the
/// process or the field is gone.
pub fn status_kib(pid: u32, field: &str) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    parse_status_kib(&text, field)
}

fn parse_status_kib(text: &str, field: &str) -> Option<u64> {
    text.lines()
        .find_map(|l| l.strip_prefix(field)?.strip_prefix(':'))?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Resident memory of `pid` (VmRSS, KiB).
pub fn rss_kib(pid: u32) -> Option<u64> {
    status_kib(pid, "VmRSS")
}

/// CPU seconds (user + system) `pid` has used, from `/proc/<pid>/stat`.
pub fn cpu_seconds(pid: u32) -> Option<f64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // SAFETY: sysconf only reads a constant.
    let tick = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    parse_stat_ticks(&text).map(|t| t / tick)
}

/// utime + stime in clock ticks: fields 14 and 15 of stat, counted after the command
/// name, which may hold spaces and parentheses (so the fields start after the last ')').
fn parse_stat_ticks(text: &str) -> Option<f64> {
    let rest = text.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let t = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok());
    Some(t(11)? + t(12)?)
}

/// File descriptors one machine's loop holds in a detector over shared memory: its
/// node's files, its services' static descriptions, dynamic parts and data segments,
/// its connections and its wake-up socket (33 counted in `/proc/<pid>/fd` of a detector
/// of 100 machines), rounded up.
pub const FDS_PER_MACHINE: u64 = 36;

/// Descriptors a process needs beyond its machines' (logs, the epoll set, the inotify
/// watch, standard streams, the config and baseline files being read).
pub const FDS_BASE: u64 = 64;

/// Makes room for `need` open files: a soft limit below it is raised to it (and the
/// hard limit too, where the process may: with CAP_SYS_RESOURCE), returning the limit
/// now in force. Fails, changing nothing, when `need` cannot be had, naming
/// both numbers; a detector would otherwise fail part-way through opening its
/// machines with an iceoryx2 error that does not say why.
pub fn ensure_open_files(need: u64, what: &str) -> Result<u64, crate::DaemonError> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes the struct it is given.
    if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) } != 0 {
        return Err(crate::DaemonError::io(
            "reading the open-file limit",
            std::io::Error::last_os_error(),
        ));
    }
    if lim.rlim_cur >= need {
        return Ok(lim.rlim_cur);
    }
    let raised = libc::rlimit {
        rlim_cur: need,
        rlim_max: lim.rlim_max.max(need),
    };
    // SAFETY: setrlimit reads the struct it is given.
    if unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &raised) } == 0 {
        tracing::info!(
            "open-file limit raised from {} to {need} for {what}",
            lim.rlim_cur
        );
        return Ok(need);
    }
    Err(crate::DaemonError::Invalid(format!(
        "{what} needs about {need} open files, and the limit is {} (hard {}): raise it \
         (`ulimit -n {need}`, or LimitNOFILE={need} in the systemd unit)",
        lim.rlim_cur, lim.rlim_max
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_and_stat_fields_are_read_as_proc_writes_them() {
        let status = "Name:\tx\nVmHWM:\t  2048 kB\nVmRSS:\t  1024 kB\n";
        assert_eq!(parse_status_kib(status, "VmRSS"), Some(1024));
        assert_eq!(parse_status_kib(status, "VmHWM"), Some(2048));
        assert_eq!(parse_status_kib(status, "VmSwap"), None);
        // A command name with a space and a ')' in it.
        let stat = "42 (a b) c) S 1 42 42 0 -1 4194560 100 0 0 0 7 5 0 0 20 0 1 0";
        assert_eq!(parse_stat_ticks(stat), Some(12.0));
        assert!(rss_kib(std::process::id()).is_some_and(|k| k > 0));
        assert!(cpu_seconds(std::process::id()).is_some());
    }

    #[test]
    fn a_guarded_child_is_stopped_when_dropped() {
        let child = std::process::Command::new("sleep")
            .arg("30")
            .spawn()
            .unwrap();
        let pid = child.id();
        let mut g = ChildGuard::with_grace(child, "sleep", Duration::from_secs(2));
        assert!(rss_kib(pid).is_some());
        assert!(g.stop(), "sleep exits on SIGTERM");
        assert!(rss_kib(pid).is_none(), "reaped");
    }

    /// A need within the limit changes nothing; one beyond what may be had fails,
    /// naming the need and the limit, and leaves the limit as it was.
    #[test]
    fn open_files_beyond_the_limit_are_refused_by_name() {
        let limit = || {
            let mut l = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            // SAFETY: getrlimit writes the struct it is given.
            assert_eq!(unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut l) }, 0);
            (l.rlim_cur, l.rlim_max)
        };
        let before = limit();
        assert_eq!(ensure_open_files(16, "a test").unwrap(), before.0);
        assert_eq!(limit(), before);
        // More than the kernel's per-process ceiling (fs.nr_open, at most 2^30 here).
        let huge = 1u64 << 40;
        let e = ensure_open_files(huge, "a test").unwrap_err().to_string();
        assert!(
            e.contains(&huge.to_string()) && e.contains(&before.0.to_string()),
            "{e}"
        );
        assert_eq!(limit(), before);
    }
}
