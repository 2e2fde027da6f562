//! The order in which the expert moves the objects of one reset: the planned order, repaired
//! where wires cross or where one wire's carry would disturb another.

use wiresort_env::cable_task::{lower_first_pairs, on_top_pairs, sweep_pairs};
use wiresort_env::{Comb, WireSortEnv};

/// The order the expert follows from the state `env` was just reset to: `planned`, repaired
/// where wires cross. Over a drawn comb a wire lying on another is moved first (pulling the lower
/// one would drag it, and nothing holds a seated end). Over a solid comb the lower one is moved
/// first: dragging the unseated ones on top of it does no harm, its teeth hold it once seated,
/// and the wires laid after it pass over it instead of sweeping under it (N = 3, 30 episodes:
/// top first 70 %, lower first 97 %; docs/studies/wire_expert.md) — unless its carry would pass over the
/// upper one and wrap the two round each other ([`lower_first_pairs`]). Over a solid comb, too,
/// a wire whose carry swings its body across another's slot is seated before that one
/// ([`sweep_pairs`]: the body would sweep the seated end out), wherever that contradicts no
/// crossing (expert, random order: N = 3 90.0 → 96.5 %, N = 4 66 → 85 %; docs/studies/wire_expert.md).
/// Sticks keep the plan.
pub fn episode_order(planned: &[usize], env: &WireSortEnv) -> Vec<usize> {
    let wires = env.wires();
    let before = match env.config().cable_task().comb {
        Comb::Drawn => on_top_pairs(&wires),
        Comb::Solid => {
            let mut before = lower_first_pairs(&wires);
            for p in sweep_pairs(&wires) {
                if !reaches(&before, p.1, p.0) {
                    before.push(p);
                }
            }
            before
        }
    };
    physical_order(planned, &before)
}

/// Whether `to` follows `from` through the chain of `(a, b)` = "a before b" pairs.
fn reaches(before: &[(usize, usize)], from: usize, to: usize) -> bool {
    let mut seen = vec![from];
    let mut stack = vec![from];
    while let Some(x) = stack.pop() {
        if x == to {
            return true;
        }
        for &(a, b) in before {
            if a == x && !seen.contains(&b) {
                seen.push(b);
                stack.push(b);
            }
        }
    }
    false
}

/// The order closest to `planned` in which every `(a, b)` of `before` has `a` ahead of `b`: at
/// each place, the first object of `planned` that nothing left unplaced must precede (when the
/// constraints form a cycle, as for wires braided over and under each other, the planned one).
pub fn physical_order(planned: &[usize], before: &[(usize, usize)]) -> Vec<usize> {
    let mut left: Vec<usize> = planned.to_vec();
    let mut out = Vec::with_capacity(left.len());
    while !left.is_empty() {
        let free = |o: usize| !before.iter().any(|&(a, b)| b == o && a != o && left.contains(&a));
        let pick = left.iter().position(|&o| free(o)).unwrap_or(0);
        out.push(left.remove(pick));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::physical_order;

    #[test]
    fn the_wire_on_top_goes_first_and_the_plan_is_kept_otherwise() {
        assert_eq!(physical_order(&[0, 1], &[]), vec![0, 1]);
        assert_eq!(physical_order(&[0, 1], &[(1, 0)]), vec![1, 0]);
        assert_eq!(physical_order(&[1, 0], &[(1, 0)]), vec![1, 0]);
        assert_eq!(physical_order(&[0, 1, 2], &[(2, 0)]), vec![1, 2, 0]);
        // Braided: 0 over 1 at one crossing, 1 over 0 at another: the plan decides.
        assert_eq!(physical_order(&[1, 0], &[(0, 1), (1, 0)]), vec![1, 0]);
    }
}
