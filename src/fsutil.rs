//! Atomic output files: everything irsbot writes (recordings, figures, results) is written
//! under a temporary name beside its target and renamed into place only when complete, so an
//! interrupted or failed run never leaves a half-written file under the final name.

use std::path::{Path, PathBuf};

/// The temporary name used while `path` is being written: `.<name>.partial-<pid><suffix>`
/// beside it (`suffix` keeps an extension a writer needs, e.g. `.png` for plotters).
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
}
