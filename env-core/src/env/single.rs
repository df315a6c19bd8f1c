//! `Env`: one walker as an RL environment. (seed, action) → (observation, reward terms,
//! terminated, truncated, reason). Functional core: `initial` (reset), `transition` (advance by
//! `dt_ctrl` under the action), `observation`, `reward`, `terminal`; this struct holds the state.

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::observation;
use super::spec::{ActionMode, SpecError, ValidSpec};
use crate::body::{Leg, Point};
use crate::contact::centre_of_pressure;
use crate::metrics::{
    collision_angles, ip_r2, margin_of_stability, CollisionWeighting, IpMethod, MosOptions,
};
use crate::params::{Model, ReflexParams};
use crate::sim::dynamics::NM;
use crate::sim::{FallReason, Status, Walker};

/// The named reward terms, in the order of every per-term array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(usize)]
pub enum RewardTerm {
    /// exp(−((v − target)/σ)²/2) with v the CoM forward velocity at the end of the interval.
    Velocity,
    /// 1 for every control step.
    Alive,
    /// −mean(stimulation²) over the interval's integration steps and the 14 muscles.
    Effort,
    /// R² of the stride that ended in this interval (left touchdown to left touchdown, single
    /// support samples at the control rate, estimator A), else 0.
    IpR2,
    /// IP height above the CoM (m) of that stride, else 0.
    IpHeight,
    /// −1 on the step that terminates with a fall, else 0.
    Fall,
}

impl RewardTerm {
    /// Number of terms.
    pub const COUNT: usize = 6;
    /// All terms in array order.
    pub const ALL: [RewardTerm; 6] = [
        RewardTerm::Velocity,
        RewardTerm::Alive,
        RewardTerm::Effort,
        RewardTerm::IpR2,
        RewardTerm::IpHeight,
        RewardTerm::Fall,
    ];
    /// Names (the `info` keys, `reward_<name>`).
    pub const NAMES: [&'static str; 6] =
        ["velocity", "alive", "effort", "ip_r2", "ip_height", "fall"];
}

/// Why an episode ended (0 = it did not).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum EndReason {
    /// Still running.
    #[default]
    None = 0,
    /// Terminated: a joint left its range (docs/model.md §3.3).
    JointRange = 1,
    /// Terminated: the hip came too low.
    PelvisLow = 2,
    /// Terminated: a knee or the hip touched the ground.
    NonFootContact = 3,
    /// Truncated: the state became non-finite (a divergence truncates, it does not terminate: the MDP did not end).
    Diverged = 4,
    /// Truncated: the time limit.
    TimeLimit = 5,
}

impl EndReason {
    /// Names, indexed by the discriminant.
    pub const NAMES: [&'static str; 6] = [
        "none",
        "joint_range",
        "pelvis_low",
        "non_foot_contact",
        "diverged",
        "time_limit",
    ];
    /// Name of this reason.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
    fn of(f: &FallReason) -> Self {
        match f {
            FallReason::JointRange { .. } => Self::JointRange,
            FallReason::PelvisLow { .. } => Self::PelvisLow,
            FallReason::NonFootContact { .. } => Self::NonFootContact,
            FallReason::Diverged { .. } => Self::Diverged,
        }
    }
}

/// Least vertical load (N) of the stance foot for a stride sample of the on-line IP fit. Single
/// support is told here by the kinematic contact flags, not by the offline analysis's force
/// threshold (docs/metrics.md §2.1), so a foot can be in contact while barely loaded; the force
/// line of such a sample has an arbitrary direction and its CoP an ill-conditioned ratio, and it
/// would weigh as much as any other in the fit. 1 N keeps every sample with a real load.
const STRIDE_COP_MIN_LOAD: f64 = 1.0;

