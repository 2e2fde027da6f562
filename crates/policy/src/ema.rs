//! An exponential moving average of a network's weights: the weights a run validates, saves and
//! acts with (DPFM-BC always, MLP-BC with `ema_decay` > 0).
//!
//! After update n the average moves towards the live weights by 1 − d with
//! d = min(decay, (1 + n) / (10 + n)) (the usual warm-up, so the first updates are not drowned by
//! the random initialisation).

use std::collections::BTreeMap;
use std::path::Path;

use tch::{Tensor, nn};

use crate::error::PolicyError;

/// Errors unless `decay` lies in [0, 1).
pub(crate) fn check_decay(decay: f64) -> Result<(), PolicyError> {
    if (0.0..1.0).contains(&decay) {
        Ok(())
    } else {
        Err(PolicyError::Invalid(format!("ema_decay must lie in [0, 1), got {decay}")))
    }
}

/// The averaged copy `net` (its variables in `vs`) of a live network.
pub(crate) struct Ema<N> {
    vs: nn::VarStore,
    net: N,
    /// (average, live) variable pairs, sharing storage with the two var stores.
    pairs: Vec<(Tensor, Tensor)>,
    decay: f64,
    updates: u64,
}

impl<N> Ema<N> {
    /// Starts the average of `live` at its current weights; `vs`/`net` is a second network of the
    /// same architecture (its own initial weights are overwritten).
    pub fn new(live: &nn::VarStore, mut vs: nn::VarStore, net: N, decay: f64) -> Result<Self, PolicyError> {
        vs.copy(live)?;
        vs.freeze();
        let live = live.variables();
        let pairs = vs.variables().into_iter().map(|(k, e)| (e, live[&k].shallow_clone())).collect();
        Ok(Self { vs, net, pairs, decay, updates: 0 })
    }

    /// The averaged network.
    pub fn net(&self) -> &N {
        &self.net
    }

    /// The averaged network's variables (what a checkpoint saves).
    pub fn vars(&self) -> &nn::VarStore {
        &self.vs
    }

    /// Moves the average towards the live weights (call after every optimiser update).
    pub fn update(&mut self) {
        self.updates += 1;
        let n = self.updates as f64;
        let decay = self.decay.min((1.0 + n) / (10.0 + n));
        tch::no_grad(|| {
            for (e, live) in &mut self.pairs {
                let _ = e.lerp_(live, 1.0 - decay);
            }
        });
    }

    /// The tensors a resumed run needs (`ema.*` and `ema.updates`).
    pub fn state(&self) -> Vec<(String, Tensor)> {
        let mut v: Vec<(String, Tensor)> =
            self.vs.variables().into_iter().map(|(k, t)| (format!("ema.{k}"), t)).collect();
        v.push(("ema.updates".into(), Tensor::from_slice(&[self.updates as i64])));
        v
    }

    /// Restores [`Ema::state`] from `named` (read from `source`, named in errors).
    pub fn load_state(&mut self, named: &BTreeMap<String, Tensor>, source: &Path) -> Result<(), PolicyError> {
        let missing = |k: &str| PolicyError::Checkpoint {
            path: source.to_path_buf(),
            message: format!("`{k}` is missing"),
        };
        tch::no_grad(|| -> Result<(), PolicyError> {
            for (k, mut e) in self.vs.variables() {
                let key = format!("ema.{k}");
                e.copy_(named.get(&key).ok_or_else(|| missing(&key))?);
            }
            Ok(())
        })?;
        self.updates =
            named.get("ema.updates").ok_or_else(|| missing("ema.updates"))?.int64_value(&[0]) as u64;
        Ok(())
    }
}
