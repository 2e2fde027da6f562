//! An ensemble written as one checkpoint: `checkpoint.json` is the first member's with the
//! members' directories listed (`members/m0`, `members/m1`, …, copies of the members' files).

use std::path::{Path, PathBuf};

use crate::checkpoint::{META, load_meta};
use crate::ensemble::Ensemble;
use crate::error::PolicyError;

/// The members' sub-directory of an ensemble checkpoint.
pub const MEMBERS: &str = "members";

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PolicyError + '_ {
    move |e| PolicyError::Io { path: path.to_path_buf(), message: e.to_string() }
}

/// Writes the ensemble of the checkpoints `members` as one checkpoint into `dir`: checks that
/// they load together ([`Ensemble::load`], one task), copies each one's weights, metadata and
/// attached phase detector into `dir/members/mK`, and writes `dir/checkpoint.json` last, so an
/// interrupted write leaves nothing that loads. An existing checkpoint in `dir` is refused
/// unless `force` (its `checkpoint.json` is then removed first and its members replaced).
pub fn save(dir: &Path, members: &[PathBuf], force: bool) -> Result<(), PolicyError> {
    let meta_path = dir.join(META);
    if meta_path.exists() && !force {
        return Err(PolicyError::Checkpoint {
            path: meta_path,
            message: format!("exists (pass {} to replace it)", wiresort_io::options::FORCE),
        });
    }
    let metas = members.iter().map(|m| load_meta(m)).collect::<Result<Vec<_>, _>>()?;
    let Some(first) = metas.first() else {
        return Err(PolicyError::Invalid("an ensemble needs at least two members, got 0".into()));
    };
    for (m, meta) in members.iter().zip(&metas) {
        meta.check_single(m)?;
        if meta.task() != first.task() {
            return Err(PolicyError::Invalid(format!(
                "ensemble member {} was trained on another task than {}",
                m.display(),
                members[0].display()
            )));
        }
    }
    Ensemble::load(members, tch::Device::Cpu, &first.obs_layout)?;
    // A member inside dir/members is kept only at its own place: copying others over it first
    // would change it.
    let inside = dir.join(MEMBERS).canonicalize().ok();
    for (k, m) in members.iter().enumerate() {
        let own = dir.join(format!("{MEMBERS}/m{k}")).canonicalize().ok();
        let here = m.canonicalize().ok();
        if let (Some(i), Some(h)) = (&inside, &here)
            && h.starts_with(i)
            && own.as_ref() != Some(h)
        {
            return Err(PolicyError::Invalid(format!(
                "ensemble member {} lies in {} at another place than m{k}: copy it elsewhere first",
                m.display(),
                i.display()
            )));
        }
    }
    // The checkpoint being replaced stops being one before its members change.
    if meta_path.exists() {
        std::fs::remove_file(&meta_path).map_err(io(&meta_path))?;
    }
    let mut names = Vec::with_capacity(members.len());
    for (k, m) in members.iter().enumerate() {
        let name = format!("{MEMBERS}/m{k}");
        let dst = dir.join(&name);
        // A member trained in place (`train --members`) stays as it is.
        if dst.canonicalize().ok().is_some_and(|d| m.canonicalize().ok() == Some(d)) {
            names.push(name);
            continue;
        }
        if dst.exists() {
            std::fs::remove_dir_all(&dst).map_err(io(&dst))?;
        }
        crate::checkpoint::copy_checkpoint(m, &dst)?;
        names.push(name);
    }
    // Members of an ensemble this one replaces, beyond its own count.
    for k in members.len().. {
        let stale = dir.join(format!("{MEMBERS}/m{k}"));
        if !stale.exists() {
            break;
        }
        std::fs::remove_dir_all(&stale).map_err(io(&stale))?;
    }
    let meta = crate::CheckpointMeta { members: names, ..first.clone() };
    let text = serde_json::to_string_pretty(&meta).map_err(|e| PolicyError::Invalid(e.to_string()))?;
    wiresort_io::atomic_write(&meta_path, text.as_bytes())?;
    Ok(())
}
