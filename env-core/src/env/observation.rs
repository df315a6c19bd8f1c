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
//! The layout is written once, as the table `BASE` (+ `DELAYED`) of this file: each block's
//! length, its row of the table above, its component names, its bounds and how its values are
//! read. [`obs_names`], [`bounds`] and [`write`](fn@write) walk that table, so they cannot
//! disagree, and a test checks the table above against it.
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

use nalgebra::Vector2;

use crate::body::{Leg, Point, VecQ};
use crate::params::{Model, GRAVITY};
use crate::sim::dynamics::{self, Evaluation, Plant, NM};
use crate::sim::{FallCriteria, State, Walker};

/// Version of the layout; bump on any change of order or meaning.
pub const OBS_VERSION: u32 = 1;
/// Length of the base observation.
pub const OBS_BASE: usize = total(&BASE);
/// Length of the optional delayed sensory block.
pub const OBS_DELAYED: usize = DELAYED.len;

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

/// What the values are read from: the walker's state, one evaluation of it, and the values
/// several blocks share.
struct Reading<'a> {
    state: &'a State,
    plant: &'a Plant,
    ev: &'a Evaluation,
    qd: VecQ,
    com_vel: Vector2<f64>,
    /// Body weight m·g (N): the ground forces' unit.
    weight: f64,
}

/// What the bounds depend on: the model (joint ranges) and the fall criteria in force.
struct Limits<'a> {
    model: &'a Model,
    fall: &'a FallCriteria,
}

