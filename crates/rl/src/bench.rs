//! Throughput of the RL updates against this machine's matmul peak (`wiresort bench rl`).
//!
//! FLOPs are counted analytically: a dense layer of a member on B rows costs 2·B·in·out forward
//! and twice that backward. A critic update is critic forward and backward (3F_c), the forward of
//! the `target_subset` of E target critics (F_c·subset/E) and target actor forward (F_a). An
//! actor update is actor forward and backward (3F_a), critic forward and backward to the 7 action
//! columns of its input only (2F_c less the first layer's gradient for the D observation columns:
//! the critic is frozen, so no weight gradients) and one more critic forward for the advantage on
//! [`ADVANTAGE_ROWS`](crate::agent::ADVANTAGE_ROWS) of the B rows.

use std::time::Instant;

use serde::Serialize;
use tch::{Device, Kind, Tensor};
use wiresort_env::Rng;

use crate::agent::Agent;
use crate::config::{Precision, RlConfig};
use crate::nets::EnsembleMlp;
use crate::replay::Batch;

/// Dense GFLOP/s of an n×n matmul in `kind` on the current thread count: the best of `reps`
/// timed products (clock boosts and neighbours make single timings vary by ±15 % here, and a
/// peak is a best case).
pub fn matmul_peak(kind: Kind, n: i64, reps: usize) -> f64 {
    let a = Tensor::randn([n, n], (Kind::Float, Device::Cpu)).to_kind(kind);
    let b = Tensor::randn([n, n], (Kind::Float, Device::Cpu)).to_kind(kind);
    let _ = a.matmul(&b);
    let best = (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            let _ = a.matmul(&b);
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    2.0 * (n * n * n) as f64 / best / 1e9
}

/// Forward FLOPs of an MLP ensemble.
pub fn mlp_flops(members: usize, rows: usize, dims: &[usize]) -> f64 {
    members as f64 * dims.windows(2).map(|w| 2.0 * rows as f64 * w[0] as f64 * w[1] as f64).sum::<f64>()
}

/// Timings of the updates for one config.
#[derive(Debug, Clone, Serialize)]
pub struct UpdateBench {
    /// ms per critic update.
    pub critic_ms: f64,
    /// ms per actor update.
    pub actor_ms: f64,
    /// ms of updates per env step (critic_updates critic + 1/actor_every actor updates).
    pub step_ms: f64,
    /// GFLOP per env step of updates.
    pub step_gflop: f64,
    /// Achieved GFLOP/s.
    pub gflops: f64,
}

fn random_batch(rows: usize, obs_dim: usize) -> Batch {
    let f = (Kind::Float, Device::Cpu);
    let act = || Tensor::rand([rows as i64, 7], f) * 2.0 - 1.0;
    Batch {
        obs: Tensor::randn([rows as i64, obs_dim as i64], f),
        base: act(),
        action: act(),
        reward: Tensor::randn([rows as i64, 1], f),
        next_obs: Tensor::randn([rows as i64, obs_dim as i64], f),
        next_base: act(),
        discount: Tensor::full([rows as i64, 1], 0.9, f),
    }
}

/// The median ms of `steps` timed calls of `f` after 5 untimed ones (the median, because
/// neighbours on a shared machine make single calls vary by tens of per cent).
fn median_ms(steps: usize, f: &mut dyn FnMut()) -> f64 {
    for _ in 0..5 {
        f();
    }
    let mut ms: Vec<f64> = (0..steps.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    ms[ms.len() / 2]
}

/// Median times of `steps` critic and actor updates of `cfg` on random batches (after 5 untimed ones).
pub fn bench_updates(cfg: &RlConfig, obs_dim: usize, steps: usize) -> UpdateBench {
    tch::manual_seed(0);
    let mut agent = Agent::new(cfg, obs_dim, Device::Cpu);
    let batch = random_batch(cfg.batch_size, obs_dim);
    let mut rng = Rng::from_seed(0);
    let critic_ms = median_ms(steps, &mut || {
        agent.update_critic(&batch, &mut rng);
    });
    let actor_ms = median_ms(steps, &mut || {
        agent.update_actor(&batch, &mut rng);
    });
    let mut dims = vec![obs_dim + 7];
    dims.extend(cfg.critic_widths());
    let fc = |out: usize| {
        let mut d = dims.clone();
        d.push(out);
        d
    };
    let b = cfg.batch_size;
    let f_c = mlp_flops(cfg.critics, b, &fc(1));
    let f_a = mlp_flops(1, b, &fc(7));
    let per_actor = 1.0 / cfg.actor_every as f64;
    let f_adv = mlp_flops(cfg.critics, b.min(crate::agent::ADVANTAGE_ROWS), &fc(1));
    // The first layer's input gradient for the observation columns, which the actor update skips.
    let f_obs_grad = mlp_flops(cfg.critics, b, &[obs_dim, cfg.critic_widths()[0]]);
    let step_gflop = (cfg.critic_updates as f64
        * ((3.0 + cfg.target_subset as f64 / cfg.critics as f64) * f_c + f_a)
        + per_actor * (3.0 * f_a + 2.0 * f_c - f_obs_grad + f_adv))
        / 1e9;
    let step_ms = cfg.critic_updates as f64 * critic_ms + per_actor * actor_ms;
    UpdateBench { critic_ms, actor_ms, step_ms, step_gflop, gflops: step_gflop / (step_ms / 1e3) }
}

/// ms per forward + backward of a critic ensemble.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct LayoutBench {
    /// One batched network, libtorch's autograd.
    pub batched: f64,
    /// `members` separate one-member networks, libtorch's autograd.
    pub separate: f64,
    /// One batched network, the fused forward and hand-written backward (`EnsembleMlp::backward`).
    pub manual: f64,
}

/// ms per forward + backward (weight gradients) of a critic ensemble of `members` as one batched
/// network (autograd and hand-written) and as `members` separate one-member networks.
pub fn bench_ensemble_layout(cfg: &RlConfig, obs_dim: usize, steps: usize) -> LayoutBench {
    let vs = tch::nn::VarStore::new(Device::Cpu);
    let input = obs_dim + 7;
    let x = Tensor::randn([cfg.batch_size as i64, input as i64], (Kind::Float, Device::Cpu));
    let batched =
        EnsembleMlp::new(&vs.root(), cfg.critics, input, cfg.critic_widths(), 1, None, cfg.precision);
    let separate: Vec<EnsembleMlp> = (0..cfg.critics)
        .map(|i| {
            EnsembleMlp::new(
                &(vs.root() / format!("s{i}")),
                1,
                input,
                cfg.critic_widths(),
                1,
                None,
                cfg.precision,
            )
        })
        .collect();
    let a = median_ms(steps, &mut || batched.forward(&x).sum(Kind::Float).backward());
    let b = median_ms(steps, &mut || {
        separate
            .iter()
            .map(|n| n.forward(&x).sum(Kind::Float))
            .fold(Tensor::from(0f32), |s, v| s + v)
            .backward()
    });
    let m = median_ms(steps, &mut || {
        let (y, tape) = batched.forward_tape(&x);
        let _ = batched.backward(&tape, &y.ones_like(), crate::nets::Need::Weights);
    });
    LayoutBench { batched: a, separate: b, manual: m }
}

/// The configs `wiresort bench rl` compares: the study's and the CPU preset, each in the given
/// precisions.
pub fn bench_configs(precisions: &[Precision]) -> Vec<(String, RlConfig)> {
    let mut out = Vec::new();
    for (name, c) in [("study", RlConfig::study()), ("cpu", RlConfig::cpu())] {
        for &p in precisions {
            out.push((format!("{name} {:?}", p).to_lowercase(), RlConfig { precision: p, ..c.clone() }));
        }
    }
    out
}
