//! `MetricsError`: what can be wrong with the inputs of a gait metric. Every message quotes the
//! offending values, so a failed evaluation explains itself in a log line (docs/metrics.md §1).

use thiserror::Error;

/// Why a gait metric could not be computed. No metric panics on bad input; it returns one of
/// these instead (docs/metrics.md §1, §2.4, §2.6, §3.2, §4.2).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MetricsError {
    /// An input series has no samples.
    #[error("input `{name}` is empty")]
    Empty {
        /// Name of the series.
        name: &'static str,
    },
    /// Two series that must be sampled together differ in length.
    #[error("input `{name}` has {len} samples but `{reference}` has {expected}")]
    LengthMismatch {
        /// Name of the offending series.
        name: &'static str,
        /// Its length.
        len: usize,
        /// Name of the series it is compared with.
        reference: &'static str,
        /// Length of that series.
        expected: usize,
    },
    /// A series is shorter than the metric needs.
    #[error("input `{name}` has {len} samples but at least {min} are needed")]
    TooFewSamples {
        /// Name of the series (or of the window).
        name: &'static str,
        /// Its length.
        len: usize,
        /// The minimum length.
        min: usize,
    },
    /// A sample is NaN or infinite.
    #[error("input `{name}` is not finite at index {index}: {value}")]
    NonFinite {
        /// Name of the series.
        name: &'static str,
        /// Index of the first non-finite sample.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The time stamps do not strictly increase.
    #[error("time does not strictly increase at index {index}: {previous} s then {value} s")]
    TimeNotIncreasing {
        /// Index of the offending sample.
        index: usize,
        /// Time of the sample before it (s).
        previous: f64,
        /// Its time (s).
        value: f64,
    },
    /// A scalar parameter is out of its range.
    #[error("parameter `{name}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Name of the parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The range it must lie in.
        reason: &'static str,
    },
    /// An event or window index lies outside the sampled series.
    #[error("{what} refers to samples {start}..{end}, outside the {len} samples given")]
    OutOfRange {
        /// What carried the index.
        what: &'static str,
        /// First sample index.
        start: usize,
        /// One past the last sample index.
        end: usize,
        /// Number of samples in the series.
        len: usize,
    },
    /// A ground reaction force of zero length has no line of action (docs/metrics.md §2.2).
    #[error("force sample {index} is zero, ({fx}, {fz}) N, and has no line of action")]
    ZeroForce {
        /// Index of the sample.
        index: usize,
        /// Its horizontal component (N).
        fx: f64,
        /// Its vertical component (N).
        fz: f64,
    },
    /// The force lines are (nearly) parallel, so no intersection point exists
    /// (docs/metrics.md §2.3, estimator B's condition-number guard, and §2.6).
    #[error(
        "the {n} force lines are parallel: the condition number {condition:e} of their \
         projector sum exceeds {limit:e}, so the intersection point is undefined"
    )]
    ParallelForces {
        /// Number of force samples.
        n: usize,
        /// Condition number of Σ_k (I − u_k u_kᵀ); infinite for exactly parallel lines.
        condition: f64,
        /// The largest condition number accepted.
        limit: f64,
    },
    /// The measured force angles do not vary, so R² divides by zero (docs/metrics.md §2.6).
    #[error(
        "R² is undefined: the force angles do not vary (SS_tot = {ss_tot:e} over {n} samples)"
    )]
    ZeroAngleVariance {
        /// Σ_k (θ_exp,k − mean θ_exp)².
        ss_tot: f64,
        /// Number of samples.
        n: usize,
    },
    /// The minimiser of estimator A stopped before it proved optimality (docs/metrics.md §2.3).
    #[error(
        "the intersection-point search stopped after {iterations} iterations at \
         ({x}, {z}) m without reaching the optimum"
    )]
    NoConvergence {
        /// Iterations made.
        iterations: usize,
        /// Last horizontal coordinate (m).
        x: f64,
        /// Last vertical coordinate (m).
        z: f64,
    },
    /// Too few gait events for the metric.
    #[error("{found} {what} found but at least {needed} are needed")]
    TooFewEvents {
        /// Which events.
        what: &'static str,
        /// How many there are.
        found: usize,
        /// How many are needed.
        needed: usize,
    },
    /// Every sample has |F|·|v| = 0, so the weighted stride angles are 0/0 (docs/metrics.md §3.2).
    #[error("all {n} samples have |F|·|v| = 0, so the weighted stride angles are undefined")]
    ZeroWeight {
        /// Number of samples.
        n: usize,
    },
    /// Θ + Λ = 0: no potential collision, so the collision fraction is 0/0 (docs/metrics.md §3.2).
    #[error("the collision fraction is undefined: Θ + Λ = {potential} rad")]
    ZeroPotentialCollision {
        /// Θ + Λ (rad).
        potential: f64,
    },
    /// The body did not move forward, so a cost per distance is undefined (docs/metrics.md §3.2).
    #[error("the distance travelled is {distance} m; a cost of transport needs forward motion")]
    NoProgress {
        /// Horizontal distance travelled (m).
        distance: f64,
    },
    /// A metric failed inside one window of a multi-window evaluation.
    #[error("{what} {window} (samples {start}..{end}): {source}")]
    InWindow {
        /// Kind of window ("single-support phase", "stride").
        what: &'static str,
        /// Index of the window in the list given.
        window: usize,
        /// First sample of the window.
        start: usize,
        /// One past its last sample.
        end: usize,
        /// What went wrong.
        #[source]
        source: Box<MetricsError>,
    },
}

impl MetricsError {
    /// Wraps an error raised inside window number `window` (samples `start..end`) of a
    /// multi-window evaluation.
    pub(crate) fn in_window(
        self,
        what: &'static str,
        window: usize,
        start: usize,
        end: usize,
    ) -> Self {
        MetricsError::InWindow {
            what,
            window,
            start,
            end,
            source: Box::new(self),
        }
    }
}
