//! Each stopping criterion fires in the situation it is meant for (docs/metrics.md §7.3).

use env_core::optimize::cmaes::{
    CmaesOptions, CmaesState, ParameterSet, StrategyParams, Termination, TerminationOptions,
};
use env_core::optimize::test_functions::sphere;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Runs ask/tell until some criterion fires (or 20 000 iterations) and returns them.
fn run(
    dim: usize,
    x0: f64,
    sigma0: f64,
    termination: TerminationOptions,
    mut f: impl FnMut(&[f64]) -> f64,
) -> (CmaesState, Vec<Termination>) {
    let params = StrategyParams::new(dim, StrategyParams::default_lambda(dim)).unwrap();
    let options = CmaesOptions {
        termination,
        bounds: None,
    };
    let mut es = CmaesState::new(params, &vec![x0; dim], sigma0, options).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    assert!(es.stop().is_empty(), "nothing fires before the first tell");
    for _ in 0..20_000 {
        let g = es.ask(&mut rng);
        let fit: Vec<f64> = g.candidates().iter().map(|x| f(x.as_slice())).collect();
        es.tell(g, &fit).unwrap();
        let stop = es.stop();
        if !stop.is_empty() {
            return (es, stop);
        }
    }
    panic!("no criterion fired");
}

fn only_tol(set: impl FnOnce(&mut TerminationOptions)) -> TerminationOptions {
    let mut t = TerminationOptions {
        tol_fun: 0.0,
        tol_fun_hist: 0.0,
        tol_x: 0.0,
        tol_stagnation: Some(0),
        tol_condition_cov: f64::INFINITY,
        tol_fac_up_x: f64::INFINITY,
        tol_up_sigma: f64::INFINITY,
        tol_flat_fitness: usize::MAX,
        no_effect_axis: false,
        no_effect_coord: false,
        max_iter: Some(usize::MAX),
        ..Default::default()
    };
    set(&mut t);
    t
}

#[test]
fn default_run_on_sphere_stops_on_tolfun_below_1e_11() {
    let (es, stop) = run(4, 1.0, 1.0, TerminationOptions::default(), sphere);
    assert!(
        matches!(stop[0], Termination::TolFun { range } if range < 1e-11),
        "{stop:?}"
    );
    assert!(es.best().unwrap().f < 1e-11);
}

#[test]
fn maxiter_and_maxfevals_fire_exactly_at_their_limits() {
    let (es, stop) = run(3, 1.0, 1.0, only_tol(|t| t.max_iter = Some(13)), sphere);
    assert_eq!(stop, vec![Termination::MaxIter { limit: 13 }]);
    assert_eq!(es.iteration(), 13);
    let (es, stop) = run(3, 1.0, 1.0, only_tol(|t| t.max_fevals = Some(50)), sphere);
    assert_eq!(stop, vec![Termination::MaxFevals { limit: 50 }]);
    assert_eq!(es.evaluations(), 56); // 8 generations of λ = 7
}

#[test]
fn ftarget_fires_once_the_best_is_below_it() {
    let (es, stop) = run(3, 1.0, 1.0, only_tol(|t| t.ftarget = Some(1e-4)), sphere);
    let best = es.best().unwrap().f;
    assert_eq!(stop, vec![Termination::FTarget { target: 1e-4, best }]);
    assert!(best <= 1e-4);
}

#[test]
fn tolx_fires_when_all_coordinate_stds_are_tiny() {
    let (es, stop) = run(3, 1.0, 1.0, only_tol(|t| t.tol_x = 1e-9), sphere);
    assert!(
        matches!(stop[0], Termination::TolX { max_std } if max_std < 1e-9),
        "{stop:?}"
    );
    assert!(es.stds().iter().all(|&s| s < 1e-9));
}

#[test]
fn tolfunhist_fires_on_a_flat_history_of_best_values() {
    // Quantised f: the best value stops changing long before σ is small.
    let step = |x: &[f64]| (sphere(x) * 1e3).floor();
    let (es, stop) = run(3, 1.0, 1.0, only_tol(|t| t.tol_fun_hist = 1e-12), step);
    assert!(
        matches!(stop[0], Termination::TolFunHist { .. }),
        "{stop:?}"
    );
    assert!(es.iteration() > 10);
}

#[test]
fn flat_fitness_fires_after_two_flat_iterations() {
    let (es, stop) = run(3, 1.0, 1.0, only_tol(|t| t.tol_flat_fitness = 1), |_| 1.0);
    assert_eq!(stop, vec![Termination::TolFlatFitness { iterations: 2 }]);
    assert_eq!(es.iteration(), 2);
}

#[test]
fn condition_fires_on_an_ill_conditioned_ellipsoid() {
    let elli = |x: &[f64]| x[0] * x[0] + 1e8 * x[1] * x[1];
    let (es, stop) = run(2, 1.0, 1.0, only_tol(|t| t.tol_condition_cov = 1e6), elli);
    assert!(matches!(stop[0], Termination::ConditionCov { condition } if condition > 1e6));
    let ev = es.eigenvalues();
    assert!(ev[1] / ev[0] > 1e6, "{ev:?}");
}

#[test]
fn noeffectcoord_fires_when_steps_vanish_against_the_mean() {
    let (_, stop) = run(3, 1e20, 1.0, only_tol(|t| t.no_effect_coord = true), sphere);
    assert_eq!(
        stop,
        vec![Termination::NoEffectCoord {
            coords: vec![0, 1, 2]
        }]
    );
}

#[test]
fn noeffectaxis_fires_when_a_principal_axis_step_vanishes() {
    let (_, stop) = run(3, 1e20, 1.0, only_tol(|t| t.no_effect_axis = true), sphere);
    assert!(
        matches!(stop[0], Termination::NoEffectAxis { .. }),
        "{stop:?}"
    );
}

#[test]
fn tolfacupx_fires_when_sigma_was_far_too_small() {
    // Linear slope: σ grows without bound.
    let (_, stop) = run(3, 0.0, 1e-6, only_tol(|t| t.tol_fac_up_x = 1e3), |x| x[0]);
    assert!(matches!(stop[0], Termination::TolFacUpX { max_std } if max_std > 1e-3));
}

#[test]
fn tolstagnation_fires_on_pure_noise() {
    let mut noise = ChaCha8Rng::seed_from_u64(99);
    let (es, stop) = run(
        2,
        0.0,
        1.0,
        only_tol(|t| t.tol_stagnation = None),
        move |_| noise.random::<f64>(),
    );
    assert_eq!(stop, vec![Termination::TolStagnation { iterations: 147 }]);
    assert!(
        es.iteration() > 500,
        "needs > 100 records of every 5th iteration"
    );
}

#[test]
fn purecma_termination_stops_on_current_range_only() {
    let params = StrategyParams::with_set(4, 8, ParameterSet::PureCma).unwrap();
    let t = TerminationOptions::purecma(4, 8);
    assert_eq!(t.max_fevals, Some(21589)); // ⌈100·8 + 150·49·√8⌉ = ⌈21588.9⌉
    let mut es = CmaesState::new(
        params,
        &[0.5; 4],
        0.5,
        CmaesOptions {
            termination: t,
            bounds: None,
        },
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    while es.stop().is_empty() {
        let g = es.ask(&mut rng);
        let f: Vec<f64> = g
            .candidates()
            .iter()
            .map(|x| sphere(x.as_slice()))
            .collect();
        es.tell(g, &f).unwrap();
    }
    assert!(matches!(es.stop()[0], Termination::TolFun { range } if range < 1e-12));
}
