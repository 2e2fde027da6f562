//! What a command may write, so that nothing a user typed loses data.
//!
//! Three kinds of output, three rules:
//! - a **new file** (`collect --out`, `eval --out`): refused when it exists, unless `--force`;
//! - a **run directory** (`train … --out`): absent or empty, or a run to continue with
//!   `--resume`; anything else (a finished run, a directory of other files) unless `--force`;
//! - **files in a directory** that other things may share (`report`, `render --out`, `sweep
//!   --out`): a file may be replaced only when the directory's manifest `.wiresort-outputs.json`
//!   says wiresort wrote it there ([`OwnedFiles`]), unless `--force`.

use crate::options::{FORCE, RESUME};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::{OutputError, atomic_write, io_err};

/// The manifest of the files wiresort wrote into a directory.
pub const MANIFEST: &str = ".wiresort-outputs.json";

/// Refuses an existing `path` unless `force` (then it is replaced: write it atomically).
pub fn check_new_file(path: &Path, force: bool) -> Result<(), OutputError> {
    if path.is_dir() {
        return Err(OutputError::Exists {
            path: path.to_path_buf(),
            reason: "is a directory; give a file name".into(),
        });
    }
    if path.exists() && !force {
        return Err(OutputError::Exists {
            path: path.to_path_buf(),
            reason: format!("already exists; choose another file, or replace it with {FORCE}"),
        });
    }
    Ok(())
}

/// Whether `dir` exists and holds any entry.
fn non_empty(dir: &Path) -> Result<bool, OutputError> {
    if !dir.exists() {
        return Ok(false);
    }
    if !dir.is_dir() {
        return Err(OutputError::Exists {
            path: dir.to_path_buf(),
            reason: "is a file; give a directory".into(),
        });
    }
    Ok(std::fs::read_dir(dir).map_err(io_err(dir))?.next().is_some())
}

/// Checks that a trainer may write its run into `dir`. `state` is the file of a resumable run
/// (e.g. `train_state.safetensors`). With `resume` the trainer checks the run itself; without it,
/// `dir` must be absent or empty, or `force` given (the caller then starts over, replacing files
/// of the same names and leaving others alone).
pub fn check_run_dir(dir: &Path, resume: bool, force: bool, state: &str) -> Result<(), OutputError> {
    if resume || !non_empty(dir)? || force {
        return Ok(());
    }
    let reason = if dir.join(state).is_file() {
        format!(
            "already holds a run; pass {RESUME} to continue it, {FORCE} to start over in it, or choose another directory"
        )
    } else if dir.join("config.json").is_file() {
        format!(
            "already holds a finished run (or other files); choose another directory, or pass {FORCE} to overwrite it"
        )
    } else {
        format!(
            "exists, is not empty and is not a wiresort run; choose another directory, or pass {FORCE} to write into it (files of the same names are replaced)"
        )
    };
    Err(OutputError::Exists { path: dir.to_path_buf(), reason })
}

/// The files (and sub-directories) wiresort created in one directory, read from and kept in its
/// manifest [`MANIFEST`].
#[derive(Debug)]
pub struct OwnedFiles {
    dir: PathBuf,
    names: BTreeSet<String>,
    force: bool,
    /// The directory had a manifest when opened.
    had_manifest: bool,
    /// Existing files count as wiresort's (a directory written before manifests existed, that
    /// the caller recognised as its own).
    adopt: bool,
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    files: BTreeSet<String>,
}

impl OwnedFiles {
    /// Reads `dir`'s manifest (none yet: nothing is owned). `force` lets [`OwnedFiles::claim`]
    /// replace files wiresort did not write.
    pub fn open(dir: &Path, force: bool) -> Result<Self, OutputError> {
        let path = dir.join(MANIFEST);
        let had_manifest = path.is_file();
        let names = if had_manifest {
            let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
            let m: Manifest = serde_json::from_str(&text).map_err(|e| OutputError::Io {
                path: path.clone(),
                message: format!("invalid manifest ({e}); delete it to start over"),
            })?;
            m.files
        } else {
            BTreeSet::new()
        };
        Ok(Self { dir: dir.to_path_buf(), names, force, had_manifest, adopt: false })
    }

    /// Treats existing files as wiresort's when the directory has no manifest and `legacy` says
    /// the caller recognised it as written by a wiresort from before manifests (e.g. its
    /// `report.md` starts with the report's own title). No effect on a directory with a manifest.
    pub fn adopting_legacy(mut self, legacy: bool) -> Self {
        self.adopt = legacy && !self.had_manifest;
        self
    }

    /// Whether `name` was written by wiresort.
    pub fn owns(&self, name: &str) -> bool {
        self.names.contains(name)
    }

    /// The path of `name` in the directory, recorded in the manifest before anything is written
    /// ([`OwnedFiles::check`] then [`OwnedFiles::record`]).
    pub fn claim(&mut self, name: &str) -> Result<PathBuf, OutputError> {
        let path = self.check(name)?;
        self.record(name)?;
        Ok(path)
    }

