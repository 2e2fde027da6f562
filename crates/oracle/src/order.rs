//! Stick orders of a collection run: fixed, balanced random, or paired.

use serde::{Deserialize, Serialize};
use wiresort_env::rng::derive_seed;

/// How the expert orders the sticks across the episodes of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum OrderMode {
    /// Stick 0 first, then 1, ...
    #[default]
    Fixed,
    /// Balanced: episode `e` uses permutation `e mod N!` (for N = 2 exactly half the episodes
    /// take each order when the count is even).
    Random,
    /// Every reset is recorded once per permutation; the episodes of one reset share its seed.
    Paired,
}

impl OrderMode {
    /// The object order a phase tracker can assume for episodes of this mode in task `env`:
    /// `0, 1, …` for fixed-order sticks; `None` (infer it from the hand's motion) otherwise, and
    /// for fixed-order wires too, whose expert moves a wire lying on another first
    /// ([`crate::physical_order::episode_order`]), so that their order depends on the layout.
    pub fn tracker_order(self, env: &wiresort_env::EnvConfig) -> Option<Vec<usize>> {
        let known = self == OrderMode::Fixed && env.task == wiresort_env::TaskKind::Sticks;
        known.then(|| (0..env.objects).collect())
    }

    /// The mode named `name` (as written by [`OrderMode::name`]), if any.
    pub fn from_name(name: &str) -> Option<Self> {
        [OrderMode::Fixed, OrderMode::Random, OrderMode::Paired].into_iter().find(|m| m.name() == name)
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            OrderMode::Fixed => "fixed",
            OrderMode::Random => "random",
            OrderMode::Paired => "paired",
        }
    }
}

/// One planned episode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlannedEpisode {
    /// Index in the run.
    pub index: usize,
    /// Reset seed.
    pub seed: u64,
    /// Order in which the expert handles the sticks.
    pub order: Vec<usize>,
}

/// All permutations of 0..n in lexicographic order.
pub fn permutations(n: usize) -> Vec<Vec<usize>> {
    fn rec(prefix: &mut Vec<usize>, used: &mut Vec<bool>, out: &mut Vec<Vec<usize>>) {
        if prefix.len() == used.len() {
            out.push(prefix.clone());
            return;
        }
        for i in 0..used.len() {
            if !used[i] {
                used[i] = true;
                prefix.push(i);
                rec(prefix, used, out);
                prefix.pop();
                used[i] = false;
            }
        }
    }
    let mut out = Vec::new();
    rec(&mut Vec::new(), &mut vec![false; n], &mut out);
    out
}

/// Reset seed of reset `r` of a collection run with seed `run_seed` (substream `collect_reset`,
/// disjoint from evaluation's substream by construction of the hash).
pub fn collect_seed(run_seed: u64, r: usize) -> u64 {
    derive_seed(run_seed, "collect_reset", &[r as u64])
}

/// The first `episodes` episodes of a run (extend with a larger count to get replacements for
/// failures: the plan is a prefix-stable sequence).
pub fn plan(mode: OrderMode, sticks: usize, run_seed: u64, episodes: usize) -> Vec<PlannedEpisode> {
    let perms = permutations(sticks);
    (0..episodes)
        .map(|e| {
            let (reset, order) = match mode {
                OrderMode::Fixed => (e, (0..sticks).collect()),
                OrderMode::Random => (e, perms[e % perms.len()].clone()),
                OrderMode::Paired => (e / perms.len(), perms[e % perms.len()].clone()),
            };
            PlannedEpisode { index: e, seed: collect_seed(run_seed, reset), order }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permutations_are_complete_and_ordered() {
        assert_eq!(permutations(1), vec![vec![0]]);
        assert_eq!(permutations(2), vec![vec![0, 1], vec![1, 0]]);
        assert_eq!(permutations(3).len(), 6);
        assert_eq!(permutations(4).len(), 24);
    }

    #[test]
    fn random_is_balanced_and_paired_shares_seeds() {
        let p = plan(OrderMode::Random, 2, 1, 200);
        let first0 = p.iter().filter(|e| e.order[0] == 0).count();
        assert_eq!(first0, 100);
        let q = plan(OrderMode::Paired, 2, 1, 6);
        assert_eq!(q[0].seed, q[1].seed);
        assert_ne!(q[1].seed, q[2].seed);
        assert_ne!(q[0].order, q[1].order);
        let sticks = wiresort_env::EnvConfig::for_sticks(2);
        assert_eq!(OrderMode::Fixed.tracker_order(&sticks), Some(vec![0, 1]));
        assert_eq!(OrderMode::Random.tracker_order(&sticks), None);
        assert_eq!(OrderMode::Fixed.tracker_order(&wiresort_env::EnvConfig::for_cables(2)), None);
        assert_eq!(OrderMode::from_name("paired"), Some(OrderMode::Paired));
        assert_eq!(OrderMode::from_name("sorted"), None);
        let f = plan(OrderMode::Fixed, 3, 1, 4);
        assert!(f.iter().all(|e| e.order == vec![0, 1, 2]));
        assert_eq!(plan(OrderMode::Fixed, 3, 1, 2), f[..2].to_vec(), "prefix-stable");
    }
}
