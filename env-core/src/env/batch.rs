//! `BatchEnv`: N [`Env`]s stepped together (rayon) into preallocated struct-of-arrays buffers,
//! with Gymnasium's autoreset modes. Batching is a layer above the
//! single-env step: the physics does not know it is vectorised (Brax).
//!
//! Determinism: each env owns its generator (env i is seeded with `seed + i`) and envs share
//! nothing, so results are bit-identical for any thread count.

use rayon::prelude::*;

use super::single::{EndReason, Env, GaitStats, StepOutcome};
use super::spec::{RewardTerm, SpecError, ValidSpec};

/// When a finished env is reset (Gymnasium 1.x `AutoresetMode`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AutoresetMode {
    /// The step after the one that ended the episode resets the env and ignores its action;
    /// that step returns the first observation, reward 0, not terminated, not truncated.
    #[default]
    NextStep,
    /// The ending step resets at once: `obs` holds the new episode's first observation,
    /// `final_obs` the last of the old (SB3's `terminal_observation`).
    SameStep,
    /// Never reset; stepping a finished env is an error.
    Disabled,
}

/// Fewest integration steps per batched step (envs × steps per control interval) worth handing
/// to rayon. A fork/join costs 7-13 µs on 2 cores with sleeping workers (measured on this
/// project's 2-core CI machine): 4-8 steps of the old 200 µs scheme, about one 1 ms step of
/// today's default (the threshold was set for the former, and is conservative for the latter);
/// the default config (10 ms control intervals of 1 ms steps) goes parallel from 4 envs on.
pub const PAR_MIN_STEPS: u64 = 32;

/// Number of gait statistics per env in [`BatchBuffers::gait`].
pub const GAIT_STATS: usize = 12;
/// Names of the columns of [`BatchBuffers::gait`].
pub const GAIT_STAT_NAMES: [&str; GAIT_STATS] = [
    "stride_r2",
    "stride_ip_height",
    "strides",
    "mean_r2",
    "mean_speed",
    "mean_step_length",
    "stride_cf",
    "mean_cf",
    "stride_mos",
    "mean_mos",
    "task_metric",
    "task_param",
];

/// The outputs of the last `reset`/`step`, one row per env. Allocated once.
#[derive(Clone, Debug, Default)]
pub struct BatchBuffers {
    /// Observations `[N, O]`.
    pub obs: Vec<f32>,
    /// Rewards `[N]`.
    pub reward: Vec<f64>,
    /// `[N]`: the episode ended in a fall.
    pub terminated: Vec<bool>,
    /// `[N]`: the episode was cut (time limit, divergence).
    pub truncated: Vec<bool>,
    /// `[N]`: [`EndReason`] as u8 (0 = running).
    pub reason: Vec<u8>,
    /// Unweighted reward terms `[N, T]` ([`RewardTerm`] order).
    pub terms: Vec<f64>,
    /// Same-step mode: the last observation of the episode that ended `[N, O]` where
    /// `has_final`; the rows of the other envs are zero (a row never shows an older ending).
    pub final_obs: Vec<f32>,
    /// `[N]`: `final_obs` is valid (same-step mode, the env ended and was reset).
    pub has_final: Vec<bool>,
    /// `[N]`: the env was reset in this step (next-step mode).
    pub was_reset: Vec<bool>,
    /// `[N]`: a stride completed in this step.
    pub stride_done: Vec<bool>,
    /// `[N]`: return of the episode so far (of the ended episode where it ended).
    pub episode_return: Vec<f64>,
    /// `[N]`: length in control steps, same convention.
    pub episode_length: Vec<u64>,
    /// Gait statistics `[N, GAIT_STATS]` ([`GAIT_STAT_NAMES`]), same convention.
    pub gait: Vec<f64>,
}

