//! Processes of the multi-process tests: a unique iceoryx2 prefix per test, and children
//! that are always stopped (SIGTERM, then SIGKILL) when their handle is dropped. A
//! daemon's stderr goes to a file (a pipe nobody reads would block a chatty child once
//! full); [`Proc::log`] reads it.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

pub static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A unique iceoryx2 prefix for one test. Declare it before the processes that use it:
/// dropped after them, it removes what iceoryx2 leaves of the prefix in /dev/shm.
pub fn prefix() -> Prefix {
    Prefix(format!(
        "gwt{}x{}_",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ))
}

/// A test's iceoryx2 prefix; its node counter in /dev/shm goes when it is dropped (only
/// if nothing else of the prefix is left there).
pub struct Prefix(pub String);

impl std::ops::Deref for Prefix {
    type Target = String;
    fn deref(&self) -> &String {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for Prefix {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_ref()
    }
}

impl AsRef<str> for Prefix {
    fn as_ref(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for Prefix {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl Drop for Prefix {
    fn drop(&mut self) {
        let _ = gearwatch::ipc::remove_leftovers(&self.0);
    }
}

/// Stops the child when dropped: SIGTERM (so it releases its shared memory), then
/// SIGKILL if it has not exited within 3 s. `.1` is the file its stderr goes to.
pub struct Proc(pub Child, pub PathBuf);

impl Proc {
    /// What the child wrote to stderr so far.
    #[allow(dead_code)]
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.1).unwrap_or_default()
    }
}

/// A fresh file for a child's stderr.
fn log_file(prefix: &str, what: &str) -> (Stdio, PathBuf) {
    let dir = std::env::temp_dir().join("gearwatch-test-logs");
    std::fs::create_dir_all(&dir).expect("log directory");
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let p = dir.join(format!("{prefix}{what}-{n}.log"));
    let f = std::fs::File::create(&p).expect("log file");
    (Stdio::from(f), p)
}

/// Starts `exe` under `prefix` with stderr to a file.
fn spawn(exe: &str, what: &str, prefix: &str, args: &[&str]) -> Proc {
    spawn_to(exe, what, prefix, args, Stdio::null())
}

/// Starts `exe` under `prefix` with stderr to a file and stdout to `out`.
fn spawn_to(exe: &str, what: &str, prefix: &str, args: &[&str], out: Stdio) -> Proc {
    let (err, path) = log_file(prefix, what);
    let child = Command::new(exe)
        .args(args)
        .env("GEARWATCH_IOX_PREFIX", prefix)
        .stdout(out)
        .stderr(err)
        .spawn()
        .unwrap_or_else(|e| panic!("start {what}: {e}"));
    Proc(child, path)
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.1);
        let name = self.1.display().to_string();
        gearwatch::daemon::process::stop_child(&mut self.0, Duration::from_secs(3), &name);
    }
}

pub fn sim(prefix: &str, args: &[&str]) -> Proc {
    spawn(env!("CARGO_BIN_EXE_gearwatch-sim"), "sim", prefix, args)
}

/// Runs `gearctl` under `prefix` and asserts it succeeded (its stderr in the message).
pub fn ctl(prefix: &str, args: &[&str]) {
    let out = gearctl_px(prefix, args);
    assert!(
        out.status.success(),
        "gearctl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

impl Proc {
    /// Waits until `needle` is in the process's log `want` times (panics after `within`,
    /// showing the log). Tests step on a daemon's own words rather than on counts of
    /// state-change lines: a sequence gap adds a NOT_OK/OK pair at any time.
    pub fn wait_log(&self, needle: &str, want: usize, within: Duration) {
        let t0 = Instant::now();
        while self.log().matches(needle).count() < want {
            assert!(
                t0.elapsed() < within,
                "{needle:?} not {want} times within {within:?}: {}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

pub fn gearctl_px(prefix: &str, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gearctl"))
        .args(args)
        .env("GEARWATCH_IOX_PREFIX", prefix)
        .output()
        .expect("run gearctl")
}

pub fn wait_exit(p: &mut Proc, within: Duration) -> Option<std::process::ExitStatus> {
    let t0 = Instant::now();
    while t0.elapsed() < within {
        if let Some(s) = p.0.try_wait().unwrap() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

/// Starts gearwatch-detect under `prefix`.
pub fn detector(prefix: &str, args: &[&str]) -> Proc {
    spawn(
        env!("CARGO_BIN_EXE_gearwatch-detect"),
        "detect",
        prefix,
        args,
    )
}

/// `gearctl status --json` of `machine` under `prefix`, waiting up to 30 s for it to serve.
#[allow(dead_code)]
pub fn status_json(prefix: &str, machine: &str) -> serde_json::Value {
    let out = gearctl_px(
        prefix,
        &[
            "status",
            "--machine",
            machine,
            "--json",
            "--timeout-s",
            "30",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Polls `machine`'s status every `every` until `ok` holds (returns that status) or
/// `within` has passed (panics naming `what`, the last status and the detector's log).
#[allow(dead_code)]
pub fn wait_status(
    prefix: &str,
    machine: &str,
    det: &Proc,
    what: &str,
    (within, every): (Duration, Duration),
    ok: &dyn Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let t0 = Instant::now();
    loop {
        let s = status_json(prefix, machine);
        if ok(&s) {
            return s;
        }
        assert!(t0.elapsed() < within, "{what}: {s}\n{}", det.log());
        std::thread::sleep(every);
    }
}

/// Starts gearwatch-bridge under `prefix`.
#[allow(dead_code)]
pub fn bridge(prefix: &str, args: &[&str]) -> Proc {
    spawn(
        env!("CARGO_BIN_EXE_gearwatch-bridge"),
        "bridge",
        prefix,
        args,
    )
}

/// A TCP port on 127.0.0.1 free at the time of the call (bound, read, released).
#[allow(dead_code)]
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

/// Starts `gearctl` under `prefix` as a long-running child (stopped when dropped).
#[allow(dead_code)]
pub fn gearctl_child(prefix: &str, args: &[&str]) -> Proc {
    spawn(env!("CARGO_BIN_EXE_gearctl"), "gearctl", prefix, args)
}

/// Sends `sig` to the child.
#[allow(dead_code)]
pub fn signal(p: &Proc, sig: i32) {
    // SAFETY: signalling our own child process.
    unsafe { libc::kill(p.0.id() as i32, sig) };
}

/// Resident memory of the child (VmRSS, KiB).
#[allow(dead_code)]
pub fn rss_kib(p: &Proc) -> u64 {
    gearwatch::daemon::process::rss_kib(p.0.id()).unwrap_or(0)
}

/// Starts `gearctl` under `prefix` with its stdout going to the file `out`.
#[allow(dead_code)]
pub fn gearctl_child_to(prefix: &str, args: &[&str], out: &std::path::Path) -> Proc {
    let f = std::fs::File::create(out).expect("stdout file");
    spawn_to(
        env!("CARGO_BIN_EXE_gearctl"),
        "gearctl",
        prefix,
        args,
        Stdio::from(f),
    )
}

/// Starts gearwatch-web under `prefix`.
#[allow(dead_code)]
pub fn web(prefix: &str, args: &[&str]) -> Proc {
    spawn(env!("CARGO_BIN_EXE_gearwatch-web"), "web", prefix, args)
}
