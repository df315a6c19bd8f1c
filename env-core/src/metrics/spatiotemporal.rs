//! Spatiotemporal gait measures: time, positions, gait events, GRF and CoM velocity → average
//! speed, step lengths, step and stride times, cadence and mechanical cost of transport.
//! Metrics-spec §3.2 (CoT_mech) and §8 (the paper's speeds and step lengths).

use super::events::{Foot, GaitEvent, Stride};
use super::{checks, MetricsError};

/// Average forward speed (x_end − x_start) / (t_end − t_start) [m/s] of a position track, e.g.
/// the hip or the CoM (model-spec's check values use the hip).
pub fn average_speed(time: &[f64], x: &[f64]) -> Result<f64, MetricsError> {
    let n = checks::time_series(2, time, &[("x", x)])?;
    Ok((x[n - 1] - x[0]) / (time[n - 1] - time[0]))
}

/// Step lengths [m]: at each heel strike, how far the landing foot's point is ahead of the other
/// foot's point, `x_landing − x_other` at that sample. With ankle positions this is the
/// model-spec check value "step length (ankle to ankle at heel strike)" (0.767 m for the
/// default gait); metrics-spec §8 compares it with the paper's 0.77–0.80 m.
pub fn step_lengths(
    heel_strikes: &[GaitEvent],
    x_left: &[f64],
    x_right: &[f64],
) -> Result<Vec<f64>, MetricsError> {
    let n = checks::series(1, &[("x_left", x_left), ("x_right", x_right)])?;
    heel_strikes
        .iter()
        .map(|hs| {
            let k = checks::range("heel strike", hs.index, hs.index + 1, n)?.start;
            Ok(match hs.foot {
                Foot::Left => x_left[k] - x_right[k],
                Foot::Right => x_right[k] - x_left[k],
            })
        })
        .collect()
}

/// Step times [s]: between consecutive heel strikes of alternating feet. A pair of heel strikes
/// of the same foot (a missed contralateral one) gives no step.
pub fn step_times(heel_strikes: &[GaitEvent]) -> Vec<f64> {
    heel_strikes
        .windows(2)
        .filter(|w| w[0].foot != w[1].foot)
        .map(|w| w[1].time - w[0].time)
        .collect()
}

/// Mean stride time [s] of the strides given.
pub fn mean_stride_time(strides: &[Stride]) -> Result<f64, MetricsError> {
    let times: Vec<f64> = strides.iter().map(Stride::duration).collect();
    mean("strides", &times)
}

/// Cadence [steps/min]: 60 / mean step time of [`step_times`].
pub fn cadence(heel_strikes: &[GaitEvent]) -> Result<f64, MetricsError> {
    Ok(60.0 / mean("steps", &step_times(heel_strikes))?)
}

/// Mechanical cost of transport CoT_mech = ∫|F·v| dt / (m·g·d) [-] (metrics-spec §3.2), with
/// `fx`, `fz` the total GRF [N], `vx`, `vz` the CoM velocity [m/s], `body_weight` = m·g [N] and
/// the distance d = ∫v_x dt. Both integrals use the trapezoidal rule on `time`, so the ratio
/// does not depend on a separately sampled position. It counts positive and negative CoM work
/// alike; for small collision angles it is close to Φ of [`collision_angles`](super::collision_angles).
pub fn mechanical_cot(
    time: &[f64],
    fx: &[f64],
    fz: &[f64],
    vx: &[f64],
    vz: &[f64],
    body_weight: f64,
) -> Result<f64, MetricsError> {
    let n = checks::time_series(2, time, &[("fx", fx), ("fz", fz), ("vx", vx), ("vz", vz)])?;
    checks::positive("body_weight", body_weight)?;
    let power = |k: usize| (fx[k] * vx[k] + fz[k] * vz[k]).abs();
    let trapezoid = |f: &dyn Fn(usize) -> f64| -> f64 {
        (1..n)
            .map(|k| 0.5 * (f(k - 1) + f(k)) * (time[k] - time[k - 1]))
            .sum()
    };
    let work = trapezoid(&power);
    let distance = trapezoid(&|k| vx[k]);
    if !(distance > 0.0) {
        return Err(MetricsError::NoProgress { distance });
    }
    Ok(work / (body_weight * distance))
}

/// Arithmetic mean, or [`MetricsError::TooFewEvents`] for no values.
fn mean(what: &'static str, values: &[f64]) -> Result<f64, MetricsError> {
    if values.is_empty() {
        return Err(MetricsError::TooFewEvents {
            what,
            found: 0,
            needed: 1,
        });
    }
    Ok(values.iter().sum::<f64>() / values.len() as f64)
}
