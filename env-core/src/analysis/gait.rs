//! Gait analysis of a recorded walk: [`Trajectory`] + body weight → gait events from the GRF,
//! per-stride and pooled IP/R² (estimators A and B, CoM-centred frame), collision fraction,
//! margin of stability and steadiness, speed, step length, stride time, cadence and mechanical
//! cost of transport. docs/metrics.md §1–§4 and §8; docs/model.md §8.5 (the first seconds of a walk are
//! aperiodic and are skipped).
//!
//! This is the adapter between the simulator's recorder and the slice functions of
//! [`crate::metrics`]; it adds no formula of its own. The trajectory's vertical axis `y` is the metrics'
//! `z` (docs/metrics.md §1).

use serde::{Deserialize, Serialize};

use crate::metrics::checks;
use crate::metrics::{
    average_speed, cadence, collision_angles, collision_per_stride, detect_gait_events,
    ip_r2_single_support, mean_stride_time, mechanical_cot, mos_at_heel_strikes, steadiness,
    step_lengths, CollisionAngles, CollisionWeighting, EventOptions, FootPoints, GaitEvent,
    GaitEvents, IpFit, IpMethod, IpOptions, IpSignals, LegGrf, MetricsError, MosOptions, MosSample,
    MosSignals, PhasePortion, SteadinessOptions, Stride, SupportWindow, DEFAULT_CONTACT_THRESHOLD,
    DEFAULT_DEBOUNCE_SECONDS, IP_START,
};
use crate::params::{Model, GRAVITY};
use crate::sim::Trajectory;

/// Default start of the analysis window (s): the first 5 s of a walk from the initial
/// conditions are aperiodic (docs/model.md §8.5).
pub const DEFAULT_SKIP_SECONDS: f64 = 5.0;

/// Choices of [`analyze`]. Every field that docs/metrics.md §9 lists as **UNVERIFIED** keeps the
/// documented default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnalysisOptions {
    /// Samples before this time (s) are not analysed: no stride, phase or heel strike that
    /// starts earlier counts. Default [`DEFAULT_SKIP_SECONDS`] (docs/model.md §8.5).
    pub skip_seconds: f64,
    /// Contact threshold as a fraction of body weight (docs/metrics.md §2.1 step 2); default
    /// [`DEFAULT_CONTACT_THRESHOLD`] = 0.05 (**UNVERIFIED** for simulation output).
    pub contact_threshold: f64,
    /// Contact debounce (s): shorter gaps join contacts, shorter contacts are dropped
    /// (docs/metrics.md §1); default [`DEFAULT_DEBOUNCE_SECONDS`] = 0.02.
    pub contact_debounce_s: f64,
    /// Part of each single-support phase entering the IP; default the whole phase
    /// (docs/metrics.md §2.1 step 3, **UNVERIFIED**).
    pub portion: PhasePortion,
    /// Start point of estimator A relative to the CoM (m); default [`IP_START`] (§2.3).
    pub ip_start: [f64; 2],
    /// Sample weights of the collision angles (docs/metrics.md §3.2, **UNVERIFIED**).
    pub collision_weighting: CollisionWeighting,
    /// Margin-of-stability options (docs/metrics.md §4.1).
    pub mos: MosOptions,
    /// Steadiness test (docs/metrics.md §4.2).
    pub steadiness: SteadinessOptions,
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        Self {
            skip_seconds: DEFAULT_SKIP_SECONDS,
            contact_threshold: DEFAULT_CONTACT_THRESHOLD,
            contact_debounce_s: DEFAULT_DEBOUNCE_SECONDS,
            portion: PhasePortion::default(),
            ip_start: IP_START,
            collision_weighting: CollisionWeighting::default(),
            mos: MosOptions::default(),
            steadiness: SteadinessOptions::default(),
        }
    }
}

impl AnalysisOptions {
    fn ip(&self, method: IpMethod) -> IpOptions {
        IpOptions {
            method,
            portion: self.portion,
        }
    }

    fn estimator_a(&self) -> IpOptions {
        self.ip(IpMethod::SumAbsDistance {
            start: self.ip_start,
        })
    }
}

