//! A sweep's results across seeds: one group per combination of axis values.

use std::path::Path;

use serde::Serialize;

use crate::state::point_result;
use crate::stats::MeanInterval;
use crate::{SweepError, SweepSpec};

/// File of the summary in the sweep directory.
pub const SUMMARY_JSON: &str = "summary.json";

/// The summary as a Markdown table: per grid point, the seeds' successes, their mean, standard
/// deviation and 95 % t-interval of the mean.
pub fn markdown(groups: &[GroupSummary]) -> String {
    let mut s = String::from(
        "| grid point | seeds | success per seed | mean | std | 95 % interval |\n|---|---|---|---|---|---|\n",
    );
    let pct = |x: f64| if x.is_nan() { "-".to_string() } else { format!("{:.1} %", 100.0 * x) };
    for g in groups {
        let per: Vec<String> =
            g.seeds.iter().zip(&g.success).map(|(s, x)| format!("{s}: {:.0} %", 100.0 * x)).collect();
        let missing = if g.missing > 0 { format!(" ({} missing)", g.missing) } else { String::new() };
        let m = &g.stats;
        let interval = if m.half_width.is_nan() {
            "-".to_string()
        } else {
            format!(
                "{:.1}–{:.1} %",
                100.0 * (m.mean - m.half_width).max(0.0),
                100.0 * (m.mean + m.half_width).min(1.0)
            )
        };
        s += &format!(
            "| {} | {}{missing} | {} | {} | {} | {interval} |\n",
            g.group,
            g.seeds.len(),
            per.join(", "),
            pct(m.mean),
            pct(m.std),
        );
    }
    s
}

/// The seeds of one grid point.
#[derive(Debug, Clone, Serialize)]
pub struct GroupSummary {
    /// Axis values, `flag=value, …` (`-` without axes).
    pub group: String,
    /// Seeds with a result, in the spec's order.
    pub seeds: Vec<u64>,
    /// Success rate of each of those seeds.
    pub success: Vec<f64>,
    /// Episodes of each.
    pub episodes: Vec<usize>,
    /// Points of the group without a result yet.
    pub missing: usize,
    /// Success across seeds: mean, std and 95 % t-interval.
    pub stats: MeanInterval,
    /// Mean return across seeds.
    pub return_mean: f64,
}

/// One [`GroupSummary`] per grid point, in the spec's order.
pub fn summarise(spec: &SweepSpec, dir: &Path) -> Result<Vec<GroupSummary>, SweepError> {
    let mut groups: Vec<(GroupSummary, Vec<f64>)> = Vec::new();
    for p in &spec.points {
        let label = spec.group_label(p);
        let at = match groups.iter().position(|(g, _)| g.group == label) {
            Some(i) => i,
            None => {
                let empty = GroupSummary {
                    group: label,
                    seeds: vec![],
                    success: vec![],
                    episodes: vec![],
                    missing: 0,
                    stats: MeanInterval::of(&[]),
                    return_mean: f64::NAN,
                };
                groups.push((empty, vec![]));
                groups.len() - 1
            }
        };
        let (g, returns) = &mut groups[at];
        match point_result(dir, p)? {
            Some(r) => {
                g.seeds.push(p.seed);
                g.success.push(r.success);
                g.episodes.push(r.episodes);
                returns.push(r.return_mean);
            }
            None => g.missing += 1,
        }
    }
    Ok(groups
        .into_iter()
        .map(|(mut g, returns)| {
            g.stats = MeanInterval::of(&g.success);
            g.return_mean = returns.iter().sum::<f64>() / returns.len() as f64;
            g
        })
        .collect())
}
