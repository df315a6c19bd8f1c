//! Property tests: invariances that must hold for any input.

use env_core::optimize::cmaes::{BoxBounds, CmaesOptions, CmaesState, StrategyParams};
use env_core::optimize::test_functions::rosenbrock;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Mean, σ and C (as bits) after `iterations` generations on `g ∘ rosenbrock`.
fn run(seed: u64, iterations: usize, g: impl Fn(f64) -> f64) -> Vec<u64> {
    let params = StrategyParams::new(3, 7).unwrap();
    let mut es = CmaesState::new(params, &[0.3; 3], 0.4, CmaesOptions::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..iterations {
        let generation = es.ask(&mut rng);
        let f: Vec<f64> = generation
            .candidates()
            .iter()
            .map(|x| g(rosenbrock(x.as_slice())))
            .collect();
        es.tell(generation, &f).unwrap();
    }
    let mut bits: Vec<u64> = es.mean().iter().map(|v| v.to_bits()).collect();
    bits.push(es.sigma().to_bits());
    bits.extend(es.covariance().iter().map(|v| v.to_bits()));
    bits
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn only_the_ranking_of_f_matters(seed in 0u64..1000, a in 0.1f64..10.0, b in -5.0f64..5.0) {
        let plain = run(seed, 15, |f| f);
        // Strictly increasing transforms that keep every f-value finite and distinct here.
        prop_assert_eq!(&plain, &run(seed, 15, |f| a * f + b));
        prop_assert_eq!(&plain, &run(seed, 15, |f| (1.0 + f).ln()));
    }

    #[test]
    fn bound_transform_lands_in_the_box(
        lb in -1e3f64..1e3,
        width in 1e-3f64..1e3,
        x in -1e6f64..1e6,
    ) {
        let ub = lb + width;
        let b = BoxBounds::new(vec![lb], vec![ub]).unwrap();
        let y = b.transform(&[x]).unwrap()[0];
        prop_assert!(lb <= y && y <= ub, "{} -> {} outside [{}, {}]", x, y, lb, ub);
    }

    #[test]
    fn inverse_then_transform_is_the_identity_on_the_box(
        lb in -1e3f64..1e3,
        width in 1e-2f64..1e3,
        t in 0.0f64..=1.0,
    ) {
        let ub = lb + width;
        let b = BoxBounds::new(vec![lb], vec![ub]).unwrap();
        let y = lb + t * width;
        let back = b.transform(&b.inverse(&[y]).unwrap()).unwrap()[0];
        prop_assert!((back - y).abs() <= 1e-9 * (1.0 + y.abs()), "{} -> {}", y, back);
    }
}
