//! Whether any of this process's iceoryx2 service files has been removed: a counter
//! that a background thread moves on each time the kernel reports (inotify) the removal
//! of a service's dynamic part in /dev/shm or of its static description in iceoryx2's
//! service directory, for this process's prefix.
//!
//! The services check ([`super::health::ServiceWatch`]) asks iceoryx2 for each of a
//! machine's services, reading and parsing their node lists and descriptions: about
//! 1.4 ms a machine, which at hundreds of machines per detector was a tenth of its core
//! though nothing had changed. A service is lost only by a removal of one of these
//! files (deleted, or deleted and made again by another process), so while the counter
//! stands still the full check can wait; the counter is one atomic load.
//!
//! When the directories cannot be watched (no inotify, a watch limit reached, or a
//! watched directory itself removed), [`Removals::counter`] answers `None` and the
//! checks run in full every time, as without this.

use iceoryx2::prelude::*;
use std::ffi::CString;
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// One directory to watch and the file suffix whose removals count there.
#[derive(Debug, Clone)]
pub struct Watched {
    pub dir: PathBuf,
    pub suffix: String,
}

/// A removal counter fed by a background thread reading one inotify descriptor.
#[derive(Debug)]
pub struct Removals {
    count: Arc<AtomicU64>,
    active: Arc<AtomicBool>,
}

impl Removals {
    /// Watches `dirs` for removed files whose names start with `prefix` and end with
    /// their directory's suffix. Fails (with the reason) when inotify or a watch cannot
    /// be set up.
    pub fn start(prefix: &str, dirs: &[Watched]) -> std::io::Result<Self> {
        // SAFETY: inotify_init1 takes flags only and returns a descriptor or -1.
        let fd = unsafe { libc::inotify_init1(libc::IN_CLOEXEC) };
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        let mut watches = Vec::new();
        for d in dirs {
            let path = CString::new(d.dir.as_os_str().as_bytes())
                .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))?;
            let mask =
                libc::IN_DELETE | libc::IN_MOVED_FROM | libc::IN_DELETE_SELF | libc::IN_MOVE_SELF;
            // SAFETY: fd is ours and open; path is a NUL-terminated string.
            let wd = unsafe { libc::inotify_add_watch(fd, path.as_ptr(), mask) };
            if wd < 0 {
                let e = std::io::Error::last_os_error();
                // SAFETY: closing the descriptor this function opened.
                unsafe { libc::close(fd) };
                return Err(e);
            }
            watches.push((wd, d.suffix.clone()));
        }
        let count = Arc::new(AtomicU64::new(0));
        let active = Arc::new(AtomicBool::new(true));
        let (c, a, prefix) = (count.clone(), active.clone(), prefix.as_bytes().to_vec());
        std::thread::Builder::new()
            .name("iox-removals".into())
            .spawn(move || read_events(fd, &watches, &prefix, &c, &a))?;
        Ok(Self { count, active })
    }

    /// Removals seen so far, or `None` when the directories are no longer watched (a
    /// watched directory was removed or the reader failed): then nothing can be
    /// concluded from the counter.
    pub fn counter(&self) -> Option<u64> {
        let n = self.count.load(Ordering::Acquire);
        self.active.load(Ordering::Acquire).then_some(n)
    }
}

/// The reader thread: counts matching removals until the descriptor fails or a
/// watched directory goes away.
fn read_events(
    fd: i32,
    watches: &[(i32, String)],
    prefix: &[u8],
    count: &AtomicU64,
    active: &AtomicBool,
) {
    let mut buf = vec![0u8; 64 * 1024];
    let head = std::mem::size_of::<libc::inotify_event>();
    loop {
        // SAFETY: buf is writable for its length; fd is this thread's open descriptor.
        let n = unsafe { libc::read(fd, buf.as_mut_ptr().cast(), buf.len()) };
        if n < 0 {
            if std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            break;
        }
        let n = n as usize;
        let mut at = 0;
        let mut counted = 0;
        while at + head <= n {
            // SAFETY: the kernel wrote whole events; read_unaligned copes with the
            // byte buffer's alignment.
            let ev: libc::inotify_event =
                unsafe { std::ptr::read_unaligned(buf[at..].as_ptr().cast()) };
            let name_end = (at + head + ev.len as usize).min(n);
            let raw = &buf[at + head..name_end];
            let name = &raw[..raw.iter().position(|&b| b == 0).unwrap_or(raw.len())];
            at = name_end;
            if ev.mask
                & (libc::IN_DELETE_SELF
                    | libc::IN_MOVE_SELF
                    | libc::IN_IGNORED
                    | libc::IN_Q_OVERFLOW)
                != 0
            {
                // A directory gone, or events lost: the counter can no longer vouch.
                active.store(false, Ordering::Release);
                count.fetch_add(1, Ordering::AcqRel);
                continue;
            }
            let suffix = watches.iter().find(|(wd, _)| *wd == ev.wd).map(|(_, s)| s);
            if suffix.is_some_and(|s| name.starts_with(prefix) && name.ends_with(s.as_bytes())) {
                counted += 1;
            }
        }
        if counted > 0 {
            count.fetch_add(counted, Ordering::AcqRel);
        }
        if !active.load(Ordering::Acquire) {
            break;
        }
    }
    active.store(false, Ordering::Release);
    // SAFETY: the descriptor is this thread's and is not used after.
    unsafe { libc::close(fd) };
}

