//! `vpp bench`: every integration scheme of the engine on the default gait, in one process and
//! one run, against the converged reference (RK4 at 10 µs, docs/model.md §8.3).
//!
//! Per scheme it measures the real-time factor on one thread (the best of `repeats` unrecorded
//! walks, the schemes interleaved round by round so that a load on the machine falls on all of
//! them alike) and, from one recorded walk, the errors against the reference: speed, step length
//! and stride time of the walker's summary (relative), R² of estimator A and the collision
//! fraction of the gait metrics (absolute; docs/metrics.md §2-§3). The same walks decide the
//! fidelity gates of docs/model.md §8.5. Then a [`BatchEnv`] of [`BATCH_ENVS`] envs steps on one
//! and on two threads (best of `repeats` runs each, alternating). The two-thread figure needs two
//! free cores: pinned to one (`taskset -c 1 vpp bench`, the way to steady the single-thread
//! figures), both threads share it and the ratio means nothing. Instruction counts are left
//! to callgrind (the command is in docs/model.md §8.5): hardware counters are not available on
//! every machine.

use std::time::Instant;

use env_core::analysis::{simulate_with_metrics, AnalysisOptions, StrideMetrics};
use env_core::env::{AutoresetMode, BatchEnv, EnvSpec, SpecError};
use env_core::sim::Scheme;
use env_core::{GaitSummary, Model, ModelError, SimOptions, Walker};
use serde::Serialize;

/// Envs of the batch measurement (the figure: 16 envs, 10 ms control steps).
pub const BATCH_ENVS: usize = 16;

/// The fidelity gates of docs/model.md §8.5: relative error of speed, step length and stride
/// time, absolute error of R² (estimator A) and of the collision fraction.
pub const GATE_RELATIVE: f64 = 0.01;
/// See [`GATE_RELATIVE`].
pub const GATE_ABSOLUTE: f64 = 0.01;

/// What `vpp bench` runs.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Simulated seconds per walk.
    pub seconds: f64,
    /// Unrecorded walks per scheme for the real-time factor, and batch runs per thread count
    /// (the best counts).
    pub repeats: usize,
    /// Control steps of the batch measurement per thread count. 1000 by default: the two-thread
    /// run of 100 steps lasted about 60 ms, short enough for thread wake-ups and the machine's
    /// noise to decide it (1.35x-1.80x over 1 thread, where 1000 steps gave 1.85x-1.86x on the
    /// same machine in the same hour, docs/model.md §8.5).
    pub batch_steps: usize,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            seconds: 20.0,
            repeats: 3,
            batch_steps: 1000,
        }
    }
}

/// Why the bench could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// Bad options, or a walker that could not be built.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The batch env could not be built or stepped.
    #[error(transparent)]
    Spec(#[from] SpecError),
}

/// The reference walk.
#[derive(Clone, Debug, Serialize)]
pub struct Reference {
    /// `reference`.
    pub name: &'static str,
    /// Integration step (s).
    pub step_s: f64,
    /// Simulated seconds per wall-clock second, of its one (recorded) walk.
    pub realtime_factor: f64,
    /// It fell (the gates are then meaningless).
    pub fell: bool,
    /// Mean speed of the summary window (m/s).
    pub speed_mps: Option<f64>,
    /// Mean step length (m).
    pub step_length_m: Option<f64>,
    /// Mean stride time (s).
    pub stride_time_s: Option<f64>,
    /// Pooled R² of estimator A.
    pub r2: Option<f64>,
    /// Collision fraction.
    pub collision_fraction: Option<f64>,
}

