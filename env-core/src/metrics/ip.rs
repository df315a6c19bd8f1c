//! Intersection point (IP, the "virtual pivot point") and its R²: centre of pressure relative to
//! the CoM and ground reaction force of single-support samples → the point the force lines pass
//! closest to, and how much of the variation of the force direction "all forces point at that
//! point" explains. docs/metrics.md §2.2–§2.6 (estimators A and B, the S1/S2 tool's angle R²).
//!
//! Frame (docs/metrics.md §1): CoM-centred and gravity-aligned; x forward, z up. Every position in
//! and out of this module is relative to the instantaneous CoM.

use serde::{Deserialize, Serialize};

use super::events::SupportWindow;
use super::lad::{self, Line};
use super::{checks, MetricsError};

/// Start point of estimator A: 0.2 m above the CoM, as in the S1/S2 tool (docs/metrics.md §2.3).
pub const IP_START: [f64; 2] = [0.0, 0.2];

/// Largest condition number of Σ_k (I − u_k u_kᵀ) accepted before the force lines count as
/// parallel and the IP as undefined (docs/metrics.md §2.3; checked before either estimator runs).
/// Near-parallel forces with a 0.01 rad wobble (fixtures S3, S3b) give about 2e4-4e4.
pub const MAX_CONDITION: f64 = 1e12;

/// Mean squared spread of the force angles (rad²) at or below which R² counts as 0/0
/// (docs/metrics.md §2.6): angles that vary by less than 1e-12 rad are constant to rounding.
const ZERO_ANGLE_VARIANCE: f64 = 1e-24;

/// How the IP is estimated (docs/metrics.md §2.3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum IpMethod {
    /// Estimator A, the reference: minimise S₁(P) = Σ_k δ_k(P), the sum of *unsquared*
    /// perpendicular distances, as the Vielemeyer/Müller group's tool does. Its tool uses scipy's
    /// BFGS from `start`; here the convex, piecewise-linear S₁ is minimised exactly by a
    /// deterministic vertex walk, so the result is the global minimum, which BFGS reaches when
    /// the lines intersect (fixtures S1, S2, S3, S4) and may miss when they are nearly parallel
    /// (S3b, docs/metrics.md §2.6). `start` (default [`IP_START`]) only breaks ties between
    /// equally good points.
    SumAbsDistance {
        /// Start point of the search, relative to the CoM (m).
        start: [f64; 2],
    },
    /// Estimator B: closed-form least squares of the perpendicular distances,
    /// (Σ_k M_k) P = Σ_k M_k b_k with M_k = I − u_k u_kᵀ, unweighted.
    LeastSquares,
}

impl Default for IpMethod {
    /// Estimator A from [`IP_START`].
    fn default() -> Self {
        IpMethod::SumAbsDistance { start: IP_START }
    }
}

/// The angle-based R² of docs/metrics.md §2.4 and its two sums.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AngleR2 {
    /// R² = 1 − SS_res / SS_tot; at most 1, no lower bound.
    pub r2: f64,
    /// SS_res = Σ_k (θ_exp,k − θ_mod,k)² (rad²).
    pub ss_res: f64,
    /// SS_tot = Σ_k (θ_exp,k − mean θ_exp)² (rad²).
    pub ss_tot: f64,
}

/// An IP estimate and its R² (docs/metrics.md §2.3–§2.4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IpFit {
    /// Horizontal IP position relative to the CoM (m), positive forward.
    pub ip_x: f64,
    /// Vertical IP position relative to the CoM (m), positive up.
    pub ip_z: f64,
    /// R² of the force directions against the CoP→IP directions, with its sums.
    pub r2: AngleR2,
    /// The estimator's objective at the IP: S₁ = Σ δ_k (m) for estimator A, S₂ = Σ δ_k² (m²)
    /// for estimator B.
    pub objective: f64,
    /// Number of force samples used.
    pub samples: usize,
}

/// Orientation of the line along (x, z) in [0, π]: atan2(z, x), plus π when negative
/// (docs/metrics.md §2.4). A line and its reverse get the same value, so a CoP→IP direction that
/// points down (IP below the CoP) is compared with the upward force along the same line.
pub fn line_orientation(x: f64, z: f64) -> f64 {
    let a = z.atan2(x);
    if a < 0.0 {
        a + std::f64::consts::PI
    } else {
        a
    }
}

