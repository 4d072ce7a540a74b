//! A fresh directory per test, and the repository config with edits.

use std::path::{Path, PathBuf};

use crate::error::Error;

/// The repository's platform config.
pub fn repo_config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/platform.toml")
}

/// A scratch directory for one test, emptied when created.
#[derive(Debug, Clone)]
pub struct Scratch {
    dir: PathBuf,
}

impl Scratch {
    /// `<tmp>/stewart-hil-e2e-<name>-<pid>`, created empty.
    pub fn new(name: &str) -> Result<Self, Error> {
        let dir =
            std::env::temp_dir().join(format!("stewart-hil-e2e-{name}-{}", std::process::id()));
        if dir.exists() {
            std::fs::remove_dir_all(&dir)
                .map_err(|e| Error::io(format!("empty {}", dir.display()), e))?;
        }
        std::fs::create_dir_all(&dir)
            .map_err(|e| Error::io(format!("create {}", dir.display()), e))?;
        Ok(Self { dir })
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// A path inside the directory.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Writes the repository config with each `(old, new)` text replaced once to
    /// `platform.toml` here; fails when an `old` text is not in the config.
    pub fn config(&self, replacements: &[(&str, &str)]) -> Result<PathBuf, Error> {
        let source = repo_config();
        let mut text = std::fs::read_to_string(&source)
            .map_err(|e| Error::io(format!("read {}", source.display()), e))?;
        for (old, new) in replacements {
            if !text.contains(old) {
                return Err(Error::io(
                    format!("the config has no `{old}`"),
                    std::io::Error::from(std::io::ErrorKind::InvalidData),
                ));
            }
            text = text.replacen(old, new, 1);
        }
        let path = self.path("platform.toml");
        std::fs::write(&path, text)
            .map_err(|e| Error::io(format!("write {}", path.display()), e))?;
        Ok(path)
    }
}
