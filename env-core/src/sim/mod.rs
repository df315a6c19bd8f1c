//! The walker: model + state + integrator + discrete events; advances by any interval.
//!
//! One step of [`Walker`] (docs/model.md §7.3): kinematics → fall check → discrete contact update
//! (touchdown, stick/slide) → one dynamics evaluation → sensors → reflex controller (stimulations
//! held over the step) → integration → divergence check. Discrete states change only here,
//! between steps, never inside the stages of a Runge-Kutta step.
//!
//! **Model, input, state.** A walker's [`Model`] and [`SimOptions`] are fixed when it is built.
//! The reflex parameters the controller applies are an input ([`Walker::set_reflex`]), which
//! starts as the model's and leaves the model alone. Everything a run changes is its
//! [`State`], down to the record of events and samples, so [`Walker::state`] and
//! [`Walker::set_state`] save and restore a run exactly.

pub mod dynamics;
pub mod integrator;
pub mod summary;
pub mod trajectory;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::body::{initial_coordinates, Kinematics, Leg, Point};
use crate::contact::{ContactPoint, FrictionTrigger, Ground};
use crate::error::ModelError;
use crate::params::{Model, Muscle, ReflexParams};
use crate::reflex::{LegSensors, ReflexState, Sensors};
pub use dynamics::Subsystems;
use dynamics::{Evaluation, Plant, StateVec, NM};
pub use integrator::Scheme;
pub use summary::GaitSummary;
pub use trajectory::Trajectory;

/// Terrain of a run (docs/metrics.md §6 for the step-down).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Terrain {
    /// Level ground at y = 0.
    #[default]
    Flat,
    /// The ground beyond an edge is lowered by `height` (m, positive = down).
    StepDown {
        /// Drop height (m).
        height: f64,
        /// Where the edge is placed.
        at: StepDownAt,
    },
}

/// Placement of a step-down edge.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepDownAt {
    /// A fixed edge at this x (m).
    Distance(f64),
    /// Synchronised to the gait: at the first touchdown of `leg` after `time`, the edge is placed
    /// `margin` ahead of that foot's toe (heel x + foot length + margin), so the drop is met by
    /// the other leg at its next touchdown, always in the same phase (docs/metrics.md §6 step 2).
    TouchdownAfter {
        /// Earliest time (s).
        time: f64,
        /// The leg whose touchdown places the edge.
        leg: Leg,
        /// Gap between that foot's toe and the edge (m).
        margin: f64,
    },
}

/// Fall criteria (docs/model.md §3.3; docs/metrics.md §5.3, whose thresholds are UNVERIFIED).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FallCriteria {
    /// The run stops when the hip is lower than this above the ground below it (m). UNVERIFIED
    /// threshold; 0.6 m is about 60 % of the initial hip height.
    pub min_hip_height: f64,
    /// Stop when a knee or the hip touches the ground.
    pub non_foot_contact: bool,
    /// Stop when a joint leaves the ranges of docs/model.md §3.3.
    pub joint_ranges: bool,
}

impl Default for FallCriteria {
    fn default() -> Self {
        Self {
            min_hip_height: 0.6,
            non_foot_contact: true,
            joint_ranges: true,
        }
    }
}

/// The default scheme: multirate with 20 contact substeps (50 µs: with the ground's damping
/// implicit in the substeps, docs/model.md §8.4-§8.5), 5 in a quiet macro step (every active
/// contact point sticking and loaded, [`integrator::is_quiet`]), and 8 muscle substeps per
/// macro step.
const MULTIRATE: Scheme = Scheme::Multirate {
    substeps: 20,
    muscle_substeps: 8,
    quiet_substeps: Some(5),
};
/// The default macro step (s): 1 ms, the longest step the options accept (the trajectory's
/// sampling interval). The default and the committed gaits pass every fidelity gate there
/// (docs/model.md §8.5); before the contact debounce (docs/metrics.md §1) a 3 ms push-off
/// chatter of the IP gait kept it at 500 µs.
const MULTIRATE_STEP: f64 = 1e-3;

