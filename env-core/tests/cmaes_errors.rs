//! Bad input gives a `CmaesError` that quotes the offending value, never a panic, and a
//! failed `tell` leaves the state untouched.

use env_core::optimize::cmaes::{
    minimize, BoxBounds, CmaesError, CmaesOptions, CmaesState, IpopOptions, MinimizeOptions,
    StrategyParams, TerminationOptions,
};
use nalgebra::DVector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn state(x0: &[f64], sigma: f64) -> Result<CmaesState, CmaesError> {
    CmaesState::new(
        StrategyParams::new(3, 7).unwrap(),
        x0,
        sigma,
        CmaesOptions::default(),
    )
}

#[test]
fn bad_x0_and_sigma_are_rejected_with_their_values() {
    let e = state(&[0.0; 2], 1.0).unwrap_err();
    assert_eq!(
        e.to_string(),
        "x0 has 2 coordinates but the strategy parameters are for dimension 3"
    );
    let e = state(&[0.0, f64::NAN, 1.0], 1.0).unwrap_err();
    assert_eq!(e.to_string(), "x0[1] = NaN is not finite");
    for sigma in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = state(&[0.0; 3], sigma).unwrap_err();
        assert!(matches!(e, CmaesError::InvalidSigma { .. }), "{e:?}");
        assert_eq!(
            e.to_string(),
            format!("sigma0 must be finite and > 0, got {sigma}")
        );
    }
}

#[test]
fn wrong_fitness_length_and_all_nan_are_rejected_and_leave_the_state_unchanged() {
    let mut es = state(&[1.0; 3], 0.5).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let before = (
        es.mean().clone(),
        es.sigma(),
        es.covariance().clone(),
        es.iteration(),
    );

    let g = es.ask(&mut rng);
    let e = es.tell(g, &[1.0; 6]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "got 6 fitness values for a generation of 7 candidates"
    );

    let g = es.ask(&mut rng);
    let e = es.tell(g, &[f64::NAN; 7]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "all 7 fitness values are NaN; nothing to rank"
    );

    let after = (
        es.mean().clone(),
        es.sigma(),
        es.covariance().clone(),
        es.iteration(),
    );
    assert_eq!(before, after);
    assert!(es.best().is_none());
}

#[test]
fn a_generation_sampled_before_the_last_tell_is_stale() {
    let mut es = state(&[1.0; 3], 0.5).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let old = es.ask(&mut rng);
    let fresh = es.ask(&mut rng);
    es.tell(fresh, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
        .unwrap();
    let e = es.tell(old, &[1.0; 7]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "generation was sampled at iteration 0 but the optimizer is at iteration 1"
    );
}

#[test]
fn malformed_injected_deviates_are_rejected() {
    let es = state(&[1.0; 3], 0.5).unwrap();
    let e = es
        .ask_with_deviates(vec![DVector::zeros(3); 6])
        .unwrap_err();
    assert_eq!(e.to_string(), "expected 7 deviate vectors (lambda), got 6");
    let mut z = vec![DVector::zeros(3); 7];
    z[4] = DVector::zeros(2);
    let e = es.ask_with_deviates(z).unwrap_err();
    assert_eq!(e.to_string(), "deviate vector 4 has length 2, expected 3");
    let mut z = vec![DVector::zeros(3); 7];
    z[2][1] = f64::INFINITY;
    let e = es.ask_with_deviates(z).unwrap_err();
    assert_eq!(e.to_string(), "deviate [2][1] = inf is not finite");
}

#[test]
fn x0_outside_bounds_and_mismatched_bounds_are_rejected() {
    let params = StrategyParams::new(3, 7).unwrap();
    let bounds = BoxBounds::new(vec![0.0; 3], vec![1.0; 3]).unwrap();
    let options = CmaesOptions {
        bounds: Some(bounds),
        ..Default::default()
    };
    let e = CmaesState::new(params.clone(), &[0.5, 1.5, 0.5], 0.1, options).unwrap_err();
    assert_eq!(
        e.to_string(),
        "point[1] = 1.5 lies outside its bounds [0, 1]"
    );
    let options = CmaesOptions {
        bounds: Some(BoxBounds::new(vec![0.0; 2], vec![1.0; 2]).unwrap()),
        ..Default::default()
    };
    let e = CmaesState::new(params, &[0.5; 3], 0.1, options).unwrap_err();
    assert_eq!(
        e.to_string(),
        "bounds have 2 lower and 2 upper values for dimension 3"
    );
}

#[test]
fn invalid_options_are_rejected_by_new_and_minimize() {
    let options = CmaesOptions {
        termination: TerminationOptions {
            tol_fun: f64::NAN,
            ..Default::default()
        },
        bounds: None,
    };
    let e =
        CmaesState::new(StrategyParams::new(3, 7).unwrap(), &[0.0; 3], 1.0, options).unwrap_err();
    assert_eq!(
        e.to_string(),
        "option tol_fun = NaN is invalid: must be >= 0 (and not NaN)"
    );

    let sphere = |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>();
    let options = MinimizeOptions {
        ipop: Some(IpopOptions {
            max_restarts: 2,
            inc_popsize: 0.5,
        }),
        ..Default::default()
    };
    let e = minimize(sphere, &[0.0; 3], 1.0, &options).unwrap_err();
    assert_eq!(
        e.to_string(),
        "option inc_popsize = 0.5 is invalid: must be >= 1"
    );
    let e = minimize(sphere, &[], 1.0, &MinimizeOptions::default()).unwrap_err();
    assert_eq!(e, CmaesError::InvalidDimension { dim: 0 });
    let options = MinimizeOptions {
        lambda: Some(1),
        ..Default::default()
    };
    let e = minimize(sphere, &[0.0; 3], 1.0, &options).unwrap_err();
    assert_eq!(e, CmaesError::PopulationTooSmall { lambda: 1 });
}