/// Estimates the IP of the force lines and its R² (docs/metrics.md §2.2–§2.4).
///
/// `cop_x`, `cop_z` (m) are the centre of pressure relative to the CoM (the base points b_k),
/// `force_x`, `force_z` the GRF (any unit: only directions matter). At least two samples, all
/// finite, no zero force, and lines that are not all parallel ([`MetricsError::ParallelForces`],
/// docs/metrics.md §2.6). Non-finite samples are rejected rather than skipped as the S1 tool's NaN
/// sums do: in simulation output they mean divergence.
///
/// ```
/// use env_core::metrics::{ip_r2, IpMethod};
/// // Three forces from CoPs on the ground, all aimed at (0.0, 0.3) m above the CoM.
/// let (cop_x, cop_z) = ([-0.1, 0.0, 0.1], [-0.9, -0.9, -0.9]);
/// let (fx, fz) = ([0.1, 0.0, -0.1], [1.2, 1.2, 1.2]);
/// let fit = ip_r2(&cop_x, &cop_z, &fx, &fz, IpMethod::default())?;
/// assert!((fit.ip_x - 0.0).abs() < 1e-12 && (fit.ip_z - 0.3).abs() < 1e-12);
/// assert!((fit.r2.r2 - 1.0).abs() < 1e-12);
/// # Ok::<(), env_core::metrics::MetricsError>(())
/// ```
pub fn ip_r2(
    cop_x: &[f64],
    cop_z: &[f64],
    force_x: &[f64],
    force_z: &[f64],
    method: IpMethod,
) -> Result<IpFit, MetricsError> {
    fit(&samples(cop_x, cop_z, force_x, force_z)?, method)
}

/// The R² of docs/metrics.md §2.4 for a given IP (`ip_x`, `ip_z` relative to the CoM (m)) and force
/// samples (as in [`ip_r2`]). Fails with [`MetricsError::ZeroAngleVariance`] when the force
/// angles do not vary (parallel forces: R² = 1 − x/0).
pub fn r2_at(
    ip_x: f64,
    ip_z: f64,
    cop_x: &[f64],
    cop_z: &[f64],
    force_x: &[f64],
    force_z: &[f64],
) -> Result<AngleR2, MetricsError> {
    checks::series(1, &[("ip", [ip_x, ip_z].as_slice())])?;
    angle_r2(&samples(cop_x, cop_z, force_x, force_z)?, [ip_x, ip_z])
}

/// The ground reaction force of one leg, sampled with the CoM (docs/metrics.md §2.2).
#[derive(Debug, Clone, Copy)]
pub struct LegGrf<'a> {
    /// Horizontal GRF (N).
    pub fx: &'a [f64],
    /// Vertical GRF (N).
    pub fz: &'a [f64],
    /// Horizontal CoP position in world coordinates (m).
    pub cop_x: &'a [f64],
    /// Vertical CoP position in world coordinates (m) (ground height on level ground,
    /// docs/metrics.md §2.1 step 5).
    pub cop_z: &'a [f64],
}

impl<'a> LegGrf<'a> {
    /// A leg's signals from four columns in the field order: `[fx, fz, cop_x, cop_z]`.
    pub fn from_columns(columns: &'a [Vec<f64>; 4]) -> Self {
        Self {
            fx: &columns[0],
            fz: &columns[1],
            cop_x: &columns[2],
            cop_z: &columns[3],
        }
    }
}

/// World-frame signals for the IP of single-support phases (docs/metrics.md §2.1–§2.2).
#[derive(Debug, Clone, Copy)]
pub struct IpSignals<'a> {
    /// Horizontal CoM position (m).
    pub com_x: &'a [f64],
    /// Vertical CoM position (m).
    pub com_z: &'a [f64],
    /// Left leg's GRF and CoP.
    pub left: LegGrf<'a>,
    /// Right leg's GRF and CoP.
    pub right: LegGrf<'a>,
}

impl IpSignals<'_> {
    /// The stance leg's samples of the `portion` of a window, CoP relative to the CoM.
    fn phase_samples(
        &self,
        window: &SupportWindow,
        portion: PhasePortion,
        n: usize,
    ) -> Result<Vec<Sample>, MetricsError> {
        checks::range("single-support window", window.start, window.end, n)?;
        let leg = window.foot.pick(self.left, self.right);
        let r = portion.apply(window.start, window.end);
        let rel_x: Vec<f64> = r.clone().map(|k| leg.cop_x[k] - self.com_x[k]).collect();
        let rel_z: Vec<f64> = r.clone().map(|k| leg.cop_z[k] - self.com_z[k]).collect();
        samples(&rel_x, &rel_z, &leg.fx[r.clone()], &leg.fz[r])
    }
}

