//! The K environments of an online run, each with its n-step accumulator, stepped together.

use std::sync::Mutex;

use wiresort_env::rng::derive_seed;
use wiresort_env::{Action, Step, WireSortEnv};
use wiresort_policy::PolicyBatch;
use wiresort_policy::parallel::run_parts;

use crate::error::RlError;
use crate::nstep::NStep;

/// One environment with its n-step accumulator (its base episode is index `i` of the run's
/// [`PolicyBatch`]).
pub(crate) struct Worker {
    pub(crate) env: WireSortEnv,
    pub(crate) acc: NStep,
    pub(crate) obs: Vec<f32>,
    pub(crate) episode: u64,
    pub(crate) ret: f64,
    pub(crate) len: u64,
    pub(crate) active: bool,
}

impl Worker {
    pub(crate) fn reset(
        &mut self,
        base: Option<&mut (dyn PolicyBatch + '_)>,
        seed: u64,
        index: usize,
    ) -> Result<(), RlError> {
        let e = [index as u64, self.episode];
        self.obs = self.env.reset(derive_seed(seed, "rl_reset", &e))?;
        if let Some(b) = base {
            b.reset(index, derive_seed(seed, "base_noise", &e));
        }
        self.acc.clear();
        (self.ret, self.len, self.active) = (0.0, 0, true);
        Ok(())
    }
}

/// Steps every worker that has an action, the workers split into contiguous chunks over up to
/// `threads` threads of libtorch's OpenMP team (physics only, no libtorch ops; on the team
/// because its threads still spin after the last op, and a std thread of ours would fight them
/// for the core, see [`run_parts`]): the steps, `None` for the idle workers.
pub(crate) fn step_workers(
    workers: &mut [Worker],
    actions: &[Option<Action>],
    threads: usize,
) -> Vec<Option<Result<Step, wiresort_env::EnvError>>> {
    let step =
        |ws: &mut [Worker], acts: &[Option<Action>]| -> Vec<Option<Result<Step, wiresort_env::EnvError>>> {
            ws.iter_mut().zip(acts).map(|(w, a)| a.as_ref().map(|a| w.env.step(a))).collect()
        };
    let busy = actions.iter().filter(|a| a.is_some()).count();
    let threads = threads.clamp(1, busy.max(1));
    if threads == 1 {
        return step(workers, actions);
    }
    let per = workers.len().div_ceil(threads);
    let parts: Vec<_> = workers
        .chunks_mut(per)
        .zip(actions.chunks(per))
        .map(|(w, a)| Mutex::new((w, a, Vec::new())))
        .collect();
    run_parts(parts.len(), &|i| {
        let mut part = parts[i].lock().unwrap_or_else(|p| p.into_inner());
        let (ws, acts, out) = &mut *part;
        *out = step(ws, acts);
    });
    parts.into_iter().flat_map(|p| p.into_inner().unwrap_or_else(|p| p.into_inner()).2).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use wiresort_env::EnvConfig;

    fn workers(n: usize) -> Vec<Worker> {
        let cfg = EnvConfig::for_sticks(1);
        let model = cfg.compile_model().unwrap();
        (0..n)
            .map(|i| {
                let mut env = WireSortEnv::with_model(cfg.clone(), model.clone()).unwrap();
                let obs = env.reset(i as u64).unwrap();
                Worker { env, acc: NStep::new(1, 0.9), obs, episode: 0, ret: 0.0, len: 0, active: true }
            })
            .collect()
    }

    /// Stepping on several threads gives every worker the step it gets on one, idle ones none.
    #[test]
    fn threaded_env_steps_equal_serial_ones() {
        let actions: Vec<Option<Action>> = (0..5)
            .map(|i| (i != 2).then(|| Action([0.3 - 0.1 * i as f32, 0.1, -0.2, 0.0, 0.05, 0.0, 1.0])))
            .collect();
        let (mut one, mut three) = (workers(5), workers(5));
        for _ in 0..3 {
            let a = step_workers(&mut one, &actions, 1);
            let b = step_workers(&mut three, &actions, 3);
            for (x, y) in a.into_iter().zip(b) {
                assert_eq!(x.map(Result::unwrap), y.map(Result::unwrap));
            }
        }
        assert!(step_workers(&mut one, &actions, 2)[2].is_none(), "an idle worker does not step");
    }
}
