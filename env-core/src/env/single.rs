//! `Env`: one walker as an RL environment. (seed, action) → (observation, reward terms,
//! terminated, truncated, reason). Functional core: `initial` (reset), `transition` (advance by
//! `dt_ctrl` under the action), `observation`, `reward`, `terminal`; this struct holds the state.

use std::collections::VecDeque;

use nalgebra::Vector2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::observation::{self, TaskValues};
use super::spec::{ActionHold, ActionMode, RewardTerm, SpecError, Task, ValidSpec};
use crate::body::{Leg, Point};
use crate::contact::centre_of_pressure;
use crate::metrics::{
    collision_angles, ip_r2, margin_of_stability, CollisionWeighting, IpMethod, MosOptions,
};
use crate::params::{Model, ReflexParams};
use crate::sim::dynamics::{Evaluation, NM};
use crate::sim::{FallReason, SimOptions, Status, StepDownAt, Terrain, Walker};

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
    /// The task's success metric of the episode so far ([`Task::metric_name`]; lower is
    /// better; NaN while undecided: before `settle_seconds`, or for `stepdown`/`push` before a
    /// fall or a recovery).
    pub task_metric: f64,
    /// The episode's task draw: the commanded speed (`walk`, `speed`, `ip`), the step-down
    /// drop (m, `stepdown`), the signed impulse of the last push (N s, `push`, 0 before the
    /// first).
    pub task_param: f64,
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

/// What the task drew at reset and what its metric has gathered this episode.
#[derive(Clone, Debug, Default)]
struct TaskState {
    /// Commanded speed (m/s).
    command: f64,
    /// Step-down edge x and drop (m).
    edge: Option<(f64, f64)>,
    /// Next push: time (s) and signed impulse (N s).
    next_push: Option<(f64, f64)>,
    /// Time of the last push (s).
    last_push: Option<f64>,
    /// Signed impulse of the last push (N s).
    last_impulse: f64,
    /// CoM x at the control steps of the trailing window, oldest first, with their times.
    window: VecDeque<(f64, f64)>,
    /// Trailing-window mean speed v̄ (m/s).
    window_speed: f64,
    /// (time, CoM x) when `settle_seconds` was reached.
    settled: Option<(f64, f64)>,
    /// `ip`: Σ |R² − target| and the number of strides after settling.
    r2_error: (f64, u32),
    /// Last completed stride's R² (NaN before the first).
    last_r2: f64,
    /// `stepdown` / `push`: the perturbation was recovered from.
    recovered: bool,
}