/// The part of each single-support phase that enters the IP (docs/metrics.md §2.1 step 3).
///
/// **UNVERIFIED**: whether the paper trims its window (e.g. 10–90 %). The default is the whole
/// phase, as in the S1/S2 tool.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhasePortion {
    /// Start as a fraction of the phase's samples, in [0, 1); default 0.
    pub start_fraction: f64,
    /// End as a fraction of the phase's samples, in (start_fraction, 1]; default 1.
    pub end_fraction: f64,
}

impl Default for PhasePortion {
    fn default() -> Self {
        Self {
            start_fraction: 0.0,
            end_fraction: 1.0,
        }
    }
}

impl PhasePortion {
    /// The samples `start + round(len·start_fraction) .. start + round(len·end_fraction)` of a
    /// window `start..end` with `len = end − start`.
    fn apply(&self, start: usize, end: usize) -> std::ops::Range<usize> {
        let len = (end - start) as f64;
        let at = |fraction: f64| start + (len * fraction).round() as usize;
        at(self.start_fraction)..at(self.end_fraction)
    }

    fn check(&self) -> Result<(), MetricsError> {
        let invalid = |name, value, reason| MetricsError::InvalidParameter {
            name,
            value,
            reason,
        };
        if !(0.0..1.0).contains(&self.start_fraction) {
            return Err(invalid(
                "start_fraction",
                self.start_fraction,
                "must lie in [0, 1)",
            ));
        }
        if !(self.end_fraction > self.start_fraction && self.end_fraction <= 1.0) {
            return Err(invalid(
                "end_fraction",
                self.end_fraction,
                "must lie in (start_fraction, 1]",
            ));
        }
        Ok(())
    }
}

/// Options of the per-phase IP (docs/metrics.md §2.1, §2.3).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct IpOptions {
    /// The estimator; default A from [`IP_START`].
    pub method: IpMethod,
    /// The part of each phase used; default the whole phase (**UNVERIFIED**, see
    /// [`PhasePortion`]).
    pub portion: PhasePortion,
}

/// The IP of one single-support phase (docs/metrics.md §2.1 step 3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseFit {
    /// The phase (its stance foot and full window).
    pub window: SupportWindow,
    /// The fit over the phase's portion.
    pub fit: IpFit,
}

/// IP fits per single-support phase and pooled over all of them (docs/metrics.md §2.1, §2.3).
///
/// **UNVERIFIED**: which one the paper's per-gait R² is ("the single support phase of one
/// stride", paper §2). Both are given; the group's tool reports one value per contact.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IpPhases {
    /// One fit per phase, in the order given.
    pub phases: Vec<PhaseFit>,
    /// One fit of the samples of all phases together, each in its own CoM frame.
    pub pooled: IpFit,
}

/// IP and R² of each single-support phase, using only the stance leg's force, and pooled over
/// all phases (docs/metrics.md §2.1–§2.4). Only the stance leg's samples inside the windows must be
/// finite; errors inside a phase give sample indices relative to the phase's portion. `windows` are usually
/// [`GaitEvents::single_support`](super::GaitEvents::single_support) of the steady strides.
pub fn ip_r2_single_support(
    signals: &IpSignals<'_>,
    windows: &[SupportWindow],
    options: &IpOptions,
) -> Result<IpPhases, MetricsError> {
    let IpSignals {
        com_x,
        com_z,
        left,
        right,
    } = *signals;
    // Only the stance leg's samples in the windows are used, and checked by `samples`: a swing
    // foot's CoP may be NaN.
    let n = checks::lengths(
        1,
        &[
            ("com_x", com_x),
            ("com_z", com_z),
            ("left.fx", left.fx),
            ("left.fz", left.fz),
            ("left.cop_x", left.cop_x),
            ("left.cop_z", left.cop_z),
            ("right.fx", right.fx),
            ("right.fz", right.fz),
            ("right.cop_x", right.cop_x),
            ("right.cop_z", right.cop_z),
        ],
    )?;
    options.portion.check()?;
    if windows.is_empty() {
        return Err(MetricsError::TooFewEvents {
            what: "single-support phases",
            found: 0,
            needed: 1,
        });
    }
    let mut phases = Vec::with_capacity(windows.len());
    let mut pooled = Vec::new();
    for (index, window) in windows.iter().enumerate() {
        let phase = signals
            .phase_samples(window, options.portion, n)
            .and_then(|s| {
                pooled.extend_from_slice(&s);
                fit(&s, options.method)
            })
            .map_err(|e| e.in_window("single-support phase", index, window.start, window.end))?;
        phases.push(PhaseFit {
            window: *window,
            fit: phase,
        });
    }
    Ok(IpPhases {
        phases,
        pooled: fit(&pooled, options.method)?,
    })
}