/// Per-stride and per-episode gait numbers, for `info` and the metric callbacks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaitStats {
    /// R² of the last completed stride (NaN before the first).
    pub stride_r2: f64,
    /// IP height of the last completed stride (m).
    pub stride_ip_height: f64,
    /// Strides completed this episode.
    pub strides: u32,
    /// Mean R² over the episode's strides (NaN if none).
    pub mean_r2: f64,
    /// Mean CoM forward speed over the episode (m/s).
    pub mean_speed: f64,
    /// Mean step length at touchdown (ankle to ankle) this episode (m, NaN if none).
    pub mean_step_length: f64,
    /// Collision fraction (docs/metrics.md §3.2) of the last completed stride, from total GRF and
    /// CoM velocity sampled at the control rate (NaN before the first).
    pub stride_cf: f64,
    /// Mean collision fraction over the episode's strides (NaN if none).
    pub mean_cf: f64,
    /// Anterior-posterior margin of stability (docs/metrics.md §4.1, default [`MosOptions`]: heel
    /// of the landing foot, l = 1 m) averaged over the touchdowns of the last completed stride,
    /// the right one inside it and the left one closing it (m, NaN before the first). Taken at
    /// the walker's leg-contact touchdowns, not the GRF-threshold heel strikes of the offline
    /// analysis, so it can differ from `vpp evaluate` by the few integration steps between them.
    pub stride_mos: f64,
    /// Mean margin of stability over every touchdown of the episode (m, NaN if none).
    pub mean_mos: f64,
}

/// What one step produced (apart from the observation, written into the caller's buffer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// Σ weight · term.
    pub reward: f64,
    /// Unweighted terms, [`RewardTerm`] order.
    pub terms: [f64; RewardTerm::COUNT],
    /// The MDP ended (a fall).
    pub terminated: bool,
    /// The episode was cut (time limit, divergence).
    pub truncated: bool,
    /// Why it ended.
    pub reason: EndReason,
    /// True in the step where a stride completed.
    pub stride_done: bool,
}

/// Samples of the current stride (control rate, single support only).
#[derive(Clone, Debug, Default)]
struct StrideSamples {
    cop_x: Vec<f64>,
    cop_z: Vec<f64>,
    fx: Vec<f64>,
    fz: Vec<f64>,
    /// Total GRF and CoM velocity of every control step of the stride (collision fraction).
    total: [Vec<f64>; 4],
}

impl StrideSamples {
    fn clear(&mut self) {
        self.cop_x.clear();
        self.cop_z.clear();
        self.fx.clear();
        self.fz.clear();
        self.total.iter_mut().for_each(Vec::clear);
    }
}

/// One walker environment.
#[derive(Clone, Debug)]
pub struct Env {
    spec: ValidSpec,
    walker: Option<Walker>,
    rng: ChaCha8Rng,
    steps: u64,
    done: bool,
    stride: StrideSamples,
    stats: GaitStats,
    r2_sum: f64,
    r2_n: u32,
    cf_sum: f64,
    cf_n: u32,
    speed_sum: f64,
    step_len_sum: f64,
    step_len_n: u32,
    /// Σ and count of the MoS of the current stride's touchdowns, and of the episode's.
    mos_stride: (f64, u32),
    mos_episode: (f64, u32),
    events_seen: usize,
    seen_left_touchdown: bool,
    episode_return: f64,
}

impl Env {
    /// A new env; call [`Env::reset`] before stepping.
    pub fn new(spec: ValidSpec) -> Self {
        Self {
            spec,
            walker: None,
            rng: ChaCha8Rng::seed_from_u64(0),
            steps: 0,
            done: true,
            stride: StrideSamples::default(),
            stats: GaitStats::default(),
            r2_sum: 0.0,
            r2_n: 0,
            cf_sum: 0.0,
            cf_n: 0,
            speed_sum: 0.0,
            step_len_sum: 0.0,
            step_len_n: 0,
            mos_stride: (0.0, 0),
            mos_episode: (0.0, 0),
            events_seen: 0,
            seen_left_touchdown: false,
            episode_return: 0.0,
        }
    }

