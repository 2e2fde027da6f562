//! Action chunks: the `hH_eE_iI` configs (predict H actions, execute the first E, re-plan; I
//! Euler steps), chunk targets with padding masks, and phase-boundary statistics.

use std::str::FromStr;

use ndarray::{Array2, Array3, Axis, concatenate};
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::data::{Split, normalized_tensor};
use crate::error::PolicyError;
use crate::normalizer::Normalizer;

/// Horizon, executed prefix and integration steps of a chunked policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChunkConfig {
    /// Predicted actions per chunk, H.
    pub horizon: usize,
    /// Actions executed before re-planning, E (1 ≤ E ≤ H).
    pub exec: usize,
    /// Euler steps per sampled chunk, I.
    pub steps: usize,
}

impl ChunkConfig {
    /// The study's N=1 default, `h8_e4_i20`.
    pub const N1: ChunkConfig = ChunkConfig { horizon: 8, exec: 4, steps: 20 };
    /// The study's N=2 default, `h4_e1_i10`.
    pub const N2: ChunkConfig = ChunkConfig { horizon: 4, exec: 1, steps: 10 };

    /// The `hH_eE_iI` name.
    pub fn name(&self) -> String {
        format!("h{}_e{}_i{}", self.horizon, self.exec, self.steps)
    }
}

impl FromStr for ChunkConfig {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let err = || format!("`{s}` is not a chunk config like h8_e4_i20 (H ≥ 1, 1 ≤ E ≤ H, I ≥ 1)");
        let [horizon, exec, steps] = numbered_parts(s, ['h', 'e', 'i']).ok_or_else(err)?;
        if horizon == 0 || exec == 0 || exec > horizon || steps == 0 {
            return Err(err());
        }
        Ok(Self { horizon, exec, steps })
    }
}

/// The action chunk of an MLP-BC policy, `hH_eE`: the network predicts the next H actions from
/// one observation, (B, D') → (B, H·7); the policy executes the first E, then predicts again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionChunk {
    /// Predicted actions per step, H.
    pub horizon: usize,
    /// Actions executed before predicting again, E (1 ≤ E ≤ H).
    pub exec: usize,
}

impl ActionChunk {
    /// The `hH_eE` name.
    pub fn name(&self) -> String {
        format!("h{}_e{}", self.horizon, self.exec)
    }

    /// Errors unless 1 ≤ E ≤ H (a chunk built in code rather than parsed).
    pub fn validate(&self) -> Result<(), PolicyError> {
        if self.exec == 0 || self.exec > self.horizon {
            return Err(PolicyError::Invalid(format!("action chunk {} needs 1 ≤ E ≤ H", self.name())));
        }
        Ok(())
    }
}

impl FromStr for ActionChunk {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let err = || format!("`{s}` is not an action chunk like h8_e4 (H ≥ 1, 1 ≤ E ≤ H)");
        let [horizon, exec] = numbered_parts(s, ['h', 'e']).ok_or_else(err)?;
        let c = Self { horizon, exec };
        c.validate().map_err(|_| err())?;
        Ok(c)
    }
}

/// The numbers of `s` = `{p0}{n0}_{p1}{n1}_…` for the prefixes `p` (`None` if it is not that).
fn numbered_parts<const K: usize>(s: &str, prefixes: [char; K]) -> Option<[usize; K]> {
    let parts: Vec<&str> = s.split('_').collect();
    if parts.len() != K {
        return None;
    }
    let mut out = [0usize; K];
    for ((o, p), prefix) in out.iter_mut().zip(&parts).zip(prefixes) {
        *o = p.strip_prefix(prefix)?.parse().ok()?;
    }
    Some(out)
}

/// Chunk targets of one demo: for every step t the actions t … t+H−1, (T, H, A), and the mask
/// (T, H) of steps that count in the loss. Past the demo's end the last action is repeated and
/// masked out; with `stop_at_boundary`, steps after the first phase change of the chunk are
/// repeated and masked out too.
pub fn chunk_targets(
    actions: &Array2<f32>,
    phases: &[u8],
    horizon: usize,
    stop_at_boundary: bool,
) -> (Array3<f32>, Array2<f32>) {
    let (t_len, a_dim) = actions.dim();
    let mut y = Array3::zeros((t_len, horizon, a_dim));
    let mut m = Array2::zeros((t_len, horizon));
    for t in 0..t_len {
        let (mut src, mut live) = (t, true);
        for k in 0..horizon {
            let j = t + k;
            live = live && j < t_len && !(stop_at_boundary && phases[j] != phases[t]);
            if live {
                src = j;
            }
            m[[t, k]] = if live { 1.0 } else { 0.0 };
            y.slice_mut(ndarray::s![t, k, ..]).assign(&actions.row(src));
        }
    }
    (y, m)
}

/// Inputs (N, D'), chunk targets (N, H, 7) and masks (N, H) of a split, before normalisation.
pub(crate) type Chunks = (Array2<f32>, Array3<f32>, Array2<f32>);

/// [`Chunks`] of a split: every step of every demo with its next H actions
/// ([`chunk_targets`]).
pub(crate) fn chunk_split(s: &Split, horizon: usize, stop: bool) -> Result<Chunks, PolicyError> {
    let (y, m) = split_chunk_targets(s, horizon, stop)?;
    Ok((s.flat_inputs()?, y, m))
}