/// Options of a simulation run (everything that is not a model parameter).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimOptions {
    /// Integration scheme. Default: multirate, 1 ms macro steps with 20 fast contact substeps
    /// and 8 muscle substeps ([`SimOptions::multirate`]; its errors against the reference are
    /// in docs/model.md §8.5 and `vpp bench`).
    pub scheme: Scheme,
    /// Integration (macro) step (s). Semi-implicit Euler needs 20 µs (docs/model.md §8: 30 µs already
    /// walks a wrong gait); the multirate scheme needs a fine clock only for its fast substeps.
    pub step: f64,
    /// Trajectory sampling interval (s); `None` records nothing.
    pub record_interval: Option<f64>,
    /// Ground profile.
    pub terrain: Terrain,
    /// Stick/slide trigger semantics (docs/model.md §2.2).
    pub friction_trigger: FrictionTrigger,
    /// When a run counts as a fall.
    pub fall: FallCriteria,
    /// Which force elements act (all by default).
    pub subsystems: Subsystems,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            scheme: MULTIRATE,
            step: MULTIRATE_STEP,
            record_interval: Some(1e-3),
            terrain: Terrain::Flat,
            friction_trigger: FrictionTrigger::Level,
            fall: FallCriteria::default(),
            subsystems: Subsystems::default(),
        }
    }
}

impl SimOptions {
    /// The reference oracle: classical RK4 at 10 µs (docs/model.md §8: converged to 0.03 %).
    pub fn reference() -> Self {
        Self {
            scheme: Scheme::Rk4,
            step: 10e-6,
            ..Self::default()
        }
    }

    /// Semi-implicit Euler on one fine clock of 20 µs (docs/model.md §8: within 0.1 % of the reference).
    pub fn fine() -> Self {
        Self {
            scheme: Scheme::SemiImplicitEuler,
            step: 20e-6,
            ..Self::default()
        }
    }

    /// The multirate scheme (the default): 1 ms macro steps, 20 fast contact substeps of
    /// 50 µs, 8 muscle substeps (docs/model.md §8.4-§8.5).
    pub fn multirate() -> Self {
        Self {
            scheme: MULTIRATE,
            step: MULTIRATE_STEP,
            ..Self::default()
        }
    }

    /// How much the delay lines are shortened to take back the mean latency of holding the
    /// stimulations over a step: half a macro step for the multirate scheme (a 200 µs hold
    /// added 100 µs to every reflex loop and slowed the gait by 0.4 %), none for the
    /// fine-clock schemes, whose delays the start-up checks of docs/model.md §11 verify to the step.
    pub fn hold_compensation(&self) -> f64 {
        match self.scheme {
            Scheme::Multirate { .. } => 0.5 * self.step,
            _ => 0.0,
        }
    }

    fn validate(&self) -> Result<(), ModelError> {
        if !(self.step.is_finite() && self.step > 0.0 && self.step <= 1e-3) {
            return Err(ModelError::Options(format!(
                "step = {} s must be in (0, 1e-3]",
                self.step
            )));
        }
        if let Scheme::Multirate {
            substeps,
            muscle_substeps,
            quiet_substeps,
        } = self.scheme
        {
            if substeps == 0 || muscle_substeps == 0 || quiet_substeps == Some(0) {
                return Err(ModelError::Options(format!(
                    "multirate substeps = {substeps}, muscle substeps = {muscle_substeps}, quiet \
                     substeps = {quiet_substeps:?}: each must be at least 1"
                )));
            }
        }
        if let Some(r) = self.record_interval {
            if !(r.is_finite() && r >= self.step) {
                return Err(ModelError::Options(format!(
                    "record_interval = {r} s must be finite and at least the step {} s",
                    self.step
                )));
            }
        }
        if let Terrain::StepDown { height, at } = self.terrain {
            let at_ok = match at {
                StepDownAt::Distance(x) => x.is_finite(),
                StepDownAt::TouchdownAfter { time, margin, .. } => {
                    time.is_finite() && margin.is_finite()
                }
            };
            if !(height.is_finite() && (0.0..=1.0).contains(&height) && at_ok) {
                return Err(ModelError::Options(format!(
                    "invalid step-down {:?}",
                    self.terrain
                )));
            }
        }
        Ok(())
    }
}

