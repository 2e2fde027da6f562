//! Closed-loop trace of a BC checkpoint (debugging aid):
//! `cargo run --release -p wiresort-policy --example closedloop -- RUN_DIR SEED`.

use std::path::PathBuf;

use wiresort_env::ObsLayout;
use wiresort_env::{Action, EnvConfig, WireSortEnv};
use wiresort_policy::load_policy;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(&a[0]);
    let sticks = wiresort_policy::checkpoint::load_meta(&dir).expect("checkpoint").obs_layout.sticks();
    let mut p = load_policy(&dir, tch::Device::Cpu, &ObsLayout::new(sticks)).expect("checkpoint");
    let seed: u64 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let mut env = WireSortEnv::new(EnvConfig::for_sticks(sticks)).expect("env");
    let mut obs = env.reset(seed).expect("reset");
    p.reset(0);
    for t in 0..200 {
        let act = p.act(&obs).expect("act");
        let s = env.privileged();
        if t % 5 == 0 || (34..46).contains(&t) {
            let fh = s.eef_mat[3].atan2(s.eef_mat[0]);
            let q = s.sticks[0].quat;
            let sy = (2.0 * (q[0] * q[3] + q[1] * q[2])).atan2(1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]));
            println!(
                "{t:>3} eef ({:+.3},{:+.3},{:.3}) fh {:+.2} stick ({:+.3},{:+.3}) yaw {:+.2} a [{}]",
                s.eef_pos[0],
                s.eef_pos[1],
                s.eef_pos[2],
                fh,
                s.sticks[0].pos[0],
                s.sticks[0].pos[1],
                sy,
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
