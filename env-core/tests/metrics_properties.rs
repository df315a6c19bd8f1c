//! Properties of the IP/R² (docs/metrics.md §2.4) and collision fraction (§3.2) on random inputs.

use std::f64::consts::PI;

use env_core::metrics::{
    collision_angles, ip_r2, line_orientation, r2_at, CollisionWeighting, IpFit, IpMethod,
    MetricsError,
};
use proptest::prelude::*;

const METHODS: [IpMethod; 2] = [
    IpMethod::SumAbsDistance { start: [0.0, 0.2] },
    IpMethod::LeastSquares,
];

/// Force samples in the CoM frame: CoPs near the ground, forces aimed near a point above the CoM
/// (each with its own miss), so the lines neither meet exactly nor run parallel. They stay within
/// about 45° of vertical, so a turn of 0.3 rad keeps every line orientation inside (0, π), away
/// from the wrap of docs/metrics.md §2.4.
#[derive(Debug, Clone)]
struct Lines {
    cop_x: Vec<f64>,
    cop_z: Vec<f64>,
    fx: Vec<f64>,
    fz: Vec<f64>,
}

impl Lines {
    fn fit(&self, method: IpMethod) -> Result<IpFit, MetricsError> {
        ip_r2(&self.cop_x, &self.cop_z, &self.fx, &self.fz, method)
    }

    /// Every CoP and force turned by `angle` about `centre`.
    fn rotated(&self, centre: [f64; 2], angle: f64) -> Lines {
        let (s, c) = angle.sin_cos();
        let turn = |x: f64, z: f64| (c * x - s * z, s * x + c * z);
        let mut out = self.clone();
        for k in 0..self.fx.len() {
            let (x, z) = turn(self.cop_x[k] - centre[0], self.cop_z[k] - centre[1]);
            (out.cop_x[k], out.cop_z[k]) = (centre[0] + x, centre[1] + z);
            (out.fx[k], out.fz[k]) = turn(self.fx[k], self.fz[k]);
        }
        out
    }
}

/// (CoP x, CoP z, miss x, miss z, |F|) per sample, and the point aimed at.
fn lines(miss: f64) -> impl Strategy<Value = Lines> {
    let sample = (
        -0.3..0.3f64,
        -1.1..-0.8f64,
        -miss..miss + f64::EPSILON,
        -miss..miss + f64::EPSILON,
        10.0..2000.0f64,
    );
    (
        prop::collection::vec(sample, 3..40),
        -0.1..0.1f64,
        0.0..1.0f64,
    )
        .prop_map(|(samples, ip_x, ip_z)| {
            let mut l = Lines {
                cop_x: vec![],
                cop_z: vec![],
                fx: vec![],
                fz: vec![],
            };
            for (bx, bz, mx, mz, magnitude) in samples {
                let (dx, dz) = (ip_x + mx - bx, ip_z + mz - bz);
                let scale = magnitude / dx.hypot(dz);
                l.cop_x.push(bx);
                l.cop_z.push(bz);
                l.fx.push(scale * dx);
                l.fz.push(scale * dz);
            }
            l
        })
}

/// Largest turn of the rotation property, plus a margin [rad].
const WRAP_MARGIN: f64 = 0.35;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

