//! Margin of stability (Hof et al. 2005) and the steadiness criterion: CoM position and
//! velocity, foot points and heel strikes → extrapolated CoM and anterior-posterior margin at
//! each heel strike → whether the margin has settled. docs/metrics.md §4.

use serde::{Deserialize, Serialize};

use super::events::{Foot, GaitEvent};
use super::{checks, MetricsError};

/// Which point of the newly landed foot bounds the base of support at heel strike
/// (docs/metrics.md §4.1).
///
/// **UNVERIFIED**: the paper's choice. The default is the heel, the contact point of the landing
/// foot in a heel/ball model; at that instant the landing foot's CoP is also at its heel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum BosPoint {
    /// The heel contact point (default).
    #[default]
    Heel,
    /// The toe (ball) contact point.
    Toe,
}

/// Options of the margin of stability (docs/metrics.md §4.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MosOptions {
    /// Pendulum length l (m) of ω₀ = √(g/l). Default 1.0 m, the Geyer–Herr leg (thigh 0.5 m +
    /// shank 0.5 m, hip to ground with the leg extended). **UNVERIFIED**: the paper's l; Hof's
    /// practical alternative is 1.2 × trochanteric height.
    pub leg_length: f64,
    /// Gravitational acceleration g (m/s²). Default 9.81 (**UNVERIFIED**: the paper's value).
    pub gravity: f64,
    /// The foot point bounding the base of support; default [`BosPoint::Heel`] (**UNVERIFIED**).
    pub bos_point: BosPoint,
}

impl Default for MosOptions {
    fn default() -> Self {
        Self {
            leg_length: 1.0,
            gravity: 9.81,
            bos_point: BosPoint::Heel,
        }
    }
}

impl MosOptions {
    /// ω₀ = √(g/l) (1/s); 3.13209 for the defaults (docs/metrics.md §4.1).
    pub fn omega0(&self) -> f64 {
        (self.gravity / self.leg_length).sqrt()
    }
}

/// Extrapolated centre of mass XcoM = x + v/ω₀ (m) (Hof et al. 2005; docs/metrics.md §4.1).
pub fn extrapolated_com(x: f64, v: f64, omega0: f64) -> f64 {
    x + v / omega0
}

/// Anterior-posterior margin of stability b = x_BoS − XcoM (m); positive when the XcoM is behind
/// the base-of-support boundary (docs/metrics.md §4.1).
///
/// ```
/// use env_core::metrics::{margin_of_stability, MosOptions};
/// // The worked example of docs/metrics.md §4.1: l = 1 m, x = 0.10 m, v = 1.30 m/s, heel at 0.62 m.
/// let b = margin_of_stability(0.10, 1.30, 0.62, MosOptions::default().omega0());
/// assert!((b - 0.10494).abs() < 1e-5);
/// ```
pub fn margin_of_stability(x: f64, v: f64, bos_x: f64, omega0: f64) -> f64 {
    bos_x - extrapolated_com(x, v, omega0)
}

/// Horizontal positions of one foot's contact points (m), sampled with the CoM
/// (docs/metrics.md §4.1: candidates for the base-of-support boundary).
#[derive(Debug, Clone, Copy)]
pub struct FootPoints<'a> {
    /// Heel contact point.
    pub heel_x: &'a [f64],
    /// Toe (ball) contact point.
    pub toe_x: &'a [f64],
}

impl<'a> FootPoints<'a> {
    fn point(&self, which: BosPoint) -> &'a [f64] {
        match which {
            BosPoint::Heel => self.heel_x,
            BosPoint::Toe => self.toe_x,
        }
    }
}

/// Signals for the margin of stability at heel strikes (docs/metrics.md §4.1).
#[derive(Debug, Clone, Copy)]
pub struct MosSignals<'a> {
    /// Horizontal CoM position (m).
    pub com_x: &'a [f64],
    /// Horizontal CoM velocity (m/s).
    pub com_vx: &'a [f64],
    /// Left foot's points.
    pub left: FootPoints<'a>,
    /// Right foot's points.
    pub right: FootPoints<'a>,
}

