//! The observation vector: (walker state, one evaluation of it) → float32 values in a
//! documented, version-stamped layout.
//!
//! Layout version [`OBS_VERSION`] = 1 (indices are offsets into the vector):
//!
//! | offset | n | content | unit / normalisation |
//! |---|---|---|---|
//! | 0 | 1 | trunk pitch θ (forward lean positive) | rad |
//! | 1 | 1 | trunk pitch rate | rad/s |
//! | 2 | 2 | CoM velocity x, y | m/s |
//! | 4 | 1 | hip height above the ground below it | m |
//! | 5 | 6 | joint angles: L ankle, knee, hip, R ankle, knee, hip (docs/model.md §1.4) | rad |
//! | 11 | 6 | joint rates, same order | rad/s |
//! | 17 | 8 | ground force (x, y) on heel L, ball L, heel R, ball R | body weights |
//! | 25 | 4 | contact flags, same order | 0/1 |
//! | 29 | 14 | muscle activation (L SOL,TA,GAS,VAS,HAM,GLU,HFL, then R) | 0..1 |
//! | 43 | 14 | fibre length l_ce / l_opt | 1 |
//! | 57 | 14 | fibre velocity dl_ce/dt / (v_max · l_opt) | 1 |
//! | 71 | 14 | MTU force F / F_max | 1 |
//! | 85 | 22 | optional (`delayed_observation`): per leg L then R the delayed reflex inputs F_SOL, F_GAS, TA stretch, F_VAS, knee over-extension, stance, F_HAM, F_GLU, HAM stretch, HFL stretch, load | as the reflexes see them |
//!
//! Bounds ([`bounds`], the Gymnasium observation space): where the physics or the fall criteria
//! bound a value it gets that bound; contact flags, stance and activations lie in [0, 1]
//! (activation follows (S − A)/τ with S in [0.01, 1] and h ≤ 1 ms ≪ τ, so it never overshoots),
//! vertical ground forces and MTU forces are ≥ 0 (one-sided springs and tendons), joint angles
//! stay in the docs/model.md §3.3 ranges and the hip above `min_hip_height` while those fall checks
//! are on, with [`FALL_MARGIN`] for the fall step itself. Everything else (rates, velocities,
//! trunk pitch, horizontal forces, fibre states, most delayed inputs) has no physical bound and
//! is declared as the float32 range: the values are always finite (a non-finite state truncates
//! the episode before it is observed, and `write` saturates the f64 → f32 conversion), and
//! Gymnasium's checker warns about infinite bounds.

use crate::body::{Leg, Point};
use crate::params::GRAVITY;
use crate::sim::dynamics::{self, Evaluation, NM};
use crate::sim::Walker;

/// Version of the layout; bump on any change of order or meaning.
pub const OBS_VERSION: u32 = 1;
/// Length of the base observation.
pub const OBS_BASE: usize = 85;
/// Length of the optional delayed sensory block.
pub const OBS_DELAYED: usize = 22;

/// The fall check runs at the start of each integration step, so the observation at a fall
/// shows a state past a limit by one integration step's motion (h ≤ 1 ms): the angle and hip
/// height bounds are widened by this (rad and m; 0.1 rad at 100 rad/s, 0.1 m at 100 m/s).
pub const FALL_MARGIN: f64 = 0.1;

/// Observation length with or without the delayed block.
pub const fn obs_dim(delayed: bool) -> usize {
    if delayed {
        OBS_BASE + OBS_DELAYED
    } else {
        OBS_BASE
    }
}

const CONTACT_NAMES: [&str; 4] = ["heel_l", "ball_l", "heel_r", "ball_r"];
const JOINT_NAMES: [&str; 6] = ["ankle_l", "knee_l", "hip_l", "ankle_r", "knee_r", "hip_r"];
const DELAYED_NAMES: [&str; 11] = [
    "f_sol",
    "f_gas",
    "ta_stretch",
    "f_vas",
    "knee_overext",
    "stance",
    "f_ham",
    "f_glu",
    "ham_stretch",
    "hfl_stretch",
    "load",
];