/// The action pipeline's memory: filter output, held action, the agent's previous action.
#[derive(Clone, Debug, Default)]
struct ActionState {
    filtered: Vec<f64>,
    held: Vec<f64>,
    previous: Vec<f64>,
    /// A leg touched down in the last step (the held action is renewed at the next).
    touchdown: bool,
    /// This step's action-rate term.
    rate: f64,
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
    task: TaskState,
    action: ActionState,
    /// The evaluation of each step's end state (observation, reward, gait tracking), kept across
    /// steps so that its ~6 KB are filled in place ([`Env::evaluate`]).
    evaluation: Option<Box<Evaluation>>,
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
            task: TaskState::default(),
            action: ActionState::default(),
            evaluation: None,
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
        let options = self.draw_task();
        let walker = Walker::new(model, options)?;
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
        self.action = ActionState::default();
        let ev = self.evaluate();
        self.track_task(&ev, None);
        self.write_obs(&ev, obs);
        self.evaluation = Some(ev);
        Ok(())
    }

    /// The task's draws for a new episode (after the reset noise, so the `walk` task draws
    /// nothing more and its episodes are those of a spec without tasks); returns the walker's
    /// options (the `stepdown` task's terrain).
    fn draw_task(&mut self) -> SimOptions {
        let s = &self.spec.spec;
        let o = &s.task_options;
        let mut options = s.sim.clone();
        let mut t = TaskState {
            command: s.target_speed,
            last_r2: f64::NAN,
            ..TaskState::default()
        };
        let uniform =
            |rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]| lo + (hi - lo) * rng.random::<f64>();
        match s.task {
            Task::Walk | Task::Ip => {}
            Task::Speed => t.command = uniform(&mut self.rng, o.speed_range),
            Task::Stepdown => {
                let height = uniform(&mut self.rng, o.step_down_range);
                let x = uniform(&mut self.rng, o.step_down_at);
                t.edge = Some((x, height));
                options.terrain = Terrain::StepDown {
                    height,
                    at: StepDownAt::Distance(x),
                };
            }
            Task::Push => t.next_push = Some(self.draw_push(0.0)),
        }
        self.task = t;
        options
    }

    /// The push after one at `now`: (time, signed impulse).
    fn draw_push(&mut self, now: f64) -> (f64, f64) {
        let o = &self.spec.spec.task_options;
        let [a, b] = o.push_interval;
        let [lo, hi] = o.push_range;
        let delay = a + (b - a) * self.rng.random::<f64>();
        let size = lo + (hi - lo) * self.rng.random::<f64>();
        let sign = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
        (now + delay, sign * size)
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
        if self.walker.is_none() {
            return Err(SpecError::Protocol("step() before reset()".into()));
        }
        let applied = self.process_action(action);
        self.push_if_due();
        let Some(w) = self.walker.as_mut() else {
            return Err(SpecError::Protocol("step() before reset()".into()));
        };
        let spec = &self.spec;
        let dt = spec.spec.dt_ctrl;
        let act: [f64; NM] = core::array::from_fn(|k| applied.get(k).copied().unwrap_or(0.0));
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
                    spec.reflex_from_action(&spec.spec.model.reflex, &applied);
                w.set_reflex(reflex)?;
                let mut hook = |stim: &mut [f64; NM], _: &crate::sim::State| {
                    effort += clipped_effort(stim, min_s);
                    n_sub += 1;
                };
                w.advance_with(dt, Some(&mut hook));
            }
        }
        self.steps += 1;
        let ev = self.evaluate();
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
        let events_before = self.events_seen;
        let stride = self.track_gait(&ev, com_vel.x);
        let w = self.walker.as_ref().expect("walker exists after reset");
        self.action.touchdown = w.events()[events_before..].iter().any(|e| e.touchdown);
        self.track_task(&ev, stride.map(|(r2, _)| r2));
        if terminated {
            self.stats.task_metric = self.task_metric(true);
        }
        self.write_obs(&ev, obs);
        self.evaluation = Some(ev);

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
            let e = (r2 - s.task_options.target_r2).abs();
            terms[RewardTerm::R2Target as usize] = (-e / s.r2_tolerance).exp();
        }
        terms[RewardTerm::Fall as usize] = if terminated { -1.0 } else { 0.0 };
        let speed_error = (self.task.window_speed - self.task.command).abs();
        terms[RewardTerm::Speed as usize] = if speed_error.is_finite() {
            (-speed_error / s.speed_tolerance).exp()
        } else {
            0.0
        };
        terms[RewardTerm::Action as usize] = -mean_square(applied.iter().copied());
        terms[RewardTerm::ActionRate as usize] = self.action.rate;
        let reward: f64 = terms
            .iter()
            .zip(s.reward.as_array())
            .map(|(t, w)| t * w)
            .sum();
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

    /// The action pipeline: clip to the bounds, low-pass filter (`action_filter`), hold
    /// (`action_hold`); returns the applied action and keeps the agent's for the rate term.
    fn process_action(&mut self, action: &[f32]) -> Vec<f64> {
        let spec = &self.spec;
        let (low, high) = spec.action_bounds();
        let raw: Vec<f64> = action
            .iter()
            .take(spec.action_dim())
            .map(|a| f64::from(a.clamp(low, high)))
            .collect();
        let a = &mut self.action;
        let first = a.filtered.is_empty();
        a.rate = if first {
            0.0
        } else {
            -0.25 * mean_square(raw.iter().zip(&a.previous).map(|(x, y)| x - y))
        };
        let tau = spec.spec.action_filter;
        if first || tau == 0.0 {
            a.filtered.clone_from(&raw);
        } else {
            // Exact for an input held over the interval: 1 − e^(−dt/τ).
            let alpha = -(-spec.spec.dt_ctrl / tau).exp_m1();
            for (f, r) in a.filtered.iter_mut().zip(&raw) {
                *f += alpha * (r - *f);
            }
        }
        if first || a.touchdown || spec.spec.action_hold == ActionHold::Control {
            a.held.clone_from(&a.filtered);
            a.touchdown = false;
        }
        a.previous = raw;
        a.held.clone()
    }

    /// `push` task: apply the push that is due (an impulse at the trunk's centre of mass,
    /// horizontal: Δq̇ = M⁻¹ Jᵀ p with the skeleton's mass matrix M and the point Jacobian J),
    /// and draw the next.
    fn push_if_due(&mut self) {
        let Some((at, impulse)) = self.task.next_push else {
            return;
        };
        let Some(w) = self.walker.as_mut() else {
            return;
        };
        let now = w.state().time;
        if now + 1e-9 < at || w.status() != &Status::Running {
            return;
        }
        let mut state = w.state().clone();
        let q = crate::sim::dynamics::q_of(&state.x);
        let qd = crate::sim::dynamics::qd_of(&state.x);
        let sk = &w.plant().skeleton;
        let kin = sk.kinematics(&q, &qd);
        let mut m = sk.mass_matrix(&kin);
        let mut rhs = kin.jac(Point::Hat).transpose() * Vector2::new(impulse, 0.0);
        // Coordinates the dynamics keep still (a rigid thigh's sheets) keep their velocity.
        for &c in crate::sim::dynamics::locked_coordinates(w.plant()) {
            m.row_mut(c).fill(0.0);
            m.column_mut(c).fill(0.0);
            m[(c, c)] = 1.0;
            rhs[c] = 0.0;
        }
        if let Some(chol) = m.cholesky() {
            let dqd = chol.solve(&rhs);
            for (k, d) in dqd.iter().enumerate() {
                state.x[crate::body::NQ + k] += d;
            }
            // Same walker, same structure: set_state cannot fail here.
            if w.set_state(state).is_ok() {
                self.task.last_push = Some(now);
                self.task.last_impulse = impulse;
            }
        }
        self.task.next_push = Some(self.draw_push(now));
    }

    /// The evaluation of the walker's current state, in the env's buffer (taken out so that the
    /// step may borrow the env beside it; the caller puts it back in `self.evaluation`).
    fn evaluate(&mut self) -> Box<Evaluation> {
        let mut ev = self.evaluation.take().unwrap_or_default();
        let w = self.walker.as_ref().expect("evaluate after reset");
        let s = w.state();
        w.plant()
            .evaluate_into(&s.x, &s.ground, &s.contacts, &mut ev);
        ev
    }

    /// Update the task's window speed and metric after a step (or at reset: `stride` None and
    /// the window started).
    fn track_task(&mut self, ev: &Evaluation, stride_r2: Option<f64>) {
        let w = self.walker.as_ref().expect("walker exists after reset");
        let (com, com_vel) = w.plant().skeleton.com(&ev.kin);
        let now = w.state().time;
        let s = &self.spec.spec;
        let o = &s.task_options;
        let t = &mut self.task;
        t.window.push_back((now, com.x));
        while t.window.len() > 2 && now - t.window[1].0 >= s.speed_window - 1e-9 {
            t.window.pop_front();
        }
        let (t0, x0) = t.window[0];
        // At the reset the window is empty: the instantaneous speed stands in.
        t.window_speed = if now > t0 {
            (com.x - x0) / (now - t0)
        } else {
            com_vel.x
        };
        if t.settled.is_none() && now >= o.settle_seconds - 1e-9 {
            t.settled = Some((now, com.x));
        }
        if let Some(r2) = stride_r2 {
            t.last_r2 = r2;
            if t.settled.is_some() {
                t.r2_error.0 += (r2 - o.target_r2).abs();
                t.r2_error.1 += 1;
            }
        }
        match s.task {
            Task::Stepdown => {
                if let Some((edge, _)) = t.edge {
                    let hip = ev.kin.pos(Point::Hip).x;
                    t.recovered |= hip - edge >= o.pass_distance;
                }
            }
            Task::Push => {
                if let Some(at) = t.last_push {
                    t.recovered |= now - at >= o.recover_seconds;
                }
            }
            _ => {}
        }
        self.stats.task_param = match s.task {
            Task::Walk | Task::Speed | Task::Ip => t.command,
            Task::Stepdown => t.edge.map_or(0.0, |(_, h)| h),
            Task::Push => t.last_impulse,
        };
        self.stats.task_metric = self.task_metric(false);
    }

    /// The task metric of the episode so far; `fell`: the episode has just ended in a fall.
    fn task_metric(&self, fell: bool) -> f64 {
        let t = &self.task;
        match self.spec.spec.task {
            Task::Walk | Task::Speed => {
                let w = self.walker.as_ref().expect("walker exists after reset");
                match t.settled {
                    Some((t0, x0)) if w.state().time > t0 => {
                        let (now, x) = *t.window.back().expect("the window holds the present");
                        ((x - x0) / (now - t0) - t.command).abs()
                    }
                    _ => f64::NAN,
                }
            }
            Task::Ip => {
                let (sum, n) = t.r2_error;
                if n > 0 {
                    sum / f64::from(n)
                } else {
                    f64::NAN
                }
            }
            Task::Stepdown | Task::Push => {
                if fell {
                    1.0
                } else if t.recovered {
                    0.0
                } else {
                    f64::NAN
                }
            }
        }
    }

    /// Write the observation of the current state from its evaluation.
    fn write_obs(&self, ev: &Evaluation, obs: &mut [f32]) {
        let w = self.walker.as_ref().expect("observe after reset");
        let t = &self.task;
        let (distance, drop) = match t.edge {
            Some((x, h)) => (x - ev.kin.pos(Point::Hip).x, h),
            None => (3.0, 0.0),
        };
        let task: TaskValues = [
            t.command,
            t.window_speed,
            distance.clamp(-1.0, 3.0),
            drop,
            if t.last_r2.is_finite() {
                t.last_r2.clamp(-1.0, 1.0)
            } else {
                self.spec.spec.task_options.target_r2
            },
        ];
        observation::write(w, ev, self.spec.obs_layout(), &task, obs);
    }

    /// Collect stride samples; on a completed stride return its (R², IP height).
    fn track_gait(&mut self, ev: &Evaluation, vx: f64) -> Option<(f64, f64)> {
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
            task_metric: f64::NAN,
            task_param: f64::NAN,
        }
    }
}

/// Mean of the squares (0 for none).
fn mean_square(v: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = v.fold((0.0, 0u32), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        0.0
    } else {
        sum / f64::from(n)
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
