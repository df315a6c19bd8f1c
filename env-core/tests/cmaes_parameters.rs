//! Strategy parameters against `tests/fixtures/cmaes_tutorial2016_parameters.json`
//! (docs/metrics.md §7.2, §7.4 step 1).

mod common;

use env_core::optimize::cmaes::{CmaesError, StrategyParams};
use serde_json::Value;

fn fixture() -> Vec<Value> {
    common::fixture("cmaes_tutorial2016_parameters.json")
}

fn num(row: &Value, key: &str) -> f64 {
    row[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {row}"))
}

#[test]
fn tutorial2016_parameters_match_fixture_to_1e_8() {
    let rows = fixture();
    assert_eq!(rows.len(), 9, "n in {{2,3,4,5,10,20,30,40,50}}");
    for row in &rows {
        let n = num(row, "n") as usize;
        let lam = num(row, "lam") as usize;
        assert_eq!(
            StrategyParams::default_lambda(n),
            lam,
            "default lambda, n = {n}"
        );
        let p = StrategyParams::new(n, lam).unwrap();
        assert_eq!(p.mu(), num(row, "mu") as usize, "mu, n = {n}");
        let scalars = [
            ("mueff", p.mueff()),
            ("mueff_minus", p.mueff_minus()),
            ("c1", p.c1()),
            ("cmu", p.cmu()),
            ("cs", p.cs()),
            ("ds", p.damps()),
            ("cc", p.cc()),
            ("chiN", p.chi_n()),
            ("alpha_mu_minus", p.alpha_mu_minus()),
            ("alpha_mueff_minus", p.alpha_mueff_minus()),
            ("alpha_posdef_minus", p.alpha_posdef_minus()),
            ("sum_w", p.sum_weights()),
        ];
        for (key, got) in scalars {
            let want = num(row, key);
            assert!(
                (got - want).abs() < 1e-8,
                "n = {n}, {key}: got {got}, fixture {want}"
            );
        }
        let want: Vec<f64> = row["weights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(p.weights().len(), want.len(), "n = {n}");
        for (i, (got, want)) in p.weights().iter().zip(&want).enumerate() {
            assert!(
                (got - want).abs() < 1e-8,
                "n = {n}, w[{i}]: got {got}, fixture {want}"
            );
        }
    }
}

#[test]
fn zero_decay_holds_for_default_population() {
    // Σw = −c₁/c_μ when the zero-decay limit α_μ⁻ is the smallest (docs/metrics.md §7.2, n = 4).
    let p = StrategyParams::new(4, 8).unwrap();
    assert!((p.sum_weights() + p.c1() / p.cmu()).abs() < 1e-14);
    assert!((p.sum_weights() + 1.018602).abs() < 1e-6);
}

#[test]
fn bad_dimension_and_population_are_errors_quoting_values() {
    let e = StrategyParams::new(0, 8).unwrap_err();
    assert_eq!(e, CmaesError::InvalidDimension { dim: 0 });
    assert_eq!(e.to_string(), "dimension must be at least 1, got 0");
    let e = StrategyParams::new(3, 1).unwrap_err();
    assert_eq!(
        e.to_string(),
        "population size lambda must be at least 2, got 1"
    );
    assert!(StrategyParams::purecma(3, 0).is_err());
}
