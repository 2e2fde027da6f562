//! Lists the steps where the phase tracker (inferred order) disagrees with the expert
//! (debugging aid): `cargo run --release -p wiresort-oracle --example disagree -- EPISODES`.

use wiresort_env::{EnvConfig, WireSortEnv};
use wiresort_oracle::{OracleConfig, OrderMode, PhaseTracker, plan, run_expert};

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    let cfg = EnvConfig::for_sticks(2);
    let mut env = WireSortEnv::new(cfg.clone()).expect("env");
    for p in plan(OrderMode::Random, 2, 0, n) {
        let ep = run_expert(&mut env, &p, &OracleConfig::default()).expect("episode");
        let mut tr = PhaseTracker::for_env(OracleConfig::default(), &cfg, None);
        for t in 0..ep.len() {
            let (ph, a) = tr.update(&ep.obs[t]).expect("tracker");
            if std::env::var("VERBOSE").is_ok() && p.index < 3 && t < 8 {
                let o = &ep.obs[t];
                println!(
                    "   ep {} t {t} eef ({:+.3},{:+.3}) s0 ({:+.3},{:+.3}) s1 ({:+.3},{:+.3}) a [{:+.2} {:+.2}]",
                    p.index, o[35], o[36], o[50], o[51], o[60], o[61], ep.actions[t].0[0], ep.actions[t].0[1]
                );
            }
            if ph != ep.phases[t] || a as u8 != ep.actives[t] {
                println!(
                    "ep {} t {t}: expert {} s{} tracker {} s{a}",
                    p.index,
                    ep.phases[t].name(),
                    ep.actives[t],
                    ph.name()
                );
            }
        }
    }
}
