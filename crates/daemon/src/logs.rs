//! The detector's alarm and trend logs: JSON lines appended to files that SIGHUP reopens
//! (for log rotation). Each machine's loop holds its own handles; every line is written
//! with one `write` on an `O_APPEND` file, so lines of several machines never interleave.
//! Alarm lines are synced to disk before the alarm is published.
//!
//! A log that cannot be written (a full disk, a read-only remount, a directory made
//! unwritable) never stops the detector: the alarm lines that failed are kept in memory
//! in order (up to [`UNWRITTEN_ALARM_LINES`]), the failure is reported once and shown in
//! the status, and [`Logs::retry`] (called every few seconds) reopens the file and
//! writes them when it can. A failed write is cut back to the last whole line, so the
//! file never holds a torn line.

use super::DaemonError;
use std::collections::VecDeque;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The two logs of one machine's loop.
#[derive(Debug)]
pub struct Logs {
    alarm_path: Option<PathBuf>,
    trend_path: Option<PathBuf>,
    alarm: Option<File>,
    trend: Option<File>,
    /// The line being written (reused).
    buf: Vec<u8>,
    /// Alarm lines not yet written, oldest first.
    unwritten: VecDeque<String>,
    /// Alarm lines dropped because `unwritten` was full.
    pub dropped: u64,
    /// Why the alarm log cannot be written, while it cannot.
    failure: Option<String>,
    /// Why the trend log could not be written last (its lines are not kept).
    trend_failure: Option<String>,
}

/// Alarm lines kept in memory while the alarm log cannot be written (several hundred
/// bytes each); beyond this the oldest go, counted in [`Logs::dropped`].
pub const UNWRITTEN_ALARM_LINES: usize = 100_000;

fn open_append(p: &Path) -> Result<File, DaemonError> {
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(p)
        .map_err(|e| DaemonError::io(format!("cannot open {} for appending", p.display()), e))
}

impl Logs {
    /// Opens (creating) both logs for appending; `None` = that log is off.
    pub fn open(alarm: Option<PathBuf>, trend: Option<PathBuf>) -> Result<Self, DaemonError> {
        let mut l = Self {
            alarm_path: alarm,
            trend_path: trend,
            alarm: None,
            trend: None,
            buf: Vec::new(),
            unwritten: VecDeque::new(),
            dropped: 0,
            failure: None,
            trend_failure: None,
        };
        l.reopen()?;
        Ok(l)
    }

    /// Reopens both files (after a rotation). On failure the old handles are kept.
    pub fn reopen(&mut self) -> Result<(), DaemonError> {
        let alarm = self.alarm_path.as_deref().map(open_append).transpose()?;
        let trend = self.trend_path.as_deref().map(open_append).transpose()?;
        (self.alarm, self.trend) = (alarm, trend);
        Ok(())
    }

    /// One complete alarm line, on disk before returning. When it cannot be written
    /// it is kept for [`Logs::retry`]; returns the reason when the log has just started
    /// failing (so the caller reports it once).
    pub fn alarm_line(&mut self, line: &str) -> Option<String> {
        if !self.unwritten.is_empty() {
            self.keep(line.to_string());
            return None;
        }
        let Some(f) = &mut self.alarm else {
            return None;
        };
        match write_synced(f, &mut self.buf, line) {
            Ok(()) => None,
            Err(e) => {
                self.keep(line.to_string());
                let p = self.alarm_path.as_deref().unwrap_or(Path::new("?"));
                let why = describe(p, &e);
                self.failure = Some(why.clone());
                Some(why)
            }
        }
    }

    fn keep(&mut self, line: String) {
        if self.unwritten.len() == UNWRITTEN_ALARM_LINES {
            self.unwritten.pop_front();
            self.dropped += 1;
        }
        self.unwritten.push_back(line);
    }

    /// Writes the kept alarm lines, in order, reopening the file first (the disk may
    /// have been remounted or the file replaced). Returns how many were written when
    /// that emptied the queue (the log works again); `None` otherwise.
    pub fn retry(&mut self) -> Option<usize> {
        if self.unwritten.is_empty() {
            return None;
        }
        let path = self.alarm_path.clone()?;
        match open_append(&path) {
            Ok(f) => self.alarm = Some(f),
            Err(e) => {
                self.failure = Some(e.to_string());
                return None;
            }
        }
        let f = self.alarm.as_mut()?;
        let mut written = 0;
        while let Some(line) = self.unwritten.front() {
            if let Err(e) = write_synced(f, &mut self.buf, line) {
                self.failure = Some(describe(&path, &e));
                return None;
            }
            self.unwritten.pop_front();
            written += 1;
        }
        self.failure = None;
        Some(written)
    }

