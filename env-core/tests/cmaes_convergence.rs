//! Convergence on standard test functions (docs/metrics.md §7.4 steps 4 and 5), small enough
//! for CI. The 30-repetition budget statistics are in `examples/cmaes_budgets.rs`.

use env_core::optimize::cmaes::{
    minimize, BoxBounds, CmaesOptions, IpopOptions, MinimizeOptions, Termination,
    TerminationOptions,
};
use env_core::optimize::test_functions::{ellipsoid, rosenbrock, sphere};

fn target(ftarget: f64, seed: u64) -> MinimizeOptions {
    MinimizeOptions {
        seed,
        cmaes: CmaesOptions {
            termination: TerminationOptions {
                ftarget: Some(ftarget),
                ..Default::default()
            },
            bounds: None,
        },
        ..Default::default()
    }
}

#[test]
fn sphere_10d_reaches_1e_12_within_the_cmaes_crate_budget() {
    // pengowen123/cmaes asserts a mean below 2140 evaluations for this case (§7.4 step 5).
    let r = minimize(sphere, &[0.1; 10], 0.1, &target(1e-12, 1)).unwrap();
    assert!(r.best.f <= 1e-12, "{r:?}");
    assert!(
        r.best.evaluation < 2140,
        "took {} evaluations",
        r.best.evaluation
    );
    assert!(matches!(r.termination[0], Termination::FTarget { .. }));
}

#[test]
fn rosenbrock_4d_from_half_converges_within_2500_evaluations() {
    // purecma needs ~1700–1800 evaluations for this start (§7.4 step 3).
    let r = minimize(rosenbrock, &[0.5; 4], 0.5, &target(1e-12, 8)).unwrap();
    assert!(r.best.f <= 1e-12, "{r:?}");
    assert!(
        r.best.evaluation < 2500,
        "took {} evaluations",
        r.best.evaluation
    );
    for x in &r.best.x {
        assert!((x - 1.0).abs() < 1e-5, "{:?}", r.best.x);
    }
}

#[test]
fn ellipsoid_5d_is_solved_and_stops_on_tolfun_by_default() {
    let r = minimize(ellipsoid, &[1.0; 5], 1.0, &MinimizeOptions::default()).unwrap();
    assert!(r.best.f < 1e-10, "{r:?}");
    assert!(r.evaluations < 6000, "took {}", r.evaluations);
    assert!(
        r.termination
            .iter()
            .any(|t| matches!(t, Termination::TolFun { .. })),
        "{:?}",
        r.termination
    );
}

#[test]
fn rotated_ellipsoid_costs_about_as_much_as_axis_parallel() {
    // pycma's rotation-invariance doctest: evaluations within a factor 2 (§7.4 step 4).
    let n = 6;
    // A fixed rotation: product of Givens rotations.
    let mut rot = nalgebra::DMatrix::<f64>::identity(n, n);
    for i in 0..n - 1 {
        let a = 0.7 + 0.3 * i as f64;
        let mut g = nalgebra::DMatrix::<f64>::identity(n, n);
        g[(i, i)] = a.cos();
        g[(i + 1, i + 1)] = a.cos();
        g[(i, i + 1)] = -a.sin();
        g[(i + 1, i)] = a.sin();
        rot = g * rot;
    }
    let rotated = |x: &[f64]| {
        let y = &rot * nalgebra::DVector::from_column_slice(x);
        ellipsoid(y.as_slice())
    };
    let plain = minimize(ellipsoid, &[1.0; 6], 1.0, &target(1e-10, 3)).unwrap();
    let turned = minimize(rotated, &[1.0; 6], 1.0, &target(1e-10, 3)).unwrap();
    let (a, b) = (plain.best.evaluation as f64, turned.best.evaluation as f64);
    assert!(plain.best.f <= 1e-10 && turned.best.f <= 1e-10);
    assert!(a / b < 2.0 && b / a < 2.0, "{a} vs {b}");
}

#[test]
fn ipop_solves_rosenbrock_from_a_tiny_step_size() {
    // pycma doctest: 4-D Rosenbrock from −1, σ₀ = 0.01, 3 restarts -> f ≤ 1e-6 (§7.4 step 4).
    let options = MinimizeOptions {
        ipop: Some(IpopOptions {
            max_restarts: 3,
            ..Default::default()
        }),
        ..target(1e-8, 2)
    };
    let r = minimize(rosenbrock, &[-1.0; 4], 0.01, &options).unwrap();
    assert!(r.best.f <= 1e-6, "{r:?}");
    assert!(r.restarts <= 3);
    assert_eq!(r.lambda, 8 << r.restarts);
}

#[test]
fn bounded_optimum_on_the_boundary_is_found_and_candidates_stay_inside() {
    // min Σ (x_i − 2)² over [−1, 1]^3: the optimum is the corner x = 1.
    let shifted = |x: &[f64]| {
        assert!(
            x.iter().all(|v| (-1.0..=1.0).contains(v)),
            "candidate outside: {x:?}"
        );
        x.iter().map(|v| (v - 2.0).powi(2)).sum::<f64>()
    };
    let bounds = BoxBounds::new(vec![-1.0; 3], vec![1.0; 3]).unwrap();
    let options = MinimizeOptions {
        cmaes: CmaesOptions {
            bounds: Some(bounds),
            ..Default::default()
        },
        ..Default::default()
    };
    let r = minimize(shifted, &[0.0; 3], 0.5, &options).unwrap();
    for (x, m) in r.best.x.iter().zip(&r.mean) {
        assert!((x - 1.0).abs() < 1e-6, "{:?}", r.best.x);
        assert!(
            (-1.0..=1.0).contains(m) && (m - 1.0).abs() < 1e-4,
            "{:?}",
            r.mean
        );
    }
}

#[test]
fn nan_fitness_ranks_last_and_the_run_still_converges() {
    // NaN in half of the space around x0 (as a crashed simulation would give).
    let half_nan = |x: &[f64]| {
        if x[0] < 0.0 {
            f64::NAN
        } else {
            sphere(&[x[0] - 1.0, x[1], x[2]])
        }
    };
    let r = minimize(half_nan, &[0.0; 3], 0.5, &target(1e-12, 4)).unwrap();
    assert!(r.best.f <= 1e-12, "{r:?}");
}