    /// The path of `name` in the directory if wiresort may write it: refused when it exists and
    /// was not written by wiresort (unless `force`). Records nothing.
    pub fn check(&self, name: &str) -> Result<PathBuf, OutputError> {
        let path = self.dir.join(name);
        if path.exists() && !self.owns(name) && !self.force && !self.adopt {
            let why = if self.had_manifest {
                format!("was not written by wiresort (not in {MANIFEST})")
            } else {
                format!(
                    "was not written by wiresort as far as it can tell (the directory has no {MANIFEST}: its files were written by hand or by a wiresort from before manifests)"
                )
            };
            return Err(OutputError::Exists {
                path,
                reason: format!("{why}; move it away or pass {FORCE} to replace it"),
            });
        }
        Ok(path)
    }

    /// Records `name` in the manifest as written by wiresort.
    pub fn record(&mut self, name: &str) -> Result<(), OutputError> {
        if self.names.insert(name.to_string()) {
            std::fs::create_dir_all(&self.dir).map_err(io_err(&self.dir))?;
            let m = Manifest { files: self.names.clone() };
            let text = serde_json::to_string_pretty(&m).expect("manifest serialises");
            atomic_write(&self.dir.join(MANIFEST), text.as_bytes())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scratch;

    #[test]
    fn new_file_needs_force_to_replace() {
        let d = scratch("file");
        let p = d.join("demos.h5");
        check_new_file(&p, false).unwrap();
        std::fs::write(&p, b"precious").unwrap();
        let e = check_new_file(&p, false).unwrap_err().to_string();
        assert!(e.contains("demos.h5") && e.contains("--force"), "{e}");
        check_new_file(&p, true).unwrap();
        assert!(check_new_file(&d, true).is_err(), "a directory is never a file");
        std::fs::remove_dir_all(d).ok();
    }

    #[test]
    fn run_dir_rules() {
        let d = scratch("run");
        let run = d.join("run");
        check_run_dir(&run, false, false, "state").unwrap(); // absent
        std::fs::create_dir_all(&run).unwrap();
        check_run_dir(&run, false, false, "state").unwrap(); // empty
        std::fs::write(run.join("notes.txt"), b"mine").unwrap();
        let e = check_run_dir(&run, false, false, "state").unwrap_err().to_string();
        assert!(e.contains("not a wiresort run"), "{e}");
        std::fs::write(run.join("config.json"), b"{}").unwrap();
        let e = check_run_dir(&run, false, false, "state").unwrap_err().to_string();
        assert!(e.contains("finished run"), "{e}");
        std::fs::write(run.join("state"), b"").unwrap();
        let e = check_run_dir(&run, false, false, "state").unwrap_err().to_string();
        assert!(e.contains("--resume"), "{e}");
        check_run_dir(&run, true, false, "state").unwrap();
        check_run_dir(&run, false, true, "state").unwrap();
        std::fs::remove_dir_all(d).ok();
    }

    #[test]
    fn owned_files_replace_only_their_own() {
        let d = scratch("owned");
        std::fs::write(d.join("report.md"), b"the user's notes").unwrap();
        let mut o = OwnedFiles::open(&d, false).unwrap();
        let e = o.claim("report.md").unwrap_err().to_string();
        assert!(e.contains("not written by wiresort"), "{e}");
        let p = o.claim("plot.png").unwrap();
        std::fs::write(&p, b"png").unwrap();
        // A second run (a new process) may replace what the first wrote.
        let mut again = OwnedFiles::open(&d, false).unwrap();
        assert!(again.owns("plot.png"));
        again.claim("plot.png").unwrap();
        assert!(again.claim("report.md").is_err());
        OwnedFiles::open(&d, true).unwrap().claim("report.md").unwrap();
        assert!(OwnedFiles::open(&d, false).unwrap().owns("report.md"));
        // A directory from before manifests, recognised by its caller, is adopted; one with a
        // manifest is not.
        let legacy = scratch("legacy");
        std::fs::write(legacy.join("report.md"), b"# wiresort BC run").unwrap();
        assert!(OwnedFiles::open(&legacy, false).unwrap().claim("report.md").is_err());
        OwnedFiles::open(&legacy, false).unwrap().adopting_legacy(true).claim("report.md").unwrap();
        std::fs::write(legacy.join("notes.md"), b"mine").unwrap();
        assert!(OwnedFiles::open(&legacy, false).unwrap().adopting_legacy(true).claim("notes.md").is_err());
        std::fs::remove_dir_all(legacy).ok();
        std::fs::write(d.join(MANIFEST), b"{\"files\": 3}").unwrap();
        let e = OwnedFiles::open(&d, false).unwrap_err().to_string();
        assert!(e.contains(MANIFEST) && e.contains("invalid manifest"), "{e}");
        std::fs::remove_dir_all(d).ok();
    }
}
