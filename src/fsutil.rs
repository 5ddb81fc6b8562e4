//! Atomic output files, the one helper every writer uses: recordings, figures, results and
//! the command line's outputs are written under a temporary name beside their target and
//! renamed into place only when complete, so an interrupted or failed run never leaves a
//! half-written file under the final name.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The temporary name used while `path` is being written: `.<name>.partial-<pid><suffix>`
/// beside it (`suffix` keeps an extension a writer needs, e.g. `.png`).
pub fn temp_path_beside(path: &Path, suffix: &str) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let tmp = format!(".{name}.partial-{}{suffix}", std::process::id());
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.join(tmp),
        _ => PathBuf::from(tmp),
    }
}

/// Writes `bytes` to `path` atomically: to [`temp_path_beside`], flushed to the disk, then
/// renamed into place. On failure the temporary file is removed and `path` is untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_path_beside(path, "");
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_temporary_name_sits_beside_the_target() {
        let pid = std::process::id();
        assert_eq!(
            temp_path_beside(Path::new("a/b/x.mcap"), ""),
            PathBuf::from(format!("a/b/.x.mcap.partial-{pid}"))
        );
        assert_eq!(
            temp_path_beside(Path::new("x.png"), ".png"),
            PathBuf::from(format!(".x.png.partial-{pid}.png"))
        );
    }

    #[test]
    fn a_failed_write_leaves_neither_file() {
        let dir = std::env::temp_dir().join(format!("irsbot-fsutil-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ok = dir.join("ok.txt");
        write_atomic(&ok, b"hello").unwrap();
        assert_eq!(std::fs::read(&ok).unwrap(), b"hello");
        assert!(!temp_path_beside(&ok, "").exists());
        // A target inside a missing directory cannot be written: an error, nothing left.
        let bad = dir.join("missing").join("x.txt");
        assert!(write_atomic(&bad, b"x").is_err());
        assert!(!bad.exists() && !temp_path_beside(&bad, "").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
