//! Integration schemes: (state, evaluation at its start, discrete inputs) → state one step later.
//!
//! Spec §7.3 explains why this model is hard: once the heel lifts, the ball contact point has an
//! effective vertical mass of about 0.2 kg against a heavily damped ground (time constant
//! ≈ 15 µs), and each touchdown has stick-slip cycles on a 10-60 µs scale that shape the gait.
//! A single explicit rate must resolve them everywhere; linearising the contact kills them.
//!
//! [`Scheme::Multirate`] splits the rates instead: the skeleton and muscles advance with a macro
//! step H (semi-implicit Euler, joint limits and sheets implicit, fibres linearly implicit), and
//! the four contact points advance inside it on a fine clock h = H/n in *contact space*: their
//! velocities respond to the nonlinear ground law through the inverse inertia `W = J A⁻¹ Jᵀ`
//! frozen over H, and the stick/slide/touchdown events are handled at every substep boundary.
//! The contact impulses then enter the macro update exactly, so the contact points end where the
//! substeps took them (to first order in the change of J over H).

use nalgebra::{SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};

use super::dynamics::{
    activation_rate, derivative, locked_coordinates, q_of, qd_of, Evaluation, LockedSolver, Plant,
    StateVec, ACT, LCE, NM, QD,
};
use crate::body::{Point, VecQ, NQ};
use crate::contact::{ContactPoint, FrictionTrigger, Ground};
use crate::muscle::contraction;

/// A fixed-step integration scheme; `SimOptions::step` is its (macro) step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Semi-implicit (symplectic) Euler: velocities first, with the joint-limit and sheet damping
    /// and stiffness implicit (folded into the mass matrix, as MuJoCo does for damping); ground
    /// contact and muscles explicit. Spec §7.3: within 0.1 % of the reference at 20 µs.
    #[default]
    SemiImplicitEuler,
    /// Classical fourth-order Runge-Kutta, every force explicit: the reference oracle at ≤ 10 µs.
    Rk4,
    /// Multirate: semi-implicit macro step for the skeleton and muscles, `substeps` contact-space
    /// substeps per macro step for the ground contact (see the module doc).
    Multirate {
        /// Contact substeps per macro step.
        substeps: u32,
    },
}

/// The discrete inputs of one step. The multirate scheme updates the contact states at its
/// substeps; the other schemes leave them alone.
pub struct StepInputs<'a> {
    /// Ground profile.
    pub ground: &'a Ground,
    /// Contact states (heel L, ball L, heel R, ball R).
    pub contacts: &'a mut [ContactPoint; 4],
    /// Stimulations held over the step.
    pub stimulation: &'a [f64; NM],
    /// Stick/slide trigger semantics.
    pub trigger: FrictionTrigger,
}

/// Advance the continuous state by one step `h` from the evaluation `ev0` at `x`.
/// `None` if a mass matrix was not positive definite.
pub fn integrate(
    plant: &Plant,
    scheme: Scheme,
    h: f64,
    x: &StateVec,
    ev0: &Evaluation,
    inputs: &mut StepInputs,
) -> Option<StateVec> {
    match scheme {
        Scheme::SemiImplicitEuler => semi_implicit_euler(plant, h, x, ev0, inputs.stimulation),
        Scheme::Rk4 => rk4(plant, h, x, ev0, inputs),
        Scheme::Multirate { substeps } => multirate(plant, h, substeps.max(1), x, ev0, inputs),
    }
}

