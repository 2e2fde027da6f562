//! Behaviour is preserved: committed checkpoints under results/ (a wire MLP-BC, a stick obs+phase
//! MLP-BC with the tracker, a residual TD3 run on a DPFM-BC base) evaluate to byte-identical JSON
//! as when their golden files were written (two episodes on seed 1000, `tests/golden/`).
//! `scripts/analysis/eval_regression.sh` compares every committed policy between two binaries.

use std::path::Path;
use std::process::Command;

#[test]
fn committed_checkpoints_evaluate_to_their_golden_json() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for run in ["w1_mlp_obs", "n2_random_mlp_obsphase_dart", "n1_residual_dpfm_weak_base"] {
        let dir = root.join("results").join(run);
        let o = Command::new(env!("CARGO_BIN_EXE_wiresort"))
            .args(["--quiet", "eval", "--checkpoint", dir.to_str().unwrap()])
            .args(["--episodes", "2", "--seed", "1000", "--workers", "1", "--json"])
            .output()
            .expect("runs the binary");
        assert!(o.status.success(), "{run}: {}", String::from_utf8_lossy(&o.stderr));
        let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/golden/eval_{run}_2ep.json"));
        let want = std::fs::read_to_string(&golden).unwrap();
        assert_eq!(
            String::from_utf8_lossy(&o.stdout),
            want,
            "{run} evaluates as it did ({})",
            golden.display()
        );
    }
}