proptest! {
    #[test]
    fn r2_never_exceeds_one(l in lines(0.3), ip_x in -1.0..1.0f64, ip_z in -3.0..2.0f64) {
        let r = r2_at(ip_x, ip_z, &l.cop_x, &l.cop_z, &l.fx, &l.fz).unwrap();
        prop_assert!(r.r2 <= 1.0, "R² = {}", r.r2);
        for method in METHODS {
            let fit = l.fit(method).unwrap();
            prop_assert!(fit.r2.r2 <= 1.0, "{method:?}: R² = {}", fit.r2.r2);
        }
    }

    #[test]
    fn lines_through_one_point_give_that_point_and_r2_one(
        l in lines(0.0),
        flips in prop::collection::vec(any::<bool>(), 40),
    ) {
        // Reversing a force keeps its line, so the lines still meet.
        let mut l = l;
        for (k, &flip) in flips.iter().enumerate().take(l.fx.len()) {
            if flip {
                (l.fx[k], l.fz[k]) = (-l.fx[k], -l.fz[k]);
            }
        }
        let want = {
            // The common point, recovered from the first two lines.
            let (a, b) = ((l.cop_x[0], l.cop_z[0], l.fx[0], l.fz[0]), (l.cop_x[1], l.cop_z[1], l.fx[1], l.fz[1]));
            let det = a.2 * b.3 - a.3 * b.2;
            prop_assume!(det.abs() > 1e-3 * a.2.hypot(a.3) * b.2.hypot(b.3));
            let t = ((b.0 - a.0) * b.3 - (b.1 - a.1) * b.2) / det;
            [a.0 + t * a.2, a.1 + t * a.3]
        };
        for method in METHODS {
            let fit = l.fit(method).unwrap();
            prop_assert!(close(fit.ip_x, want[0], 1e-7) && close(fit.ip_z, want[1], 1e-7),
                "{method:?}: {fit:?} vs {want:?}");
            prop_assert!((fit.r2.r2 - 1.0).abs() < 1e-9, "{method:?}: R² = {}", fit.r2.r2);
        }
    }

    #[test]
    fn rotating_every_force_about_the_ip_leaves_ip_and_r2_unchanged(
        l in lines(0.2),
        angle in -0.3..0.3f64, // below WRAP_MARGIN
    ) {
        for method in METHODS {
            let fit = l.fit(method).unwrap();
            let ip = [fit.ip_x, fit.ip_z];
            // R² compares line orientations in [0, π) (docs/metrics.md §2.4); the property holds
            // while no CoP→IP line turns across horizontal, where the orientation wraps.
            let clear = (0..l.fx.len()).all(|k| {
                let theta = line_orientation(ip[0] - l.cop_x[k], ip[1] - l.cop_z[k]);
                (WRAP_MARGIN..PI - WRAP_MARGIN).contains(&theta)
            });
            prop_assume!(clear);
            let turned = l.rotated(ip, angle).fit(method).unwrap();
            prop_assert!(close(turned.ip_x, ip[0], 1e-7) && close(turned.ip_z, ip[1], 1e-7),
                "{method:?}: {turned:?} vs {ip:?}");
            prop_assert!(close(turned.r2.r2, fit.r2.r2, 1e-9),
                "{method:?}: R² {} vs {}", turned.r2.r2, fit.r2.r2);
        }
    }

    #[test]
    fn ip_and_r2_do_not_depend_on_force_magnitudes(
        l in lines(0.2),
        factors in prop::collection::vec((1e-3..1e3f64, any::<bool>()), 40),
    ) {
        let mut scaled = l.clone();
        for (k, &(factor, flip)) in factors.iter().enumerate().take(l.fx.len()) {
            let f = if flip { -factor } else { factor };
            (scaled.fx[k], scaled.fz[k]) = (f * l.fx[k], f * l.fz[k]);
        }
        for method in METHODS {
            let (a, b) = (l.fit(method).unwrap(), scaled.fit(method).unwrap());
            prop_assert!(close(a.ip_x, b.ip_x, 1e-9) && close(a.ip_z, b.ip_z, 1e-9),
                "{method:?}: {a:?} vs {b:?}");
            prop_assert!(close(a.r2.r2, b.r2.r2, 1e-9), "{method:?}: R² {} vs {}", a.r2.r2, b.r2.r2);
        }
    }

    #[test]
    fn collision_fraction_lies_in_the_unit_interval(
        samples in prop::collection::vec(
            (-2000.0..2000.0f64, -2000.0..2000.0f64, -3.0..3.0f64, -3.0..3.0f64), 1..60),
        uniform in any::<bool>(),
    ) {
        let col = |i: usize| samples.iter().map(|s| [s.0, s.1, s.2, s.3][i]).collect::<Vec<f64>>();
        let weighting = if uniform { CollisionWeighting::Uniform } else { CollisionWeighting::ForceTimesSpeed };
        let c = collision_angles(&col(0), &col(1), &col(2), &col(3), weighting).unwrap();
        prop_assert!((0.0..=1.0).contains(&c.collision_fraction), "CF = {}", c.collision_fraction);
    }
}