/// Metrics of one stride, from a heel strike to the next heel strike of the same foot
/// (docs/metrics.md §2.1, §3.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StrideMetrics {
    /// The stride's heel strikes; `stride.start.foot` is the foot that starts it.
    pub stride: Stride,
    /// Stride time (s).
    pub duration_s: f64,
    /// Mean forward CoM speed over the stride (m/s).
    pub speed_mps: f64,
    /// Estimator A's IP and R², pooled over the stride's two single-support phases (each
    /// sample relative to its own CoM; docs/metrics.md §2.3–§2.4).
    pub ip: IpFit,
    /// Estimator B's (closed-form least squares) IP and R² over the same samples.
    pub ip_lsq: IpFit,
    /// Collision angles and fraction over the stride with the total GRF (docs/metrics.md §3.2).
    pub collision: CollisionAngles,
}

/// Metrics of a walk (the `metrics` part of `vpp evaluate --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaitMetrics {
    /// Start of the analysis window (s).
    pub window_start_s: f64,
    /// Last sample analysed (s).
    pub window_end_s: f64,
    /// Body weight m·g used for the contact threshold (N).
    pub body_weight_n: f64,
    /// Heel strikes (GRF touchdowns) in the window, both feet.
    pub heel_strikes: usize,
    /// Every stride inside the window, both feet, ordered by start (left and right strides
    /// overlap by one step).
    pub strides: Vec<StrideMetrics>,
    /// Estimator A's R², pooled over every single-support phase in the window (docs/metrics.md
    /// §2.3–§2.4; the group's reference estimator).
    pub r2: f64,
    /// Estimator A's IP, horizontal, relative to the CoM (m).
    pub ip_x_m: f64,
    /// Estimator A's IP, vertical, relative to the CoM (m).
    pub ip_z_m: f64,
    /// Estimator B's (least squares) pooled R².
    pub r2_lsq: f64,
    /// Estimator B's IP, horizontal, relative to the CoM (m).
    pub ip_lsq_x_m: f64,
    /// Estimator B's IP, vertical, relative to the CoM (m).
    pub ip_lsq_z_m: f64,
    /// Mean over single-support phases of estimator A's per-phase R² (the group's tool reports
    /// one value per contact, docs/metrics.md §2.1).
    pub r2_phase_mean: f64,
    /// Smallest per-phase R² of estimator A.
    pub r2_phase_min: f64,
    /// Single-support phases in the window.
    pub single_support_phases: usize,
    /// Mean collision fraction of the strides (docs/metrics.md §3.2).
    pub collision_fraction: f64,
    /// Margin of stability at each heel strike in the window (docs/metrics.md §4.1).
    pub mos: Vec<MosSample>,
    /// The judged MoS range max − min (m) (docs/metrics.md §4.2).
    pub mos_range_m: f64,
    /// The steadiness criterion passed (docs/metrics.md §4.2).
    pub steady: bool,
    /// Mean forward CoM speed from the first to the last heel strike of the window (m/s).
    pub speed_mps: f64,
    /// Mean step length, ankle to ankle at heel strike (m) (docs/metrics.md §8).
    pub step_length_m: f64,
    /// Mean stride time (s).
    pub stride_time_s: f64,
    /// Cadence (steps/min).
    pub cadence_spm: f64,
    /// Mechanical cost of transport ∫|F·v| dt / (m g d) from the first to the last heel
    /// strike (docs/metrics.md §3.2).
    pub cot_mech: f64,
}

/// The body weight m·g (N) of a model, with g of docs/model.md §1.1.
pub fn body_weight(model: &Model) -> f64 {
    model.body.total_mass() * GRAVITY
}

