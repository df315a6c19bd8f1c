//! Collision angle and collision fraction (Lee, Bertram et al.): total GRF and CoM velocity →
//! force angle θ, velocity angle λ, collision angle φ = θ + λ, their weighted stride averages
//! Θ, Λ, Φ and the collision fraction CF = Φ / (Θ + Λ). docs/metrics.md §3.

use serde::{Deserialize, Serialize};

use super::events::Stride;
use super::{checks, MetricsError};

/// The angles of one sample (docs/metrics.md §3.1), all in radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InstantAngles {
    /// Force angle θ = atan2(F_x, F_z): tilt of F from vertical, positive when F points forward.
    pub theta: f64,
    /// Velocity angle λ = atan2(v_z, v_x): tilt of v from horizontal, positive when moving up.
    pub lambda: f64,
    /// Collision angle φ = θ + λ; F·v = |F||v| sin φ, so φ < 0 is negative CoM work.
    pub phi: f64,
}

/// The angles θ, λ and φ of one sample of total GRF `force` = (F_x, F_z) and CoM `velocity`
/// = (v_x, v_z) (docs/metrics.md §3.1).
pub fn instantaneous_angles(force: [f64; 2], velocity: [f64; 2]) -> InstantAngles {
    let theta = force[0].atan2(force[1]);
    let lambda = velocity[1].atan2(velocity[0]);
    InstantAngles {
        theta,
        lambda,
        phi: theta + lambda,
    }
}

/// Per-sample weights of the stride averages (docs/metrics.md §3.2).
///
/// **UNVERIFIED**: the weighting of Lee et al.'s Table 1 could not be read; the default is the
/// reconstruction of docs/metrics.md §3.2, consistent with Φ ≈ CoT_mech.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CollisionWeighting {
    /// w_k = |F_k|·|v_k| (default): samples weigh by the power they could carry.
    #[default]
    ForceTimesSpeed,
    /// w_k = 1: a plain time average over equally spaced samples.
    Uniform,
}

/// Weighted averages of the absolute angles over a period, and the collision fraction
/// (docs/metrics.md §3.2). Angles in radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CollisionAngles {
    /// Θ = Σ w|θ| / Σ w.
    pub theta: f64,
    /// Λ = Σ w|λ| / Σ w.
    pub lambda: f64,
    /// Φ = Σ w|φ| / Σ w, the collision angle.
    pub phi: f64,
    /// CF = Φ / (Θ + Λ) in [0, 1]: 0 for a rigid inverted-pendulum vault, 1 for a pure bounce.
    pub collision_fraction: f64,
}

/// Θ, Λ, Φ and CF over the samples given (docs/metrics.md §3.2). `fx`, `fz` are the total GRF
/// (both feet) (N), `vx`, `vz` the CoM velocity (m/s).
///
/// ```
/// use env_core::metrics::{collision_angles, CollisionWeighting};
/// // A vault: force along the leg, velocity perpendicular to it, so no collision.
/// let (fx, fz) = ([-0.2f64.sin(), 0.0, 0.2f64.sin()], [0.2f64.cos(), 1.0, 0.2f64.cos()]);
/// let (vx, vz) = ([0.2f64.cos(), 1.0, 0.2f64.cos()], [0.2f64.sin(), 0.0, -0.2f64.sin()]);
/// let c = collision_angles(&fx, &fz, &vx, &vz, CollisionWeighting::default())?;
/// assert!(c.collision_fraction < 1e-12 && c.theta > 0.1);
/// # Ok::<(), env_core::metrics::MetricsError>(())
/// ```
pub fn collision_angles(
    fx: &[f64],
    fz: &[f64],
    vx: &[f64],
    vz: &[f64],
    weighting: CollisionWeighting,
) -> Result<CollisionAngles, MetricsError> {
    let n = checks::series(1, &[("fx", fx), ("fz", fz), ("vx", vx), ("vz", vz)])?;
    let (mut w_sum, mut theta, mut lambda, mut phi, mut potential) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..n {
        let (f, v) = ([fx[k], fz[k]], [vx[k], vz[k]]);
        let a = instantaneous_angles(f, v);
        let w = match weighting {
            CollisionWeighting::ForceTimesSpeed => f[0].hypot(f[1]) * v[0].hypot(v[1]),
            CollisionWeighting::Uniform => 1.0,
        };
        w_sum += w;
        theta += w * a.theta.abs();
        lambda += w * a.lambda.abs();
        phi += w * a.phi.abs();
        // Summed term by term, so that |θ + λ| ≤ |θ| + |λ| carries over to the rounded sums
        // and CF ≤ 1 holds exactly.
        potential += w * (a.theta.abs() + a.lambda.abs());
    }
    if w_sum.is_nan() || w_sum <= 0.0 {
        return Err(MetricsError::ZeroWeight { n });
    }
    if potential.is_nan() || potential <= 0.0 {
        return Err(MetricsError::ZeroPotentialCollision {
            potential: potential / w_sum,
        });
    }
    Ok(CollisionAngles {
        theta: theta / w_sum,
        lambda: lambda / w_sum,
        phi: phi / w_sum,
        collision_fraction: phi / potential,
    })
}

/// Collision angles of each stride and the mean collision fraction (docs/metrics.md §3.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StrideCollisions {
    /// One result per stride, in the order given.
    pub strides: Vec<CollisionAngles>,
    /// Arithmetic mean of the strides' collision fractions.
    pub mean_collision_fraction: f64,
}

/// [`collision_angles`] over each stride `[start.index, end.index)`, and their mean CF. This is
/// the documented default period (docs/metrics.md §3.2): whole strides with the total GRF, averaged over the analysed
/// strides. **UNVERIFIED**: the paper's period (stride or stance, one leg or both) and whether
/// it averages the strides' CFs (done here) or pools their samples (call [`collision_angles`]
/// on the whole span instead); docs/metrics.md §3.2, §9 item 4.
pub fn collision_per_stride(
    fx: &[f64],
    fz: &[f64],
    vx: &[f64],
    vz: &[f64],
    strides: &[Stride],
    weighting: CollisionWeighting,
) -> Result<StrideCollisions, MetricsError> {
    let n = checks::series(1, &[("fx", fx), ("fz", fz), ("vx", vx), ("vz", vz)])?;
    if strides.is_empty() {
        return Err(MetricsError::TooFewEvents {
            what: "strides",
            found: 0,
            needed: 1,
        });
    }
    let per_stride = strides
        .iter()
        .enumerate()
        .map(|(window, s)| {
            let (start, end) = (s.start.index, s.end.index);
            checks::range("stride", start, end, n)
                .and_then(|r| {
                    let r = || r.clone();
                    collision_angles(&fx[r()], &fz[r()], &vx[r()], &vz[r()], weighting)
                })
                .map_err(|e| e.in_window("stride", window, start, end))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mean =
        per_stride.iter().map(|c| c.collision_fraction).sum::<f64>() / per_stride.len() as f64;
    Ok(StrideCollisions {
        strides: per_stride,
        mean_collision_fraction: mean,
    })
}
