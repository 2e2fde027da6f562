//! Replay buffers of n-step transitions and the mixed offline/online minibatch.
//!
//! Storage is flat f32 rows on the host (one `Vec` per field, a ring once full); a minibatch is
//! gathered into one (B, ·) tensor per field. At B = 512 that is ~75k floats per batch, far below
//! the cost of one critic update, so the buffers stay on the host whatever the device.

use std::collections::BTreeMap;
use std::path::Path;

use tch::{Device, Kind, Tensor};
use wiresort_env::Rng;

use crate::error::RlError;
use crate::nstep::Transition;

/// A minibatch on the training device. Shapes: obs/next_obs (B, D), base/action/next_base (B, 7),
/// reward/discount (B, 1).
#[derive(Debug)]
pub struct Batch {
    /// s_t.
    pub obs: Tensor,
    /// Base action at s_t.
    pub base: Tensor,
    /// Executed action.
    pub action: Tensor,
    /// n-step discounted reward.
    pub reward: Tensor,
    /// s_{t+k}.
    pub next_obs: Tensor,
    /// Base action at s_{t+k}.
    pub next_base: Tensor,
    /// γ^k or 0.
    pub discount: Tensor,
}

/// Field names and widths (obs fields have width D).
const FIELDS: [&str; 7] = ["obs", "base", "action", "reward", "next_obs", "next_base", "discount"];

/// A ring buffer of transitions.
#[derive(Debug, Clone)]
pub struct Replay {
    obs_dim: usize,
    capacity: usize,
    len: usize,
    next: usize,
    data: [Vec<f32>; 7],
}

impl Replay {
    /// An empty buffer for observations of `obs_dim` values.
    pub fn new(obs_dim: usize, capacity: usize) -> Self {
        Self { obs_dim, capacity, len: 0, next: 0, data: Default::default() }
    }

    fn width(&self, field: usize) -> usize {
        match field {
            0 | 4 => self.obs_dim,
            3 | 6 => 1,
            _ => 7,
        }
    }