/// One block of consecutive observation components: a row of the layout table.
struct Block {
    /// Number of components.
    len: usize,
    /// The table's "content" column (read by the test that checks the module doc's table).
    #[cfg_attr(not(test), allow(dead_code))]
    content: &'static str,
    /// The table's "unit / normalisation" column (read by the same test).
    #[cfg_attr(not(test), allow(dead_code))]
    unit: &'static str,
    /// The name of component `k` of the block.
    name: fn(usize) -> String,
    /// (low, high) of component `k` (f64, saturated to float32 by [`bounds`]).
    bounds: fn(&Limits<'_>, usize) -> (f64, f64),
    /// The value of component `k`.
    value: fn(&Reading<'_>, usize) -> f64,
}

/// Components without a physical bound: the float32 range (see the module doc).
fn unbounded(_: &Limits<'_>, _: usize) -> (f64, f64) {
    (f64::MIN, f64::MAX)
}

fn flag(_: &Limits<'_>, _: usize) -> (f64, f64) {
    (0.0, 1.0)
}

fn non_negative(_: &Limits<'_>, _: usize) -> (f64, f64) {
    (0.0, f64::MAX)
}

fn bit(b: bool) -> f64 {
    f64::from(u8::from(b))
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
/// Position of the stance flag in a leg's delayed inputs.
const DELAYED_STANCE: usize = 5;

/// Coordinate of joint `k` (ankle, knee, hip of the left leg, then the right: `Leg::joints`).
fn joint(k: usize) -> usize {
    Leg::BOTH[k / 3].joints()[k % 3]
}

/// The base layout, in order.
const BASE: [Block; 12] = [
    Block {
        len: 1,
        content: "trunk pitch θ (forward lean positive)",
        unit: "rad",
        name: |_| "trunk_pitch".into(),
        bounds: unbounded,
        value: |r, _| r.ev.kin.trunk_pitch().0,
    },
    Block {
        len: 1,
        content: "trunk pitch rate",
        unit: "rad/s",
        name: |_| "trunk_pitch_rate".into(),
        bounds: unbounded,
        value: |r, _| r.ev.kin.trunk_pitch().1,
    },
    Block {
        len: 2,
        content: "CoM velocity x, y",
        unit: "m/s",
        name: |k| ["com_vx", "com_vy"][k].into(),
        bounds: unbounded,
        value: |r, k| r.com_vel[k],
    },
    Block {
        len: 1,
        content: "hip height above the ground below it",
        unit: "m",
        name: |_| "hip_height".into(),
        bounds: |l, _| {
            if l.fall.min_hip_height.is_finite() {
                (l.fall.min_hip_height - FALL_MARGIN, f64::MAX)
            } else {
                (f64::MIN, f64::MAX)
            }
        },
        value: |r, _| {
            let hip = r.ev.kin.pos(Point::Hip);
            hip.y - r.state.ground.height(hip.x)
        },
    },
    Block {
        len: 6,
        content: "joint angles: L ankle, knee, hip, R ankle, knee, hip (docs/model.md §1.4)",
        unit: "rad",
        name: |k| format!("{}_angle", JOINT_NAMES[k]),
        bounds: |l, k| {
            let limits = &l.model.limits;
            if l.fall.joint_ranges {
                let r = [limits.ankle_range, limits.knee_range, limits.hip_range][k % 3];
                (r[0] - FALL_MARGIN, r[1] + FALL_MARGIN)
            } else {
                (f64::MIN, f64::MAX)
            }
        },
        value: |r, k| r.state.x[joint(k)],
    },
    Block {
        len: 6,
        content: "joint rates, same order",
        unit: "rad/s",
        name: |k| format!("{}_rate", JOINT_NAMES[k]),
        bounds: unbounded,
        value: |r, k| r.qd[joint(k)],
    },
    Block {
        len: 8,
        content: "ground force (x, y) on heel L, ball L, heel R, ball R",
        unit: "body weights",
        name: |k| format!("{}_f{}", CONTACT_NAMES[k / 2], ["x", "y"][k % 2]),
        // The vertical force only pushes (docs/model.md §2.2).
        bounds: |l, k| {
            if k % 2 == 1 {
                non_negative(l, k)
            } else {
                unbounded(l, k)
            }
        },
        value: |r, k| r.ev.contact_force[k / 2][k % 2] / r.weight,
    },
    Block {
        len: 4,
        content: "contact flags, same order",
        unit: "0/1",
        name: |k| format!("{}_contact", CONTACT_NAMES[k]),
        bounds: flag,
        value: |r, k| bit(r.state.contacts[k].in_contact),
    },
    Block {
        len: NM,
        content: "muscle activation (L SOL,TA,GAS,VAS,HAM,GLU,HFL, then R)",
        unit: "0..1",
        name: |k| format!("{}_activation", crate::sim::muscle_name(k)),
        bounds: flag,
        value: |r, k| dynamics::activation(&r.state.x, k),
    },
    Block {
        len: NM,
        content: "fibre length l_ce / l_opt",
        unit: "1",
        name: |k| format!("{}_fibre_length", crate::sim::muscle_name(k)),
        bounds: unbounded,
        value: |r, k| dynamics::fibre_length(&r.state.x, k) / r.mtu(k).l_opt,
    },
    Block {
        len: NM,
        content: "fibre velocity dl_ce/dt / (v_max · l_opt)",
        unit: "1",
        name: |k| format!("{}_fibre_velocity", crate::sim::muscle_name(k)),
        bounds: unbounded,
        value: |r, k| {
            let mtu = r.mtu(k);
            r.ev.lce_rate[k] / (mtu.v_max * mtu.l_opt)
        },
    },
    Block {
        len: NM,
        content: "MTU force F / F_max",
        unit: "1",
        name: |k| format!("{}_force", crate::sim::muscle_name(k)),
        bounds: non_negative,
        value: |r, k| r.ev.mtu_force[k] / r.mtu(k).f_max,
    },
];

/// The optional block (`delayed_observation`), after [`BASE`].
const DELAYED: Block = Block {
    len: 2 * DELAYED_NAMES.len(),
    content: "optional (`delayed_observation`): per leg L then R the delayed reflex inputs F_SOL, \
              F_GAS, TA stretch, F_VAS, knee over-extension, stance, F_HAM, F_GLU, HAM stretch, \
              HFL stretch, load",
    unit: "as the reflexes see them",
    name: |k| {
        let n = DELAYED_NAMES.len();
        format!("delayed_{}_{}", ["l", "r"][k / n], DELAYED_NAMES[k % n])
    },
    bounds: |l, k| {
        if k % DELAYED_NAMES.len() == DELAYED_STANCE {
            flag(l, k)
        } else {
            unbounded(l, k)
        }
    },
    value: |r, k| {
        let n = DELAYED_NAMES.len();
        let d = &r.state.reflex.delayed[k / n];
        [
            d.f_sol,
            d.f_gas,
            d.ta_stretch,
            d.f_vas,
            d.knee_overext,
            bit(d.stance),
            d.f_ham,
            d.f_glu,
            d.ham_stretch,
            d.hfl_stretch,
            d.load,
        ][k % n]
    },
};

const fn total(blocks: &[Block]) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < blocks.len() {
        n += blocks[i].len;
        i += 1;
    }
    n
}

/// The blocks of the layout with or without the delayed block, in order.
fn layout(delayed: bool) -> impl Iterator<Item = &'static Block> {
    BASE.iter().chain(delayed.then_some(&DELAYED))
}

impl Reading<'_> {
    fn mtu(&self, k: usize) -> &crate::params::MtuParams {
        &self.plant.model.muscles.mtu[k % 7]
    }
}