/// Which joint left its range.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Joint {
    /// Ankle.
    Ankle,
    /// Knee.
    Knee,
    /// Hip.
    Hip,
}

/// A point of the body that must not touch the ground (docs/model.md §3.3), named as in the
/// fall reason's JSON and text.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NonFootPoint {
    /// The left knee.
    KneeLeft,
    /// The right knee.
    KneeRight,
    /// The hip.
    Hip,
}

impl NonFootPoint {
    /// Every point, in the order the fall check tests them.
    pub const ALL: [NonFootPoint; 3] = [Self::KneeLeft, Self::KneeRight, Self::Hip];

    /// The body point it is.
    pub fn point(self) -> Point {
        match self {
            Self::KneeLeft => Point::KneeL,
            Self::KneeRight => Point::KneeR,
            Self::Hip => Point::Hip,
        }
    }

    /// `knee_left`, `knee_right` or `hip`.
    pub fn name(self) -> &'static str {
        match self {
            Self::KneeLeft => "knee_left",
            Self::KneeRight => "knee_right",
            Self::Hip => "hip",
        }
    }
}

impl std::fmt::Display for NonFootPoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How a run diverged. Serialised as its text (`"mass matrix not positive definite"`,
/// `"state component 7 became NaN"`), which the CLI JSON and the bridge's `fall` text carry.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum Divergence {
    /// The mass matrix (or the implicit operator built on it) lost positive definiteness.
    NotPositiveDefinite,
    /// A component of the state vector became NaN or infinite.
    NonFinite {
        /// Its index in `[q, q̇, A, l_ce]`.
        component: usize,
        /// The value it took.
        value: f64,
    },
}

const NOT_POSITIVE_DEFINITE: &str = "mass matrix not positive definite";

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotPositiveDefinite => f.write_str(NOT_POSITIVE_DEFINITE),
            Self::NonFinite { component, value } => {
                write!(f, "state component {component} became {value}")
            }
        }
    }
}

impl From<Divergence> for String {
    fn from(d: Divergence) -> Self {
        d.to_string()
    }
}

impl TryFrom<String> for Divergence {
    type Error = String;
    /// The text [`Divergence`]'s `Display` writes, read back.
    fn try_from(text: String) -> Result<Self, Self::Error> {
        if text == NOT_POSITIVE_DEFINITE {
            return Ok(Self::NotPositiveDefinite);
        }
        text.strip_prefix("state component ")
            .and_then(|rest| rest.split_once(" became "))
            .and_then(|(i, v)| Some((i.parse().ok()?, v.parse().ok()?)))
            .map(|(component, value)| Self::NonFinite { component, value })
            .ok_or_else(|| format!("{text:?} is not a divergence"))
    }
}

/// Why a run stopped early.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum FallReason {
    /// A joint left its allowed interval (docs/model.md §3.3).
    JointRange {
        /// Leg.
        leg: Leg,
        /// Joint.
        joint: Joint,
        /// Its angle (deg).
        angle_deg: f64,
    },
    /// The hip came too close to the ground.
    PelvisLow {
        /// Hip height above the ground below it (m).
        height: f64,
    },
    /// A knee or the hip touched the ground.
    NonFootContact {
        /// Which.
        point: NonFootPoint,
    },
    /// The state became non-finite or the mass matrix lost positive definiteness; the last
    /// finite state is kept.
    Diverged {
        /// What failed.
        what: Divergence,
    },
}

impl FallReason {
    /// The mass matrix (or the implicit operator built on it) lost positive definiteness.
    fn not_positive_definite() -> Self {
        FallReason::Diverged {
            what: Divergence::NotPositiveDefinite,
        }
    }
}