/// Analyses a recorded walk (docs/metrics.md §1–§4, §8). `model` gives the body weight and where
/// the ankle sits on the foot (for step lengths). Fails when the window holds no complete
/// stride, fewer heel strikes than the steadiness test needs, or when any metric fails; the
/// error names the window it failed in.
pub fn analyze(
    trajectory: &Trajectory,
    model: &Model,
    options: &AnalysisOptions,
) -> Result<GaitMetrics, MetricsError> {
    let columns = Columns::new(trajectory, model)?;
    let events = columns.events(options)?;
    let window = Window::of(&columns, &events, options)?;
    let strides = window
        .strides
        .iter()
        .enumerate()
        .map(|(k, s)| {
            stride_metrics(&columns, &events, s, options)
                .map_err(|e| e.in_window("stride", k, s.start.index, s.end.index))
        })
        .collect::<Result<Vec<_>, _>>()?;

    let ip = columns.ip();
    let a = ip_r2_single_support(&ip, &window.phases, &options.estimator_a())?;
    let b = ip_r2_single_support(&ip, &window.phases, &options.ip(IpMethod::LeastSquares))?;
    let phase_r2: Vec<f64> = a.phases.iter().map(|p| p.fit.r2.r2).collect();

    let c = &columns;
    let collisions = collision_per_stride(
        &c.fx,
        &c.fz,
        &c.com_vx,
        &c.com_vz,
        &window.strides,
        options.collision_weighting,
    )?;
    let mos = mos_at_heel_strikes(&c.mos(), &window.heel_strikes, &options.mos)?;
    let steady = steadiness(&mos, &options.steadiness)?;
    let (first, last) = window.span();
    let span = first..last + 1;
    let cot = mechanical_cot(
        &c.time[span.clone()],
        &c.fx[span.clone()],
        &c.fz[span.clone()],
        &c.com_vx[span.clone()],
        &c.com_vz[span.clone()],
        c.body_weight,
    )?;
    let steps = step_lengths(&window.heel_strikes, &c.ankle_x[0], &c.ankle_x[1])?;
    Ok(GaitMetrics {
        window_start_s: options.skip_seconds,
        window_end_s: c.time[c.time.len() - 1],
        body_weight_n: c.body_weight,
        heel_strikes: window.heel_strikes.len(),
        r2: a.pooled.r2.r2,
        ip_x_m: a.pooled.ip_x,
        ip_z_m: a.pooled.ip_z,
        r2_lsq: b.pooled.r2.r2,
        ip_lsq_x_m: b.pooled.ip_x,
        ip_lsq_z_m: b.pooled.ip_z,
        r2_phase_mean: phase_r2.iter().sum::<f64>() / phase_r2.len() as f64,
        r2_phase_min: phase_r2.iter().copied().fold(f64::INFINITY, f64::min),
        single_support_phases: window.phases.len(),
        collision_fraction: collisions.mean_collision_fraction,
        mos_range_m: steady.range,
        steady: steady.steady,
        mos,
        speed_mps: average_speed(&c.time[span.clone()], &c.com_x[span])?,
        step_length_m: steps.iter().sum::<f64>() / steps.len() as f64,
        stride_time_s: mean_stride_time(&window.strides)?,
        cadence_spm: cadence(&window.heel_strikes)?,
        cot_mech: cot,
        strides,
    })
}

/// The GRF gait events of a recorded walk (docs/metrics.md §2.1), over the whole record: what
/// [`analyze`] detects before it applies its window.
pub fn gait_events(
    trajectory: &Trajectory,
    model: &Model,
    options: &AnalysisOptions,
) -> Result<GaitEvents, MetricsError> {
    Columns::new(trajectory, model)?.events(options)
}

/// The metrics of one stride of `events` (detected on `columns`).
fn stride_metrics(
    columns: &Columns,
    events: &GaitEvents,
    stride: &Stride,
    options: &AnalysisOptions,
) -> Result<StrideMetrics, MetricsError> {
    let (start, end) = (stride.start.index, stride.end.index);
    let phases: Vec<SupportWindow> = events
        .single_support
        .iter()
        .filter(|w| w.start >= start && w.end <= end)
        .copied()
        .collect();
    let ip = columns.ip();
    let a = ip_r2_single_support(&ip, &phases, &options.estimator_a())?;
    let b = ip_r2_single_support(&ip, &phases, &options.ip(IpMethod::LeastSquares))?;
    let c = columns;
    let r = start..end;
    let collision = collision_angles(
        &c.fx[r.clone()],
        &c.fz[r.clone()],
        &c.com_vx[r.clone()],
        &c.com_vz[r],
        options.collision_weighting,
    )?;
    Ok(StrideMetrics {
        stride: *stride,
        duration_s: stride.duration(),
        speed_mps: average_speed(&c.time[start..=end], &c.com_x[start..=end])?,
        ip: a.pooled,
        ip_lsq: b.pooled,
        collision,
    })
}

