//! Processes of the multi-process tests: a unique iceoryx2 prefix per test, and children
//! that are always stopped (SIGTERM, then SIGKILL) when their handle is dropped.

use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

pub static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A unique iceoryx2 prefix for one test.
pub fn prefix() -> String {
    format!(
        "gwt{}x{}_",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

/// Stops the child when dropped: SIGTERM (so it releases its shared memory), then
/// SIGKILL if it has not exited within 3 s.
pub struct Proc(pub Child);

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            // SAFETY: signalling our own child process.
            unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(3) {
                if let Ok(Some(_)) = self.0.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub fn sim(prefix: &str, args: &[&str]) -> Proc {
    Proc(
        Command::new(env!("CARGO_BIN_EXE_gearwatch-sim"))
            .args(args)
            .env("GEARWATCH_IOX_PREFIX", prefix)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start gearwatch-sim"),
    )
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
    Proc(
        Command::new(env!("CARGO_BIN_EXE_gearwatch-detect"))
            .args(args)
            .env("GEARWATCH_IOX_PREFIX", prefix)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start gearwatch-detect"),
    )
}