impl std::fmt::Display for FallReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FallReason::JointRange {
                leg,
                joint,
                angle_deg,
            } => write!(f, "{leg:?} {joint:?} out of range at {angle_deg:.1} deg"),
            FallReason::PelvisLow { height } => write!(f, "hip {height:.3} m above ground"),
            FallReason::NonFootContact { point } => write!(f, "{point} touched the ground"),
            FallReason::Diverged { what } => write!(f, "diverged: {what}"),
        }
    }
}

/// Result of advancing the walker.
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    /// Still walking.
    Running,
    /// Stopped; the walker will not advance further.
    Stopped(FallReason),
}

/// A leg touchdown or lift-off: the leg's contact flag (heel or ball on the ground, exact to one
/// integration step) changed. Not to be confused with [`crate::metrics::GaitEvent`], a
/// touchdown or lift-off found by a threshold on the vertical ground reaction force.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LegContactEvent {
    /// Time (s).
    pub time: f64,
    /// Leg.
    pub leg: Leg,
    /// true = touchdown, false = lift-off.
    pub touchdown: bool,
    /// Ankle x of the left and right leg at the event (m).
    pub ankle_x: [f64; 2],
    /// Hip x at the event (m).
    pub hip_x: f64,
    /// Heel x of the left and right foot at the event (m): the base-of-support boundary of the
    /// margin of stability at a touchdown (docs/metrics.md §4.1).
    pub heel_x: [f64; 2],
    /// CoM x and forward velocity at the event (m, m/s), for the extrapolated CoM.
    pub com_x: f64,
    /// See `com_x`.
    pub com_vx: f64,
}

/// Everything a run changes: continuous and discrete state, controller memory, the walker's
/// status and what it has recorded. A clone taken with [`Walker::state`] and given back with
/// [`Walker::set_state`] continues the run bit for bit.
#[derive(Clone, Debug)]
pub struct State {
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Continuous state `[q, q̇, A, l_ce]`.
    pub x: StateVec,
    /// Discrete contact states: heel L, ball L, heel R, ball R.
    pub contacts: [ContactPoint; 4],
    /// Reflex controller memory.
    pub reflex: ReflexState,
    /// Stimulations of the current step (left 0..7, right 7..14).
    pub stimulation: [f64; NM],
    /// Current ground profile.
    pub ground: Ground,
    /// Leg contact flags at the last discrete update, left then right: a touchdown or lift-off
    /// is a change of these.
    pub leg_contact: [bool; 2],
    /// Running, or stopped with the reason.
    pub status: Status,
    /// What the run has recorded so far.
    pub record: Record,
}

/// The record of a run: its leg contact events and its trajectory samples.
#[derive(Clone, Debug, Default)]
pub struct Record {
    /// Leg touchdowns and lift-offs, in time order.
    pub events: Vec<LegContactEvent>,
    /// Samples every `SimOptions::record_interval` (empty without one).
    pub trajectory: Trajectory,
    /// Time of the next trajectory sample (s).
    pub next_sample: f64,
}

/// Hook to change the stimulations the reflexes computed, before they are applied (used by the
/// RL action modes). Arguments: the reflex stimulations (modifiable) and the state.
pub type StimulationHook<'a> = &'a mut StimulationFn<'a>;
/// The function type behind [`StimulationHook`].
pub type StimulationFn<'a> = dyn FnMut(&mut [f64; NM], &State) + 'a;

/// The Geyer & Herr walker.
#[derive(Clone, Debug)]
pub struct Walker {
    /// The model and its derived constants: fixed for the walker's life.
    plant: Plant,
    options: SimOptions,
    /// The reflex controller's parameters: an input, initially the model's (see the module doc).
    reflex: ReflexParams,
    state: State,
    /// What each step writes before it reads (not state): its evaluation and the integrator's
    /// workspace. Boxed, so that taking them out for a step moves a pointer.
    buffers: Option<Box<StepBuffers>>,
}

/// A [`Walker`]'s buffers of one step.
#[derive(Clone, Debug, Default)]
struct StepBuffers {
    evaluation: Evaluation,
    integrator: integrator::Workspace,
}