/// Names of the observation components, in layout order.
pub fn obs_names(delayed: bool) -> Vec<String> {
    layout(delayed)
        .flat_map(|b| (0..b.len).map(b.name))
        .collect()
}

/// (low, high) of every observation component for this model and these fall criteria (see the
/// module doc for where each bound comes from).
pub fn bounds(model: &Model, fall: &FallCriteria, delayed: bool) -> (Vec<f32>, Vec<f32>) {
    let limits = &Limits { model, fall };
    layout(delayed)
        .flat_map(|b| (0..b.len).map(move |k| (b.bounds)(limits, k)))
        .map(|(low, high)| (saturate(low), saturate(high)))
        .unzip()
}

/// f64 → f32 clamped to the finite float32 range (NaN stays NaN).
fn saturate(v: f64) -> f32 {
    (v as f32).clamp(f32::MIN, f32::MAX)
}

/// Fill `out` (length [`obs_dim`]) from the walker and an evaluation of its current state.
pub fn write(w: &Walker, ev: &Evaluation, delayed: bool, out: &mut [f32]) {
    let plant = w.plant();
    let (_, com_vel) = plant.skeleton.com(&ev.kin);
    let reading = Reading {
        state: w.state(),
        plant,
        ev,
        qd: dynamics::qd_of(&w.state().x),
        com_vel,
        weight: plant.skeleton.total_mass * GRAVITY,
    };
    let reading = &reading;
    let values = layout(delayed).flat_map(|b| (0..b.len).map(move |k| (b.value)(reading, k)));
    for (o, v) in out.iter_mut().zip(values) {
        *o = saturate(v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The module doc's table is the layout table, row for row.
    #[test]
    fn the_documented_table_is_the_layout() {
        let documented: Vec<&str> = include_str!("observation.rs")
            .lines()
            .filter(|l| l.starts_with("//! | ") && !l.starts_with("//! | offset"))
            .collect();
        let mut offset = 0;
        let rows: Vec<String> = layout(true)
            .map(|b| {
                let row = format!("//! | {offset} | {} | {} | {} |", b.len, b.content, b.unit);
                offset += b.len;
                row
            })
            .collect();
        assert_eq!(documented, rows);
        assert_eq!(offset, obs_dim(true));
    }

    #[test]
    fn names_and_bounds_cover_every_component_once() {
        let model = Model::default();
        for delayed in [false, true] {
            let names = obs_names(delayed);
            let (low, high) = bounds(&model, &FallCriteria::default(), delayed);
            let n = obs_dim(delayed);
            assert_eq!((names.len(), low.len(), high.len()), (n, n, n));
            let unique: std::collections::BTreeSet<&String> = names.iter().collect();
            assert_eq!(unique.len(), n, "names are unique");
            assert!(low.iter().zip(&high).all(|(l, h)| l <= h));
        }
    }
}