    /// Stored transitions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds `t`, overwriting the oldest transition once full.
    pub fn push(&mut self, t: &Transition) {
        assert_eq!(t.obs.len(), self.obs_dim, "transition of another observation size");
        let rows: [&[f32]; 7] =
            [&t.obs, &t.base, &t.action, &[t.reward], &t.next_obs, &t.next_base, &[t.discount]];
        for (f, row) in rows.iter().enumerate() {
            let w = self.width(f);
            if self.len < self.capacity {
                self.data[f].extend_from_slice(row);
            } else {
                self.data[f][self.next * w..(self.next + 1) * w].copy_from_slice(row);
            }
        }
        self.next = (self.next + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Appends `count` uniformly drawn rows (with replacement) to `out`, field by field.
    fn sample_into(&self, count: usize, rng: &mut Rng, out: &mut [Vec<f32>; 7]) {
        for _ in 0..count {
            let i = rng.below(self.len as u64) as usize;
            for (f, o) in out.iter_mut().enumerate() {
                let w = self.width(f);
                o.extend_from_slice(&self.data[f][i * w..(i + 1) * w]);
            }
        }
    }

    /// The buffer as named tensors (`PREFIX.FIELD`, `PREFIX.cursor`) for a training state.
    pub fn to_named(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out: Vec<(String, Tensor)> = FIELDS
            .iter()
            .enumerate()
            .map(|(f, name)| {
                let t = Tensor::from_slice(&self.data[f]).view([self.len as i64, self.width(f) as i64]);
                (format!("{prefix}.{name}"), t)
            })
            .collect();
        out.push((format!("{prefix}.cursor"), Tensor::from_slice(&[self.next as i64, self.len as i64])));
        out
    }

    /// Restores a buffer written by [`Replay::to_named`]; `source` names the file in errors.
    pub fn from_named(
        named: &BTreeMap<String, Tensor>,
        prefix: &str,
        obs_dim: usize,
        capacity: usize,
        source: &Path,
    ) -> Result<Self, RlError> {
        let bad = |m: String| RlError::Checkpoint { path: source.to_path_buf(), message: m };
        let get = |k: String| named.get(&k).ok_or_else(|| bad(format!("`{k}` is missing")));
        let cur = get(format!("{prefix}.cursor"))?;
        let (next, len) = (cur.int64_value(&[0]) as usize, cur.int64_value(&[1]) as usize);
        let mut r = Self::new(obs_dim, capacity);
        for (f, name) in FIELDS.iter().enumerate() {
            let t = get(format!("{prefix}.{name}"))?;
            if t.size() != [len as i64, r.width(f) as i64] {
                return Err(bad(format!(
                    "`{prefix}.{name}` has shape {:?}, expected [{len}, {}]",
                    t.size(),
                    r.width(f)
                )));
            }
            r.data[f] = Vec::<f32>::try_from(t.to_kind(Kind::Float).view([-1]))?;
        }
        if len > capacity || next >= capacity.max(1) {
            return Err(bad(format!("`{prefix}.cursor` ({next}, {len}) does not fit capacity {capacity}")));
        }
        (r.len, r.next) = (len, next);
        Ok(r)
    }
}

/// Draws a minibatch of `size`: `round(size·offline_frac)` rows from `offline` (when it has any)
/// and the rest from `online`, as tensors on `device`.
pub fn mixed_batch(
    offline: &Replay,
    online: &Replay,
    size: usize,
    offline_frac: f64,
    rng: &mut Rng,
    device: Device,
) -> Batch {
    let n_off = if offline.is_empty() { 0 } else { (size as f64 * offline_frac).round() as usize };
    let n_off = if online.is_empty() { size } else { n_off };
    let mut cols: [Vec<f32>; 7] = Default::default();
    offline.sample_into(n_off, rng, &mut cols);
    online.sample_into(size - n_off, rng, &mut cols);
    let d = online.obs_dim as i64;
    let t = |f: usize, w: i64| Tensor::from_slice(&cols[f]).view([size as i64, w]).to_device(device);
    Batch {
        obs: t(0, d),
        base: t(1, 7),
        action: t(2, 7),
        reward: t(3, 1),
        next_obs: t(4, d),
        next_base: t(5, 7),
        discount: t(6, 1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tr(tag: f32) -> Transition {
        Transition {
            obs: vec![tag; 3],
            base: [0.0; 7],
            action: [tag; 7],
            reward: tag,
            next_obs: vec![tag + 0.5; 3],
            next_base: [0.0; 7],
            discount: 0.9,
        }
    }

    #[test]
    fn the_ring_overwrites_the_oldest_and_round_trips() {
        let mut r = Replay::new(3, 4);
        for i in 0..6 {
            r.push(&tr(i as f32));
        }
        assert_eq!(r.len(), 4);
        let mut rewards: Vec<f32> = r.data[3].clone();
        rewards.sort_by(f32::total_cmp);
        assert_eq!(rewards, vec![2.0, 3.0, 4.0, 5.0]);
        let named: BTreeMap<String, Tensor> = r.to_named("online").into_iter().collect();
        let back = Replay::from_named(&named, "online", 3, 4, Path::new("x")).unwrap();
        assert_eq!((back.len, back.next, &back.data), (r.len, r.next, &r.data));
        let e = Replay::from_named(&named, "online", 5, 4, Path::new("state.safetensors"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("state.safetensors") && e.contains("online.obs"), "{e}");
    }

    #[test]
    fn the_batch_mixes_offline_and_online_by_the_fraction() {
        let (mut off, mut on) = (Replay::new(3, 100), Replay::new(3, 100));
        for _ in 0..10 {
            off.push(&tr(-1.0));
            on.push(&tr(1.0));
        }
        let mut rng = Rng::from_seed(0);
        let b = mixed_batch(&off, &on, 512, 0.5, &mut rng, Device::Cpu);
        assert_eq!(b.obs.size(), [512, 3]);
        assert_eq!(b.discount.size(), [512, 1]);
        let r = Vec::<f32>::try_from(b.reward.view([-1])).unwrap();
        assert_eq!(r.iter().filter(|&&v| v < 0.0).count(), 256, "exactly half from the demos");
        let b = mixed_batch(&off, &on, 64, 0.0, &mut rng, Device::Cpu);
        assert!(Vec::<f32>::try_from(b.reward.view([-1])).unwrap().iter().all(|&v| v > 0.0));
        // Before any online data exists the batch is all demos.
        let b = mixed_batch(&off, &Replay::new(3, 10), 8, 0.5, &mut rng, Device::Cpu);
        assert!(Vec::<f32>::try_from(b.reward.view([-1])).unwrap().iter().all(|&v| v < 0.0));
    }
}