/// One line of action: base point b (CoP relative to CoM) and force f.
#[derive(Debug, Clone, Copy)]
struct Sample {
    base: [f64; 2],
    force: [f64; 2],
}

impl Sample {
    /// The line in normal form n·P = n·b with unit normal n ⟂ f.
    fn line(&self) -> Line {
        let norm = self.force[0].hypot(self.force[1]);
        let normal = [self.force[1] / norm, -self.force[0] / norm];
        Line {
            normal,
            offset: normal[0] * self.base[0] + normal[1] * self.base[1],
        }
    }
}

/// Validated samples from the four series of [`ip_r2`].
fn samples(
    cop_x: &[f64],
    cop_z: &[f64],
    force_x: &[f64],
    force_z: &[f64],
) -> Result<Vec<Sample>, MetricsError> {
    checks::series(
        2,
        &[
            ("cop_x", cop_x),
            ("cop_z", cop_z),
            ("force_x", force_x),
            ("force_z", force_z),
        ],
    )?;
    (0..cop_x.len())
        .map(|k| {
            let (fx, fz) = (force_x[k], force_z[k]);
            if fx == 0.0 && fz == 0.0 {
                return Err(MetricsError::ZeroForce { index: k, fx, fz });
            }
            Ok(Sample {
                base: [cop_x[k], cop_z[k]],
                force: [fx, fz],
            })
        })
        .collect()
}

/// Estimates the IP of validated samples and its R².
fn fit(samples: &[Sample], method: IpMethod) -> Result<IpFit, MetricsError> {
    let lines: Vec<Line> = samples.iter().map(Sample::line).collect();
    let normal_sum = NormalSum::of(&lines);
    let condition = normal_sum.condition();
    if condition.is_nan() || condition > MAX_CONDITION {
        return Err(MetricsError::ParallelForces {
            n: samples.len(),
            condition,
            limit: MAX_CONDITION,
        });
    }
    let (ip, objective) = match method {
        IpMethod::SumAbsDistance { start } => {
            checks::series(1, &[("start", start.as_slice())])?;
            let m = lad::minimize_sum_abs(&lines, start)?;
            (m.point, m.objective)
        }
        IpMethod::LeastSquares => {
            let p = normal_sum.solve();
            (p, lines.iter().map(|l| l.residual(p).powi(2)).sum())
        }
    };
    Ok(IpFit {
        ip_x: ip[0],
        ip_z: ip[1],
        r2: angle_r2(samples, ip)?,
        objective,
        samples: samples.len(),
    })
}

/// The normal equations of estimator B. With M_k = I − u_k u_kᵀ = n_k n_kᵀ (n_k the unit normal)
/// and M_k b_k = n_k (n_k·b_k): A = Σ n_k n_kᵀ, rhs = Σ n_k c_k.
struct NormalSum {
    a: [[f64; 2]; 2],
    rhs: [f64; 2],
}

impl NormalSum {
    fn of(lines: &[Line]) -> Self {
        let mut s = NormalSum {
            a: [[0.0; 2]; 2],
            rhs: [0.0; 2],
        };
        for l in lines {
            let n = l.normal;
            for i in 0..2 {
                for j in 0..2 {
                    s.a[i][j] += n[i] * n[j];
                }
                s.rhs[i] += n[i] * l.offset;
            }
        }
        s
    }

    fn det(&self) -> f64 {
        self.a[0][0] * self.a[1][1] - self.a[0][1] * self.a[1][0]
    }

    /// λ_max / λ_min of the symmetric positive semi-definite A; infinite when singular.
    fn condition(&self) -> f64 {
        let half_trace = 0.5 * (self.a[0][0] + self.a[1][1]);
        let half_gap = (0.5 * (self.a[0][0] - self.a[1][1])).hypot(self.a[0][1]);
        let lambda_max = half_trace + half_gap;
        let det = self.det();
        if det > 0.0 {
            lambda_max * lambda_max / det
        } else {
            f64::INFINITY
        }
    }

