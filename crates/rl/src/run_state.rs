//! The resumable state of an online run: `train_state.safetensors` (agent, optimiser moments,
//! online replay) and `train_state.json` (step counters, RNG states, the open logging window, the
//! length of `metrics.jsonl`), written atomically and checked against each other on load.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::agent::Agent;
use crate::config::RlConfig;
use crate::error::{RlError, io};
use crate::records::Window;
use crate::replay::Replay;

/// Training-state tensors.
pub const STATE: &str = "train_state.safetensors";
/// Training-state scalars.
pub const STATE_JSON: &str = "train_state.json";

/// Scalars of the resumable state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Progress {
    pub(crate) env_steps: u64,
    pub(crate) episodes: u64,
    pub(crate) worker_episodes: Vec<u64>,
    pub(crate) last_checkpoint: u64,
    pub(crate) next_log: u64,
    pub(crate) next_eval: u64,
    pub(crate) explore_rng: [u64; 4],
    pub(crate) batch_rng: [u64; 4],
    pub(crate) update_rng: [u64; 4],
    pub(crate) window: Window,
    pub(crate) metrics_len: u64,
    /// Wall seconds of training up to the last log record.
    pub(crate) wall_s: f64,
}

pub(crate) fn save_state(dir: &Path, agent: &Agent, online: &Replay, p: &Progress) -> Result<(), RlError> {
    let mut named = agent.to_named();
    named.extend(online.to_named("online"));
    named.push(("progress.env_steps".into(), Tensor::from_slice(&[p.env_steps as i64])));
    let cpu: Vec<(String, Tensor)> = named.into_iter().map(|(k, t)| (k, t.to_device(Device::Cpu))).collect();
    let path = dir.join(STATE);
    let tmp = dir.join(format!(".{STATE}.tmp"));
    Tensor::write_safetensors(&cpu, &tmp)?;
    std::fs::rename(&tmp, &path).map_err(io(&path))?;
    let text = serde_json::to_string_pretty(p).map_err(|e| RlError::Config(e.to_string()))?;
    Ok(wiresort_io::atomic_write(&dir.join(STATE_JSON), text.as_bytes())?)
}

pub(crate) fn load_state(
    dir: &Path,
    agent: &mut Agent,
    online: &mut Replay,
    cfg: &RlConfig,
) -> Result<Progress, RlError> {
    let jpath = dir.join(STATE_JSON);
    let text = std::fs::read_to_string(&jpath).map_err(io(&jpath))?;
    let p: Progress = serde_json::from_str(&text)
        .map_err(|e| RlError::Checkpoint { path: jpath.clone(), message: format!("invalid: {e}") })?;
    let path = dir.join(STATE);
    let named: BTreeMap<String, Tensor> = Tensor::read_safetensors(&path)
        .map_err(|e| RlError::Checkpoint { path: path.clone(), message: format!("cannot read: {e}") })?
        .into_iter()
        .collect();
    let stamp = named.get("progress.env_steps").map(|t| t.int64_value(&[0]) as u64);
    if stamp != Some(p.env_steps) {
        return Err(RlError::Checkpoint {
            path,
            message: format!(
                "holds env step {stamp:?} but {} says {}: the pair is inconsistent",
                jpath.display(),
                p.env_steps
            ),
        });
    }
    agent.load_named(&named, &path)?;
    *online = Replay::from_named(&named, "online", agent.obs_dim(), cfg.buffer_capacity, &path)?;
    if p.worker_episodes.len() != cfg.envs {
        return Err(RlError::Checkpoint {
            path: jpath,
            message: format!("has {} environments, the config {}", p.worker_episodes.len(), cfg.envs),
        });
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nstep::Transition;
    use wiresort_env::Rng;

    fn state(dir: &Path) -> (RlConfig, Agent, Replay, Progress) {
        let cfg = RlConfig { hidden: vec![8, 8], envs: 2, buffer_capacity: 16, ..RlConfig::cpu() };
        let agent = Agent::new(&cfg, 3, Device::Cpu);
        let mut online = Replay::new(3, cfg.buffer_capacity);
        for k in 0..5 {
            let v = k as f32;
            online.push(&Transition {
                obs: vec![v, 1.0, 2.0],
                base: [0.1 * v; 7],
                action: [-0.1 * v; 7],
                reward: v,
                next_obs: vec![v + 1.0, 1.0, 2.0],
                next_base: [0.2; 7],
                discount: 0.99,
            });
        }
        let p = Progress {
            env_steps: 123,
            episodes: 4,
            worker_episodes: vec![2, 2],
            last_checkpoint: 123,
            next_log: 200,
            next_eval: 300,
            explore_rng: Rng::substream(1, "explore", &[]).state(),
            batch_rng: Rng::substream(1, "batch", &[]).state(),
            update_rng: Rng::substream(1, "update", &[]).state(),
            window: Window::default(),
            metrics_len: 77,
            wall_s: 1.5,
        };
        std::fs::create_dir_all(dir).unwrap();
        (cfg, agent, online, p)
    }

    /// A saved state loads back equal (agent tensors, online replay, counters); a tensor file
    /// and a JSON file of different checkpoints, or another environment count, are refused with
    /// the file named.
    #[test]
    fn the_resumable_state_round_trips_and_mismatches_are_refused() {
        let dir = std::env::temp_dir().join(format!("wiresort-run-state-{}", std::process::id()));
        let (cfg, agent, online, p) = state(&dir);
        save_state(&dir, &agent, &online, &p).unwrap();
        let mut agent2 = Agent::new(&RlConfig { seed: 99, ..cfg.clone() }, 3, Device::Cpu);
        let mut online2 = Replay::new(3, cfg.buffer_capacity);
        let back = load_state(&dir, &mut agent2, &mut online2, &cfg).unwrap();
        assert_eq!(back, p);
        assert_eq!(online2.len(), 5);
        let named = |v: Vec<(String, Tensor)>| v.into_iter().collect::<BTreeMap<_, _>>();
        let (a, b) = (named(agent.to_named()), named(agent2.to_named()));
        let (oa, ob) = (named(online.to_named("online")), named(online2.to_named("online")));
        for (x, y) in [(a, b), (oa, ob)] {
            assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>());
            for (k, t) in &x {
                assert!(t.equal(&y[k]), "{k} differs after loading");
            }
        }
        let e =
            load_state(&dir, &mut agent2, &mut online2, &RlConfig { envs: 3, ..cfg.clone() }).unwrap_err();
        assert!(e.to_string().contains(STATE_JSON) && e.to_string().contains("3"), "{e}");
        let json = dir.join(STATE_JSON);
        let text =
            std::fs::read_to_string(&json).unwrap().replace("\"env_steps\": 123", "\"env_steps\": 124");
        std::fs::write(&json, text).unwrap();
        let e = load_state(&dir, &mut agent2, &mut online2, &cfg).unwrap_err().to_string();
        assert!(e.contains(STATE) && e.contains("inconsistent"), "{e}");
        std::fs::remove_dir_all(dir).ok();
    }
}
