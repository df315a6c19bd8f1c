//! Metric callbacks while a walk runs: model + options + an observer → the walk advanced in
//! chunks, each stride's metrics reported as soon as the stride is complete, and the episode's
//! summary and metrics at the end (callbacks per CMA-ES evaluation and per RL
//! rollout; docs/metrics.md §2–§4).
//!
//! ```no_run
//! use env_core::analysis::{simulate_with_metrics, AnalysisOptions, StrideMetrics};
//! use env_core::{Model, SimOptions};
//! let mut r2 = Vec::new();
//! let mut on_stride = |s: &StrideMetrics| r2.push(s.ip.r2.r2);
//! let episode = simulate_with_metrics(
//!     Model::default(), SimOptions::default(), &AnalysisOptions::default(), 20.0, &mut on_stride,
//! )?;
//! println!("{} strides, pooled R² {:?}", r2.len(), episode.metrics.map(|m| m.r2));
//! # Ok::<(), env_core::ModelError>(())
//! ```

use serde::{Deserialize, Serialize};

use super::gait::{
    analyze, strides_ending_after, AnalysisOptions, Columns, GaitMetrics, StrideMetrics,
};
use crate::error::ModelError;
use crate::metrics::MetricsError;
use crate::sim::{GaitSummary, Status};
use crate::{Model, SimOptions, Walker};

/// Simulated time between two looks for completed strides (s). A stride is reported at most
/// this long after its closing heel strike.
pub const CHUNK_SECONDS: f64 = 0.25;

/// The result of one observed walk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// The simulator's summary (fall status, kinematic speed and step length).
    pub summary: GaitSummary,
    /// The gait metrics of [`analyze`], if they could be computed.
    pub metrics: Option<GaitMetrics>,
    /// Why they could not (e.g. a fall before the analysis window), as the error's message.
    pub metrics_error: Option<String>,
}

/// Receives metrics while a walk runs. Both methods default to doing nothing; any
/// `FnMut(&StrideMetrics)` closure is an observer of strides.
pub trait MetricsObserver {
    /// A stride (docs/metrics.md §3.2: heel strike to heel strike of one foot) was completed; called
    /// in the order the strides end, each once.
    fn on_stride(&mut self, _stride: &StrideMetrics) {}
    /// A completed stride's metrics failed (e.g. parallel forces, docs/metrics.md §2.6).
    fn on_stride_error(&mut self, _error: &MetricsError) {}
    /// The walk ended (time up or fall); called once, last.
    fn on_episode(&mut self, _episode: &Episode) {}
}

impl<F: FnMut(&StrideMetrics)> MetricsObserver for F {
    fn on_stride(&mut self, stride: &StrideMetrics) {
        self(stride)
    }
}

/// Walks `model` for `seconds` (or until it falls), reporting every stride that starts after
/// `analysis.skip_seconds` to `observer` as it completes and the [`Episode`] at the end, which
/// is also returned. The walk must record (`options.record_interval` set). Fails only when the
/// walker cannot be built; metric failures go to the observer and into the episode.
pub fn simulate_with_metrics(
    model: Model,
    options: SimOptions,
    analysis: &AnalysisOptions,
    seconds: f64,
    observer: &mut dyn MetricsObserver,
) -> Result<Episode, ModelError> {
    if options.record_interval.is_none() {
        return Err(ModelError::Options(
            "metrics need a recorded trajectory: record_interval is None".into(),
        ));
    }
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(ModelError::Options(format!(
            "seconds = {seconds} must be positive"
        )));
    }
    let started = std::time::Instant::now();
    let mut walker = Walker::new(model, options)?;
    let mut reported: Option<usize> = None;
    loop {
        let to_go = seconds - walker.state().time;
        let running = *walker.advance(CHUNK_SECONDS.min(to_go)) == Status::Running;
        let done = !running || walker.state().time >= seconds - 0.5 * walker.options().step;
        if let Ok(columns) = Columns::new(walker.trajectory(), walker.model()) {
            // Too few samples or events for detection so far is not an error yet.
            if let Ok(strides) = strides_ending_after(&columns, reported, done, analysis) {
                for (stride, result) in strides {
                    reported = Some(stride.end.index);
                    match result {
                        Ok(s) => observer.on_stride(&s),
                        Err(e) => observer.on_stride_error(&e),
                    }
                }
            }
        }
        if done {
            break;
        }
    }
    let summary = GaitSummary::of(&walker, started.elapsed().as_secs_f64());
    let (metrics, metrics_error) = match analyze(walker.trajectory(), walker.model(), analysis) {
        Ok(m) => (Some(m), None),
        Err(e) => (None, Some(e.to_string())),
    };
    let episode = Episode {
        summary,
        metrics,
        metrics_error,
    };
    observer.on_episode(&episode);
    Ok(episode)
}