/// The chunk targets (N, H, 7) and masks (N, H) of a split, demo after demo.
pub(crate) fn split_chunk_targets(
    s: &Split,
    horizon: usize,
    stop: bool,
) -> Result<(Array3<f32>, Array2<f32>), PolicyError> {
    let (ys, ms): (Vec<_>, Vec<_>) =
        s.actions.iter().zip(&s.phases).map(|(a, p)| chunk_targets(a, p, horizon, stop)).unzip();
    let inv = |e: ndarray::ShapeError| PolicyError::Invalid(e.to_string());
    let y = concatenate(Axis(0), &ys.iter().map(|a| a.view()).collect::<Vec<_>>()).map_err(inv)?;
    let m = concatenate(Axis(0), &ms.iter().map(|a| a.view()).collect::<Vec<_>>()).map_err(inv)?;
    Ok((y, m))
}

/// Chunk targets (N, H, 7), each action normalised with `norm`, as a tensor (N, H, 7) on
/// `device`.
pub(crate) fn chunk_tensor(y: &Array3<f32>, norm: &Normalizer, device: Device) -> Tensor {
    let (n, h, a) = y.dim();
    let flat = y.to_shape((n * h, a)).expect("contiguous").to_owned();
    normalized_tensor(&flat, norm, device).view([n as i64, h as i64, a as i64])
}

/// A mask (N, H) as a float tensor (N, H) on `device`.
pub(crate) fn mask_tensor(m: &Array2<f32>, device: Device) -> Tensor {
    Tensor::from_slice(m.as_standard_layout().as_slice().expect("standard layout"))
        .view([m.nrows() as i64, m.ncols() as i64])
        .to_device(device)
}

/// How often chunks cross a phase boundary when re-planning every E steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoundaryStats {
    /// Chunks counted (re-planning points t = 0, E, 2E, … of every demo).
    pub chunks: usize,
    /// Fraction whose executed prefix (t … t+E−1, within the demo) spans more than one phase.
    pub exec_crossing: f64,
    /// Fraction whose full horizon (t … t+H−1, within the demo) spans more than one phase.
    pub horizon_crossing: f64,
}

/// [`BoundaryStats`] over the phase labels of a set of demos.
pub fn boundary_stats<'a>(
    demos: impl IntoIterator<Item = &'a [u8]>,
    horizon: usize,
    exec: usize,
) -> BoundaryStats {
    let (mut chunks, mut ex, mut ho) = (0usize, 0usize, 0usize);
    let crosses = |p: &[u8], t: usize, len: usize| p[t..(t + len).min(p.len())].iter().any(|&q| q != p[t]);
    for p in demos {
        for t in (0..p.len()).step_by(exec.max(1)) {
            chunks += 1;
            ex += crosses(p, t, exec) as usize;
            ho += crosses(p, t, horizon) as usize;
        }
    }
    let frac = |c: usize| if chunks == 0 { 0.0 } else { c as f64 / chunks as f64 };
    BoundaryStats { chunks, exec_crossing: frac(ex), horizon_crossing: frac(ho) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_names_are_refused() {
        let c: ChunkConfig = "h8_e4_i20".parse().unwrap();
        assert_eq!(c, ChunkConfig::N1);
        assert_eq!(c.name(), "h8_e4_i20");
        for bad in ["h8_e9_i20", "h0_e0_i1", "8_4_20", "h8_e4", "h8_e4_i0", "h8_e4_i20_x1"] {
            assert!(bad.parse::<ChunkConfig>().is_err(), "{bad}");
        }
        let a: ActionChunk = "h8_e4".parse().unwrap();
        assert_eq!(a, ActionChunk { horizon: 8, exec: 4 });
        assert_eq!(a.name(), "h8_e4");
        for bad in ["h8_e9", "h0_e0", "h8", "h8_e4_i20", "e4_h8", "h8_e-1"] {
            assert!(bad.parse::<ActionChunk>().is_err(), "{bad}");
        }
    }

    #[test]
    fn chunks_pad_past_the_end_and_stop_at_boundaries() {
        let a = Array2::from_shape_fn((4, 1), |(t, _)| t as f32);
        let phases = [0u8, 0, 1, 1];
        let (y, m) = chunk_targets(&a, &phases, 3, false);
        assert_eq!(y.slice(ndarray::s![2, .., 0]).to_vec(), vec![2.0, 3.0, 3.0]);
        assert_eq!(m.row(2).to_vec(), vec![1.0, 1.0, 0.0]);
        assert_eq!(m.row(0).to_vec(), vec![1.0, 1.0, 1.0]);
        let (y, m) = chunk_targets(&a, &phases, 3, true);
        assert_eq!(y.slice(ndarray::s![0, .., 0]).to_vec(), vec![0.0, 1.0, 1.0]);
        assert_eq!(m.row(0).to_vec(), vec![1.0, 1.0, 0.0]);
        assert_eq!(m.row(1).to_vec(), vec![1.0, 0.0, 0.0]);
    }

    #[test]
    fn boundary_fractions_count_replanning_points() {
        // Phases 0 0 0 1 1 1 2 2, E = 2, H = 4: chunks at t = 0, 2, 4, 6.
        let p = [0u8, 0, 0, 1, 1, 1, 2, 2];
        let s = boundary_stats([&p[..]], 4, 2);
        assert_eq!(s.chunks, 4);
        assert_eq!(s.exec_crossing, 0.25); // only t = 2 ([0, 1]) crosses within E.
        assert_eq!(s.horizon_crossing, 0.75); // t = 0, 2, 4 cross; t = 6 does not.
    }
}
