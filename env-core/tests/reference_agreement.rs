//! The production integrators agree with the converged reference (RK4 at 10 µs) on speed, step
//! length and stride time within 1 % over a 20 s walk (issue 2; docs/model.md §8): the default
//! multirate scheme and semi-implicit Euler on the fine clock.

mod common;

use env_core::SimOptions;

#[test]
fn production_schemes_are_within_1_percent_of_the_rk4_reference_over_20_s() {
    let reference = common::walk(SimOptions::reference(), 20.0);
    for (name, options) in [
        ("default (multirate)", SimOptions::default()),
        ("fine", SimOptions::fine()),
    ] {
        eprintln!("{name}:");
        within_1_percent(&common::walk(options, 20.0), &reference);
    }
}

fn within_1_percent(production: &env_core::GaitSummary, reference: &env_core::GaitSummary) {
    assert!(!reference.fell && !production.fell);
    for (what, p, r) in [
        ("speed", production.speed_mps, reference.speed_mps),
        (
            "step length",
            production.step_length_m,
            reference.step_length_m,
        ),
        (
            "stride time",
            production.stride_time_s,
            reference.stride_time_s,
        ),
    ] {
        let (p, r) = (p.unwrap(), r.unwrap());
        let e = common::rel(p, r);
        eprintln!(
            "{what}: production {p:.5}, reference {r:.5}, error {:.3} %",
            100.0 * e
        );
        assert!(e < 0.01, "{what}: {p} vs reference {r}");
    }
}
