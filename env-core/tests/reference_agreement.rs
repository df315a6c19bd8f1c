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
use env_core::sim::Scheme;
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
/// RK4 reference value, the non-IP gaits' within 10 % of it. The RK4 values are those of `vpp
/// evaluate --params FILE --scheme rk4 --json` for the issue-4 gaits (results/README.md) and of
/// the README's `vpp paper-table --scheme rk4` for the study's.
///
/// A non-IP gait's R² is the ratio of two nearly equal sums and moves by units with any change
/// of integrator (docs/model.md §8.5): under the default's six nearest clocks (one contact,
/// quiet or muscle substep more or fewer) leg 7's single walks scatter from −16 % to +4 % of
/// its RK4 value, so one walk inside 10 % is a draw. Their gate is the median of the default
/// and those six walks, every one of them steady.
#[test]
fn committed_gaits_keep_their_character_under_the_default_scheme() {
    for (name, rk4_r2, tolerance) in [
        ("ip_gait.json", 0.9622, 0.02),
        ("study17/ip_125_best.json", 0.979, 0.02),
    ] {
        let r2 = steady_r2(name, SimOptions::default());
        assert!(
            (r2 - rk4_r2).abs() <= tolerance,
            "{name}: R² {r2} vs RK4 {rk4_r2}"
        );
    }
    for (name, rk4_r2) in [
        ("non_ip_gait.json", -102.15),
        ("study17/non_ip_leg7_best.json", -1002.523),
    ] {
        let mut r2: Vec<f64> = default_and_nearest_clocks()
            .into_iter()
            .map(|options| steady_r2(name, options))
            .collect();
        r2.sort_by(f64::total_cmp);
        let median = r2[r2.len() / 2];
        eprintln!("{name}: median R² {median:.4} of {r2:?}");
        assert!(
            (median - rk4_r2).abs() <= 0.1 * rk4_r2.abs(),
            "{name}: median R² {median} vs RK4 {rk4_r2}"
        );
    }
}

/// R² of committed gait `name` walked under `options`, which must be steady.
fn steady_r2(name: &str, options: SimOptions) -> f64 {
    let scheme = options.scheme;
    let episode = walk_model(committed(name), options);
    let m = episode.metrics.as_ref().expect("metrics");
    eprintln!("{name}: R² {:.4}, steady {} ({scheme:?})", m.r2, m.steady);
    assert!(!episode.summary.fell && m.steady, "{name} is not steady");
    m.r2
}

/// The default options and the six with one contact, quiet or muscle substep more or fewer.
fn default_and_nearest_clocks() -> Vec<SimOptions> {
    let default = SimOptions::default();
    let Scheme::Multirate {
        substeps,
        muscle_substeps,
        quiet_substeps: Some(quiet),
    } = default.scheme
    else {
        panic!("the default is multirate with quiet steps")
    };
    let clocks = |substeps, muscle_substeps, quiet| SimOptions {
        scheme: Scheme::Multirate {
            substeps,
            muscle_substeps,
            quiet_substeps: Some(quiet),
        },
        ..SimOptions::default()
    };
    vec![
        clocks(substeps, muscle_substeps, quiet),
        clocks(substeps - 1, muscle_substeps, quiet),
        clocks(substeps + 1, muscle_substeps, quiet),
        clocks(substeps, muscle_substeps - 1, quiet),
        clocks(substeps, muscle_substeps + 1, quiet),
        clocks(substeps, muscle_substeps, quiet - 1),
        clocks(substeps, muscle_substeps, quiet + 1),
    ]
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
