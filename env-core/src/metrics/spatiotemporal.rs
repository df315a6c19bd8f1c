//! Spatiotemporal gait measures: time, positions, gait events, GRF and CoM velocity → average
//! speed, step lengths, step and stride times, cadence and mechanical cost of transport.
//! docs/metrics.md §3.2 (CoT_mech) and §8 (the paper's speeds and step lengths).

use super::events::{GaitEvent, Stride};
use super::{checks, MetricsError};

/// Average forward speed (x_end − x_start) / (t_end − t_start) (m/s) of a position track, e.g.
/// the hip or the CoM (docs/model.md §11's check values use the hip; docs/metrics.md §8).
pub fn average_speed(time: &[f64], x: &[f64]) -> Result<f64, MetricsError> {
    let n = checks::time_series(2, time, &[("x", x)])?;
    Ok((x[n - 1] - x[0]) / (time[n - 1] - time[0]))
}

/// Step lengths (m): at each heel strike, how far the landing foot's point is ahead of the other
/// foot's point, `x_landing − x_other` at that sample. With ankle positions this is the
/// check value "step length (ankle to ankle at heel strike)" of docs/model.md §11 (0.767 m for the
/// default gait); docs/metrics.md §8 compares it with the paper's 0.77–0.80 m.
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
            let (landing, other) = hs.foot.pick((x_left, x_right), (x_right, x_left));
            Ok(landing[k] - other[k])
        })
        .collect()
}

/// Step times (s): between consecutive heel strikes of alternating feet. A pair of heel strikes
/// of the same foot (a missed contralateral one) gives no step. docs/metrics.md §8.
pub fn step_times(heel_strikes: &[GaitEvent]) -> Vec<f64> {
    heel_strikes
        .windows(2)
        .filter(|w| w[0].foot != w[1].foot)
        .map(|w| w[1].time - w[0].time)
        .collect()
}

/// Mean stride time (s) of the strides given (docs/metrics.md §8).
pub fn mean_stride_time(strides: &[Stride]) -> Result<f64, MetricsError> {
    let times: Vec<f64> = strides.iter().map(Stride::duration).collect();
    mean("strides", &times)
}

/// Cadence (steps/min): 60 / mean step time of [`step_times`] (docs/metrics.md §8).
pub fn cadence(heel_strikes: &[GaitEvent]) -> Result<f64, MetricsError> {
    Ok(60.0 / mean("steps", &step_times(heel_strikes))?)
}

/// Mechanical cost of transport CoT_mech = ∫|F·v| dt / (m·g·d) (-) (docs/metrics.md §3.2), with
/// `fx`, `fz` the total GRF (N), `vx`, `vz` the CoM velocity (m/s), `body_weight` = m·g (N) and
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
    if distance.is_nan() || distance <= 0.0 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::Foot;

    fn strike(foot: Foot, index: usize, time: f64) -> GaitEvent {
        GaitEvent { foot, index, time }
    }

    #[test]
    fn uniform_motion_has_its_own_speed() {
        let t: Vec<f64> = (0..11).map(|k| 0.1 * k as f64).collect();
        let x: Vec<f64> = t.iter().map(|t| 0.4 + 1.3 * t).collect();
        assert!((average_speed(&t, &x).unwrap() - 1.3).abs() < 1e-12);
        assert!(average_speed(&t[..1], &x[..1]).is_err());
    }

    #[test]
    fn step_length_is_positive_when_the_landing_foot_is_ahead() {
        let (left, right) = ([0.0, 0.8, 0.8], [0.1, 0.0, 1.55]);
        let hs = [strike(Foot::Left, 1, 0.5), strike(Foot::Right, 2, 1.0)];
        let steps = step_lengths(&hs, &left, &right).unwrap();
        assert!(
            (steps[0] - 0.8).abs() < 1e-12 && (steps[1] - 0.75).abs() < 1e-12,
            "{steps:?}"
        );
    }

    #[test]
    fn half_second_steps_are_a_cadence_of_120_per_minute() {
        let hs = [
            strike(Foot::Left, 0, 0.0),
            strike(Foot::Right, 1, 0.5),
            strike(Foot::Left, 2, 1.0),
            strike(Foot::Left, 3, 2.0), // a missed right heel strike: no step
            strike(Foot::Right, 4, 2.5),
        ];
        assert_eq!(step_times(&hs), [0.5, 0.5, 0.5]);
        assert!((cadence(&hs).unwrap() - 120.0).abs() < 1e-9);
        let strides = [
            Stride {
                start: hs[0],
                end: hs[2],
            },
            Stride {
                start: hs[1],
                end: hs[4],
            },
        ];
        assert!((mean_stride_time(&strides).unwrap() - 1.5).abs() < 1e-12);
        assert!(cadence(&hs[..1]).is_err());
    }

    #[test]
    fn constant_braking_costs_force_over_weight() {
        let t: Vec<f64> = (0..101).map(|k| 0.01 * k as f64).collect();
        let n = t.len();
        let (fx, fz, vx, vz) = (vec![-80.0; n], vec![800.0; n], vec![1.3; n], vec![0.0; n]);
        let cot = mechanical_cot(&t, &fx, &fz, &vx, &vz, 800.0).unwrap();
        assert!((cot - 0.1).abs() < 1e-12, "{cot}");
        let upright = mechanical_cot(&t, &vec![0.0; n], &fz, &vx, &vz, 800.0).unwrap();
        assert!(upright.abs() < 1e-15);
        let err = mechanical_cot(&t, &fx, &fz, &vec![0.0; n], &vz, 800.0).unwrap_err();
        assert_eq!(err, MetricsError::NoProgress { distance: 0.0 });
    }
}
