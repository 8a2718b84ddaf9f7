//! Filesystem writes that must never leave a half-written file or folder.
//!
//! Owns: `write_atomic` (one file: a temporary sibling, then a rename) and
//! `write_dir_atomic` (a whole folder assembled under a temporary sibling name and
//! swapped into place). A reader sees the old content or the new, never a mix; a
//! failure leaves the old content untouched and removes the temporaries.
//!
//! Used by `dataset` (dataset CSV export) and `report` (run folders, reports), and
//! by the CLI for its own output folders. Must not: import anything else of the
//! crate, or know what the bytes mean — it is the bottom of the module graph.

use std::io;
use std::path::{Path, PathBuf};

fn unique_suffix() -> String {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    format!("{}-{nanos}", std::process::id())
}

fn sibling(path: &Path, tag: &str) -> PathBuf {
    let name = path.file_name().map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.{tag}-{}", unique_suffix()))
}

/// Write `bytes` to `path` via a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    let tmp = sibling(path, "tmp");
    let res = std::fs::write(&tmp, bytes).and_then(|_| std::fs::rename(&tmp, path));
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Replace the folder `dir` with one holding exactly `files` (name, bytes).
pub fn write_dir_atomic(dir: &Path, files: &[(String, Vec<u8>)]) -> io::Result<()> {
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    let tmp = sibling(dir, "tmp");
    let build = || -> io::Result<()> {
        std::fs::create_dir(&tmp)?;
        for (name, bytes) in files {
            let p = tmp.join(name);
            if let Some(parent) = p.parent() {
                std::fs::create_dir_all(parent)?;
            }
            std::fs::write(p, bytes)?;
        }
        Ok(())
    };
    if let Err(e) = build() {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let old = sibling(dir, "old");
    let had_old = dir.exists();
    if had_old {
        if let Err(e) = std::fs::rename(dir, &old) {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    }
    if let Err(e) = std::fs::rename(&tmp, dir) {
        if had_old {
            let _ = std::fs::rename(&old, dir);
        }
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    if had_old {
        let _ = std::fs::remove_dir_all(&old);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dir_swap_replaces_and_cleans_up() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("results").join("exp");
        write_dir_atomic(&dir, &[("a.txt".into(), b"1".to_vec()), ("sub/b.txt".into(), b"2".to_vec())]).unwrap();
        assert_eq!(std::fs::read(dir.join("sub/b.txt")).unwrap(), b"2");
        write_dir_atomic(&dir, &[("c.txt".into(), b"3".to_vec())]).unwrap();
        assert!(!dir.join("a.txt").exists(), "old files are gone");
        assert_eq!(std::fs::read(dir.join("c.txt")).unwrap(), b"3");
        let leftovers: Vec<_> = std::fs::read_dir(tmp.path().join("results")).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(leftovers, vec![std::ffi::OsString::from("exp")]);
    }

    #[test]
    fn atomic_file_write() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("d/x.csv");
        write_atomic(&p, b"hello").unwrap();
        write_atomic(&p, b"bye").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"bye");
        assert_eq!(std::fs::read_dir(tmp.path().join("d")).unwrap().count(), 1);
    }
}