    /// Why the alarm log cannot be written, and how many lines wait for it.
    pub fn alarm_trouble(&self) -> (Option<&str>, usize) {
        (self.failure.as_deref(), self.unwritten.len())
    }

    /// One complete trend line (not kept when it fails: the trend is a sampling).
    /// Returns the reason when the trend log has just started failing.
    pub fn trend_line(&mut self, line: &str) -> Option<String> {
        let f = self.trend.as_mut()?;
        match write_line(f, &mut self.buf, line) {
            Ok(()) => {
                self.trend_failure = None;
                None
            }
            Err(e) => {
                let p = self.trend_path.as_deref().unwrap_or(Path::new("?"));
                let why = format!("cannot write the trend log {}: {e}", p.display());
                let first = self.trend_failure.is_none();
                self.trend_failure = Some(why.clone());
                first.then_some(why)
            }
        }
    }
}

/// Why the alarm log at `p` cannot be written.
fn describe(p: &Path, e: &std::io::Error) -> String {
    format!("cannot write the alarm log {}: {e}", p.display())
}

/// `line` and its newline, synced; a failed write is cut back to the file's length
/// before it, so no torn line stays behind.
fn write_synced(f: &mut File, buf: &mut Vec<u8>, line: &str) -> std::io::Result<()> {
    let before = f.metadata().map(|m| m.len()).ok();
    if let Err(e) = write_line(f, buf, line).and_then(|()| f.sync_data()) {
        if let Some(len) = before
            && f.metadata().is_ok_and(|m| m.is_file() && m.len() > len)
        {
            let _ = f.set_len(len);
        }
        return Err(e);
    }
    Ok(())
}

/// `line` and its newline in one write.
fn write_line(f: &mut File, buf: &mut Vec<u8>, line: &str) -> std::io::Result<()> {
    buf.clear();
    buf.extend_from_slice(line.as_bytes());
    buf.push(b'\n');
    f.write_all(buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_appended_whole_and_reopen_follows_a_rotation() {
        let dir = std::env::temp_dir().join(format!("gearwatch-logs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, t) = (dir.join("alarms.jsonl"), dir.join("trend.jsonl"));
        let _ = std::fs::remove_file(&a);
        let _ = std::fs::remove_file(&t);
        let mut logs = Logs::open(Some(a.clone()), Some(t.clone())).unwrap();
        assert_eq!(logs.alarm_line("{\"n\":1}"), None);
        assert_eq!(logs.trend_line("{\"n\":2}"), None);
        std::fs::rename(&a, dir.join("alarms.jsonl.1")).unwrap();
        logs.reopen().unwrap();
        assert_eq!(logs.alarm_line("{\"n\":3}"), None);
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "{\"n\":3}\n");
        assert_eq!(
            std::fs::read_to_string(dir.join("alarms.jsonl.1")).unwrap(),
            "{\"n\":1}\n"
        );
        assert_eq!(std::fs::read_to_string(&t).unwrap(), "{\"n\":2}\n");
    }

    /// A full device (a symlink to /dev/full): lines are kept in order and the failure
    /// reported once; when the path leads to a writable file again they are written.
    #[test]
    fn lines_that_cannot_be_written_are_kept_and_written_later() {
        let dir = std::env::temp_dir().join(format!("gearwatch-full-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (link, real) = (dir.join("alarms.jsonl"), dir.join("real.jsonl"));
        let _ = std::fs::remove_file(&link);
        let _ = std::fs::remove_file(&real);
        std::os::unix::fs::symlink("/dev/full", &link).unwrap();
        let mut logs = Logs::open(Some(link.clone()), None).unwrap();
        let first = logs.alarm_line("{\"n\":1}").expect("the failure reported");
        assert!(
            first.contains("alarm log") && first.contains("alarms.jsonl"),
            "{first}"
        );
        assert_eq!(logs.alarm_line("{\"n\":2}"), None, "reported once");
        assert_eq!(logs.retry(), None);
        assert_eq!(logs.alarm_trouble().1, 2);
        assert!(logs.alarm_trouble().0.is_some());
        // The path leads to a writable file again.
        std::fs::remove_file(&link).unwrap();
        std::os::unix::fs::symlink(&real, &link).unwrap();
        assert_eq!(logs.retry(), Some(2));
        assert_eq!(logs.alarm_trouble(), (None, 0));
        assert_eq!(logs.alarm_line("{\"n\":3}"), None);
        assert_eq!(
            std::fs::read_to_string(&real).unwrap(),
            "{\"n\":1}\n{\"n\":2}\n{\"n\":3}\n"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_unopenable_log_is_an_error_naming_the_path() {
        let e = Logs::open(Some("/nonexistent-dir/alarms.jsonl".into()), None).unwrap_err();
        assert!(
            e.to_string().contains("/nonexistent-dir/alarms.jsonl"),
            "{e}"
        );
    }
}