/// The margin of stability at one heel strike (docs/metrics.md §4.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MosSample {
    /// The heel strike (its foot is the newly landed one).
    pub heel_strike: GaitEvent,
    /// Extrapolated CoM (m).
    pub xcom: f64,
    /// Margin of stability b (m).
    pub mos: f64,
}

/// The anterior-posterior margin of stability at each heel strike, bounded by the chosen point of
/// the newly landed foot (docs/metrics.md §4.1).
pub fn mos_at_heel_strikes(
    signals: &MosSignals<'_>,
    heel_strikes: &[GaitEvent],
    options: &MosOptions,
) -> Result<Vec<MosSample>, MetricsError> {
    let MosSignals {
        com_x,
        com_vx,
        left,
        right,
    } = *signals;
    let n = checks::series(
        1,
        &[
            ("com_x", com_x),
            ("com_vx", com_vx),
            ("left.heel_x", left.heel_x),
            ("left.toe_x", left.toe_x),
            ("right.heel_x", right.heel_x),
            ("right.toe_x", right.toe_x),
        ],
    )?;
    checks::positive("leg_length", options.leg_length)?;
    checks::positive("gravity", options.gravity)?;
    let omega0 = options.omega0();
    heel_strikes
        .iter()
        .map(|&hs| {
            let k = checks::range("heel strike", hs.index, hs.index + 1, n)?.start;
            let foot = hs.foot.pick(left, right);
            let bos_x = foot.point(options.bos_point)[k];
            Ok(MosSample {
                heel_strike: hs,
                xcom: extrapolated_com(com_x[k], com_vx[k], omega0),
                mos: margin_of_stability(com_x[k], com_vx[k], bos_x, omega0),
            })
        })
        .collect()
}

/// Default number of consecutive heel strikes of the steadiness test: 6 **\[paper\]** (docs/metrics.md §4.2).
pub const STEADY_HEEL_STRIKES: usize = 6;
/// Default largest MoS range of a steady gait: 0.75 cm **\[paper\]** (docs/metrics.md §4.2).
pub const STEADY_MAX_RANGE: f64 = 0.0075;

/// Whether heel strikes of both feet form one sequence (docs/metrics.md §4.2).
/// **UNVERIFIED**; default [`Pooling::Pooled`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Pooling {
    /// Left and right heel strikes in one time-ordered sequence (default).
    #[default]
    Pooled,
    /// Each foot on its own; the gait's range is the larger of the two feet's.
    PerFoot,
}

/// Which run of consecutive heel strikes is judged (docs/metrics.md §4.2).
/// **UNVERIFIED**; default [`WindowChoice::Last`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum WindowChoice {
    /// The last `heel_strikes` of the sequence (default).
    #[default]
    Last,
    /// The most uniform run anywhere in the sequence.
    AnyConsecutive,
}

/// Options of the steadiness test (docs/metrics.md §4.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SteadinessOptions {
    /// Consecutive heel strikes judged together; default [`STEADY_HEEL_STRIKES`] = 6.
    /// **UNVERIFIED** (attributed to Song & Geyer 2015 and the paper).
    pub heel_strikes: usize,
    /// Largest max − min of the MoS over them for a steady gait (m); default
    /// [`STEADY_MAX_RANGE`] = 0.0075. **UNVERIFIED**, as `heel_strikes`.
    pub max_range: f64,
    /// Pooled or per-foot sequences (**UNVERIFIED**).
    pub pooling: Pooling,
    /// Last run or any run (**UNVERIFIED**).
    pub window: WindowChoice,
}

impl Default for SteadinessOptions {
    fn default() -> Self {
        Self {
            heel_strikes: STEADY_HEEL_STRIKES,
            max_range: STEADY_MAX_RANGE,
            pooling: Pooling::Pooled,
            window: WindowChoice::Last,
        }
    }
}