impl BatchBuffers {
    /// Zeroed buffers for `n` envs with observations of length `obs_dim` (gait statistics NaN:
    /// no stride yet).
    pub fn new(n: usize, obs_dim: usize) -> Self {
        let o = obs_dim;
        BatchBuffers {
            obs: vec![0.0; n * o],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            reason: vec![0; n],
            terms: vec![0.0; n * RewardTerm::COUNT],
            final_obs: vec![0.0; n * o],
            has_final: vec![false; n],
            was_reset: vec![false; n],
            stride_done: vec![false; n],
            episode_return: vec![0.0; n],
            episode_length: vec![0; n],
            gait: vec![f64::NAN; n * GAIT_STATS],
        }
    }
}

/// Per-env scratch of one step, scattered into the SoA buffers afterwards.
#[derive(Clone, Copy, Debug)]
pub(crate) struct EnvOut {
    pub(crate) outcome: StepOutcome,
    pub(crate) has_final: bool,
    pub(crate) was_reset: bool,
    pub(crate) episode_return: f64,
    pub(crate) episode_length: u64,
    pub(crate) gait: GaitStats,
}

impl Default for EnvOut {
    fn default() -> Self {
        Self {
            outcome: StepOutcome {
                reward: 0.0,
                terms: [0.0; RewardTerm::COUNT],
                terminated: false,
                truncated: false,
                reason: EndReason::None,
                stride_done: false,
            },
            has_final: false,
            was_reset: false,
            episode_return: 0.0,
            episode_length: 0,
            gait: GaitStats::default(),
        }
    }
}

/// N environments with one spec.
pub struct BatchEnv {
    envs: Vec<Env>,
    mode: AutoresetMode,
    pool: Option<rayon::ThreadPool>,
    sequential: bool,
    obs_dim: usize,
    act_dim: usize,
    outs: Vec<EnvOut>,
    /// The outputs of the last call.
    pub buffers: BatchBuffers,
}

impl std::fmt::Debug for BatchEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchEnv")
            .field("num_envs", &self.envs.len())
            .field("mode", &self.mode)
            .field("sequential", &self.sequential)
            .finish()
    }
}