/// One scheme measured against the reference.
#[derive(Clone, Debug, Serialize)]
pub struct SchemeRow {
    /// Preset name (`fine`, `default`, ...), as `vpp simulate --scheme` spells it where it can.
    pub name: &'static str,
    /// What it is.
    pub description: String,
    /// (Macro) step (s).
    pub step_s: f64,
    /// Fast substeps per step (multirate schemes), else `null`.
    pub substeps: Option<u32>,
    /// Simulated seconds per wall-clock second on one thread (best of the repeats).
    pub realtime_factor: f64,
    /// `realtime_factor` over the fine scheme's, in this run.
    pub ratio_to_fine: f64,
    /// Relative speed error (signed).
    pub speed_err: Option<f64>,
    /// Relative step-length error.
    pub step_length_err: Option<f64>,
    /// Relative stride-time error.
    pub stride_time_err: Option<f64>,
    /// R² minus the reference's.
    pub r2_err: Option<f64>,
    /// Collision fraction minus the reference's.
    pub cf_err: Option<f64>,
    /// Every gate holds (|relative| < 1 %, |absolute| ≤ 0.01, neither walk fell).
    pub faithful: bool,
    /// The unrecorded timing walks ended bit-identical to the recorded one.
    pub deterministic: bool,
    /// It fell.
    pub fell: bool,
}

/// The batch env measurement.
#[derive(Clone, Debug, Serialize)]
pub struct BatchRow {
    /// Envs in the batch.
    pub envs: usize,
    /// Control interval (s).
    pub dt_ctrl_s: f64,
    /// Env steps (control intervals) per wall-clock second on one thread.
    pub threads_1_steps_per_s: f64,
    /// The same on two threads.
    pub threads_2_steps_per_s: f64,
}

/// The whole `vpp bench --json` object.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// Simulated seconds per walk.
    pub seconds: f64,
    /// The reference.
    pub reference: Reference,
    /// The schemes, fine first.
    pub schemes: Vec<SchemeRow>,
    /// The batch env.
    pub batch: BatchRow,
}

/// The schemes `vpp bench` measures, fine first (the denominator of `ratio_to_fine`).
pub fn schemes() -> Vec<(&'static str, SimOptions)> {
    vec![
        ("fine", SimOptions::fine()),
        ("default", SimOptions::default()),
        // The previous default (every macro step on 20 contact substeps), measured side by
        // side: what the quiet steps buy, and what they cost in fidelity.
        (
            "no-quiet-steps",
            SimOptions {
                scheme: Scheme::Multirate {
                    substeps: 20,
                    muscle_substeps: 8,
                    quiet_substeps: None,
                },
                ..SimOptions::default()
            },
        ),
    ]
}

fn describe(o: &SimOptions) -> String {
    let us = o.step * 1e6;
    match o.scheme {
        Scheme::SemiImplicitEuler => format!("semi-implicit Euler, {us:.0} µs"),
        Scheme::Rk4 => format!("RK4, {us:.0} µs"),
        Scheme::Multirate {
            substeps,
            muscle_substeps,
            quiet_substeps,
        } => {
            let quiet = quiet_substeps
                .filter(|q| *q != substeps)
                .map_or(String::new(), |q| format!(" ({q} when quiet)"));
            format!(
                "multirate, {us:.0} µs macro / {substeps} contact{quiet}, {muscle_substeps} \
                 muscle substeps"
            )
        }
    }
}

fn unrecorded(options: &SimOptions) -> SimOptions {
    SimOptions {
        record_interval: None,
        ..options.clone()
    }
}

fn recorded(options: &SimOptions) -> SimOptions {
    SimOptions {
        record_interval: options.record_interval.or(Some(1e-3)),
        ..options.clone()
    }
}

/// One recorded walk: its summary, R² and collision fraction (`None` when the metrics fail).
fn measured(
    options: &SimOptions,
    seconds: f64,
) -> Result<(GaitSummary, Option<f64>, Option<f64>), ModelError> {
    let mut ignore = |_: &StrideMetrics| {};
    let e = simulate_with_metrics(
        Model::default(),
        recorded(options),
        &AnalysisOptions::default(),
        seconds,
        &mut ignore,
    )?;
    let m = e.metrics.as_ref();
    Ok((
        e.summary.clone(),
        m.map(|m| m.r2),
        m.map(|m| m.collision_fraction),
    ))
}