/// The strides, single-support phases and heel strikes inside the analysis window.
struct Window {
    strides: Vec<Stride>,
    phases: Vec<SupportWindow>,
    heel_strikes: Vec<GaitEvent>,
}

impl Window {
    fn of(
        columns: &Columns,
        events: &GaitEvents,
        options: &AnalysisOptions,
    ) -> Result<Self, MetricsError> {
        let skip = checks::non_negative("skip_seconds", options.skip_seconds)?;
        let strides: Vec<Stride> = events
            .strides
            .iter()
            .filter(|s| s.start.time >= skip)
            .copied()
            .collect();
        if strides.is_empty() {
            return Err(MetricsError::TooFewEvents {
                what: "strides after skip_seconds",
                found: 0,
                needed: 1,
            });
        }
        let first = strides[0].start.index;
        let last = strides.iter().map(|s| s.end.index).max().unwrap_or(first);
        let phases = events
            .single_support
            .iter()
            .filter(|w| w.start >= first && w.end <= last)
            .copied()
            .collect();
        let heel_strikes = events
            .heel_strikes()
            .iter()
            .filter(|e| e.index >= first && e.index <= last)
            .copied()
            .collect();
        debug_assert!(last < columns.time.len());
        Ok(Self {
            strides,
            phases,
            heel_strikes,
        })
    }

    /// Sample indices of the first and last heel strike of the window.
    fn span(&self) -> (usize, usize) {
        let first = self.heel_strikes.first().map_or(0, |e| e.index);
        let last = self.heel_strikes.last().map_or(first, |e| e.index);
        (first, last)
    }
}

/// The trajectory's channels as the metrics' columns (y → z), owned.
pub(crate) struct Columns {
    pub(crate) time: Vec<f64>,
    com_x: Vec<f64>,
    com_z: Vec<f64>,
    com_vx: Vec<f64>,
    com_vz: Vec<f64>,
    /// Per foot (left, right): GRF x, GRF z, CoP x, CoP z.
    legs: [[Vec<f64>; 4]; 2],
    /// Total GRF.
    fx: Vec<f64>,
    fz: Vec<f64>,
    /// Per foot: heel x, ball x, ankle x.
    heel_x: [Vec<f64>; 2],
    toe_x: [Vec<f64>; 2],
    ankle_x: [Vec<f64>; 2],
    body_weight: f64,
}

impl Columns {
    pub(crate) fn new(t: &Trajectory, model: &Model) -> Result<Self, MetricsError> {
        if t.is_empty() {
            return Err(MetricsError::Empty { name: "trajectory" });
        }
        let col = |f: &dyn Fn(usize) -> f64| -> Vec<f64> { (0..t.len()).map(f).collect() };
        let foot = &model.body;
        // The ankle lies on the heel–ball line, `ankle_to_ball` behind the ball (docs/model.md §1).
        let ankle_share = foot.ankle_to_ball / foot.foot_length;
        let leg = |i: usize| -> [Vec<f64>; 4] {
            [
                col(&|k| t.grf[k][2 * i]),
                col(&|k| t.grf[k][2 * i + 1]),
                col(&|k| t.cop[k][2 * i]),
                col(&|k| t.cop[k][2 * i + 1]),
            ]
        };
        // contact_pos: heel L, ball L, heel R, ball R, each (x, y).
        let heel = |i: usize| col(&|k| t.contact_pos[k][4 * i]);
        let ball = |i: usize| col(&|k| t.contact_pos[k][4 * i + 2]);
        let ankle = |i: usize| {
            col(&|k| {
                let (h, b) = (t.contact_pos[k][4 * i], t.contact_pos[k][4 * i + 2]);
                b + ankle_share * (h - b)
            })
        };
        Ok(Self {
            time: t.time.clone(),
            com_x: col(&|k| t.com[k][0]),
            com_z: col(&|k| t.com[k][1]),
            com_vx: col(&|k| t.com_vel[k][0]),
            com_vz: col(&|k| t.com_vel[k][1]),
            legs: [leg(0), leg(1)],
            fx: col(&|k| t.grf[k][0] + t.grf[k][2]),
            fz: col(&|k| t.grf[k][1] + t.grf[k][3]),
            heel_x: [heel(0), heel(1)],
            toe_x: [ball(0), ball(1)],
            ankle_x: [ankle(0), ankle(1)],
            body_weight: body_weight(model),
        })
    }