impl BatchEnv {
    /// `n` envs. `threads`: `None` uses rayon's global pool, `Some(1)` steps sequentially
    /// (no fork/join cost), `Some(k)` a private pool of k threads. Batches with less work than
    /// [`PAR_MIN_STEPS`] always step sequentially (the results are the same either way).
    pub fn new(
        spec: ValidSpec,
        n: usize,
        mode: AutoresetMode,
        threads: Option<usize>,
    ) -> Result<Self, SpecError> {
        if n == 0 || n > 65_536 {
            return Err(SpecError::Option(format!(
                "num_envs = {n} must be in [1, 65536]"
            )));
        }
        let pool = match threads {
            Some(0) => return Err(SpecError::Option("num_threads = 0 must be >= 1".into())),
            Some(k) if k > 1 => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(k)
                    .build()
                    .map_err(|e| SpecError::Option(format!("cannot start {k} threads: {e}")))?,
            ),
            _ => None,
        };
        let substeps = (spec.spec.dt_ctrl / spec.spec.sim.step).round().max(1.0) as u64;
        let workers = pool
            .as_ref()
            .map_or_else(rayon::current_num_threads, |p| p.current_num_threads());
        let sequential = threads == Some(1)
            || workers < 2
            || (n as u64).saturating_mul(substeps) < PAR_MIN_STEPS;
        let (o, a) = (spec.obs_dim(), spec.action_dim());
        let buffers = BatchBuffers::new(n, o);
        Ok(Self {
            envs: (0..n).map(|_| Env::new(spec.clone())).collect(),
            mode,
            pool,
            sequential,
            obs_dim: o,
            act_dim: a,
            outs: vec![EnvOut::default(); n],
            buffers,
        })
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.envs.len()
    }
    /// Always false (a batch has at least one env).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }
    /// Observation length per env.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    /// Action length per env.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }
    /// The autoreset mode.
    pub fn autoreset_mode(&self) -> AutoresetMode {
        self.mode
    }
    /// The envs (read-only).
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }
    /// The spec shared by all envs.
    pub fn spec(&self) -> &ValidSpec {
        self.envs[0].spec()
    }

    /// Reset every env: env i with `seed + i` (wrapping), or continuing its generator when
    /// `seed` is `None`. Fills `buffers.obs`; clears the other per-step outputs.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<(), SpecError> {
        let seeds: Vec<Option<u64>> = (0..self.len())
            .map(|i| seed.map(|s| s.wrapping_add(i as u64)))
            .collect();
        self.reset_with(&seeds)
    }

    /// Reset every env with its own optional seed (length must be N).
    pub fn reset_with(&mut self, seeds: &[Option<u64>]) -> Result<(), SpecError> {
        if seeds.len() != self.len() {
            return Err(SpecError::Option(format!(
                "{} seeds given for {} envs",
                seeds.len(),
                self.len()
            )));
        }
        let o = self.obs_dim;
        for ((env, seed), obs) in self
            .envs
            .iter_mut()
            .zip(seeds)
            .zip(self.buffers.obs.chunks_mut(o))
        {
            env.reset(*seed, obs)?;
        }
        for out in self.outs.iter_mut() {
            *out = EnvOut::default();
        }
        self.scatter();
        Ok(())
    }

    /// Step every env with its row of `actions` (`[N, A]`, row-major). All actions are checked
    /// before any env moves; on error nothing changes.
    pub fn step(&mut self, actions: &[f32]) -> Result<(), SpecError> {
        let mut obs = std::mem::take(&mut self.buffers.obs);
        let r = self.step_into(actions, &mut obs);
        self.buffers.obs = obs;
        r
    }

    /// [`BatchEnv::step`] writing the observations into `obs` (`[N, O]`) instead of
    /// `buffers.obs`, which is left as it was: the caller owns the memory (the Python binding
    /// passes a numpy array, saving a copy per step). The other outputs go to `buffers`.
    pub fn step_into(&mut self, actions: &[f32], obs: &mut [f32]) -> Result<(), SpecError> {
        let (n, a, o) = (self.len(), self.act_dim, self.obs_dim);
        if obs.len() != n * o {
            return Err(SpecError::Protocol(format!(
                "observation buffer has {} values, expected {n} x {o}",
                obs.len()
            )));
        }
        if actions.len() != n * a {
            return Err(SpecError::ActionShape {
                got: vec![actions.len()],
                expected: vec![n, a],
            });
        }
        check_rows(self.envs[0].spec(), actions)?;
        if self.mode == AutoresetMode::Disabled {
            if let Some(i) = self.envs.iter().position(Env::is_done) {
                return Err(SpecError::Protocol(format!(
                    "env {i} has ended and autoreset is disabled: reset() first"
                )));
            }
        }
        let mode = self.mode;
        let b = &mut self.buffers;
        let work = |(((env, out), obs), fin): EnvSlots<'_>, act: &[f32]| {
            step_one(env, out, obs, fin, act, mode)
        };
        let results: Vec<Result<(), SpecError>> = if self.sequential {
            self.envs
                .iter_mut()
                .zip(self.outs.iter_mut())
                .zip(obs.chunks_mut(o))
                .zip(b.final_obs.chunks_mut(o))
                .zip(actions.chunks(a))
                .map(|(x, act)| work(x, act))
                .collect()
        } else {
            let mut run = || {
                self.envs
                    .par_iter_mut()
                    .zip(self.outs.par_iter_mut())
                    .zip(obs.par_chunks_mut(o))
                    .zip(b.final_obs.par_chunks_mut(o))
                    .zip(actions.par_chunks(a))
                    .map(|(x, act)| work(x, act))
                    .collect()
            };
            match &self.pool {
                Some(p) => p.install(run),
                None => run(),
            }
        };
        results.into_iter().collect::<Result<Vec<()>, _>>()?;
        self.scatter();
        Ok(())
    }

    /// Copy the per-env scratch into the SoA buffers (see [`BatchBuffers::scatter`]).
    fn scatter(&mut self) {
        self.buffers.scatter(&self.outs, self.obs_dim);
    }
}