impl Walker {
    /// A walker at the initial conditions of docs/model.md §7.1.
    pub fn new(model: Model, options: SimOptions) -> Result<Self, ModelError> {
        model.validate()?;
        options.validate()?;
        let plant = Plant::new(model, options.subsystems);
        let m = &plant.model;
        let (q, qd) = initial_coordinates(&m.initial);
        let mut act = [0.0; NM];
        let mut lce = [0.0; NM];
        for leg in Leg::BOTH {
            let geo = plant.geometry.leg(leg.joints().map(|j| q[j]));
            for i in 0..7 {
                act[leg.index() * 7 + i] = m.muscles.initial_activation;
                // Tendon exactly at slack length: zero initial force (docs/model.md §5.4).
                lce[leg.index() * 7 + i] = geo.length[i] - m.muscles.mtu[i].l_slack;
            }
        }
        let ground = match options.terrain {
            Terrain::StepDown {
                height,
                at: StepDownAt::Distance(x),
            } => Ground {
                edge_x: Some(x),
                drop: height,
            },
            _ => Ground::FLAT,
        };
        let state = State {
            time: 0.0,
            steps: 0,
            x: dynamics::pack(&q, &qd, &act, &lce),
            contacts: [ContactPoint::default(); 4],
            reflex: ReflexState::with_hold_compensation(
                &m.controller,
                options.step,
                options.hold_compensation(),
            ),
            stimulation: [m.controller.min_stimulation; NM],
            ground,
            leg_contact: [false; 2],
            status: Status::Running,
            record: Record::default(),
        };
        Ok(Self {
            reflex: m.reflex.clone(),
            plant,
            options,
            state,
            buffers: None,
        })
    }

    /// The model the walker was built with (its `reflex` are the initial controller
    /// parameters; [`Walker::reflex`] are the current ones).
    pub fn model(&self) -> &Model {
        &self.plant.model
    }
    /// The reflex parameters the controller applies now.
    pub fn reflex(&self) -> &ReflexParams {
        &self.reflex
    }
    /// The run options.
    pub fn options(&self) -> &SimOptions {
        &self.options
    }
    /// The current state (clone it to save the run; [`Walker::set_state`] restores it).
    pub fn state(&self) -> &State {
        &self.state
    }
    /// Continue from `state`, a state of a walker with this model and these options (saved
    /// with [`Walker::state`]): the walk from there is bit-identical to the one that followed
    /// when it was saved, as long as the controller input ([`Walker::set_reflex`]) is the same.
    ///
    /// # Errors
    /// [`ModelError::Options`] when the state's controller memory has other delay lines than
    /// this walker's (a state of another integration step or controller); nothing changes then.
    pub fn set_state(&mut self, state: State) -> Result<(), ModelError> {
        if !state.reflex.same_structure(&self.state.reflex) {
            return Err(ModelError::Options(
                "the state's reflex delay lines differ from this walker's: it comes from a \
                 walker with another step or controller"
                    .into(),
            ));
        }
        self.state = state;
        Ok(())
    }
    /// Running or stopped (with the reason).
    pub fn status(&self) -> &Status {
        &self.state.status
    }
    /// The recorded trajectory.
    pub fn trajectory(&self) -> &Trajectory {
        &self.state.record.trajectory
    }
    /// Leg touchdowns and lift-offs so far.
    pub fn events(&self) -> &[LegContactEvent] {
        &self.state.record.events
    }
    /// The derived model constants.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Replace the reflex parameters the controller applies from now on (the RL `reflex`
    /// action mode changes them between control intervals). They are the controller's input,
    /// not part of the model: [`Walker::model`] keeps the values it was built with. Checked
    /// against [`ReflexParams::BOUNDS`]; on error nothing changes.
    pub fn set_reflex(&mut self, reflex: ReflexParams) -> Result<(), ModelError> {
        reflex.validate()?;
        self.reflex = reflex;
        Ok(())
    }

