//! Exact replay of pycma's purecma on the 4-D Rosenbrock function (docs/metrics.md §7.4 step 2),
//! from `tests/fixtures/purecma_rosen4_seed8_first3iters.json`.
//!
//! Iterations 1 and 2 are replayed from the recorded deviates: purecma's lazy
//! eigendecomposition has not run yet, so B = I and D = I in both implementations and the
//! candidates agree to rounding. Before iteration 3 both decompose C; eigenvector signs may
//! differ, so the deviates are recovered from the recorded candidates with our own B and D
//! (and checked against the recorded ones up to a sign per axis).
//!
//! Fixture caveat: purecma updates `ps` and `pc` in place, so the fixture's three `ps`/`pc`
//! entries are the same list, i.e. the values after iteration 3. They are compared there only.

mod common;

use env_core::optimize::cmaes::{CmaesOptions, CmaesState, StrategyParams};
use env_core::optimize::test_functions::rosenbrock;
use nalgebra::{DMatrix, DVector};
use serde_json::Value;

fn fixture() -> Vec<Value> {
    let v: Value = common::fixture("purecma_rosen4_seed8_first3iters.json");
    v["iterations"].as_array().unwrap().clone()
}

fn vector(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vector).collect()
}

fn max_abs_diff(a: impl IntoIterator<Item = f64>, b: impl IntoIterator<Item = f64>) -> f64 {
    a.into_iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn start() -> CmaesState {
    let params = StrategyParams::purecma(4, 8).unwrap();
    CmaesState::new(params, &[0.5; 4], 0.5, CmaesOptions::default()).unwrap()
}

/// Asks with `z`, checks the candidates against the fixture, tells the recorded f-values and
/// checks mean, σ and C; returns the largest deviation seen.
fn replay(es: &mut CmaesState, it: &Value, z: Vec<DVector<f64>>) -> f64 {
    let generation = es.ask_with_deviates(z).unwrap();
    let recorded = matrix(&it["candidates"]);
    let mut worst = 0.0f64;
    for (x, want) in generation.candidates().iter().zip(&recorded) {
        worst = worst.max(max_abs_diff(x.iter().copied(), want.iter().copied()));
    }
    let f = vector(&it["fvalues"]);
    for (x, fx) in recorded.iter().zip(&f) {
        assert!(
            (rosenbrock(x) - fx).abs() <= 1e-12 * fx.abs(),
            "fixture f-values are Rosenbrock"
        );
    }
    es.tell(generation, &f).unwrap();
    worst = worst.max(max_abs_diff(
        es.mean().iter().copied(),
        vector(&it["xmean"]),
    ));
    worst = worst.max((es.sigma() - it["sigma"].as_f64().unwrap()).abs());
    let c = matrix(&it["C"]);
    worst.max(max_abs_diff(
        es.covariance().iter().copied(),
        (0..4)
            .flat_map(|j| (0..4).map(move |i| (i, j)))
            .map(|(i, j)| c[i][j]),
    ))
}

fn recorded_deviates(it: &Value) -> Vec<DVector<f64>> {
    vector(&it["normal_deviates"])
        .chunks(4)
        .map(DVector::from_column_slice)
        .collect()
}

#[test]
fn iteration_1_replays_purecma_to_1e_14() {
    let its = fixture();
    let mut es = start();
    let worst = replay(&mut es, &its[0], recorded_deviates(&its[0]));
    assert!(worst < 1e-14, "largest deviation {worst:e}");
    // The numbers quoted in docs/metrics.md §7.4.
    let m = [-0.0021151, 0.0149503, 0.4806360, 0.2040457];
    assert!(max_abs_diff(es.mean().iter().copied(), m) < 5e-8);
    assert!((es.sigma() - 0.4964251).abs() < 5e-8);
}

#[test]
fn iterations_2_and_3_replay_purecma_to_1e_14_across_the_lazy_eigendecomposition() {
    let its = fixture();
    let mut es = start();
    replay(&mut es, &its[0], recorded_deviates(&its[0]));
    // Iteration 2: purecma's eigensystem is still the identity (8 evaluations ≤ gap 8.6).
    assert_eq!(es.eigenvalues(), DVector::from_element(4, 1.0));
    let worst2 = replay(&mut es, &its[1], recorded_deviates(&its[1]));
    assert!(worst2 < 1e-14, "iteration 2: largest deviation {worst2:e}");

    // After 16 evaluations both decompose C; the fixture's iteration-3 eigenvalues are those.
    let ev = vector(&its[2]["C_eigenvalues"]);
    let ev_diff = max_abs_diff(es.eigenvalues().iter().copied(), ev.iter().copied());
    assert!(
        ev_diff < 1e-14,
        "eigenvalues {:?} vs {ev:?}",
        es.eigenvalues()
    );

    // Recover z_k = D⁻¹ Bᵀ (x_k − m)/σ from the recorded candidates.
    let b: DMatrix<f64> = es.eigenbasis().clone();
    let d = es.eigenvalues().map(f64::sqrt);
    let z: Vec<DVector<f64>> = matrix(&its[2]["candidates"])
        .iter()
        .map(|x| {
            let y = (DVector::from_column_slice(x) - es.mean()) / es.sigma();
            (b.transpose() * y).component_div(&d)
        })
        .collect();
    // ... which are purecma's deviates up to one sign per eigenvector.
    let recorded = recorded_deviates(&its[2]);
    for axis in 0..4 {
        let sign = (z[0][axis] / recorded[0][axis]).signum();
        for (zk, rk) in z.iter().zip(&recorded) {
            assert!(
                (zk[axis] - sign * rk[axis]).abs() < 1e-12,
                "axis {axis}: {} vs {}",
                zk[axis],
                rk[axis]
            );
        }
    }
    let worst3 = replay(&mut es, &its[2], z);
    assert!(worst3 < 1e-14, "iteration 3: largest deviation {worst3:e}");
    let ps = max_abs_diff(es.ps().iter().copied(), vector(&its[2]["ps"]));
    let pc = max_abs_diff(es.pc().iter().copied(), vector(&its[2]["pc"]));
    assert!(ps < 1e-14 && pc < 1e-14, "ps {ps:e}, pc {pc:e}");
    // docs/metrics.md §7.4: after iteration 3.
    let m = [0.3692274, 0.2204749, 0.6109512, 0.2347911];
    assert!(max_abs_diff(es.mean().iter().copied(), m) < 5e-8);
    assert!((es.sigma() - 0.4065366).abs() < 5e-8);
}
