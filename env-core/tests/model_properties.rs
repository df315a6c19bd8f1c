//! Properties of the model over random states, not only at the initial posture: the mass
//! matrix is symmetric positive definite for any posture within the joint ranges
//! (docs/model.md §1.1, §3.3), and a muscle's force stays within its bounds (docs/model.md §5.3)
//! for any activation, fibre length and joint angles, and over walks under random stimulations.

use std::f64::consts::PI;

use env_core::body::{coord, Leg, Skeleton, VecQ};
use env_core::muscle::{buffer_elastic, contraction, force_length, leg_geometry, parallel_elastic};
use env_core::params::{Model, MtuParams, MuscleParams};
use env_core::sim::dynamics::NM;
use env_core::sim::State;
use env_core::{SimOptions, Walker};
use proptest::prelude::*;

/// A value of `range` at fraction `u` in [0, 1].
fn within(range: [f64; 2], u: f64) -> f64 {
    range[0] + u * (range[1] - range[0])
}

/// Generalised coordinates of a posture: anywhere, any foot angle, every joint inside its fall
/// range (the walker stops outside them), sheets compressed or stretched by up to 2 cm.
fn posture() -> impl Strategy<Value = VecQ> {
    (
        (-10.0..10.0f64, -1.0..2.0f64, -PI..PI),
        proptest::array::uniform6(0.0..=1.0f64),
        proptest::array::uniform2(-0.02..0.02f64),
    )
        .prop_map(|((x, y, foot), joints, sheets)| {
            let l = Model::default().limits;
            let mut q = VecQ::zeros();
            q[coord::X] = x;
            q[coord::Y] = y;
            q[coord::FOOT_L] = foot;
            for (leg, u) in Leg::BOTH.iter().zip(joints.chunks(3)) {
                let [a, k, h] = leg.joints();
                q[a] = within(l.ankle_range, u[0]);
                q[k] = within(l.knee_range, u[1]);
                q[h] = within(l.hip_range, u[2]);
                q[leg.sheet()] = sheets[leg.index()];
            }
            q
        })
}

/// The most tendon force (normalised) the fibre holds while it lengthens no faster than v_max:
/// the balance `f_se = (A·f_l + f_pe)·f_v − f_be` of docs/model.md §5.3 at f_v = N.
fn eccentric_capacity(p: &MuscleParams, activation: f64, l_norm: f64) -> f64 {
    p.eccentric_n * (activation * force_length(p, l_norm) + parallel_elastic(p, l_norm))
        - buffer_elastic(p, l_norm)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn the_mass_matrix_is_symmetric_positive_definite_in_any_posture(q in posture()) {
        let model = Model::default();
        let skeleton = Skeleton::new(&model.body);
        let m = skeleton.mass_matrix(&skeleton.kinematics(&q, &VecQ::zeros()));
        prop_assert_eq!(m, m.transpose());
        let eigen = m.symmetric_eigen().eigenvalues;
        prop_assert!(eigen.min() > 0.0, "eigenvalues {eigen}");
        prop_assert!(m.cholesky().is_some());
        // Translating the whole body moves all 80 kg, whatever the posture.
        prop_assert!((m[(coord::X, coord::X)] - model.body.total_mass()).abs() < 1e-12);
    }

    /// Tendon force is in [0, F_max·capacity] exactly while the fibre lengthens no faster than
    /// v_max; above the capacity the fibre yields faster (the steep continuation of the
    /// force-velocity law, docs/model.md §5.3), which unloads the tendon. It never shortens faster
    /// than v_max.
    #[test]
    fn muscle_force_stays_within_its_bounds(
        activation in 0.01..=1.0f64,
        l_norm in 0.2..2.0f64,
        joints in proptest::array::uniform3(0.0..=1.0f64),
        muscle in 0usize..7,
    ) {
        let model = Model::default();
        let (p, l) = (&model.muscles, &model.limits);
        let angles = [
            within(l.ankle_range, joints[0]),
            within(l.knee_range, joints[1]),
            within(l.hip_range, joints[2]),
        ];
        let mtu: &MtuParams = &p.mtu[muscle];
        let l_mtu = leg_geometry(p, angles).length[muscle];
        let (force, fibre_velocity) = contraction(p, mtu, activation, l_norm * mtu.l_opt, l_mtu);
        prop_assert!(force.is_finite() && force >= 0.0, "force {force}");
        let v_norm = fibre_velocity / (mtu.v_max * mtu.l_opt);
        prop_assert!(v_norm >= -1.0 - 1e-12, "shortens at {v_norm} v_max");
        let bound = mtu.f_max * eccentric_capacity(p, activation, l_norm);
        let tol = 1e-9 * (1.0 + bound.abs());
        if v_norm < 1.0 - 1e-9 {
            prop_assert!(force <= bound + tol, "{force} N > {bound} N at v = {v_norm} v_max");
        } else if v_norm > 1.0 + 1e-9 {
            prop_assert!(force >= bound - tol, "{force} N < {bound} N at v = {v_norm} v_max");
        }
    }
}

proptest! {
    // Each case is a 0.3 s walk.
    #![proptest_config(ProptestConfig::with_cases(12))]

    /// Whatever the stimulations (held per muscle, the walker clips them to [0.01, 1]), the
    /// activations stay in [0.01, 1] and every muscle force is finite and never pulls less than
    /// zero, at every recorded sample.
    #[test]
    fn random_stimulations_keep_activations_and_forces_in_range(
        levels in proptest::array::uniform14(-0.5..1.5f64),
    ) {
        let mut w = Walker::new(Model::default(), SimOptions::default()).unwrap();
        let mut hook = |stim: &mut [f64; NM], _: &State| *stim = levels;
        w.advance_with(0.3, Some(&mut hook));
        let t = w.trajectory();
        prop_assert!(t.len() >= 2);
        let floor = w.model().controller.min_stimulation;
        for (k, (act, force)) in t.activation.iter().zip(&t.mtu_force).enumerate() {
            for m in 0..NM {
                prop_assert!(
                    (floor - 1e-15..=1.0 + 1e-15).contains(&act[m]),
                    "sample {k}, muscle {m}: activation {}", act[m]
                );
                let f = force[m];
                prop_assert!(f.is_finite() && f >= 0.0, "sample {k}, muscle {m}: force {f}");
            }
        }
    }
}
