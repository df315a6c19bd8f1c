//! The production integrators agree with the converged reference (RK4 at 10 µs) over a 20 s
//! walk by the fidelity gates of docs/model.md §8.5 (issues 2 and 18): speed, step length and
//! stride time within 1 %, and R² of estimator A and the collision fraction within 0.01
//! (docs/metrics.md §2-§3), for the default multirate scheme and semi-implicit Euler on the
//! fine clock. `vpp bench` prints the same errors with the real-time factors. The default scheme
//! must also keep the study's committed gaits what the study says they are, and the step-downs
//! the protocol finds (issue 18's remaining gates).

use std::path::Path;

use env_core::analysis::{
    simulate_with_metrics, stepdown, AnalysisOptions, Episode, StepDownOptions, StrideMetrics,
};
use env_core::{Model, SimOptions};

/// Relative gate on speed, step length and stride time.
const RELATIVE: f64 = 0.01;
/// Absolute gate on R² and the collision fraction.
const ABSOLUTE: f64 = 0.01;

#[test]
fn production_schemes_pass_the_fidelity_gates_against_the_rk4_reference_over_20_s() {
    let reference = walk(SimOptions::reference());
    for (name, options) in [
        ("default (multirate)", SimOptions::default()),
        ("fine", SimOptions::fine()),
    ] {
        eprintln!("{name}:");
        within_gates(&walk(options), &reference);
    }
}

/// A committed gait of `results/`.
fn committed(name: &str) -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../results")
        .join(name);
    Model::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The committed gaits under the default scheme: steady, the IP gaits' R² within 0.02 of their
/// RK4 reference value, the non-IP gaits' within 10 % of it (their R² is the ratio of two nearly
/// equal sums and moves by units with any change of integrator, docs/model.md §8.5). The RK4
/// values are those of `vpp evaluate --params FILE --scheme rk4 --json` for the issue-4 gaits
/// (results/README.md) and of the README's `vpp paper-table --scheme rk4` for the study's.
#[test]
fn committed_gaits_keep_their_character_under_the_default_scheme() {
    for (name, rk4_r2, tolerance) in [
        ("ip_gait.json", 0.9622, 0.02),
        ("study17/ip_125_best.json", 0.979, 0.02),
        ("non_ip_gait.json", -102.15, 10.2),
        ("study17/non_ip_leg7_best.json", -1002.523, 100.3),
    ] {
        let episode = walk_model(committed(name), SimOptions::default());
        let m = episode.metrics.as_ref().expect("metrics");
        eprintln!("{name}: R² {:.4} (RK4 {rk4_r2}), steady {}", m.r2, m.steady);
        assert!(!episode.summary.fell && m.steady, "{name} is not steady");
        assert!(
            (m.r2 - rk4_r2).abs() <= tolerance,
            "{name}: R² {} vs RK4 {rk4_r2}",
            m.r2
        );
    }
}

/// The step-down protocol (1 cm steps) finds under the default scheme what it found when the
/// gates were set: 3 cm for the default gait (the paper's), 4 cm for the IP gait and 2 cm for
/// the non-IP gait of `results/`.
#[test]
fn step_downs_stay_those_of_the_gates() {
    for (model, recovered, fails) in [
        (Model::default(), 0.03, 0.04),
        (committed("ip_gait.json"), 0.04, 0.05),
        (committed("non_ip_gait.json"), 0.02, 0.03),
    ] {
        let options = StepDownOptions {
            max_height: fails,
            ..StepDownOptions::default()
        };
        let report = stepdown(&model, &SimOptions::default(), &options).unwrap();
        assert_eq!(report.max_recovered_m, recovered, "{report:?}");
        assert_eq!(report.first_failure_m, Some(fails), "{report:?}");
    }
}

/// A recorded 20 s walk of the default model with its gait metrics.
fn walk(options: SimOptions) -> Episode {
    walk_model(Model::default(), options)
}

/// A recorded 20 s walk of `model` with its gait metrics.
fn walk_model(model: Model, options: SimOptions) -> Episode {
    let mut ignore = |_: &StrideMetrics| {};
    simulate_with_metrics(
        model,
        SimOptions {
            record_interval: Some(1e-3),
            ..options
        },
        &AnalysisOptions::default(),
        20.0,
        &mut ignore,
    )
    .expect("valid model and options")
}

fn within_gates(production: &Episode, reference: &Episode) {
    let (p, r) = (&production.summary, &reference.summary);
    assert!(!r.fell && !p.fell);
    for (what, p, r) in [
        ("speed", p.speed_mps, r.speed_mps),
        ("step length", p.step_length_m, r.step_length_m),
        ("stride time", p.stride_time_s, r.stride_time_s),
    ] {
        let (p, r) = (p.expect(what), r.expect(what));
        let e = (p - r).abs() / r.abs();
        eprintln!(
            "{what}: production {p:.5}, reference {r:.5}, error {:.3} %",
            100.0 * e
        );
        assert!(e < RELATIVE, "{what}: {p} vs reference {r}");
    }
    let (pm, rm) = (
        production.metrics.as_ref().expect("production metrics"),
        reference.metrics.as_ref().expect("reference metrics"),
    );
    for (what, p, r) in [
        ("R² (estimator A)", pm.r2, rm.r2),
        (
            "collision fraction",
            pm.collision_fraction,
            rm.collision_fraction,
        ),
    ] {
        eprintln!(
            "{what}: production {p:.4}, reference {r:.4}, error {:+.4}",
            p - r
        );
        assert!((p - r).abs() <= ABSOLUTE, "{what}: {p} vs reference {r}");
    }
}
