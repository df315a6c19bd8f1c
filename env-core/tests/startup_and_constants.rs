//! Deterministic implementation checks of docs/model.md §11: constants and the start-up transient
//! of the stimulations at 5, 10 and 20 ms.

use env_core::params::{Muscle, GRAVITY};
use env_core::{Model, SimOptions, Walker};

#[test]
fn derived_constants_match_the_check_values() {
    let m = Model::default();
    assert!((m.body.total_mass() - 80.0).abs() < 1e-12);
    assert!((m.ground.k_y - m.body.total_mass() * GRAVITY / 0.01).abs() < 1e-9);
    assert!((m.ground.k_x - m.body.total_mass() * GRAVITY / 0.1).abs() < 1e-9);
    assert!((m.ground.k_y - 78_480.0).abs() < 1e-9 && (m.ground.k_x - 7_848.0).abs() < 1e-9);
    assert!((m.body.sheet_stiffness() - 104_967.0).abs() < 0.5);
    assert!((m.limits.stiffness - 17.1887).abs() < 1e-4);
    // A 524.8 N compressive load gives s = 5 mm, i.e. L = 1.
    let s = 524.8 / m.body.sheet_stiffness();
    assert!((s / m.controller.delta_th_ref - 1.0).abs() < 1e-3);
}

/// Stimulations of the first 25 ms, one sample per integration step.
fn startup() -> (Vec<f64>, Vec<[f64; 14]>, Vec<[f64; 14]>) {
    let options = SimOptions {
        record_interval: Some(20e-6),
        // One controller step per 20 µs, so the delays show to the step.
        ..SimOptions::fine()
    };
    let mut w = Walker::new(Model::default(), options).unwrap();
    w.advance(0.025);
    let t = w.trajectory();
    (
        t.time.clone(),
        t.stimulation.clone(),
        t.fibre_length.clone(),
    )
}

fn at(time: &[f64], t: f64) -> usize {
    time.iter().position(|x| *x >= t - 1e-9).unwrap()
}

#[test]
fn startup_stimulations_follow_the_delays() {
    let (time, stim, lce) = startup();
    let (sol, ta, vas, hfl) = (
        Muscle::Sol.index(),
        Muscle::Ta.index(),
        Muscle::Vas.index(),
        Muscle::Hfl.index(),
    );
    let r = |m: usize| 7 + m;
    // 0 ≤ t < 5 ms: every stimulation is 0.01.
    for k in 0..at(&time, 0.005) {
        assert!(
            stim[k].iter().all(|s| (*s - 0.01).abs() < 1e-15),
            "t = {}: {:?}",
            time[k],
            stim[k]
        );
    }
    // From 5 ms: hip spindles arrive. Left HFL = 0.01 + 0.5·(0.960 − 0.65) ≈ 0.165; the right HFL
    // is inhibited by the stretched right HAM (l̃ = 1.116) and clipped to 0.01.
    let k5 = at(&time, 0.005);
    let l_hfl0 = lce[0][hfl] / 0.11;
    assert!((stim[k5][hfl] - (0.01 + 0.5 * (l_hfl0 - 0.65))).abs() < 1e-12);
    assert!(
        (stim[k5][hfl] - 0.165).abs() < 1e-3,
        "left HFL {}",
        stim[k5][hfl]
    );
    assert_eq!(stim[k5][r(hfl)], 0.01);
    // From 10 ms the left leg is in stance: VAS gets its pre-stimulation, HFL drops to the
    // (still unloaded) balance law.
    let k10 = at(&time, 0.010);
    assert!((stim[k10 - 1][vas] - 0.01).abs() < 1e-15);
    assert!(
        (stim[k10][vas] - 0.08).abs() < 1e-3,
        "left VAS {}",
        stim[k10][vas]
    );
    assert!(
        stim[k10][hfl] < 0.02,
        "left HFL in stance {}",
        stim[k10][hfl]
    );
    assert_eq!(stim[k10][r(vas)], 0.01, "right leg stays in swing");
    // From 20 ms the TA spindle arrives: left TA = 0.01 + 1.1·(0.807 − 0.72) ≈ 0.106 (the
    // delayed sample is the initial fibre length).
    let k20 = at(&time, 0.020);
    assert!((stim[k20 - 1][ta] - 0.01).abs() < 1e-12);
    assert!(
        (stim[k20][ta] - 0.1057).abs() < 1e-3,
        "left TA {}",
        stim[k20][ta]
    );
    assert_eq!(
        stim[k20][sol],
        0.01 + 1.2 * 0.0,
        "SOL force at t = 0 was zero"
    );
}
