//! How well an RL run's critic knows the policy's returns (debugging aid):
//! `cargo run --release -p wiresort-rl --example critic_accuracy -- RUN_DIR [EPISODES] [EVAL_SEED]`.
//!
//! Rolls the policy out (no exploration) from the first EPISODES (default 20) held-out resets of
//! EVAL_SEED (default 1000) with `trace::trace_rollout`, and compares, step by step, the critic's
//! Q(s, a) (mean over its members) with the discounted return G_t = Σ_j γ^j r_{t+j} the rollout
//! really collected (γ from the run's config.json). A successful episode terminates, so G_t is
//! exact; a truncated one bootstraps in training, so its last 100 steps (whose missing tail
//! weighs γ^100 ≈ 5 % and more) are left out. Prints the mean Q, mean G, mean bias Q − G and the
//! RMSE for successful and failed episodes, and the mean advantage Q(s, a) − Q(s, a_base).

use std::path::PathBuf;

fn main() {
    tch::set_num_threads(1);
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(a.first().expect("RUN_DIR"));
    let episodes: usize = a.get(1).map_or(20, |s| s.parse().expect("EPISODES"));
    let eval_seed: u64 = a.get(2).map_or(1000, |s| s.parse().expect("EVAL_SEED"));
    let path = dir.join("config.json");
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("config.json"))
            .expect("config.json: JSON");
    // The run's RL config, typed (unknown fields are errors, as for the trainer).
    let rl: wiresort_rl::RlConfig =
        serde_json::from_value(config["rl"].clone()).expect("config.json: field `rl`");
    let gamma = rl.gamma;
    let env = wiresort_rl::policy::run_task(&dir).expect("run dir");
    // [successful, failed]: (steps, Σq, Σg, Σ(q−g)², Σadvantage, episodes)
    let mut acc = [(0usize, 0.0, 0.0, 0.0, 0.0, 0usize); 2];
    for i in 0..episodes {
        let seed = wiresort_eval::eval_seed(eval_seed, i);
        let (steps, success) = wiresort_rl::trace::trace_rollout(&dir, &env, seed).expect("rollout");
        let mut g = vec![0.0; steps.len() + 1];
        for t in (0..steps.len()).rev() {
            g[t] = steps[t].reward + gamma * g[t + 1];
        }
        let kept = if success { steps.len() } else { steps.len().saturating_sub(100) };
        let s = &mut acc[usize::from(!success)];
        s.5 += 1;
        for (t, st) in steps.iter().take(kept).enumerate() {
            s.0 += 1;
            s.1 += st.q_final;
            s.2 += g[t];
            s.3 += (st.q_final - g[t]).powi(2);
            s.4 += st.advantage;
        }
        println!("episode {i} (reset seed {seed}): success {success}, {} steps", steps.len());
    }
    println!("{}: γ {gamma}, {episodes} episodes of eval seed {eval_seed}", dir.display());
    for (name, s) in ["successful", "failed"].iter().zip(acc) {
        if s.0 == 0 {
            println!("  {name}: none");
            continue;
        }
        let n = s.0 as f64;
        println!(
            "  {name}: {} episodes, {} steps: mean Q {:.2}, mean G {:.2}, bias Q − G {:+.2}, RMSE {:.2}, advantage {:+.4}",
            s.5,
            s.0,
            s.1 / n,
            s.2 / n,
            (s.1 - s.2) / n,
            (s.3 / n).sqrt(),
            s.4 / n
        );
    }
}
