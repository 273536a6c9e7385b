//! What iceoryx2 leaves in /dev/shm by design once every process of a prefix has
//! stopped: one `*.global_mgmt` segment per prefix (the node counter), which nothing
//! removes. An installation's prefix lives as long as the installation, so its one file is
//! harmless; a short-lived prefix (a test, a demo, a benchmark run) leaves one file per run.
//! [`remove_leftovers`] removes that file, and only when nothing else of the prefix is
//! left, that is when no process of the prefix can still be running.

use std::path::Path;

const SHM: &str = "/dev/shm";

/// Whether `name` is `prefix`'s own node-counter segment: the prefix, a 40-digit hex
/// hash, `_node.`, then anything ending in `.global_mgmt` (not a longer prefix's).
fn is_own_counter(name: &str, prefix: &str) -> bool {
    let Some(rest) = name.strip_prefix(prefix) else {
        return false;
    };
    let Some((hash, tail)) = rest.split_once('_') else {
        return false;
    };
    hash.len() == 40
        && hash.bytes().all(|b| b.is_ascii_hexdigit())
        && tail.starts_with("node.")
        && tail.ends_with(".global_mgmt")
}

/// Removes `prefix`'s node-counter segment from /dev/shm if it is the only file of the
/// prefix there; returns how many files were removed (0 or 1). Call it after every
/// process of the prefix has stopped. An empty prefix (iceoryx2's default) is left alone.
pub fn remove_leftovers(prefix: &str) -> std::io::Result<usize> {
    remove_leftovers_in(Path::new(SHM), prefix)
}

fn remove_leftovers_in(dir: &Path, prefix: &str) -> std::io::Result<usize> {
    if prefix.is_empty() {
        return Ok(0);
    }
    let mut counters = Vec::new();
    for e in std::fs::read_dir(dir)? {
        let name = e?.file_name().to_string_lossy().into_owned();
        if is_own_counter(&name, prefix) {
            counters.push(name);
        } else if name.starts_with(prefix) && !counters_of_longer_prefix(&name, prefix) {
            // Something of this prefix is still there: a process may be running.
            return Ok(0);
        }
    }
    for c in &counters {
        std::fs::remove_file(dir.join(c))?;
    }
    Ok(counters.len())
}

/// A longer prefix's own node counter (`<prefix>more_<hash>_node...global_mgmt`): not a
/// sign that anything of `prefix` runs.
fn counters_of_longer_prefix(name: &str, prefix: &str) -> bool {
    name.ends_with(".global_mgmt") && name.len() > prefix.len() && !is_own_counter(name, prefix)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HASH: &str = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5";

    #[test]
    fn only_the_prefixs_own_counter_goes_and_only_when_alone() {
        let dir = std::env::temp_dir().join(format!("gw-leftovers-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let own = format!("gwa_{HASH}_node.0_10_0.global_mgmt");
        let longer = format!("gwa_bench1_{HASH}_node.0_10_0.global_mgmt");
        let data = format!("gwa_{HASH}_123.data");
        for f in [&own, &longer, &data] {
            std::fs::write(dir.join(f), b"").unwrap();
        }
        // A data segment of the prefix: something may run, nothing is removed.
        assert_eq!(remove_leftovers_in(&dir, "gwa_").unwrap(), 0);
        assert!(dir.join(&own).exists());
        std::fs::remove_file(dir.join(&data)).unwrap();
        assert_eq!(remove_leftovers_in(&dir, "gwa_").unwrap(), 1);
        assert!(!dir.join(&own).exists());
        // The longer prefix's counter is its own business.
        assert!(dir.join(&longer).exists());
        assert_eq!(remove_leftovers_in(&dir, "gwa_bench1_").unwrap(), 1);
        assert_eq!(remove_leftovers_in(&dir, "").unwrap(), 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
