//! The repository stays one a user can clone: results/ within its size budget
//! (docs/architecture.md, "Results"). A row that does not belong to the benchmark keeps its
//! evaluations, config and command, not its weights.

use std::path::Path;

/// Bytes results/ may hold.
const RESULTS_BUDGET: u64 = 200 << 20;

fn size(p: &Path) -> u64 {
    let m = std::fs::symlink_metadata(p).unwrap();
    if m.is_dir() { std::fs::read_dir(p).unwrap().map(|e| size(&e.unwrap().path())).sum() } else { m.len() }
}

#[test]
fn results_stay_within_their_size_budget() {
    let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results");
    let total = size(&results);
    assert!(
        total <= RESULTS_BUDGET,
        "results/ holds {:.1} MiB, over its budget of {} MiB: keep weights for benchmark rows only",
        total as f64 / (1 << 20) as f64,
        RESULTS_BUDGET >> 20
    );
}
