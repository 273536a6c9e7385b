//! The `--baseline` file: the detector's learnt baselines kept across restarts. The
//! detector layer gives their text form ([`Baselines::to_json`]); this file reads and
//! writes it durably. A save goes to a temporary file beside the target, is flushed to
//! the device (fsync), renamed over the target, and the directory is flushed too, so
//! that a crash or a power cut leaves the old file or the new one, never half of one.

use gearwatch_detect::baselines::Baselines;
use std::io::Write;
use std::path::Path;

/// Reads the baselines in `path`. The error names what was wrong with the file.
pub fn load(path: &Path) -> Result<Baselines, String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    Baselines::from_json(&text)
}

/// Writes every baseline to `path` (temporary file, fsync, rename, fsync of the folder).
pub fn save(baselines: &Baselines, path: &Path) -> Result<(), String> {
    let text = baselines.to_json()?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()
    };
    write().map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    // A directory opened read-only can be fsynced on Linux; it makes the rename durable.
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| format!("{}: {e}", dir.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A save replaces the file whole and leaves no temporary file; a missing file and a
    /// file that is not JSON are refused, named.
    #[test]
    fn saves_whole_and_refuses_what_is_not_a_baseline_file() {
        let dir = std::env::temp_dir().join(format!("gw-store-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("b.json");
        save(&Baselines::default(), &p).unwrap();
        assert!(load(&p).unwrap().is_empty());
        assert!(!dir.join("b.json.tmp").exists());
        std::fs::write(&p, "not json").unwrap();
        assert!(load(&p).unwrap_err().starts_with("not a baseline file"));
        assert!(load(&dir.join("absent.json")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
