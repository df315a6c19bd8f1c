//! Evaluation budgets of the built-in CMA-ES over 30 seeds, against the reference numbers of
//! docs/metrics.md §7.4 (steps 3 and 5). A statistical check, too slow and too noisy for CI.
//!
//! Typical usage:
//!
//! ```text
//! cargo run --release -p env-core --example cmaes_budgets
//! ```
//!
//! Part 1 runs the purecma-compatible modes with purecma's stopping rule and compares the
//! median evaluations with purecma's doctest numbers (one seed of Python's `random`) and with
//! the median of purecma itself over `random.seed(1..=200)`, measured once when this example
//! was written (pycma 4.4.0's `purecma.py` 3.0.0). Over those 200 seeds purecma reached
//! f < 1e-12 in 200 runs on Rosenbrock, f < 1e-13 in 122 with active weights (one run ended in
//! the local minimum f ≈ 3.7) and f < 1e-13 in 200 on the ellipsoid. Part 2 runs the default (Hansen 2016 tutorial, active) parameters on the
//! `cmaes` crate's benchmark (x0 = 0.1·1, σ0 = 0.1, target 1e-12): its tests assert a mean below
//! the listed number of evaluations and a maximum below twice that mean.

use env_core::optimize::cmaes::{
    minimize, CmaesOptions, MinimizeOptions, ParameterSet, StrategyParams, TerminationOptions,
};
use env_core::optimize::test_functions::{ellipsoid, ellipsoid_cmaes_crate, rosenbrock, sphere};

const REPETITIONS: u64 = 30;

/// A benchmark objective.
type Objective = fn(&[f64]) -> f64;

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    if s.len() % 2 == 1 {
        s[m]
    } else {
        (s[m - 1] + s[m]) / 2.0
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// Per-seed outcomes of one case.
struct Runs {
    stop_evals: Vec<f64>,
    best_evals: Vec<f64>,
    best_f: Vec<f64>,
}

fn repeat(f: Objective, x0: &[f64], sigma0: f64, options: impl Fn(u64) -> MinimizeOptions) -> Runs {
    let mut runs = Runs {
        stop_evals: vec![],
        best_evals: vec![],
        best_f: vec![],
    };
    for seed in 1..=REPETITIONS {
        let r = minimize(f, x0, sigma0, &options(seed)).unwrap();
        runs.stop_evals.push(r.evaluations as f64);
        runs.best_evals.push(r.best.evaluation as f64);
        runs.best_f.push(r.best.f);
    }
    runs
}

/// A case of part 1.
struct PurecmaCase {
    name: &'static str,
    set: ParameterSet,
    f: Objective,
    x0: Vec<f64>,
    sigma0: f64,
    lambda: usize,
    /// Evaluations: doctest stop, doctest best, purecma median stop, purecma median best.
    reference: [f64; 4],
    /// The f-value the doctest asserts.
    f_bound: f64,
}

/// Part 1: purecma modes with purecma's stopping rule.
fn purecma_case(case: &PurecmaCase) {
    let PurecmaCase {
        name,
        set,
        f,
        ref x0,
        sigma0,
        lambda,
        reference,
        f_bound,
    } = *case;
    let n = x0.len();
    // purecma computes maxfevals from its default λ, also when λ is replaced afterwards.
    let termination = TerminationOptions::purecma(n, StrategyParams::default_lambda(n));
    let runs = repeat(f, x0, sigma0, |seed| MinimizeOptions {
        set,
        lambda: Some(lambda),
        seed,
        cmaes: CmaesOptions {
            termination: termination.clone(),
            bounds: None,
        },
        ipop: None,
    });
    let [doc_stop, doc_best, ref_stop, ref_best] = reference;
    let (stop, best) = (median(&runs.stop_evals), median(&runs.best_evals));
    let reached = runs.best_f.iter().filter(|&&f| f < f_bound).count();
    println!(
        "{name:<28} stop {stop:>7.0} (doc {doc_stop:>5.0}, purecma median {ref_stop:>5.0}, {:+5.1} %)  \
         best@ {best:>7.0} (doc {doc_best:>5.0}, purecma median {ref_best:>5.0}, {:+5.1} %)  \
         f < {f_bound:.0e}: {reached}/{REPETITIONS} (worst {:.1e})",
        100.0 * (stop / ref_stop - 1.0),
        100.0 * (best / ref_best - 1.0),
        max(&runs.best_f),
    );
}

/// Part 2: default parameters on the `cmaes` crate's benchmark.
fn crate_case(name: &str, f: Objective, n: usize, mean_bound: f64) {
    let runs = repeat(f, &vec![0.1; n], 0.1, |seed| MinimizeOptions {
        seed,
        cmaes: CmaesOptions {
            termination: TerminationOptions {
                ftarget: Some(1e-12),
                ..Default::default()
            },
            bounds: None,
        },
        ..Default::default()
    });
    let failures = runs.best_f.iter().filter(|&&f| f > 1e-12).count();
    let evals: Vec<f64> = runs.best_evals;
    let (avg, med, top) = (mean(&evals), median(&evals), max(&evals));
    let verdict = if avg < mean_bound && top < 2.0 * avg {
        "ok"
    } else {
        "ABOVE"
    };
    println!(
        "{name:<16} n = {n:>2}: mean {avg:>7.0}  median {med:>7.0}  max {top:>7.0}  \
         (crate bound: mean < {mean_bound:>5.0}, max < 2 mean) {verdict}, \
         {failures} of {REPETITIONS} missed 1e-12",
    );
}

fn main() {
    println!("Part 1: purecma-compatible modes, purecma stopping rule, {REPETITIONS} seeds");
    let cases = [
        PurecmaCase {
            name: "rosen 4-D, purecma",
            set: ParameterSet::PureCma,
            f: rosenbrock,
            x0: vec![0.5; 4],
            sigma0: 0.5,
            lambda: 8,
            reference: [1712.0, 1704.0, 1816.0, 1800.0],
            f_bound: 1e-12,
        },
        PurecmaCase {
            name: "rosen 4-D, purecma active",
            set: ParameterSet::PureCmaActive,
            f: rosenbrock,
            x0: vec![0.5; 4],
            sigma0: 0.5,
            lambda: 8,
            reference: [1592.0, 1584.0, 1520.0, 1508.0],
            f_bound: 1e-13,
        },
        PurecmaCase {
            name: "elli 3-D lambda 300, active",
            set: ParameterSet::PureCmaActive,
            f: ellipsoid,
            x0: vec![1.0; 3],
            sigma0: 1.0,
            lambda: 300,
            reference: [9300.0, 9300.0, 9600.0, 9600.0],
            f_bound: 1e-13,
        },
    ];
    for case in &cases {
        purecma_case(case);
    }

    println!("\nPart 2: default parameters (tutorial 2016, active), x0 = 0.1, sigma0 = 0.1");
    let crate_cases: [(&str, Objective, usize, f64); 8] = [
        ("sphere", sphere, 3, 700.0),
        ("sphere", sphere, 10, 2140.0),
        ("sphere", sphere, 30, 5730.0),
        ("ellipsoid 1e6", ellipsoid_cmaes_crate, 3, 940.0),
        ("ellipsoid 1e6", ellipsoid_cmaes_crate, 10, 4500.0),
        ("ellipsoid 1e6", ellipsoid_cmaes_crate, 30, 29000.0),
        ("rosenbrock", rosenbrock, 3, 1320.0),
        ("rosenbrock", rosenbrock, 10, 6060.0),
    ];
    for (name, f, n, bound) in crate_cases {
        crate_case(name, f, n, bound);
    }
}
