//! Running the expert for one episode and recording everything a dataset stores.

use wiresort_env::{Action, WireSortEnv};

use crate::config::OracleConfig;
use crate::error::OracleError;
use crate::expert::Expert;
use crate::order::PlannedEpisode;
use crate::phase::Phase;
use crate::physical_order::episode_order;
use crate::tracker::PhaseTracker;
use crate::view::ObjectGeometry;

/// One recorded expert episode of `T` steps.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// Reset seed.
    pub seed: u64,
    /// Stick order the expert followed.
    pub order: Vec<usize>,
    /// Observations, `T + 1` rows of `obs_dim` (row t before action t, row T the last).
    pub obs: Vec<Vec<f32>>,
    /// The expert's actions (the labels), `T` rows of 7.
    pub actions: Vec<Action>,
    /// The actions executed: the labels plus `action_noise` on the arm dimensions (equal to
    /// `actions` without noise).
    pub executed: Vec<Action>,
    /// Rewards, `T`.
    pub rewards: Vec<f32>,
    /// Episode ended after this step (terminated or truncated), `T`.
    pub dones: Vec<bool>,
    /// Every stick placed after this step, `T`.
    pub successes: Vec<bool>,
    /// Phase label of each step, `T`.
    pub phases: Vec<Phase>,
    /// Active stick of each step, `T`.
    pub actives: Vec<u8>,
    /// Simulator state before each step (`T` rows of `WireSortEnv::sim_state` length).
    pub states: Vec<Vec<f64>>,
    /// Whether the episode ended in success.
    pub success: bool,
    /// Why the episode was cut short by the physics, if it was.
    pub divergence: Option<String>,
}

impl Episode {
    /// Number of steps `T`.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether no step was taken.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Steps spent in each phase (summed over sticks).
    pub fn phase_durations(&self) -> [usize; Phase::COUNT] {
        let mut d = [0; Phase::COUNT];
        for p in &self.phases {
            d[p.index() as usize] += 1;
        }
        d
    }

    /// Fraction of steps on which a phase tracker fed this episode's observations agrees with
    /// the expert's (phase, active) labels. `order`: the tracker's known order, or `None`.
    pub fn tracker_agreement(
        &self,
        env: &WireSortEnv,
        cfg: &OracleConfig,
        order: Option<Vec<usize>>,
    ) -> Result<f64, OracleError> {
        let mut tracker = PhaseTracker::for_env(cfg.clone(), env.config(), order);
        let mut agree = 0;
        for t in 0..self.len() {
            let (p, a) = tracker.update(&self.obs[t])?;
            if p == self.phases[t] && a as u8 == self.actives[t] {
                agree += 1;
            }
        }
        Ok(if self.is_empty() { 1.0 } else { agree as f64 / self.len() as f64 })
    }
}

/// Who executes the actions of a recorded episode while the expert labels every step: the
/// expert itself with optional action noise ([`ActionNoise`], DART-style collection), or a
/// learned policy (DAgger-style collection, where the labels are the expert's corrections of the
/// states the policy visits).
pub trait Driver: Send {
    /// Starts the episode with reset seed `seed` (any noise of the driver follows it).
    fn reset(&mut self, seed: u64);
    /// The action executed in the state whose observation is `obs`; `label` is the expert's
    /// action for the same state.
    fn action(&mut self, obs: &[f32], label: &Action) -> Result<Action, OracleError>;
}

/// The expert's own actions plus Gaussian noise of std `std` on the six arm dimensions
/// (clamped to [−1, 1]); the gripper command stays the label's. `std` 0 executes the labels.
#[derive(Debug, Clone)]
pub struct ActionNoise {
    std: f64,
    rng: wiresort_env::Rng,
}

impl ActionNoise {
    /// Noise of std `std` (its stream is re-seeded by every [`Driver::reset`]).
    pub fn new(std: f64) -> Self {
        Self { std, rng: wiresort_env::Rng::substream(0, "action_noise", &[]) }
    }
}

impl Driver for ActionNoise {
    fn reset(&mut self, seed: u64) {
        self.rng = wiresort_env::Rng::substream(seed, "action_noise", &[]);
    }

    fn action(&mut self, _obs: &[f32], label: &Action) -> Result<Action, OracleError> {
        let mut executed = *label;
        if self.std > 0.0 {
            for v in &mut executed.0[..6] {
                *v = (*v + (self.std * self.rng.normal()) as f32).clamp(-1.0, 1.0);
            }
        }
        Ok(executed)
    }
}

/// Runs the expert from `plan`'s reset until the episode ends (success, horizon or divergence),
/// executing its actions with `cfg.action_noise`.
pub fn run_expert(
    env: &mut WireSortEnv,
    plan: &PlannedEpisode,
    cfg: &OracleConfig,
) -> Result<Episode, OracleError> {
    run_driven(env, plan, cfg, &mut ActionNoise::new(cfg.action_noise))
}

/// Runs one episode from `plan`'s reset in which `driver` executes the actions and the expert
/// labels every step (its action, phase and active object for the state reached), until the
/// episode ends.
pub fn run_driven(
    env: &mut WireSortEnv,
    plan: &PlannedEpisode,
    cfg: &OracleConfig,
    driver: &mut dyn Driver,
) -> Result<Episode, OracleError> {
    let n = env.config().objects;
    let mut sorted = plan.order.clone();
    sorted.sort_unstable();
    if sorted != (0..n).collect::<Vec<_>>() {
        return Err(OracleError::BadOrder { order: plan.order.clone(), sticks: n });
    }
    let first_obs = env.reset(plan.seed)?;
    let order = episode_order(&plan.order, env);
    let mut expert = Expert::new(cfg.clone(), order.clone(), ObjectGeometry::of(env.config()));
    let mut ep = Episode {
        seed: plan.seed,
        order,
        obs: vec![first_obs],
        actions: Vec::new(),
        executed: Vec::new(),
        rewards: Vec::new(),
        dones: Vec::new(),
        successes: Vec::new(),
        phases: Vec::new(),
        actives: Vec::new(),
        states: Vec::new(),
        success: false,
        divergence: None,
    };
    driver.reset(plan.seed);
    loop {
        let step = expert.act(&env.privileged());
        ep.states.push(env.sim_state());
        let executed = driver.action(ep.obs.last().map_or(&[][..], Vec::as_slice), &step.action)?;
        let out = env.step(&executed)?;
        ep.actions.push(step.action);
        ep.executed.push(executed);
        ep.phases.push(step.phase);
        ep.actives.push(step.active as u8);
        ep.rewards.push(out.reward as f32);
        let done = out.done();
        ep.dones.push(done);
        ep.successes.push(out.success);
        ep.obs.push(out.obs);
        if done {
            ep.success = out.success;
            ep.divergence = out.info.divergence;
            return Ok(ep);
        }
    }
}