/// Names of the observation components, in layout order.
pub fn obs_names(delayed: bool) -> Vec<String> {
    let mut n: Vec<String> = [
        "trunk_pitch",
        "trunk_pitch_rate",
        "com_vx",
        "com_vy",
        "hip_height",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    n.extend(JOINT_NAMES.iter().map(|j| format!("{j}_angle")));
    n.extend(JOINT_NAMES.iter().map(|j| format!("{j}_rate")));
    for c in CONTACT_NAMES {
        n.push(format!("{c}_fx"));
        n.push(format!("{c}_fy"));
    }
    n.extend(CONTACT_NAMES.iter().map(|c| format!("{c}_contact")));
    for what in ["activation", "fibre_length", "fibre_velocity", "force"] {
        n.extend((0..NM).map(|k| format!("{}_{what}", crate::sim::muscle_name(k))));
    }
    if delayed {
        for leg in ["l", "r"] {
            n.extend(DELAYED_NAMES.iter().map(|d| format!("delayed_{leg}_{d}")));
        }
    }
    n
}

/// (low, high) of every observation component for this model and these fall criteria (see the
/// module doc for where each bound comes from).
pub fn bounds(
    model: &crate::params::Model,
    fall: &crate::sim::FallCriteria,
    delayed: bool,
) -> (Vec<f32>, Vec<f32>) {
    let n = obs_dim(delayed);
    let (mut lo, mut hi) = (vec![f64::MIN; n], vec![f64::MAX; n]);
    let mut set = |i: usize, l: f64, h: f64| {
        lo[i] = l;
        hi[i] = h;
    };
    if fall.min_hip_height.is_finite() {
        set(4, fall.min_hip_height - FALL_MARGIN, f64::MAX);
    }
    if fall.joint_ranges {
        let l = &model.limits;
        for (k, r) in [l.ankle_range, l.knee_range, l.hip_range]
            .iter()
            .cycle()
            .take(6)
            .enumerate()
        {
            set(5 + k, r[0] - FALL_MARGIN, r[1] + FALL_MARGIN);
        }
    }
    for k in 0..4 {
        set(18 + 2 * k, 0.0, f64::MAX);
        set(25 + k, 0.0, 1.0);
    }
    for k in 0..NM {
        set(29 + k, 0.0, 1.0);
        set(71 + k, 0.0, f64::MAX);
    }
    if delayed {
        for leg in 0..2 {
            set(OBS_BASE + 11 * leg + 5, 0.0, 1.0);
        }
    }
    let f32s = |v: Vec<f64>| v.into_iter().map(saturate).collect();
    (f32s(lo), f32s(hi))
}

/// f64 → f32 clamped to the finite float32 range (NaN stays NaN).
fn saturate(v: f64) -> f32 {
    (v as f32).clamp(f32::MIN, f32::MAX)
}

/// Fill `out` (length [`obs_dim`]) from the walker and an evaluation of its current state.
pub fn write(w: &Walker, ev: &Evaluation, delayed: bool, out: &mut [f32]) {
    let s = w.state();
    let x = &s.x;
    let plant = w.plant();
    let m = &plant.model;
    let qd = dynamics::qd_of(x);
    let (theta, theta_dot) = ev.kin.trunk_pitch();
    let (_, com_vel) = plant.skeleton.com(&ev.kin);
    let hip = ev.kin.pos(Point::Hip);
    let weight = plant.skeleton.total_mass * GRAVITY;
    let mut v: [f64; OBS_BASE + OBS_DELAYED] = [0.0; OBS_BASE + OBS_DELAYED];
    v[0] = theta;
    v[1] = theta_dot;
    v[2] = com_vel.x;
    v[3] = com_vel.y;
    v[4] = hip.y - s.ground.height(hip.x);
    // Ankle, knee, hip of the left leg, then the right (Leg::joints order).
    for (k, j) in Leg::BOTH.iter().flat_map(|l| l.joints()).enumerate() {
        v[5 + k] = x[j];
        v[11 + k] = qd[j];
    }
    for k in 0..4 {
        v[17 + 2 * k] = ev.contact_force[k].x / weight;
        v[18 + 2 * k] = ev.contact_force[k].y / weight;
        v[25 + k] = f64::from(u8::from(s.contacts[k].in_contact));
    }
    for k in 0..NM {
        let mtu = &m.muscles.mtu[k % 7];
        v[29 + k] = dynamics::activation(x, k);
        v[43 + k] = dynamics::fibre_length(x, k) / mtu.l_opt;
        v[57 + k] = ev.lce_rate[k] / (mtu.v_max * mtu.l_opt);
        v[71 + k] = ev.mtu_force[k] / mtu.f_max;
    }
    if delayed {
        for leg in Leg::BOTH {
            let d = &s.reflex.delayed[leg.index()];
            let vals = [
                d.f_sol,
                d.f_gas,
                d.ta_stretch,
                d.f_vas,
                d.knee_overext,
                f64::from(u8::from(d.stance)),
                d.f_ham,
                d.f_glu,
                d.ham_stretch,
                d.hfl_stretch,
                d.load,
            ];
            let o = OBS_BASE + 11 * leg.index();
            v[o..o + 11].copy_from_slice(&vals);
        }
    }
    for (o, val) in out.iter_mut().zip(v.iter()) {
        *o = saturate(*val);
    }
}
