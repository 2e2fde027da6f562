//! Closed-loop trace of a BC checkpoint (debugging aid):
//! `cargo run --release -p wiresort-policy --example closedloop -- RUN_DIR SEED [EVERY] [STEPS] [PHASE_MODEL]`.
//!
//! Prints every EVERY-th step (default 5, up to STEPS, default 500): grip-site position and yaw,
//! finger opening, each stick's position and yaw, the phase tracker's (phase, active stick) and
//! the policy's action. With PHASE_MODEL (a `train phase` run dir) an obs+phase policy takes its
//! context from that detector (as `eval --phase-model`); the printed phase stays the tracker's.

use std::path::PathBuf;

use wiresort_env::ObsLayout;
use wiresort_env::{Action, WireSortEnv};
use wiresort_oracle::{OracleConfig, PhaseTracker};
use wiresort_policy::load_policy;

fn yaw(q: [f64; 4]) -> f64 {
    (2.0 * (q[0] * q[3] + q[1] * q[2])).atan2(1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]))
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(&a[0]);
    let arg = |i: usize, d: u64| a.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (seed, every, steps) = (arg(1, 0), arg(2, 5) as usize, arg(3, 500) as usize);
    // The task the checkpoint was trained on (sticks or wires).
    let cfg = wiresort_policy::checkpoint::load_meta(&dir).expect("checkpoint").task();
    let mut p = load_policy(&dir, tch::Device::Cpu, &ObsLayout::for_config(&cfg)).expect("checkpoint");
    let mut env = WireSortEnv::new(cfg.clone()).expect("env");
    let mut tracker = PhaseTracker::for_env(OracleConfig::for_env(&cfg), &cfg, None);
    let mut obs = env.reset(seed).expect("reset");
    if let Some(d) = a.get(4) {
        p.set_phase_source(&wiresort_policy::PhaseSourceSpec::Learned(PathBuf::from(d))).expect("detector");
    }
    p.reset(0);
    for t in 0..steps {
        let (phase, active) = tracker.update(&obs).expect("tracker");
        let act = p.act(&obs).expect("act");
        let s = env.privileged();
        if t % every == 0 {
            let mut st: Vec<String> = s
                .sticks
                .iter()
                .map(|k| format!("({:+.3},{:+.3},{:.3} {:+.2})", k.pos[0], k.pos[1], k.pos[2], yaw(k.quat)))
                .collect();
            st.extend(s.wires.iter().map(|w| {
                format!(
                    "(grasp {:+.3},{:+.3},{:.4} {:+.2})",
                    w.grasp[0], w.grasp[1], w.grasp[2], w.grasp_heading
                )
            }));
            println!(
                "{t:>3} eef ({:+.3},{:+.3},{:.3} {:+.2}) w {:.3} {} s{active} sticks {} a [{}]",
                s.eef_pos[0],
                s.eef_pos[1],
                s.eef_pos[2],
                s.eef_mat[3].atan2(s.eef_mat[0]),
                s.gripper_width,
                phase.name(),
                st.join(" "),
                act.iter().map(|x| format!("{x:+.2}")).collect::<Vec<_>>().join(" ")
            );
        }
        let step = env.step(&Action(act)).expect("step");
        let done = step.done();
        obs = step.obs;
        if done {
            println!("done at {t}: success {}", step.success);
            break;
        }
    }
}
