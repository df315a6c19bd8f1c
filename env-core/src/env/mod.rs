//! # env: the walker as a reinforcement-learning environment
//!
//! (spec, seed, actions) → (observations, reward terms, terminated, truncated, reasons).
//!
//! | module | inputs → outputs |
//! |---|---|
//! | [`spec`] | options (JSON/serde) → validated [`ValidSpec`]; action checks |
//! | [`observation`] | walker state → float32 observation, layout version [`OBS_VERSION`] |
//! | [`single`] | one [`Env`]: reset(seed), step(action) with the three action modes and the reward terms |
//! | [`batch`] | [`BatchEnv`]: N envs, rayon above [`PAR_MIN_STEPS`], SoA buffers, autoreset modes |
//!
//! ```
//! use env_core::env::{AutoresetMode, BatchEnv, EnvSpec};
//! let spec = EnvSpec { max_episode_seconds: 0.05, ..EnvSpec::default() }.validate()?;
//! let mut batch = BatchEnv::new(spec, 2, AutoresetMode::NextStep, Some(1))?;
//! batch.reset(Some(7))?;
//! let actions = vec![0.0f32; 2 * batch.act_dim()];
//! batch.step(&actions)?;
//! assert_eq!(batch.buffers.obs.len(), 2 * batch.obs_dim());
//! assert!(batch.buffers.reward.iter().all(|r| r.is_finite()));
//! # Ok::<(), env_core::env::SpecError>(())
//! ```

pub mod batch;
pub mod observation;
pub mod single;
pub mod spec;

pub use batch::{
    AutoresetMode, BatchBuffers, BatchEnv, GAIT_STATS, GAIT_STAT_NAMES, PAR_MIN_STEPS,
};
pub use observation::{obs_dim, obs_names, FALL_MARGIN, OBS_BASE, OBS_DELAYED, OBS_VERSION};
pub use single::{EndReason, Env, GaitStats, RewardTerm, StepOutcome};
pub use spec::{ActionMode, EnvSpec, ResetNoise, RewardWeights, SpecError, ValidSpec};