/// The outcome of the steadiness test (docs/metrics.md §4.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Steadiness {
    /// `range < max_range`.
    pub steady: bool,
    /// The judged MoS range max − min (m) (stage 2 of the staged cost adds it, docs/metrics.md
    /// §5.2).
    pub range: f64,
}

/// Judges whether the margin of stability has settled: max − min of the MoS over
/// `heel_strikes` consecutive heel strikes below `max_range` (docs/metrics.md §4.2).
///
/// ```
/// use env_core::metrics::steadiness_of_values;
/// // The example of docs/metrics.md §4.2: range 0.0038 m passes.
/// let mos = [0.0621, 0.0648, 0.0633, 0.0659, 0.0640, 0.0655];
/// let s = steadiness_of_values(&mos, &Default::default())?;
/// assert!(s.steady && (s.range - 0.0038).abs() < 1e-12);
/// # Ok::<(), env_core::metrics::MetricsError>(())
/// ```
pub fn steadiness_of_values(
    mos: &[f64],
    options: &SteadinessOptions,
) -> Result<Steadiness, MetricsError> {
    checks::positive("max_range", options.max_range)?;
    let range = judged_range(mos, options)?;
    Ok(Steadiness {
        steady: range < options.max_range,
        range,
    })
}

/// [`steadiness_of_values`] for heel-strike samples in time order, pooled or per foot as
/// `options.pooling` says (docs/metrics.md §4.2).
pub fn steadiness(
    samples: &[MosSample],
    options: &SteadinessOptions,
) -> Result<Steadiness, MetricsError> {
    let values_of = |foot: Option<Foot>| -> Vec<f64> {
        samples
            .iter()
            .filter(|s| foot.is_none_or(|f| s.heel_strike.foot == f))
            .map(|s| s.mos)
            .collect()
    };
    match options.pooling {
        Pooling::Pooled => steadiness_of_values(&values_of(None), options),
        Pooling::PerFoot => {
            let left = steadiness_of_values(&values_of(Some(Foot::Left)), options)?;
            let right = steadiness_of_values(&values_of(Some(Foot::Right)), options)?;
            Ok(if left.range >= right.range {
                left
            } else {
                right
            })
        }
    }
}