impl BatchBuffers {
    /// Copy per-env scratch (row i of every buffer from `outs[i]`) into the SoA buffers, and
    /// zero the `final_obs` rows of the envs that did not end in this call (the rule `final_obs`
    /// documents, kept here only).
    pub(crate) fn scatter(&mut self, outs: &[EnvOut], obs_dim: usize) {
        let b = self;
        let t = RewardTerm::COUNT;
        let o = obs_dim.max(1);
        for (row, out) in b.final_obs.chunks_mut(o).zip(outs) {
            if !out.has_final {
                row.fill(0.0);
            }
        }
        for (i, out) in outs.iter().enumerate() {
            let s = &out.outcome;
            b.reward[i] = s.reward;
            b.terminated[i] = s.terminated;
            b.truncated[i] = s.truncated;
            b.reason[i] = s.reason as u8;
            b.terms[i * t..(i + 1) * t].copy_from_slice(&s.terms);
            b.stride_done[i] = s.stride_done;
            b.has_final[i] = out.has_final;
            b.was_reset[i] = out.was_reset;
            b.episode_return[i] = out.episode_return;
            b.episode_length[i] = out.episode_length;
            let g = &out.gait;
            b.gait[i * GAIT_STATS..(i + 1) * GAIT_STATS].copy_from_slice(&[
                g.stride_r2,
                g.stride_ip_height,
                f64::from(g.strides),
                g.mean_r2,
                g.mean_speed,
                g.mean_step_length,
                g.stride_cf,
                g.mean_cf,
                g.stride_mos,
                g.mean_mos,
                g.task_metric,
                g.task_param,
            ]);
        }
    }
}

/// Check every row of a row-major `[rows, act_dim]` action array; errors give the flat index.
pub(crate) fn check_rows(spec: &ValidSpec, actions: &[f32]) -> Result<(), SpecError> {
    let a = spec.action_dim().max(1);
    for (i, row) in actions.chunks(a).enumerate() {
        spec.check_action(row).map_err(|e| match e {
            SpecError::ActionNotFinite { index, value } => SpecError::ActionNotFinite {
                index: i * a + index,
                value,
            },
            SpecError::ActionOutOfBounds {
                index,
                value,
                low,
                high,
            } => SpecError::ActionOutOfBounds {
                index: i * a + index,
                value,
                low,
                high,
            },
            other => other,
        })?;
    }
    Ok(())
}

/// One env's mutable slots of a step: (((env, scratch), obs row), final-obs row).
type EnvSlots<'a> = (
    ((&'a mut Env, &'a mut EnvOut), &'a mut [f32]),
    &'a mut [f32],
);

/// One env's step with the batch's autoreset rules (shared with [`crate::env::pool`]).
pub(crate) fn step_one(
    env: &mut Env,
    out: &mut EnvOut,
    obs: &mut [f32],
    final_obs: &mut [f32],
    action: &[f32],
    mode: AutoresetMode,
) -> Result<(), SpecError> {
    *out = EnvOut::default();
    if mode == AutoresetMode::NextStep && env.is_done() {
        env.reset(None, obs)?;
        out.was_reset = true;
        out.gait = env.gait_stats();
        return Ok(());
    }
    let outcome = env.step(action, obs)?;
    out.outcome = outcome;
    out.episode_return = env.episode_return();
    out.episode_length = env.elapsed_steps();
    out.gait = env.gait_stats();
    if mode == AutoresetMode::SameStep && (outcome.terminated || outcome.truncated) {
        final_obs.copy_from_slice(obs);
        out.has_final = true;
        env.reset(None, obs)?;
    }
    Ok(())
}