    /// Advance by `dt` seconds (rounded to whole steps) or until the walker stops.
    pub fn advance(&mut self, dt: f64) -> &Status {
        self.advance_with(dt, None)
    }

    /// [`Walker::advance`] with a hook that may modify the stimulations of every step.
    pub fn advance_with(&mut self, dt: f64, hook: Option<StimulationHook<'_>>) -> &Status {
        let n = (dt / self.options.step).round().max(0.0) as u64;
        let mut no_hook = |_: &mut [f64; NM], _: &State| {};
        let has_hook = hook.is_some();
        let hook: StimulationHook<'_> = match hook {
            Some(h) => h,
            None => &mut no_hook,
        };
        for _ in 0..n {
            if self.state.status != Status::Running {
                break;
            }
            if let Err(reason) = self.step(has_hook.then_some(&mut *hook)) {
                self.state.status = Status::Stopped(reason);
            }
        }
        &self.state.status
    }

    /// Run until `seconds` of simulated time or a fall; returns the gait summary.
    pub fn run(&mut self, seconds: f64) -> GaitSummary {
        let started = std::time::Instant::now();
        self.advance(seconds - self.state.time);
        GaitSummary::of(self, started.elapsed().as_secs_f64())
    }

    fn step(&mut self, hook: Option<&mut StimulationFn<'_>>) -> Result<(), FallReason> {
        // The buffers leave the walker for the step (a pointer move), so that the step may
        // borrow both.
        let mut buffers = self.buffers.take().unwrap_or_default();
        let result = self.step_with(&mut buffers, hook);
        self.buffers = Some(buffers);
        result
    }

    fn step_with(
        &mut self,
        buffers: &mut StepBuffers,
        hook: Option<&mut StimulationFn<'_>>,
    ) -> Result<(), FallReason> {
        let StepBuffers {
            evaluation: ev,
            integrator: workspace,
        } = buffers;
        let h = self.options.step;
        let x = self.state.x;
        self.plant
            .skeleton
            .kinematics_into(&dynamics::q_of(&x), &dynamics::qd_of(&x), &mut ev.kin);
        self.check_fall(&ev.kin)?;
        self.update_contacts(&ev.kin);
        self.plant
            .complete_evaluation(&x, &self.state.ground, &self.state.contacts, ev);
        let ev = &*ev;
        let sensors = self.sensors(ev)?;
        let c = &self.plant.model.controller;
        let stim = self
            .state
            .reflex
            .step(&self.reflex, c, &self.plant.fmax, &sensors);
        let mut flat = [0.0; NM];
        flat[..7].copy_from_slice(&stim[0]);
        flat[7..].copy_from_slice(&stim[1]);
        if let Some(hook) = hook {
            hook(&mut flat, &self.state);
            for s in flat.iter_mut() {
                *s = if s.is_finite() {
                    s.clamp(c.min_stimulation, 1.0)
                } else {
                    c.min_stimulation
                };
            }
        }
        self.state.stimulation = flat;
        if let Some(interval) = self.options.record_interval {
            if self.state.time >= self.state.record.next_sample - 0.5 * h {
                // A sample reads the state the trajectory belongs to: take the trajectory out
                // while the sample is written (a move, no copy of the samples).
                let mut trajectory = std::mem::take(&mut self.state.record.trajectory);
                trajectory.record(&self.plant, &self.state, ev);
                self.state.record.trajectory = trajectory;
                self.state.record.next_sample += interval;
            }
        }
        let mut inputs = integrator::StepInputs {
            ground: &self.state.ground,
            contacts: &mut self.state.contacts,
            stimulation: &self.state.stimulation,
            trigger: self.options.friction_trigger,
        };
        let next = integrator::integrate(
            &self.plant,
            self.options.scheme,
            h,
            &x,
            ev,
            &mut inputs,
            workspace,
        )
        .ok_or_else(FallReason::not_positive_definite)?;
        // Over the slice: nalgebra's own element iterator does not unroll (1.2 % of a step).
        if let Some(component) = next.as_slice().iter().position(|v| !v.is_finite()) {
            return Err(FallReason::Diverged {
                what: Divergence::NonFinite {
                    component,
                    value: next[component],
                },
            });
        }
        self.state.x = next;
        self.state.steps += 1;
        self.state.time = self.state.steps as f64 * h;
        Ok(())
    }

    fn check_fall(&self, kin: &Kinematics) -> Result<(), FallReason> {
        let f = &self.options.fall;
        let q = dynamics::q_of(&self.state.x);
        let l = &self.plant.model.limits;
        if f.joint_ranges {
            for leg in Leg::BOTH {
                let [a, k, h] = leg.joints();
                for (joint, c, range) in [
                    (Joint::Ankle, a, l.ankle_range),
                    (Joint::Knee, k, l.knee_range),
                    (Joint::Hip, h, l.hip_range),
                ] {
                    let phi = q[c];
                    if !(range[0]..=range[1]).contains(&phi) {
                        return Err(FallReason::JointRange {
                            leg,
                            joint,
                            angle_deg: phi.to_degrees(),
                        });
                    }
                }
            }
        }
        let ground = &self.state.ground;
        let hip = kin.pos(Point::Hip);
        let above = |p: Vector2<f64>| p.y - ground.height(p.x);
        if f.non_foot_contact {
            for point in NonFootPoint::ALL {
                if above(kin.pos(point.point())) <= 0.0 {
                    return Err(FallReason::NonFootContact { point });
                }
            }
        }
        if above(hip) < f.min_hip_height {
            return Err(FallReason::PelvisLow { height: above(hip) });
        }
        Ok(())
    }

    /// Discrete contact update at the start of a step, and the leg touchdown/lift-off events
    /// (including those the multirate scheme found at its substeps during the last step).
    fn update_contacts(&mut self, kin: &Kinematics) {
        let g = &self.plant.model.ground;
        for (k, p) in Point::CONTACTS.iter().enumerate() {
            self.state.contacts[k].update(
                g,
                &self.state.ground,
                self.options.friction_trigger,
                kin.pos(*p),
                kin.vel(*p),
            );
        }
        let now = self.leg_contacts();
        for leg in Leg::BOTH {
            let i = leg.index();
            if now[i] != self.state.leg_contact[i] {
                let (com, com_vel) = self.plant.skeleton.com(kin);
                self.state.record.events.push(LegContactEvent {
                    time: self.state.time,
                    leg,
                    touchdown: now[i],
                    ankle_x: [kin.pos(Point::AnkleL).x, kin.pos(Point::AnkleR).x],
                    hip_x: kin.pos(Point::Hip).x,
                    heel_x: [kin.pos(Point::HeelL).x, kin.pos(Point::HeelR).x],
                    com_x: com.x,
                    com_vx: com_vel.x,
                });
                self.place_step_down(leg, now[i], kin);
            }
        }
        self.state.leg_contact = now;
    }

    fn place_step_down(&mut self, leg: Leg, touchdown: bool, kin: &Kinematics) {
        if let Terrain::StepDown {
            height,
            at:
                StepDownAt::TouchdownAfter {
                    time,
                    leg: trigger,
                    margin,
                },
        } = self.options.terrain
        {
            if touchdown
                && leg == trigger
                && self.state.time >= time
                && self.state.ground.edge_x.is_none()
            {
                let heel = if leg == Leg::Left {
                    Point::HeelL
                } else {
                    Point::HeelR
                };
                let edge = kin.pos(heel).x + self.plant.model.body.foot_length + margin;
                self.state.ground = Ground {
                    edge_x: Some(edge),
                    drop: height,
                };
            }
        }
    }

    /// Leg contact flags (heel or ball on the ground), left then right.
    pub fn leg_contacts(&self) -> [bool; 2] {
        let c = &self.state.contacts;
        [
            c[0].in_contact || c[1].in_contact,
            c[2].in_contact || c[3].in_contact,
        ]
    }

    fn sensors(&self, ev: &Evaluation) -> Result<Sensors, FallReason> {
        let x = &self.state.x;
        let qd = dynamics::qd_of(x);
        let load = self
            .plant
            .load_signal(x, ev)
            .ok_or_else(FallReason::not_positive_definite)?;
        let contact = self.leg_contacts();
        let legs = Leg::BOTH.map(|leg| {
            let i = leg.index();
            let knee = leg.joints()[1];
            LegSensors {
                force: core::array::from_fn(|m| ev.mtu_force[i * 7 + m]),
                fibre_length: core::array::from_fn(|m| {
                    dynamics::fibre_length(x, i * 7 + m) / self.plant.model.muscles.mtu[m].l_opt
                }),
                knee: (x[knee], qd[knee]),
                contact: contact[i],
                load: load[i],
            }
        });
        Ok(Sensors {
            legs,
            trunk: ev.kin.trunk_pitch(),
        })
    }
}

