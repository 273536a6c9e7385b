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
}
