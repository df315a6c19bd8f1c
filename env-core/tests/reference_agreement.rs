//! The production integrator agrees with the converged reference (RK4 at 10 µs) on speed, step
//! length and stride time within 1 % over a 20 s walk (issue 2; spec §7.3).

mod common;

use env_core::SimOptions;

#[test]
fn production_scheme_is_within_1_percent_of_the_rk4_reference_over_20_s() {
    let reference = common::walk(SimOptions::reference(), 20.0);
    let production = common::walk(SimOptions::default(), 20.0);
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