fn relative(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    Some((a? - b?) / b?)
}

fn absolute(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    Some(a? - b?)
}

/// Same outcome bit for bit (wall time aside).
fn same_walk(a: &GaitSummary, b: &GaitSummary) -> bool {
    let bits = |v: Option<f64>| v.map(f64::to_bits);
    a.fell == b.fell
        && a.distance_m.to_bits() == b.distance_m.to_bits()
        && bits(a.speed_mps) == bits(b.speed_mps)
        && bits(a.step_length_m) == bits(b.step_length_m)
        && bits(a.stride_time_s) == bits(b.stride_time_s)
}

/// Run the bench.
///
/// # Errors
/// [`BenchError::Model`] for non-positive seconds or repeats; [`BenchError::Spec`] if the
/// batch env fails.
pub fn bench(options: &BenchOptions) -> Result<BenchReport, BenchError> {
    let seconds = options.seconds;
    if !(seconds.is_finite() && seconds > 0.0) || options.repeats == 0 || options.batch_steps == 0 {
        return Err(ModelError::Options(format!(
            "--seconds {seconds} must be positive, --repeats {} and --batch-steps {} at least 1",
            options.repeats, options.batch_steps
        ))
        .into());
    }
    let (reference, r2, cf) = measured(&SimOptions::reference(), seconds)?;
    let ref_options = SimOptions::reference();
    let reference = Reference {
        name: "reference",
        step_s: ref_options.step,
        realtime_factor: reference.realtime_factor,
        fell: reference.fell,
        speed_mps: reference.speed_mps,
        step_length_m: reference.step_length_m,
        stride_time_s: reference.stride_time_s,
        r2,
        collision_fraction: cf,
    };

    let list = schemes();
    let mut recorded_walks = Vec::with_capacity(list.len());
    for (_, o) in &list {
        recorded_walks.push(measured(o, seconds)?);
    }
    // Timing: unrecorded walks, interleaved round by round; the best wall time counts.
    let mut best = vec![f64::INFINITY; list.len()];
    let mut deterministic = vec![true; list.len()];
    for _ in 0..options.repeats {
        for (i, (_, o)) in list.iter().enumerate() {
            let mut w = Walker::new(Model::default(), unrecorded(o))?;
            let started = Instant::now();
            let s = w.run(seconds);
            best[i] = best[i].min(started.elapsed().as_secs_f64());
            deterministic[i] &= same_walk(&s, &recorded_walks[i].0);
        }
    }
    let rtf: Vec<f64> = best.iter().map(|b| seconds / b).collect();
    let schemes = list
        .iter()
        .enumerate()
        .map(|(i, (name, o))| {
            let (s, r2, cf) = &recorded_walks[i];
            let row = SchemeRow {
                name,
                description: describe(o),
                step_s: o.step,
                substeps: match o.scheme {
                    Scheme::Multirate { substeps, .. } => Some(substeps),
                    _ => None,
                },
                realtime_factor: rtf[i],
                ratio_to_fine: rtf[i] / rtf[0],
                speed_err: relative(s.speed_mps, reference.speed_mps),
                step_length_err: relative(s.step_length_m, reference.step_length_m),
                stride_time_err: relative(s.stride_time_s, reference.stride_time_s),
                r2_err: absolute(*r2, reference.r2),
                cf_err: absolute(*cf, reference.collision_fraction),
                faithful: false,
                deterministic: deterministic[i],
                fell: s.fell,
            };
            SchemeRow {
                faithful: faithful(&row, &reference),
                ..row
            }
        })
        .collect();
    Ok(BenchReport {
        seconds,
        reference,
        schemes,
        batch: batch(options.batch_steps, options.repeats)?,
    })
}

