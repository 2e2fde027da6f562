//! Paired comparison of two policies evaluated on the same resets (e.g. a refined policy against
//! its base): success of each with its Wilson interval, the episodes the second fixes and breaks,
//! the exact McNemar p of that difference, and each policy's failures by the phase they ended in.
//!
//! Inputs are `wiresort eval` JSON files (`per_episode[*].seed`, `.success`, `.final_phase`);
//! episodes are matched by their reset seed, so the two files must hold the same resets.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::stats::{mcnemar_exact, wilson};
use crate::{ReportError, input, read_json};

/// One episode of an evaluation file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Outcome {
    /// Reset seed.
    pub seed: u64,
    /// Success.
    pub success: bool,
    /// Phase a failed episode ended in (absent for successes and for the expert).
    #[serde(default)]
    pub final_phase: Option<String>,
}

/// The episodes of an evaluation JSON file, in file order.
pub fn read_outcomes(path: &Path) -> Result<Vec<Outcome>, ReportError> {
    let v = read_json(path)?;
    let per = v.get("per_episode").ok_or_else(|| input(path)("`per_episode` is missing".into()))?;
    serde_json::from_value(per.clone()).map_err(|e| input(path)(format!("`per_episode`: {e}")))
}

/// One policy's side of a comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Side {
    /// The evaluation files.
    pub files: Vec<PathBuf>,
    /// Successful episodes.
    pub successes: usize,
    /// 95 % Wilson interval of the success rate.
    pub interval: (f64, f64),
    /// Failed episodes by final phase (`unknown` where the file names none).
    pub failures_by_phase: BTreeMap<String, usize>,
}

/// A paired comparison of policy A (e.g. the base) and policy B (e.g. the refined policy).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Paired {
    /// Label of the pair group (e.g. the evaluation seeds), as given.
    pub label: String,
    /// Episodes (pairs).
    pub episodes: usize,
    /// Policy A.
    pub a: Side,
    /// Policy B.
    pub b: Side,
    /// Resets A fails and B solves.
    pub fixed: usize,
    /// Resets A solves and B fails.
    pub broken: usize,
    /// Two-sided exact McNemar p of fixed against broken.
    pub p_value: f64,
}

fn side(files: &[PathBuf], outcomes: &[Outcome]) -> Side {
    let successes = outcomes.iter().filter(|o| o.success).count();
    let mut failures_by_phase = BTreeMap::new();
    for o in outcomes.iter().filter(|o| !o.success) {
        *failures_by_phase.entry(o.final_phase.clone().unwrap_or_else(|| "unknown".into())).or_default() += 1;
    }
    Side { files: files.to_vec(), successes, interval: wilson(successes, outcomes.len()), failures_by_phase }
}

/// Pairs the episodes of the A files with those of the B files (the i-th A file with the i-th B
/// file, matched by reset seed) and pools them. Errors name the file whose resets differ.
pub fn compare(label: &str, a_files: &[PathBuf], b_files: &[PathBuf]) -> Result<Paired, ReportError> {
    if a_files.len() != b_files.len() || a_files.is_empty() {
        let path = a_files.first().or(b_files.first()).cloned().unwrap_or_default();
        return Err(ReportError::Input {
            path,
            message: format!(
                "a paired comparison needs one B file per A file ({} A, {} B)",
                a_files.len(),
                b_files.len()
            ),
        });
    }
    let (mut a_all, mut b_all) = (Vec::new(), Vec::new());
    for (fa, fb) in a_files.iter().zip(b_files) {
        let (a, b) = (read_outcomes(fa)?, read_outcomes(fb)?);
        let by_seed: BTreeMap<u64, Outcome> = b.into_iter().map(|o| (o.seed, o)).collect();
        if by_seed.len() != a.len() {
            return Err(input(fb)(format!(
                "{} distinct resets, {} in {}: evaluate both on the same seed and episode count",
                by_seed.len(),
                a.len(),
                fa.display()
            )));
        }
        for o in a {
            let m = by_seed.get(&o.seed).ok_or_else(|| {
                input(fb)(format!("has no episode with reset seed {} of {}", o.seed, fa.display()))
            })?;
            b_all.push(m.clone());
            a_all.push(o);
        }
    }
    let pairs: Vec<(&Outcome, &Outcome)> = a_all.iter().zip(&b_all).collect();
    let fixed = pairs.iter().filter(|(a, b)| !a.success && b.success).count();
    let broken = pairs.iter().filter(|(a, b)| a.success && !b.success).count();
    Ok(Paired {
        label: label.into(),
        episodes: pairs.len(),
        a: side(a_files, &a_all),
        b: side(b_files, &b_all),
        fixed,
        broken,
        p_value: mcnemar_exact(fixed, broken),
    })
}