    /// The configuration.
    pub fn spec(&self) -> &ValidSpec {
        &self.spec
    }
    /// The walker (after the first reset).
    pub fn walker(&self) -> Option<&Walker> {
        self.walker.as_ref()
    }
    /// Control steps taken this episode.
    pub fn elapsed_steps(&self) -> u64 {
        self.steps
    }
    /// Gait numbers of the episode so far.
    pub fn gait_stats(&self) -> GaitStats {
        self.stats
    }
    /// Undiscounted return of the episode so far.
    pub fn episode_return(&self) -> f64 {
        self.episode_return
    }
    /// The episode ended (or none started).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Start an episode: re-seed if `seed` is given (else continue this env's generator), draw
    /// the initial-condition noise, and write the first observation into `obs`.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), SpecError> {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        let model = self.initial_model();
        let walker = Walker::new(model, self.spec.spec.sim.clone())?;
        self.walker = Some(walker);
        self.steps = 0;
        self.done = false;
        self.stride.clear();
        self.stats = GaitStats::default();
        self.r2_sum = 0.0;
        self.r2_n = 0;
        self.cf_sum = 0.0;
        self.cf_n = 0;
        self.speed_sum = 0.0;
        self.step_len_sum = 0.0;
        self.step_len_n = 0;
        self.mos_stride = (0.0, 0);
        self.mos_episode = (0.0, 0);
        self.events_seen = 0;
        self.seen_left_touchdown = false;
        self.episode_return = 0.0;
        self.observe(obs);
        Ok(())
    }

    /// The model with reset noise applied to the initial conditions.
    fn initial_model(&mut self) -> Model {
        let mut m = self.spec.spec.model.clone();
        let n = &self.spec.spec.reset_noise;
        // Normal::new fails only for a non-finite or negative std, excluded by validation.
        if let (Ok(speed), Ok(angle)) = (Normal::new(0.0, n.speed), Normal::new(0.0, n.joint_angle))
        {
            m.initial.speed += speed.sample(&mut self.rng);
            for a in m.initial.left.iter_mut().chain(m.initial.right.iter_mut()) {
                *a += angle.sample(&mut self.rng);
            }
        }
        m
    }

    /// Advance by one control interval under `action` and write the next observation. The
    /// action is checked first ([`ValidSpec::check_action`]); on error nothing changes.
    pub fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<StepOutcome, SpecError> {
        self.spec.check_action(action)?;
        if self.done {
            return Err(SpecError::Protocol(
                "step() on an env whose episode ended (or never started): call reset() first"
                    .into(),
            ));
        }
        let Some(w) = self.walker.as_mut() else {
            return Err(SpecError::Protocol("step() before reset()".into()));
        };
        let spec = &self.spec;
        let dt = spec.spec.dt_ctrl;
        let (low, high) = spec.action_bounds();
        let act: [f64; NM] =
            core::array::from_fn(|k| action.get(k).map_or(0.0, |a| f64::from(a.clamp(low, high))));
        let min_s = spec.spec.model.controller.min_stimulation;
        let mut effort = 0.0;
        let mut n_sub = 0u64;
        match spec.spec.action_mode {
            ActionMode::Residual => {
                let scale = spec.spec.residual_scale;
                let mut hook = |stim: &mut [f64; NM], _: &crate::sim::State| {
                    for (s, a) in stim.iter_mut().zip(&act) {
                        *s += scale * a;
                    }
                    effort += clipped_effort(stim, min_s);
                    n_sub += 1;
                };
                w.advance_with(dt, Some(&mut hook));
            }
            ActionMode::Stimulation => {
                let mut hook = |stim: &mut [f64; NM], _: &crate::sim::State| {
                    *stim = act;
                    effort += clipped_effort(stim, min_s);
                    n_sub += 1;
                };
                w.advance_with(dt, Some(&mut hook));
            }
            ActionMode::Reflex => {
                let reflex: ReflexParams =
                    spec.reflex_from_action(&spec.spec.model.reflex, &action[..spec.action_dim()]);
                w.set_reflex(reflex)?;
                let mut hook = |stim: &mut [f64; NM], _: &crate::sim::State| {
                    effort += clipped_effort(stim, min_s);
                    n_sub += 1;
                };
                w.advance_with(dt, Some(&mut hook));
            }
        }
        self.steps += 1;
        let ev = self.observe(obs);
        let w = self.walker.as_ref().expect("walker exists after reset");
        let (_, com_vel) = w.plant().skeleton.com(&ev.kin);
        let (terminated, truncated, reason) = match w.status() {
            Status::Stopped(f) => {
                let r = EndReason::of(f);
                (r != EndReason::Diverged, r == EndReason::Diverged, r)
            }
            Status::Running if self.steps >= self.spec.max_steps => {
                (false, true, EndReason::TimeLimit)
            }
            Status::Running => (false, false, EndReason::None),
        };
        let stride = self.track_gait(&ev, com_vel.x);

        let s = &self.spec.spec;
        let mut terms = [0.0; RewardTerm::COUNT];
        let dv = if com_vel.x.is_finite() {
            (com_vel.x - s.target_speed) / s.velocity_sigma
        } else {
            f64::INFINITY
        };
        terms[RewardTerm::Velocity as usize] = (-0.5 * dv * dv).exp();
        terms[RewardTerm::Alive as usize] = 1.0;
        terms[RewardTerm::Effort as usize] = -effort / (n_sub.max(1) * NM as u64) as f64;
        if let Some((r2, h)) = stride {
            terms[RewardTerm::IpR2 as usize] = r2;
            terms[RewardTerm::IpHeight as usize] = h;
        }
        terms[RewardTerm::Fall as usize] = if terminated { -1.0 } else { 0.0 };
        let wts = &s.reward;
        let weights = [
            wts.velocity,
            wts.alive,
            wts.effort,
            wts.ip_r2,
            wts.ip_height,
            wts.fall,
        ];
        let reward: f64 = terms.iter().zip(weights).map(|(t, w)| t * w).sum();
        self.episode_return += reward;
        self.done = terminated || truncated;
        Ok(StepOutcome {
            reward,
            terms,
            terminated,
            truncated,
            reason,
            stride_done: stride.is_some(),
        })
    }

    /// Write the observation of the current state; returns the evaluation used.
    fn observe(&self, obs: &mut [f32]) -> crate::sim::dynamics::Evaluation {
        let w = self.walker.as_ref().expect("observe after reset");
        let s = w.state();
        let ev = w.plant().evaluate(&s.x, &s.ground, &s.contacts);
        observation::write(w, &ev, self.spec.spec.delayed_observation, obs);
        ev
    }

    /// Collect stride samples; on a completed stride return its (R², IP height).
    fn track_gait(&mut self, ev: &crate::sim::dynamics::Evaluation, vx: f64) -> Option<(f64, f64)> {
        let w = self.walker.as_ref().expect("walker exists after reset");
        self.speed_sum += vx;
        self.stats.mean_speed = self.speed_sum / self.steps as f64;
        let contacts = w.leg_contacts();
        let (com, com_vel) = w.plant().skeleton.com(&ev.kin);
        let grf: Vector2<f64> = ev.contact_force.iter().sum();
        for (buf, v) in self
            .stride
            .total
            .iter_mut()
            .zip([grf.x, grf.y, com_vel.x, com_vel.y])
        {
            buf.push(v);
        }
        if contacts[0] != contacts[1] {
            let leg = if contacts[0] { 0 } else { 1 };
            let (h, b) = (ev.contact_force[2 * leg], ev.contact_force[2 * leg + 1]);
            let f: Vector2<f64> = h + b;
            let heel = ev.kin.pos(Point::CONTACTS[2 * leg]);
            let ball = ev.kin.pos(Point::CONTACTS[2 * leg + 1]);
            if let Some(cop) = centre_of_pressure(heel, h, ball, b, STRIDE_COP_MIN_LOAD) {
                self.stride.cop_x.push(cop.x - com.x);
                self.stride.cop_z.push(cop.y - com.y);
                self.stride.fx.push(f.x);
                self.stride.fz.push(f.y);
            }
        }
        let mut result = None;
        let omega0 = MosOptions::default().omega0();
        let events = w.events();
        for e in &events[self.events_seen..] {
            if !e.touchdown {
                continue;
            }
            let step = (e.ankle_x[e.leg.index()] - e.ankle_x[e.leg.other().index()]).abs();
            self.step_len_sum += step;
            self.step_len_n += 1;
            let mos = margin_of_stability(e.com_x, e.com_vx, e.heel_x[e.leg.index()], omega0);
            if mos.is_finite() {
                for (sum, n) in [&mut self.mos_stride, &mut self.mos_episode] {
                    *sum += mos;
                    *n += 1;
                }
                let (sum, n) = self.mos_episode;
                self.stats.mean_mos = sum / f64::from(n);
            }
            if e.leg == Leg::Left {
                if self.seen_left_touchdown {
                    let s = &self.stride;
                    let fit = ip_r2(&s.cop_x, &s.cop_z, &s.fx, &s.fz, IpMethod::default());
                    let (r2, height) = match fit {
                        Ok(f) if f.r2.r2.is_finite() => (f.r2.r2, f.ip_z),
                        _ => (f64::NAN, f64::NAN),
                    };
                    let [gx, gz, vx, vz] = &s.total;
                    let cf = collision_angles(gx, gz, vx, vz, CollisionWeighting::default())
                        .map_or(f64::NAN, |c| c.collision_fraction);
                    self.stats.stride_cf = cf;
                    if cf.is_finite() {
                        self.cf_sum += cf;
                        self.cf_n += 1;
                        self.stats.mean_cf = self.cf_sum / f64::from(self.cf_n);
                    }
                    self.stats.strides += 1;
                    let (sum, n) = self.mos_stride;
                    self.stats.stride_mos = if n > 0 { sum / f64::from(n) } else { f64::NAN };
                    self.stats.stride_r2 = r2;
                    self.stats.stride_ip_height = height;
                    if r2.is_finite() {
                        self.r2_sum += r2;
                        self.r2_n += 1;
                        self.stats.mean_r2 = self.r2_sum / f64::from(self.r2_n);
                        result = Some((r2, height));
                    }
                }
                self.seen_left_touchdown = true;
                self.stride.clear();
                self.mos_stride = (0.0, 0);
            }
        }
        self.events_seen = events.len();
        if self.step_len_n > 0 {
            self.stats.mean_step_length = self.step_len_sum / f64::from(self.step_len_n);
        }
        result
    }
}

impl Default for GaitStats {
    /// Nothing measured yet: NaN means, zero strides.
    fn default() -> Self {
        Self {
            stride_r2: f64::NAN,
            stride_ip_height: f64::NAN,
            strides: 0,
            mean_r2: f64::NAN,
            mean_speed: f64::NAN,
            mean_step_length: f64::NAN,
            stride_cf: f64::NAN,
            mean_cf: f64::NAN,
            stride_mos: f64::NAN,
            mean_mos: f64::NAN,
        }
    }
}

/// Σ s² of the stimulations as the walker will apply them (clipped to [min, 1]).
fn clipped_effort(stim: &[f64; NM], min_s: f64) -> f64 {
    stim.iter()
        .map(|s| {
            let c = if s.is_finite() {
                s.clamp(min_s, 1.0)
            } else {
                min_s
            };
            c * c
        })
        .sum()
}