    pub(crate) fn events(&self, options: &AnalysisOptions) -> Result<GaitEvents, MetricsError> {
        let events = EventOptions {
            body_weight: self.body_weight,
            threshold_fraction: options.contact_threshold,
            debounce_s: options.contact_debounce_s,
        };
        detect_gait_events(&self.time, &self.legs[0][1], &self.legs[1][1], &events)
    }

    fn ip(&self) -> IpSignals<'_> {
        IpSignals {
            com_x: &self.com_x,
            com_z: &self.com_z,
            left: LegGrf::from_columns(&self.legs[0]),
            right: LegGrf::from_columns(&self.legs[1]),
        }
    }

    fn mos(&self) -> MosSignals<'_> {
        let foot = |i: usize| FootPoints {
            heel_x: &self.heel_x[i],
            toe_x: &self.toe_x[i],
        };
        MosSignals {
            com_x: &self.com_x,
            com_vx: &self.com_vx,
            left: foot(0),
            right: foot(1),
        }
    }
}

/// A completed stride and its metrics, or why they failed.
pub(crate) type StrideResult = (Stride, Result<StrideMetrics, MetricsError>);

/// The metrics of the strides of a (growing) record that end after sample `after` and start
/// after `options.skip_seconds`, in order: what [`super::observer`] reports as a walk goes on.
/// Until the record is `complete`, a stride whose closing touchdown lies within the contact
/// debounce of the last sample is held back: that touchdown may still turn out to be a blip
/// the debounce drops, or a liftoff in it may still be joined (docs/metrics.md §1).
pub(crate) fn strides_ending_after(
    columns: &Columns,
    after: Option<usize>,
    complete: bool,
    options: &AnalysisOptions,
) -> Result<Vec<StrideResult>, MetricsError> {
    let events = columns.events(options)?;
    let last = columns.time.last().copied().unwrap_or(f64::NEG_INFINITY);
    let settled = |s: &Stride| complete || s.end.time < last - options.contact_debounce_s;
    let mut fresh: Vec<Stride> = events
        .strides
        .iter()
        .filter(|s| s.start.time >= options.skip_seconds && after.is_none_or(|a| s.end.index > a))
        .filter(|s| settled(s))
        .copied()
        .collect();
    fresh.sort_by_key(|s| s.end.index);
    Ok(fresh
        .iter()
        .map(|s| (*s, stride_metrics(columns, &events, s, options)))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{SimOptions, Walker};

    /// A swing foot that scuffs the ground at the very end of a growing record: its touchdown
    /// closes a stride if taken as it stands, but it may be a blip that the debounce drops once
    /// it is over, so the observer holds that stride back until the record is complete or the
    /// touchdown is older than the debounce.
    #[test]
    fn a_stride_closing_at_a_blip_in_progress_is_held_back_until_the_record_settles() {
        let model = Model::default();
        let mut walker = Walker::new(model.clone(), SimOptions::default()).unwrap();
        walker.advance(6.0);
        // Walk on to the middle of a right swing (100 unloaded samples).
        let swinging = |w: &Walker| {
            w.trajectory()
                .grf
                .iter()
                .rev()
                .take(100)
                .all(|g| g[3] == 0.0)
        };
        while !swinging(&walker) {
            walker.advance(0.01);
        }
        let mut trajectory = walker.trajectory().clone();
        let last = trajectory.len() - 1;
        trajectory.grf[last][3] = 500.0;
        trajectory.cop[last][2] = trajectory.contact_pos[last][4];
        trajectory.cop[last][3] = 0.0;
        let options = AnalysisOptions {
            skip_seconds: 3.0,
            ..Default::default()
        };
        let columns = Columns::new(&trajectory, &model).unwrap();
        let ends = |complete| -> Vec<usize> {
            strides_ending_after(&columns, None, complete, &options)
                .unwrap()
                .iter()
                .map(|(s, _)| s.end.index)
                .collect()
        };
        assert_eq!(ends(true).last(), Some(&last), "{:?}", ends(true));
        assert!(!ends(false).contains(&last), "{:?}", ends(false));
        // Strides that closed earlier are reported either way.
        assert_eq!(ends(false), ends(true)[..ends(true).len() - 1]);
    }
}
