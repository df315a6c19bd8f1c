//! Same seed, same result: bit for bit, whatever the rayon thread count.

use env_core::optimize::cmaes::{
    minimize, CmaesOptions, CmaesState, IpopOptions, MinimizeOptions, MinimizeResult,
    StrategyParams, TerminationOptions,
};
use env_core::optimize::test_functions::rastrigin;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn options(seed: u64) -> MinimizeOptions {
    MinimizeOptions {
        seed,
        cmaes: CmaesOptions {
            termination: TerminationOptions {
                max_fevals: Some(6000),
                ..Default::default()
            },
            bounds: None,
        },
        ipop: Some(IpopOptions::default()),
        ..Default::default()
    }
}

fn run_on_threads(threads: usize, seed: u64) -> MinimizeResult {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| minimize(rastrigin, &[3.0; 5], 2.0, &options(seed)).unwrap())
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn same_seed_is_bit_identical_on_1_and_2_threads() {
    let one = run_on_threads(1, 11);
    let two = run_on_threads(2, 11);
    assert!(one.restarts >= 1, "the run should exercise IPOP: {one:?}");
    assert_eq!(bits(&one.best.x), bits(&two.best.x));
    assert_eq!(one.best.f.to_bits(), two.best.f.to_bits());
    assert_eq!(bits(&one.mean), bits(&two.mean));
    assert_eq!(bits(&one.stds), bits(&two.stds));
    assert_eq!(
        (
            one.evaluations,
            one.iterations,
            one.restarts,
            one.best.evaluation
        ),
        (
            two.evaluations,
            two.iterations,
            two.restarts,
            two.best.evaluation
        )
    );
}

#[test]
fn different_seeds_give_different_runs() {
    let a = run_on_threads(1, 11);
    let b = run_on_threads(1, 12);
    assert_ne!(bits(&a.mean), bits(&b.mean));
}

#[test]
fn ask_tell_with_a_seeded_rng_is_reproducible() {
    let run = || {
        let params = StrategyParams::new(4, 8).unwrap();
        let mut es = CmaesState::new(params, &[1.0; 4], 0.3, CmaesOptions::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..50 {
            let g = es.ask(&mut rng);
            let f: Vec<f64> = g
                .candidates()
                .iter()
                .map(|x| rastrigin(x.as_slice()))
                .collect();
            es.tell(g, &f).unwrap();
        }
        (
            bits(es.mean().as_slice()),
            es.sigma().to_bits(),
            bits(es.covariance().as_slice()),
        )
    };
    assert_eq!(run(), run());
}
