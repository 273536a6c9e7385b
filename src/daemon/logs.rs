//! The detector's alarm and trend logs: JSON lines appended to files that SIGHUP reopens
//! (for log rotation). Each machine's loop holds its own handles; every line is written
//! with one `write` on an `O_APPEND` file, so lines of several machines never interleave.
//! Alarm lines are synced to disk before the alarm is published.

use super::DaemonError;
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
}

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

    /// One complete alarm line, on disk before returning.
    pub fn alarm_line(&mut self, line: &str) -> std::io::Result<()> {
        if let Some(f) = &mut self.alarm {
            write_line(f, &mut self.buf, line)?;
            f.sync_data()?;
        }
        Ok(())
    }

    /// One complete trend line.
    pub fn trend_line(&mut self, line: &str) -> std::io::Result<()> {
        match &mut self.trend {
            Some(f) => write_line(f, &mut self.buf, line),
            None => Ok(()),
        }
    }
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
        logs.alarm_line("{\"n\":1}").unwrap();
        logs.trend_line("{\"n\":2}").unwrap();
        std::fs::rename(&a, dir.join("alarms.jsonl.1")).unwrap();
        logs.reopen().unwrap();
        logs.alarm_line("{\"n\":3}").unwrap();
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "{\"n\":3}\n");
        assert_eq!(
            std::fs::read_to_string(dir.join("alarms.jsonl.1")).unwrap(),
            "{\"n\":1}\n"
        );
        assert_eq!(std::fs::read_to_string(&t).unwrap(), "{\"n\":2}\n");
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