fn rk4(
    plant: &Plant,
    h: f64,
    x: &StateVec,
    ev0: &Evaluation,
    inputs: &StepInputs,
) -> Option<StateVec> {
    let stim = inputs.stimulation;
    let f = |y: &StateVec| {
        derivative(
            plant,
            y,
            &plant.evaluate(y, inputs.ground, inputs.contacts),
            stim,
        )
    };
    let k1 = derivative(plant, x, ev0, stim)?;
    let k2 = f(&(x + (0.5 * h) * k1))?;
    let k3 = f(&(x + (0.5 * h) * k2))?;
    let k4 = f(&(x + h * k3))?;
    Some(x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
}

/// `A = M + h·D + h²·K` with the diagonal implicit damping and stiffness of the evaluation, and
/// the matching right-hand side correction `−h²·K·q̇`.
fn implicit_operator(
    plant: &Plant,
    h: f64,
    ev: &Evaluation,
    qd: &VecQ,
) -> Option<(LockedSolver, VecQ)> {
    let mut a = ev.mass;
    let mut correction = VecQ::zeros();
    for c in 0..NQ {
        a[(c, c)] += h * ev.damping[c] + h * h * ev.stiffness[c];
        correction[c] = -h * h * ev.stiffness[c] * qd[c];
    }
    Some((LockedSolver::new(a, locked_coordinates(plant))?, correction))
}

fn semi_implicit_euler(
    plant: &Plant,
    h: f64,
    x: &StateVec,
    ev: &Evaluation,
    stim: &[f64; NM],
) -> Option<StateVec> {
    let qd = qd_of(x);
    let (solver, correction) = implicit_operator(plant, h, ev, &qd)?;
    let qd_new = qd + solver.solve(h * ev.force + correction);
    let mut y = *x;
    y.fixed_rows_mut::<NQ>(QD).copy_from(&qd_new);
    y.fixed_rows_mut::<NQ>(0).copy_from(&(q_of(x) + h * qd_new));
    let act = activation_rate(plant, x, stim);
    for k in 0..NM {
        y[ACT + k] += h * act[k];
        y[LCE + k] += h * ev.lce_rate[k];
    }
    Some(y)
}

/// Contact-space quantities are stacked per point: rows 2k, 2k+1 are point k's (x, y).
type Stack = SVector<f64, 8>;

fn multirate(
    plant: &Plant,
    h: f64,
    substeps: u32,
    x: &StateVec,
    ev: &Evaluation,
    inputs: &mut StepInputs,
) -> Option<StateVec> {
    let g = &plant.model.ground;
    let qd = qd_of(x);
    let (solver, correction) = implicit_operator(plant, h, ev, &qd)?;

    // Macro step without contact: the free velocity change.
    let mut contact_free = ev.force;
    for (k, p) in Point::CONTACTS.iter().enumerate() {
        contact_free -= ev.kin.jac(*p).transpose() * ev.contact_force[k];
    }
    let dv_free = solver.solve(h * contact_free + correction);

    // Points that can touch the ground within this step.
    let active: [bool; 4] = core::array::from_fn(|k| {
        let p = ev.kin.pos(Point::CONTACTS[k]);
        let v = ev.kin.vel(Point::CONTACTS[k]);
        let clearance = p.y - inputs.ground.height(p.x);
        inputs.contacts[k].in_contact || clearance <= 2.0 * (-v.y).max(0.0) * h + 1e-3
    });
    let mut jc = SMatrix::<f64, 8, NQ>::zeros();
    for k in (0..4).filter(|k| active[*k]) {
        jc.fixed_rows_mut::<2>(2 * k)
            .copy_from(ev.kin.jac(Point::CONTACTS[k]));
    }
    let response = solver.solve_columns(jc.transpose()); // A⁻¹ Jᵀ (11 × 8)
    let w = jc * response; // contact-space inverse inertia (8 × 8)

    // Contact substeps (semi-implicit Euler in contact space, events at substep boundaries).
    let hs = h / f64::from(substeps);
    let mut pos: [Vector2<f64>; 4] = Point::CONTACTS.map(|p| ev.kin.pos(p));
    let mut vel: [Vector2<f64>; 4] = Point::CONTACTS.map(|p| ev.kin.vel(p));
    let free_kick = jc * dv_free;
    let (mut impulse, mut position_impulse) = (Stack::zeros(), Stack::zeros());
    for j in 0..substeps {
        let mut f = Stack::zeros();
        for k in (0..4).filter(|k| active[*k]) {
            // At j = 0 the walker has just updated the contact states at this very state.
            if j > 0 {
                inputs.contacts[k].update(g, inputs.ground, inputs.trigger, pos[k], vel[k]);
            }
            let fk = inputs.contacts[k].force(g, inputs.ground, pos[k], vel[k]);
            f[2 * k] = fk.x;
            f[2 * k + 1] = fk.y;
        }
        impulse += hs * f;
        position_impulse += (hs * (h - f64::from(j) * hs)) * f;
        let mut dv = hs * (w * f);
        if j == 0 {
            dv += free_kick;
        }
        for k in (0..4).filter(|k| active[*k]) {
            vel[k] += Vector2::new(dv[2 * k], dv[2 * k + 1]);
            pos[k] += hs * vel[k];
        }
    }

    // Macro update with the exact contact impulses: J·Δq reproduces the substep path.
    let v_free = qd + dv_free;
    let mut y = *x;
    y.fixed_rows_mut::<NQ>(QD)
        .copy_from(&(v_free + response * impulse));
    y.fixed_rows_mut::<NQ>(0)
        .copy_from(&(q_of(x) + h * v_free + response * position_impulse));
    muscles_linearly_implicit(plant, h, x, ev, inputs.stimulation, &mut y);
    Some(y)
}

/// Activation by forward Euler (τ = 10 ms ≫ H); fibre lengths by one linearly implicit Euler
/// step, `l' = l + h·v/(1 − h·∂v/∂l)`, because at low activation the fibre's own time constant
/// drops below a millisecond (spec §7.3).
fn muscles_linearly_implicit(
    plant: &Plant,
    h: f64,
    x: &StateVec,
    ev: &Evaluation,
    stim: &[f64; NM],
    y: &mut StateVec,
) {
    let mp = &plant.model.muscles;
    let act = activation_rate(plant, x, stim);
    for k in 0..NM {
        let mtu = &mp.mtu[k % 7];
        let (a, l) = (x[ACT + k], x[LCE + k]);
        let dl = 1e-7 * mtu.l_opt;
        let v = ev.lce_rate[k];
        let slope = (contraction(mp, mtu, a, l + dl, ev.mtu_length[k]).1 - v) / dl;
        y[ACT + k] = a + h * act[k];
        y[LCE + k] = l + h * v / (1.0 - h * slope.min(0.0));
    }
}