fn phases(s: &Side) -> String {
    if s.failures_by_phase.is_empty() {
        return "—".into();
    }
    s.failures_by_phase.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
}

/// A Markdown table of comparisons, one row each: A and B success with intervals, fixed / broken,
/// McNemar p, and the failures by phase of both.
pub fn markdown(rows: &[Paired], a_name: &str, b_name: &str) -> String {
    let mut s = format!(
        "| episodes | {a_name} | {b_name} | fixed / broken | McNemar p | {a_name} failures | {b_name} failures |\n|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let rate = |x: &Side| {
            format!(
                "{}/{} = {:.1} % ({:.1}–{:.1})",
                x.successes,
                r.episodes,
                100.0 * x.successes as f64 / r.episodes.max(1) as f64,
                100.0 * x.interval.0,
                100.0 * x.interval.1
            )
        };
        let _ = writeln!(
            s,
            "| {} ({}) | {} | {} | {} / {} | {:.3} | {} | {} |",
            r.episodes,
            r.label,
            rate(&r.a),
            rate(&r.b),
            r.fixed,
            r.broken,
            r.p_value,
            phases(&r.a),
            phases(&r.b)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval_file(dir: &Path, name: &str, episodes: &[(u64, bool, Option<&str>)]) -> PathBuf {
        let per: Vec<_> = episodes
            .iter()
            .map(|(seed, success, phase)| {
                serde_json::json!({"seed": seed, "success": success, "ret": 0.0, "length": 10, "final_phase": phase})
            })
            .collect();
        let path = dir.join(name);
        std::fs::write(&path, serde_json::json!({"success_rate": 0.5, "per_episode": per}).to_string())
            .unwrap();
        path
    }

    #[test]
    fn pairs_by_reset_seed_counts_fixed_and_broken_and_refuses_other_resets() {
        let dir = std::env::temp_dir().join(format!("wiresort_compare_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a = eval_file(
            &dir,
            "a.json",
            &[(1, false, Some("approach")), (2, true, None), (3, false, Some("lift"))],
        );
        // The same resets in another order: 1 fixed, 2 broken, 3 still failing.
        let b = eval_file(
            &dir,
            "b.json",
            &[(3, false, Some("approach")), (2, false, Some("place")), (1, true, None)],
        );
        let r = compare("seed 1000", std::slice::from_ref(&a), std::slice::from_ref(&b)).unwrap();
        assert_eq!((r.episodes, r.fixed, r.broken), (3, 1, 1));
        assert_eq!((r.a.successes, r.b.successes), (1, 1));
        assert_eq!(r.a.failures_by_phase, BTreeMap::from([("approach".into(), 1), ("lift".into(), 1)]));
        assert_eq!(r.b.failures_by_phase, BTreeMap::from([("approach".into(), 1), ("place".into(), 1)]));
        assert_eq!(r.p_value, 1.0);
        let md = markdown(&[r], "base", "refined");
        assert!(md.contains("| 3 (seed 1000) | 1/3 = 33.3 %") && md.contains("| 1 / 1 | 1.000 |"), "{md}");
        // Pooling two pairs adds their episodes.
        let pooled = compare("pooled", &[a.clone(), a.clone()], &[b.clone(), b.clone()]).unwrap();
        assert_eq!((pooled.episodes, pooled.fixed, pooled.broken), (6, 2, 2));
        let other = eval_file(&dir, "other.json", &[(1, true, None), (2, true, None), (9, true, None)]);
        let e = compare("x", std::slice::from_ref(&a), std::slice::from_ref(&other)).unwrap_err().to_string();
        assert!(e.contains("other.json") && e.contains("reset seed 3"), "{e}");
        let e = compare("x", std::slice::from_ref(&a), &[]).unwrap_err().to_string();
        assert!(e.contains("one B file per A file"), "{e}");
        let broken = dir.join("broken.json");
        std::fs::write(&broken, r#"{"per_episode": [{"seed": "x"}]}"#).unwrap();
        let e = read_outcomes(&broken).unwrap_err().to_string();
        assert!(e.contains("broken.json") && e.contains("per_episode"), "{e}");
        std::fs::remove_dir_all(dir).ok();
    }
}