    /// A⁻¹ rhs (Cramer's rule; A is well conditioned after the guard).
    fn solve(&self) -> [f64; 2] {
        let det = self.det();
        [
            (self.a[1][1] * self.rhs[0] - self.a[0][1] * self.rhs[1]) / det,
            (self.a[0][0] * self.rhs[1] - self.a[1][0] * self.rhs[0]) / det,
        ]
    }
}

/// R² of docs/metrics.md §2.4: θ_exp = orientation of the force, θ_mod = orientation of CoP→IP.
fn angle_r2(samples: &[Sample], ip: [f64; 2]) -> Result<AngleR2, MetricsError> {
    let n = samples.len();
    let measured: Vec<f64> = samples
        .iter()
        .map(|s| line_orientation(s.force[0], s.force[1]))
        .collect();
    let mean = measured.iter().sum::<f64>() / n as f64;
    let ss_tot: f64 = measured.iter().map(|t| (t - mean).powi(2)).sum();
    let ss_res: f64 = samples
        .iter()
        .zip(&measured)
        .map(|(s, t)| (t - line_orientation(ip[0] - s.base[0], ip[1] - s.base[1])).powi(2))
        .sum();
    if ss_tot.is_nan() || ss_tot <= ZERO_ANGLE_VARIANCE * n as f64 {
        return Err(MetricsError::ZeroAngleVariance { ss_tot, n });
    }
    Ok(AngleR2 {
        r2: 1.0 - ss_res / ss_tot,
        ss_res,
        ss_tot,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::Foot;

    const N: usize = 300;
    const P_LEFT: [f64; 2] = [0.02, 0.25];
    const P_RIGHT: [f64; 2] = [-0.01, 0.30];

    /// World-frame signals of a synthetic walk: in each window the stance leg's force points at
    /// the CoM plus its target; elsewhere both legs carry an unrelated force and a NaN CoP, as
    /// the recorder gives for an unloaded foot.
    struct Walk {
        com_x: Vec<f64>,
        com_z: Vec<f64>,
        legs: [[Vec<f64>; 4]; 2],
    }

    impl Walk {
        fn new(windows: &[(SupportWindow, [f64; 2])]) -> Self {
            let com_x: Vec<f64> = (0..N).map(|k| 0.013 * k as f64).collect();
            let com_z: Vec<f64> = (0..N)
                .map(|k| 1.0 + 0.02 * (0.05 * k as f64).sin())
                .collect();
            let unrelated = [
                vec![50.0; N],
                vec![10.0; N],
                vec![f64::NAN; N],
                vec![0.0; N],
            ];
            let mut walk = Walk {
                com_x,
                com_z,
                legs: [unrelated.clone(), unrelated],
            };
            for (w, target) in windows {
                walk.aim(w.foot, w.start..w.end, *target);
            }
            walk
        }

        /// Aims the `foot`'s forces over `samples` at CoM + `target`, the CoP rolling forward.
        fn aim(&mut self, foot: Foot, samples: std::ops::Range<usize>, target: [f64; 2]) {
            let leg = &mut self.legs[foot as usize];
            let len = samples.len() as f64;
            for (i, k) in samples.enumerate() {
                let cop_x = self.com_x[k] - 0.15 + 0.3 * i as f64 / len;
                let dx = self.com_x[k] + target[0] - cop_x;
                let dz = self.com_z[k] + target[1];
                let scale = 700.0 * (1.0 + 0.2 * (i as f64 / len)) / dx.hypot(dz);
                [leg[0][k], leg[1][k], leg[2][k], leg[3][k]] = [scale * dx, scale * dz, cop_x, 0.0];
            }
        }

        fn signals(&self) -> IpSignals<'_> {
            IpSignals {
                com_x: &self.com_x,
                com_z: &self.com_z,
                left: LegGrf::from_columns(&self.legs[0]),
                right: LegGrf::from_columns(&self.legs[1]),
            }
        }
    }

    fn window(foot: Foot, start: usize, end: usize) -> SupportWindow {
        SupportWindow {
            foot,
            start,
            end,
            start_time: 0.0,
            end_time: 0.0,
        }
    }

    fn windows() -> [SupportWindow; 2] {
        [window(Foot::Left, 20, 120), window(Foot::Right, 150, 250)]
    }

    fn near(fit: &IpFit, p: [f64; 2], tol: f64) -> bool {
        (fit.ip_x - p[0]).abs() < tol && (fit.ip_z - p[1]).abs() < tol
    }

    #[test]
    fn each_phase_uses_only_its_stance_legs_force() {
        let [l, r] = windows();
        let walk = Walk::new(&[(l, P_LEFT), (r, P_RIGHT)]);
        for method in [IpMethod::default(), IpMethod::LeastSquares] {
            let options = IpOptions {
                method,
                ..Default::default()
            };
            let fits = ip_r2_single_support(&walk.signals(), &windows(), &options).unwrap();
            assert!(
                near(&fits.phases[0].fit, P_LEFT, 1e-9),
                "{:?}",
                fits.phases[0]
            );
            assert!(
                near(&fits.phases[1].fit, P_RIGHT, 1e-9),
                "{:?}",
                fits.phases[1]
            );
            assert!(fits.phases.iter().all(|p| (p.fit.r2.r2 - 1.0).abs() < 1e-9));
            assert_eq!(fits.pooled.samples, 200);
            assert!(
                fits.pooled.r2.r2 < 1.0 - 1e-6,
                "two IPs pooled: {:?}",
                fits.pooled
            );
            assert!(fits.pooled.ip_x < 0.03 && fits.pooled.ip_x > -0.02);
        }
    }

    #[test]
    fn a_trimmed_portion_leaves_out_the_phase_edges() {
        let [l, _] = windows();
        let mut walk = Walk::new(&[(l, P_LEFT)]);
        walk.aim(Foot::Left, 20..30, [0.5, 0.5]);
        walk.aim(Foot::Left, 110..120, [-0.5, 0.1]);
        let full = ip_r2_single_support(&walk.signals(), &[l], &IpOptions::default()).unwrap();
        assert!(full.phases[0].fit.r2.r2 < 0.999, "{:?}", full.phases[0]);
        let middle = IpOptions {
            portion: PhasePortion {
                start_fraction: 0.1,
                end_fraction: 0.9,
            },
            ..Default::default()
        };
        let trimmed = ip_r2_single_support(&walk.signals(), &[l], &middle).unwrap();
        assert_eq!(trimmed.phases[0].fit.samples, 80);
        assert!(
            near(&trimmed.phases[0].fit, P_LEFT, 1e-9),
            "{:?}",
            trimmed.phases[0]
        );
    }

    #[test]
    fn an_error_inside_a_phase_names_the_phase() {
        let [l, r] = windows();
        let mut walk = Walk::new(&[(l, P_LEFT), (r, P_RIGHT)]);
        walk.legs[1][0][170] = 0.0;
        walk.legs[1][1][170] = 0.0;
        let err = ip_r2_single_support(&walk.signals(), &windows(), &IpOptions::default());
        let Err(MetricsError::InWindow {
            window: 1, source, ..
        }) = err
        else {
            panic!("{err:?}")
        };
        assert_eq!(
            *source,
            MetricsError::ZeroForce {
                index: 20,
                fx: 0.0,
                fz: 0.0
            }
        );
        let beyond = [window(Foot::Left, 250, N + 1)];
        let err = ip_r2_single_support(&walk.signals(), &beyond, &IpOptions::default());
        assert!(err.unwrap_err().to_string().contains("301"));
    }

    #[test]
    fn portions_outside_the_unit_interval_are_rejected() {
        let walk = Walk::new(&[]);
        for (start_fraction, end_fraction) in [(-0.1, 1.0), (0.5, 0.5), (0.0, 1.2)] {
            let options = IpOptions {
                portion: PhasePortion {
                    start_fraction,
                    end_fraction,
                },
                ..Default::default()
            };
            let err = ip_r2_single_support(&walk.signals(), &windows(), &options).unwrap_err();
            assert!(
                matches!(err, MetricsError::InvalidParameter { .. }),
                "{err}"
            );
        }
    }

    #[test]
    fn line_orientation_maps_both_directions_of_a_line_to_one_angle() {
        let up = line_orientation(0.1, 1.0);
        assert!((up - line_orientation(-0.1, -1.0)).abs() < 1e-15);
        assert!((0.0..std::f64::consts::PI).contains(&up));
    }
}