/// Every gate of docs/model.md §8.5 holds.
pub fn faithful(row: &SchemeRow, reference: &Reference) -> bool {
    let rel = |e: Option<f64>| e.is_some_and(|e| e.abs() < GATE_RELATIVE);
    let abs = |e: Option<f64>| e.is_some_and(|e| e.abs() <= GATE_ABSOLUTE);
    !row.fell
        && !reference.fell
        && rel(row.speed_err)
        && rel(row.step_length_err)
        && rel(row.stride_time_err)
        && abs(row.r2_err)
        && abs(row.cf_err)
}

/// Env steps per second of a [`BATCH_ENVS`]-env batch (default spec, zero actions, next-step
/// autoreset) on one and on two threads: the best of `repeats` runs each, alternating 1, 2, 1,
/// 2, … so that a slow minute of a shared machine does not fall on one thread count only (on
/// the 2-core CI machine one run each gave 2-thread speed-ups from 1.26x to 2.04x).
fn batch(steps: usize, repeats: usize) -> Result<BatchRow, SpecError> {
    let spec = EnvSpec::default().validate()?;
    let dt = spec.spec.dt_ctrl;
    let rate = |threads: usize| -> Result<f64, SpecError> {
        let mut env = BatchEnv::new(
            spec.clone(),
            BATCH_ENVS,
            AutoresetMode::NextStep,
            Some(threads),
        )?;
        env.reset(Some(0))?;
        let actions = vec![0.0_f32; BATCH_ENVS * env.act_dim()];
        let started = Instant::now();
        for _ in 0..steps {
            env.step(&actions)?;
        }
        Ok((BATCH_ENVS * steps) as f64 / started.elapsed().as_secs_f64())
    };
    let (mut one, mut two) = (0.0_f64, 0.0_f64);
    for _ in 0..repeats {
        one = one.max(rate(1)?);
        two = two.max(rate(2)?);
    }
    Ok(BatchRow {
        envs: BATCH_ENVS,
        dt_ctrl_s: dt,
        threads_1_steps_per_s: one,
        threads_2_steps_per_s: two,
    })
}

/// The human-readable table of a report.
pub fn print(r: &BenchReport) {
    let pct = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{:+.2} %", 100.0 * v));
    let abs = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:+.4}"));
    let val = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.4}"));
    let x = &r.reference;
    println!(
        "reference: RK4 {:.0} µs, {:.2}x real time{}: speed {} m/s, step {} m, stride {} s, R² {}, CF {}",
        x.step_s * 1e6,
        x.realtime_factor,
        if x.fell { ", FELL" } else { "" },
        val(x.speed_mps),
        val(x.step_length_m),
        val(x.stride_time_s),
        val(x.r2),
        val(x.collision_fraction),
    );
    println!(
        "{:<10} {:<34} {:>9} {:>7} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8}",
        "scheme", "", "x real", "/fine", "speed", "step", "stride", "R²", "CF", "gates"
    );
    for s in &r.schemes {
        println!(
            "{:<10} {:<34} {:>9.1} {:>7.2} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8}",
            s.name,
            s.description,
            s.realtime_factor,
            s.ratio_to_fine,
            pct(s.speed_err),
            pct(s.step_length_err),
            pct(s.stride_time_err),
            abs(s.r2_err),
            abs(s.cf_err),
            if s.faithful { "pass" } else { "FAIL" },
        );
    }
    let b = &r.batch;
    println!(
        "batch: {} envs, {:.0} ms control steps: {:.0} env steps/s on 1 thread ({:.1}x real time), {:.0} on 2 ({:.2}x the 1-thread rate)",
        b.envs,
        b.dt_ctrl_s * 1e3,
        b.threads_1_steps_per_s,
        b.threads_1_steps_per_s * b.dt_ctrl_s,
        b.threads_2_steps_per_s,
        b.threads_2_steps_per_s / b.threads_1_steps_per_s,
    );
    println!(
        "{} s walks; real-time factors: best of the repeats on one thread; errors against the reference",
        r.seconds
    );
}