/// Muscle order helper for external users: the name of flat muscle index `k` (e.g. `L_SOL`).
pub fn muscle_name(k: usize) -> String {
    let side = if k < 7 { "L" } else { "R" };
    format!("{side}_{}", Muscle::ALL[k % 7].name())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CLI JSON (`fall_reason`), the bridge's `fall` text and the stderr/table lines are
    /// contracts: every variant's JSON and text are pinned, and the JSON reads back.
    #[test]
    fn fall_reasons_serialise_and_print_as_the_contract_says() {
        let cases = [
            (
                FallReason::JointRange {
                    leg: Leg::Right,
                    joint: Joint::Knee,
                    angle_deg: 39.5,
                },
                r#"{"kind":"joint_range","leg":"right","joint":"knee","angle_deg":39.5}"#,
                "Right Knee out of range at 39.5 deg",
            ),
            (
                FallReason::PelvisLow { height: 0.59 },
                r#"{"kind":"pelvis_low","height":0.59}"#,
                "hip 0.590 m above ground",
            ),
            (
                FallReason::NonFootContact {
                    point: NonFootPoint::KneeLeft,
                },
                r#"{"kind":"non_foot_contact","point":"knee_left"}"#,
                "knee_left touched the ground",
            ),
            (
                FallReason::NonFootContact {
                    point: NonFootPoint::KneeRight,
                },
                r#"{"kind":"non_foot_contact","point":"knee_right"}"#,
                "knee_right touched the ground",
            ),
            (
                FallReason::NonFootContact {
                    point: NonFootPoint::Hip,
                },
                r#"{"kind":"non_foot_contact","point":"hip"}"#,
                "hip touched the ground",
            ),
            (
                FallReason::not_positive_definite(),
                r#"{"kind":"diverged","what":"mass matrix not positive definite"}"#,
                "diverged: mass matrix not positive definite",
            ),
            (
                FallReason::Diverged {
                    what: Divergence::NonFinite {
                        component: 7,
                        value: f64::NAN,
                    },
                },
                r#"{"kind":"diverged","what":"state component 7 became NaN"}"#,
                "diverged: state component 7 became NaN",
            ),
            (
                FallReason::Diverged {
                    what: Divergence::NonFinite {
                        component: 12,
                        value: f64::NEG_INFINITY,
                    },
                },
                r#"{"kind":"diverged","what":"state component 12 became -inf"}"#,
                "diverged: state component 12 became -inf",
            ),
        ];
        for (reason, json, text) in cases {
            assert_eq!(serde_json::to_string(&reason).unwrap(), json);
            assert_eq!(reason.to_string(), text);
            let back: FallReason = serde_json::from_str(json).unwrap();
            assert_eq!(serde_json::to_string(&back).unwrap(), json);
        }
        let bad = r#"{"kind":"diverged","what":"state component x became 1"}"#;
        assert!(serde_json::from_str::<FallReason>(bad).is_err());
        let bad = r#"{"kind":"non_foot_contact","point":"elbow"}"#;
        assert!(serde_json::from_str::<FallReason>(bad).is_err());
    }
}
