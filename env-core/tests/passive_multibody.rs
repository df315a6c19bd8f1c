//! The skeleton alone: with muscles, contact and joint limits off, mechanical energy is conserved
//! and a body at rest in the air falls at g (issue 2, "Passive multibody").

mod common;

use env_core::body::{coord, Leg};
use env_core::params::ThighModel;
use env_core::sim::{dynamics, Scheme};
use env_core::{Model, SimOptions, Walker};

/// Rigid thighs: the sheets are locked, so no spring-damper exchanges or dissipates energy.
fn rigid() -> Model {
    let mut m = Model::default();
    m.body.thigh = ThighModel::RigidThigh;
    m
}

fn energy(w: &Walker) -> f64 {
    let x = &w.state().x;
    let kin = w
        .plant()
        .skeleton
        .kinematics(&dynamics::q_of(x), &dynamics::qd_of(x));
    w.plant().skeleton.mechanical_energy(&kin)
}

fn energy_drift(scheme: Scheme, step: f64) -> f64 {
    let mut model = rigid();
    // Start tumbling: joint velocities excite every coordinate.
    model.initial.speed = 0.5;
    let options = common::passive(SimOptions {
        scheme,
        step,
        record_interval: None,
        ..Default::default()
    });
    let mut w = Walker::new(model, options).unwrap();
    w.advance(1e-9);
    let e0 = energy(&w);
    let mut worst: f64 = 0.0;
    for _ in 0..20 {
        w.advance(0.1);
        worst = worst.max((energy(&w) - e0).abs());
    }
    assert_eq!(*w.status(), env_core::Status::Running);
    worst / e0.abs()
}

#[test]
fn energy_is_conserved_to_the_integrators_tolerance_over_2_s() {
    let rk4 = energy_drift(Scheme::Rk4, 20e-6);
    let sie = energy_drift(Scheme::SemiImplicitEuler, 20e-6);
    eprintln!("relative energy error over 2 s: RK4 {rk4:.3e}, semi-implicit Euler {sie:.3e}");
    assert!(rk4 < 1e-9, "RK4 drift {rk4}");
    // Symplectic Euler: bounded O(h) oscillation, no secular drift.
    assert!(sie < 1e-3, "semi-implicit Euler drift {sie}");
    assert!(rk4 < sie, "RK4 is the more accurate");
}

#[test]
fn a_body_at_rest_in_the_air_falls_at_g() {
    for scheme in [
        Scheme::Rk4,
        Scheme::SemiImplicitEuler,
        SimOptions::default().scheme,
    ] {
        let mut model = rigid();
        model.initial.speed = 0.0;
        let options = common::passive(SimOptions {
            scheme,
            record_interval: None,
            ..SimOptions::fine()
        });
        let mut w = Walker::new(model, options).unwrap();
        let t = 0.3;
        w.advance(t);
        let q = dynamics::q_of(&w.state().x);
        let qd = dynamics::qd_of(&w.state().x);
        let drop = -q[coord::Y];
        assert!(
            common::rel(drop, 0.5 * 9.81 * t * t) < 1e-3,
            "{scheme:?}: fell {drop} m in {t} s"
        );
        assert!(
            common::rel(-qd[coord::Y], 9.81 * t) < 1e-9,
            "{scheme:?}: vy {}",
            qd[coord::Y]
        );
        for leg in Leg::BOTH {
            for j in leg.joints() {
                assert!(
                    qd[j].abs() < 1e-9,
                    "{scheme:?}: joint {j} moves at {}",
                    qd[j]
                );
            }
        }
    }
}