/// The process's watch over its iceoryx2 prefix (started on first use), or `None` when
/// it could not be set up (logged once).
pub fn process() -> Option<&'static Removals> {
    static R: OnceLock<Option<Removals>> = OnceLock::new();
    R.get_or_init(|| {
        let cfg = match super::config() {
            Ok(c) => c,
            Err(e) => {
                tracing::warn!("not watching for removed service files: {e}");
                return None;
            }
        };
        let g = &cfg.global;
        let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
        let dirs = [
            Watched {
                dir: PathBuf::from("/dev/shm"),
                suffix: text(g.service.dynamic_config_storage_suffix.as_bytes()),
            },
            Watched {
                dir: PathBuf::from(text(g.service_dir().as_bytes())),
                suffix: text(g.service.static_config_storage_suffix.as_bytes()),
            },
        ];
        let dirs: Vec<Watched> = dirs
            .into_iter()
            .filter(|d| Path::new(&d.dir).is_dir())
            .collect();
        if dirs.len() < 2 {
            tracing::info!("not watching for removed service files: a directory is missing");
            return None;
        }
        match Removals::start(&text(g.prefix.as_bytes()), &dirs) {
            Ok(r) => Some(r),
            Err(e) => {
                tracing::warn!(
                    "not watching for removed service files (checking in full each time): {e}"
                );
                None
            }
        }
    })
    .as_ref()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    fn wait_for(r: &Removals, want: u64) -> Option<u64> {
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(5) {
            if r.counter() == Some(want) {
                return Some(want);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        r.counter()
    }

    /// Only removals of the prefix's files with the directory's suffix count; the
    /// removal of the directory itself turns the counter off.
    #[test]
    fn removals_of_the_prefix_files_count() {
        let dir = std::env::temp_dir().join(format!("gw-removals-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = |name: &str| {
            let p = dir.join(name);
            std::fs::write(&p, b"x").unwrap();
            p
        };
        let mine = file("pfx_abc.dynamic");
        let other_prefix = file("other_abc.dynamic");
        let other_suffix = file("pfx_abc.data");
        let moved = file("pfx_def.dynamic");
        let r = Removals::start(
            "pfx_",
            &[Watched {
                dir: dir.clone(),
                suffix: ".dynamic".into(),
            }],
        )
        .unwrap();
        assert_eq!(r.counter(), Some(0));
        std::fs::remove_file(&other_prefix).unwrap();
        std::fs::remove_file(&other_suffix).unwrap();
        std::fs::remove_file(&mine).unwrap();
        assert_eq!(
            wait_for(&r, 1),
            Some(1),
            "one removal of the prefix's files"
        );
        std::fs::rename(
            &moved,
            std::env::temp_dir().join(format!("gw-moved-{}", std::process::id())),
        )
        .unwrap();
        assert_eq!(
            wait_for(&r, 2),
            Some(2),
            "a file moved away counts as removed"
        );
        let _ = std::fs::remove_file(
            std::env::temp_dir().join(format!("gw-moved-{}", std::process::id())),
        );
        std::fs::remove_dir_all(&dir).unwrap();
        let t = Instant::now();
        while r.counter().is_some() && t.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(
            r.counter(),
            None,
            "the directory gone: no longer vouched for"
        );
    }
}