/// The MoS range of the judged run: of the last run, or the smallest of all runs.
fn judged_range(mos: &[f64], options: &SteadinessOptions) -> Result<f64, MetricsError> {
    let needed = options.heel_strikes;
    if needed < 2 {
        return Err(MetricsError::InvalidParameter {
            name: "heel_strikes",
            value: needed as f64,
            reason: "must be at least 2",
        });
    }
    if mos.len() < needed {
        return Err(MetricsError::TooFewEvents {
            what: "heel strikes",
            found: mos.len(),
            needed,
        });
    }
    checks::series(1, &[("mos", mos)])?;
    let range = |run: &[f64]| {
        let max = run.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let min = run.iter().copied().fold(f64::INFINITY, f64::min);
        max - min
    };
    Ok(match options.window {
        WindowChoice::Last => range(&mos[mos.len() - needed..]),
        WindowChoice::AnyConsecutive => {
            mos.windows(needed).map(range).fold(f64::INFINITY, f64::min)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strikes(feet: &[Foot], mos: &[f64]) -> Vec<MosSample> {
        feet.iter()
            .zip(mos)
            .enumerate()
            .map(|(k, (&foot, &mos))| MosSample {
                heel_strike: GaitEvent {
                    foot,
                    index: k,
                    time: 0.55 * k as f64,
                },
                xcom: 0.0,
                mos,
            })
            .collect()
    }

    #[test]
    fn extrapolated_com_matches_the_worked_example() {
        let omega0 = MosOptions::default().omega0();
        assert!((omega0 - 3.13209).abs() < 1e-5);
        let short = MosOptions {
            leg_length: 0.9,
            ..Default::default()
        };
        assert!((short.omega0() - 3.30151).abs() < 1e-5);
        assert!((extrapolated_com(0.10, 1.30, omega0) - 0.51506).abs() < 1e-5);
    }

    #[test]
    fn margin_is_taken_at_the_landing_foots_chosen_point() {
        let (com_x, com_vx) = ([0.0, 0.10, 0.3], [1.3; 3]);
        let (l_heel, l_toe) = ([0.0, 0.62, 0.62], [0.0, 0.80, 0.80]);
        let (r_heel, r_toe) = ([9.0; 3], [9.0; 3]);
        let signals = MosSignals {
            com_x: &com_x,
            com_vx: &com_vx,
            left: FootPoints {
                heel_x: &l_heel,
                toe_x: &l_toe,
            },
            right: FootPoints {
                heel_x: &r_heel,
                toe_x: &r_toe,
            },
        };
        let hs = [GaitEvent {
            foot: Foot::Left,
            index: 1,
            time: 0.1,
        }];
        let heel = mos_at_heel_strikes(&signals, &hs, &MosOptions::default()).unwrap();
        assert!((heel[0].mos - 0.10494).abs() < 1e-5 && (heel[0].xcom - 0.51506).abs() < 1e-5);
        let toe = MosOptions {
            bos_point: BosPoint::Toe,
            ..Default::default()
        };
        let toe = mos_at_heel_strikes(&signals, &hs, &toe).unwrap();
        assert!((toe[0].mos - (0.80 - 0.51506)).abs() < 1e-5);
        let late = [GaitEvent { index: 3, ..hs[0] }];
        let err = mos_at_heel_strikes(&signals, &late, &MosOptions::default()).unwrap_err();
        assert!(
            matches!(
                err,
                MetricsError::OutOfRange {
                    start: 3,
                    len: 3,
                    ..
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn a_range_of_0_8_cm_is_not_steady() {
        let mos = [0.060, 0.064, 0.062, 0.068, 0.061, 0.065];
        let s = steadiness_of_values(&mos, &Default::default()).unwrap();
        assert!(!s.steady && (s.range - 0.008).abs() < 1e-12, "{s:?}");
    }

    #[test]
    fn an_early_steady_run_passes_only_when_any_run_counts() {
        let mos = [0.060, 0.061, 0.060, 0.062, 0.061, 0.060, 0.090];
        let last = steadiness_of_values(&mos, &Default::default()).unwrap();
        let any = SteadinessOptions {
            window: WindowChoice::AnyConsecutive,
            ..Default::default()
        };
        let any = steadiness_of_values(&mos, &any).unwrap();
        assert!(!last.steady && any.steady && (any.range - 0.002).abs() < 1e-12);
    }

    #[test]
    fn a_left_right_offset_is_unsteady_pooled_but_steady_per_foot() {
        let feet: Vec<Foot> = (0..12)
            .map(|k| if k % 2 == 0 { Foot::Left } else { Foot::Right })
            .collect();
        let mos: Vec<f64> = (0..12)
            .map(|k| if k % 2 == 0 { 0.06 } else { 0.07 })
            .collect();
        let samples = strikes(&feet, &mos);
        let pooled = steadiness(&samples, &Default::default()).unwrap();
        let per_foot = SteadinessOptions {
            pooling: Pooling::PerFoot,
            ..Default::default()
        };
        let per_foot = steadiness(&samples, &per_foot).unwrap();
        assert!(!pooled.steady && per_foot.steady && per_foot.range < 1e-12);
    }

    #[test]
    fn fewer_heel_strikes_than_the_window_is_an_error() {
        let err = steadiness_of_values(&[0.06; 5], &Default::default()).unwrap_err();
        assert_eq!(
            err,
            MetricsError::TooFewEvents {
                what: "heel strikes",
                found: 5,
                needed: 6
            }
        );
        let one = SteadinessOptions {
            heel_strikes: 1,
            ..Default::default()
        };
        assert!(matches!(
            steadiness_of_values(&[0.06; 5], &one),
            Err(MetricsError::InvalidParameter {
                name: "heel_strikes",
                ..
            })
        ));
    }
}
