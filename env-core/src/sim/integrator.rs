//! Integration schemes: (state, evaluation at its start, discrete inputs) → state one step later.
//!
//! docs/model.md §8 explains why this model is hard: once the heel lifts, the ball contact point has an
//! effective vertical mass of about 0.2 kg against a heavily damped ground (time constant
//! ≈ 15 µs), and each touchdown has stick-slip cycles on a 10-60 µs scale that shape the gait.
//! A single explicit rate must resolve them everywhere; linearising the contact kills them.
//! What sets that rate is the ground's damping (`k·δ/v_max`), not its springs or the stick-slip
//! events: taken implicitly on its own, it lets the contact clock run at 50 µs.
//!
//! [`Scheme::Multirate`] (the default of [`SimOptions`](super::SimOptions)) splits the rates
//! instead: the skeleton advances with a macro step H (semi-implicit Euler in hip-rooted
//! coordinates, [`HipFrame`]) and the muscles (their fibre-tendon dynamics are milliseconds
//! slow: m substeps along a predicted MTU length path, 8 by default), and the contact points
//! near the ground, the joints near a limit and the thigh sheets advance inside H on the fine
//! clock h = H/n (coarser in a quiet step, [`is_quiet`]) in *contact space*: their velocities
//! respond to the nonlinear ground, limit and sheet laws through the inverse inertia
//! `W = G A⁻¹ Gᵀ` frozen over H (the vertical ground damping implicitly, the rest explicitly),
//! and the stick/slide/touchdown events are handled at every substep boundary. The fast impulses
//! then enter the macro update exactly, so the contact points end where the substeps took them
//! (to first order in the change of G over H).

use nalgebra::{SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};

use super::dynamics::{
    derivative, limit_torque, locked_coordinates, q_of, qd_of, Evaluation, LockedSolver, Plant,
    RowSpace, RowSpaceStorage, StateVec, ACT, LCE, LIMITED, NM, QD,
};
use crate::body::{coord, HipFrame, Leg, MatQ, Point, VecQ, NQ};
use crate::contact::{vertical_spring_damper, ContactPoint, Friction, FrictionTrigger, Ground};
use crate::muscle::{contractions, ForceLengthSeries};

/// A fixed-step integration scheme; `SimOptions::step` is its (macro) step. The default scheme
/// and step are those of [`SimOptions::default`](super::SimOptions): multirate, 1 ms / 20
/// contact substeps / 8 muscle substeps (docs/model.md §8.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Semi-implicit (symplectic) Euler: velocities first, with the joint-limit and sheet damping
    /// and stiffness implicit (folded into the mass matrix, as MuJoCo does for damping); ground
    /// contact and muscles explicit. docs/model.md §8.2: within 0.1 % of the reference at 20 µs
    /// ([`SimOptions::fine`](super::SimOptions::fine)).
    SemiImplicitEuler,
    /// Classical fourth-order Runge-Kutta, every force explicit: the reference oracle at ≤ 10 µs.
    Rk4,
    /// Semi-implicit macro step for the skeleton (in hip-rooted coordinates) and muscles,
    /// contact points, joint limits and thigh sheets on `substeps` fast substeps (see the module
    /// doc); the default at 1 ms / 20 contact substeps / 8 muscle substeps. Measured against
    /// the RK4 reference (20 s walk, window 10-20 s, `vpp bench`) in docs/model.md §8.5.
    Multirate {
        /// Contact substeps per macro step.
        substeps: u32,
        /// Muscle substeps per macro step (the fibres' explicit clock; 1 if absent: the fibres
        /// take the macro step). The muscles do not need the contact clock: at 200 µs one muscle
        /// step was enough, at 500 µs three are, at 1 ms eight (docs/model.md §8.5).
        #[serde(default = "one_muscle_substep")]
        muscle_substeps: u32,
        /// Contact substeps of a *quiet* macro step, one whose every active contact point is
        /// sticking and carries more than [`QUIET_MIN_LOAD`] ([`is_quiet`]); `None` (the
        /// default when absent): every macro step takes `substeps`. No event is near in such a
        /// step, and the springs' own clock is slow (docs/model.md §8.4 item 4): the default
        /// takes 5 there, 20 elsewhere, within every fidelity gate (§8.5).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        quiet_substeps: Option<u32>,
    },
}

/// The least vertical load (N) of a sticking contact point in a quiet macro step ([`is_quiet`]):
/// about a fifth of the body weight. Lighter points are where a foot is being loaded or
/// unloaded (touchdown, heel-off, push-off), and the contact clock matters there: with the
/// threshold at 75 N or below the gait walked 1 % slow, from 85 to 300 N it stays inside the
/// gates (docs/model.md §8.5).
pub const QUIET_MIN_LOAD: f64 = 150.0;

/// A macro step is quiet when every contact point that can act in it is in contact, sticking
/// and loaded by more than [`QUIET_MIN_LOAD`] at its start: then no touchdown, lift-off or
/// stick/slide event is near, and the contact rows are stiff springs whose own period (tens of
/// ms) a coarse substep resolves. A step with no active contact point is quiet too (the feet
/// cannot both be in the air while walking, so it only happens in a fall). Joint limits and
/// sheets are springs of the same kind and do not count.
pub fn is_quiet(
    active: &[bool; 4],
    contacts: &[ContactPoint; 4],
    force: &[Vector2<f64>; 4],
) -> bool {
    (0..4).filter(|&k| active[k]).all(|k| {
        contacts[k].in_contact && contacts[k].mode == Friction::Stick && force[k].y > QUIET_MIN_LOAD
    })
}

fn one_muscle_substep() -> u32 {
    1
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

/// Buffers a scheme reuses from step to step. Not state: a step writes everything of them it
/// reads, so any workspace gives the same step.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    /// The multirate step's fast rows ([`RowSpace`]).
    fast: RowSpaceStorage<NF>,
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
    workspace: &mut Workspace,
) -> Option<StateVec> {
    match scheme {
        Scheme::SemiImplicitEuler => semi_implicit_euler(plant, h, x, ev0, inputs.stimulation),
        Scheme::Rk4 => rk4(plant, h, x, ev0, inputs),
        Scheme::Multirate {
            substeps,
            muscle_substeps,
            quiet_substeps,
        } => multirate(
            plant,
            h,
            Clocks {
                substeps: substeps.max(1),
                quiet_substeps: quiet_substeps.unwrap_or(substeps).max(1),
                muscle_substeps: muscle_substeps.max(1),
            },
            x,
            ev0,
            inputs,
            workspace,
        ),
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

/// `a ← A = M + h·D + h²·K` (`a` holding M) with the diagonal implicit damping and stiffness of
/// the evaluation; returns the matching right-hand side correction `−h²·K·q̇`. The operator is
/// built where the solver then factors it (a returned matrix or solver cost a copy each).
fn add_implicit_terms(h: f64, a: &mut MatQ, damping: &VecQ, stiffness: &VecQ, qd: &VecQ) -> VecQ {
    let mut correction = VecQ::zeros();
    for c in 0..NQ {
        a[(c, c)] += h * damping[c] + h * h * stiffness[c];
        correction[c] = -h * h * stiffness[c] * qd[c];
    }
    correction
}

fn semi_implicit_euler(
    plant: &Plant,
    h: f64,
    x: &StateVec,
    ev: &Evaluation,
    stim: &[f64; NM],
) -> Option<StateVec> {
    let qd = qd_of(x);
    let mut a = ev.mass;
    let correction = add_implicit_terms(h, &mut a, &ev.damping, &ev.stiffness, &qd);
    let solver = LockedSolver::new(a, locked_coordinates(plant))?;
    let qd_new = qd + solver.solve(h * ev.force + correction);
    let mut y = *x;
    y.fixed_rows_mut::<NQ>(QD).copy_from(&qd_new);
    y.fixed_rows_mut::<NQ>(0).copy_from(&(q_of(x) + h * qd_new));
    muscles_euler_step(plant, h, x, ev, stim, &mut y);
    Some(y)
}

/// One muscle step of `h` with the stimulation held: exact activation, forward Euler fibres.
fn muscles_euler_step(
    plant: &Plant,
    h: f64,
    x: &StateVec,
    ev: &Evaluation,
    stim: &[f64; NM],
    y: &mut StateVec,
) {
    let decay = activation_decay(plant, h);
    for k in 0..NM {
        y[ACT + k] = stim[k] + (x[ACT + k] - stim[k]) * decay;
        y[LCE + k] = x[LCE + k] + h * ev.lce_rate[k];
    }
}

/// Exact activation dynamics over `h` with the stimulation held (docs/model.md §5.3: a first-order lag
/// 1/(τs + 1)): `A' = S + (A − S)·e^(−h/τ)`. Forward Euler would shorten τ by h/(2τ), 2.5 % at
/// 0.5 ms.
fn activation_decay(plant: &Plant, h: f64) -> f64 {
    (-h / plant.model.muscles.tau).exp()
}

/// Fast-space rows: 2 per contact point (x, y), one per limited joint coordinate, one per thigh
/// sheet.
const NF: usize = 8 + 6 + 2;
/// First row of the joint limits, then of the sheets.
const LIMIT_ROWS: usize = 8;
const SHEET_ROWS: usize = LIMIT_ROWS + 6;
type Fast = SVector<f64, NF>;

/// The multirate step's substep counts per macro step: contact substeps (`substeps` in
/// general, `quiet_substeps` in a quiet one) and muscle substeps.
#[derive(Clone, Copy)]
struct Clocks {
    substeps: u32,
    quiet_substeps: u32,
    muscle_substeps: u32,
}

fn multirate(
    plant: &Plant,
    h: f64,
    clock: Clocks,
    x: &StateVec,
    ev: &Evaluation,
    inputs: &mut StepInputs,
    workspace: &mut Workspace,
) -> Option<StateVec> {
    let g = &plant.model.ground;
    let limits = &plant.model.limits;
    let (q, qd) = (q_of(x), qd_of(x));
    let sheets = !plant.rigid_thighs();

    // The macro step runs in hip-rooted coordinates z (body::HipFrame): there the slow forces
    // held over H change at the rate of the legs' own motion, not of the whole body about the
    // swinging left ball. A force f of q is Pᵀ·f in z, and q̈ = P·z̈ + Ṗ·ż adds the ball's
    // velocity-product term, which enters as the force −M·Ṗ·ż on the right-hand side.
    let frame = HipFrame::at(&ev.kin);
    let ball_bias = HipFrame::ball_bias(&ev.kin);
    let (z, zd) = HipFrame::hip_rooted(&ev.kin, &q, &qd);
    let in_z = |f: &VecQ| frame.force(&(f - ev.mass.fixed_columns::<2>(coord::X) * ball_bias));

    // The slow part: everything but contact, joint limits and sheets.
    let mut slow_force = ev.force - ev.limit.force - ev.sheet.force;
    for (k, p) in Point::CONTACTS.iter().enumerate() {
        slow_force -= ev.kin.jac(*p).transpose() * ev.contact_force[k];
    }
    let mut a = ev.mass;
    frame.congruence_in_place(&mut a);
    let correction = add_implicit_terms(
        h,
        &mut a,
        &(ev.damping - ev.limit.damping - ev.sheet.damping),
        &(ev.stiffness - ev.limit.stiffness - ev.sheet.stiffness),
        &zd,
    );
    let solver = LockedSolver::new(a, locked_coordinates(plant))?;
    let slow_rhs = h * in_z(&slow_force) + correction;
    let mut y = *x;
    let mut dv_free;
    if clock.muscle_substeps == 1 {
        // One muscle step per macro step: the fibres step as in semi-implicit Euler and the
        // tendon forces stay at their start values, so no MTU length path is needed.
        dv_free = solver.solve(slow_rhs);
        muscles_euler_step(plant, h, x, ev, inputs.stimulation, &mut y);
    } else {
        // Predict the end posture with every force at its start value (contact, limits and
        // sheets too) for the MTU length path of the muscle substeps; the muscles read only the
        // joint coordinates, which z shares with q.
        let dz_pred;
        (dv_free, dz_pred) = solver.solve_pair(slow_rhs, h * in_z(&ev.force) + correction);
        let z_pred = z + h * (zd + dz_pred);
        let mean_force_change = muscles_substepped(
            plant,
            h,
            clock.muscle_substeps,
            x,
            &z_pred,
            ev,
            inputs.stimulation,
            &mut y,
        );
        if plant.subsystems.muscles {
            // Joint torques are the same generalised force in z.
            dv_free += solver.solve(h * muscle_generalised_force(ev, &mean_force_change));
        }
    }

    // The fast rows that can act within this step: contact points near the ground, joints near
    // a limit, and the sheets (stiff springs carrying the body weight, always).
    let contact_active: [bool; 4] = core::array::from_fn(|k| {
        let p = ev.kin.pos(Point::CONTACTS[k]);
        let v = ev.kin.vel(Point::CONTACTS[k]);
        let clearance = p.y - inputs.ground.height(p.x);
        plant.subsystems.contact
            && (inputs.contacts[k].in_contact || clearance <= 2.0 * (-v.y).max(0.0) * h + 1e-3)
    });
    let limit_active: [bool; 6] = core::array::from_fn(|i| {
        let c = LIMITED[i];
        let (low, up) = plant.limit_bounds(c);
        let reach = 2.0 * qd[c].abs() * h + 1e-3;
        plant.subsystems.joint_limits
            && (low.is_some_and(|lo| q[c] < lo + reach) || up.is_some_and(|u| q[c] > u - reach))
    });
    let mut gm = SMatrix::<f64, NF, NQ>::zeros();
    for k in (0..4).filter(|k| contact_active[*k]) {
        gm.fixed_rows_mut::<2>(2 * k)
            .copy_from(&frame.rows(ev.kin.jac(Point::CONTACTS[k])));
    }
    // Joint and sheet coordinates are their own rows in z as in q.
    for i in (0..6).filter(|i| limit_active[*i]) {
        gm[(LIMIT_ROWS + i, LIMITED[i])] = 1.0;
    }
    for leg in Leg::BOTH.iter().filter(|_| sheets) {
        gm[(SHEET_ROWS + leg.index(), leg.sheet())] = 1.0;
    }
    let active_rows: [bool; NF] = core::array::from_fn(|r| match r {
        r if r < LIMIT_ROWS => contact_active[r / 2],
        r if r < SHEET_ROWS => limit_active[r - LIMIT_ROWS],
        _ => sheets,
    });
    // Fast-space inverse inertia G A⁻¹ Gᵀ. The inactive rows of G are zero, and so are those
    // of W and of the kicks, so the substeps' velocity changes stay zero there; W·f runs over
    // the active columns alone (RowSpace::inverse_inertia_times).
    let mut fast = RowSpace::new(&solver, &mut workspace.fast);
    fast.span(&gm, &active_rows);

    // Fast substeps (semi-implicit Euler in fast space, events at substep boundaries), fewer
    // when no contact event is near.
    let substeps = if is_quiet(&contact_active, inputs.contacts, &ev.contact_force) {
        clock.quiet_substeps
    } else {
        clock.substeps
    };
    let hs = h / f64::from(substeps);
    let mut pos: [Vector2<f64>; 4] = Point::CONTACTS.map(|p| ev.kin.pos(p));
    let mut vel: [Vector2<f64>; 4] = Point::CONTACTS.map(|p| ev.kin.vel(p));
    // J̇ż of the contact points in z: their J̇q̇ plus the ball's term (every point moves with it).
    let bias: [Vector2<f64>; 4] = Point::CONTACTS.map(|p| ev.kin.bias[p as usize] + ball_bias);
    let mut angle: [f64; 6] = LIMITED.map(|c| q[c]);
    let mut rate: [f64; 6] = LIMITED.map(|c| qd[c]);
    let mut sheet: [f64; 2] = Leg::BOTH.map(|leg| q[leg.sheet()]);
    let mut sheet_rate: [f64; 2] = Leg::BOTH.map(|leg| qd[leg.sheet()]);
    let kick_per_substep = (gm * dv_free) / f64::from(substeps);
    let (mut impulse, mut position_impulse) = (Fast::zeros(), Fast::zeros());
    for j in 0..substeps {
        let mut f = Fast::zeros();
        for k in (0..4).filter(|k| contact_active[*k]) {
            // At j = 0 the walker has just updated the contact states at this very state, and
            // the evaluation holds their forces.
            let fk = if j > 0 {
                inputs.contacts[k].update(g, inputs.ground, inputs.trigger, pos[k], vel[k])
            } else {
                ev.contact_force[k]
            };
            f[2 * k] = fk.x;
            f[2 * k + 1] = fk.y;
        }
        for i in (0..6).filter(|i| limit_active[*i]) {
            let (low, up) = plant.limit_bounds(LIMITED[i]);
            f[LIMIT_ROWS + i] = limit_torque(angle[i], rate[i], low, up, limits).0;
        }
        for i in (0..2).filter(|_| sheets) {
            f[SHEET_ROWS + i] = plant.sheet_law(sheet[i], sheet_rate[i]).0;
        }
        // The ground's damping is what needs a fine explicit clock (its time constant is
        // ≈ 15 µs on the ball alone): take it implicitly, the springs explicitly.
        let mut damped = DampedRows::default();
        let pushing: [bool; 4] = core::array::from_fn(|k| contact_active[k] && f[2 * k + 1] > 0.0);
        for k in (0..4).filter(|k| pushing[*k]) {
            let (spring, damping) =
                vertical_spring_damper(g, inputs.ground.height(pos[k].x) - pos[k].y);
            f[2 * k + 1] = spring;
            damped.push(k, damping);
        }
        // The slow forces act over the whole step, as they do in continuous time: a kick at the
        // start would swing the contact velocity by ~1 cm/s against a law with v_max = 3 cm/s.
        let mut du = hs * fast.inverse_inertia_times(&f) + kick_per_substep;
        let free_vy: [f64; 4] = core::array::from_fn(|k| vel[k].y + du[2 * k + 1] + hs * bias[k].y);
        damped.apply(&fast, hs, &free_vy, &mut f, &mut du)?;
        impulse += hs * f;
        position_impulse += (hs * (h - f64::from(j) * hs)) * f;
        for k in (0..4).filter(|k| contact_active[*k]) {
            // J̇ż: the point accelerates with the posture even at constant ż (the macro step
            // sees the same change through the posture at its end).
            vel[k] += Vector2::new(du[2 * k], du[2 * k + 1]) + hs * bias[k];
            pos[k] += hs * vel[k];
        }
        for i in (0..6).filter(|i| limit_active[*i]) {
            rate[i] += du[LIMIT_ROWS + i];
            angle[i] += hs * rate[i];
        }
        for i in (0..2).filter(|_| sheets) {
            sheet_rate[i] += du[SHEET_ROWS + i];
            sheet[i] += hs * sheet_rate[i];
        }
    }

    // Macro update with the exact fast impulses: G·Δz reproduces the substep path.
    // With the slow velocity change spread evenly over n substeps, the positions see a fraction
    // (n + 1)/(2n) of it (1 for n = 1: semi-implicit Euler).
    let n = f64::from(substeps);
    let (dzd_fast, dz_fast) = fast.solve_pair(&impulse, &position_impulse);
    let zd_new = zd + dv_free + dzd_fast;
    let z_new = z + h * zd + (h * (n + 1.0) / (2.0 * n)) * dv_free + dz_fast;
    let (q_new, qd_new) = plant.skeleton.ball_rooted(&z_new, &zd_new);
    y.fixed_rows_mut::<NQ>(QD).copy_from(&qd_new);
    y.fixed_rows_mut::<NQ>(0).copy_from(&q_new);
    Some(y)
}

/// The contact points whose vertical ground damping a fast substep takes implicitly: the
/// points that penetrate with the law pushing at the start of the substep.
#[derive(Default)]
struct DampedRows {
    point: [usize; 4],
    damping: [f64; 4],
    n: usize,
}

impl DampedRows {
    fn push(&mut self, point: usize, damping: f64) {
        self.point[self.n] = point;
        self.damping[self.n] = damping;
        self.n += 1;
    }

    fn remove(&mut self, i: usize) {
        self.n -= 1;
        self.point[i] = self.point[self.n];
        self.damping[i] = self.damping[self.n];
    }

    /// Solve `v = v_free − h·W_VV·C·v` for the end vertical velocities v of the damped points,
    /// where `v_free` is where the springs and every other force take them (`free_vy`, per
    /// point). `f` holds the springs on those rows and `du` their velocity change; both gain
    /// the damping forces `−C·v`. The law only pushes (`F_y = max(0, s − c·v)`): a point whose
    /// solution would pull is released (no force at all this substep) and the rest solved again.
    /// `None` if the system is singular (it is not for a positive definite W).
    fn apply(
        &mut self,
        fast: &RowSpace<NF>,
        hs: f64,
        free_vy: &[f64; 4],
        f: &mut Fast,
        du: &mut Fast,
    ) -> Option<()> {
        let row = |k: usize| 2 * k + 1;
        while self.n > 0 {
            let mut m = [[0.0; 4]; 4];
            let mut v = [0.0; 4];
            let points = &self.point[..self.n];
            for (i, &pi) in points.iter().enumerate() {
                v[i] = free_vy[pi];
                for (j, &pj) in points.iter().enumerate() {
                    m[i][j] = hs * fast.inverse_inertia(row(pi), row(pj)) * self.damping[j];
                }
                m[i][i] += 1.0;
            }
            solve_unpivoted(self.n, &mut m, &mut v)?;
            if let Some(i) = (0..self.n).find(|&i| f[row(self.point[i])] < self.damping[i] * v[i]) {
                let r = row(self.point[i]);
                *du -= hs * fast.inverse_inertia_column(r) * f[r];
                f[r] = 0.0;
                self.remove(i);
                continue;
            }
            for (i, vi) in v[..self.n].iter().enumerate() {
                let r = row(self.point[i]);
                let damping_force = -self.damping[i] * vi;
                f[r] += damping_force;
                *du += hs * fast.inverse_inertia_column(r) * damping_force;
            }
            return Some(());
        }
        Some(())
    }
}

/// Solve the leading `n`×`n` block of `m·v = rhs` in place (`v` holds `rhs` on entry) by Gaussian
/// elimination without pivoting. Meant for `I + h·W·C` with W positive definite and C a positive
/// diagonal: it is `C^(-1/2)·S·C^(1/2)` with S = I + h·C^(1/2)·W·C^(1/2) positive definite, so
/// every pivot is a ratio of positive leading minors and no row exchange is needed (a general
/// LU with pivot search cost 7 % of the default scheme's instructions for these ≤ 4 rows).
/// `None` if a pivot is not positive.
#[allow(clippy::needless_range_loop)] // index loops read as the elimination's formulas
fn solve_unpivoted(n: usize, m: &mut [[f64; 4]; 4], v: &mut [f64; 4]) -> Option<()> {
    for k in 0..n {
        let pivot = m[k][k];
        if pivot.is_nan() || pivot <= 0.0 {
            return None;
        }
        for i in k + 1..n {
            let factor = m[i][k] / pivot;
            for j in k + 1..n {
                m[i][j] -= factor * m[k][j];
            }
            v[i] -= factor * v[k];
        }
    }
    for k in (0..n).rev() {
        let tail: f64 = (k + 1..n).map(|j| m[k][j] * v[j]).sum();
        v[k] = (v[k] - tail) / m[k][k];
    }
    Some(())
}

/// Generalised force of per-muscle force changes `df` at the geometry of the evaluation.
fn muscle_generalised_force(ev: &Evaluation, df: &[f64; NM]) -> VecQ {
    let mut f = VecQ::zeros();
    for leg in Leg::BOTH {
        let i = leg.index();
        let dfl: [f64; 7] = core::array::from_fn(|m| df[i * 7 + m]);
        let torque = crate::muscle::joint_torques(&ev.geometry[i], &dfl);
        for (c, t) in leg.joints().iter().zip(torque) {
            f[*c] += t;
        }
    }
    f
}

/// Muscles on their own clock: activation and fibre length by forward Euler over `substeps`
/// substeps, with the MTU length moving linearly from its value at the start of the step to its
/// value at the predicted end posture `q_end` (only its joint coordinates are read, so either
/// root works). Writes the new activations and fibre lengths into `y` and returns the mean
/// tendon force over the step minus the force at its start (N).
///
/// The fibres must not be stepped implicitly: on the steep eccentric branch of the inverse
/// force-velocity law (f_v just below N, docs/model.md §5.3) the linearisation overstates the stiffness
/// by two orders of magnitude and holds the fibre back, which walked 4 % fast at 20 µs.
#[allow(clippy::too_many_arguments)]
fn muscles_substepped(
    plant: &Plant,
    h: f64,
    substeps: u32,
    x: &StateVec,
    q_end: &VecQ,
    ev: &Evaluation,
    stim: &[f64; NM],
    y: &mut StateVec,
) -> [f64; NM] {
    let end_length: [[f64; 7]; 2] =
        Leg::BOTH.map(|leg| plant.geometry.lengths(leg.joints().map(|j| q_end[j])));
    let hs = h / f64::from(substeps);
    let decay = activation_decay(plant, hs);
    // The substeps run outermost: each muscle is a chain of dependent divisions and an exp,
    // and 14 independent chains side by side keep the divider busy (the same operations in
    // the same order per muscle as one chain after another, so the results are bit-identical).
    let mut a: [f64; NM] = core::array::from_fn(|k| x[ACT + k]);
    let mut l: [f64; NM] = core::array::from_fn(|k| x[LCE + k] + hs * ev.lce_rate[k]);
    let mut force_sum = ev.mtu_force;
    let mut force_length = ForceLengthSeries::<NM>::default();
    for j in 1..substeps {
        let s = f64::from(j) / f64::from(substeps);
        let mut l_mtu = [0.0; NM];
        for k in 0..NM {
            let (m0, m1) = (ev.mtu_length[k], end_length[k / 7][k % 7]);
            a[k] = stim[k] + (a[k] - stim[k]) * decay;
            l_mtu[k] = m0 + s * (m1 - m0);
        }
        let (mut force, mut rate) = ([0.0; NM], [0.0; NM]);
        contractions(&plant.law, &a, &l, &l_mtu, &mut force, &mut rate, |k, e| {
            force_length.factor(k, e)
        });
        for k in 0..NM {
            force_sum[k] += force[k];
            l[k] += hs * rate[k];
        }
    }
    let mut change = [0.0; NM];
    for k in 0..NM {
        y[ACT + k] = stim[k] + (a[k] - stim[k]) * decay;
        y[LCE + k] = l[k];
        change[k] = force_sum[k] / f64::from(substeps) - ev.mtu_force[k];
    }
    change
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{SimOptions, Walker};
    use crate::Model;
    use rand::{RngExt, SeedableRng};

    /// Quiet means every active point sticking under more than `QUIET_MIN_LOAD`; inactive
    /// points do not count.
    #[test]
    fn a_step_is_quiet_only_with_every_active_point_sticking_under_load() {
        let mut stuck = ContactPoint::default();
        stuck.in_contact = true;
        let loaded = Vector2::new(10.0, QUIET_MIN_LOAD + 1.0);
        let contacts = [stuck; 4];
        let active = [true, true, false, false];
        let force = [loaded, loaded, Vector2::zeros(), Vector2::zeros()];
        assert!(is_quiet(&active, &contacts, &force));
        let mut light = force;
        light[1].y = QUIET_MIN_LOAD;
        assert!(!is_quiet(&active, &contacts, &light));
        let mut sliding = contacts;
        sliding[0].mode = Friction::Slide;
        assert!(!is_quiet(&active, &sliding, &force));
        let mut approaching = contacts;
        approaching[1] = ContactPoint::default();
        assert!(!is_quiet(&active, &approaching, &force));
        // The unloaded right foot is not active here, so it does not count.
        assert!(is_quiet(&active, &approaching.map(|_| stuck), &force));
    }

    /// Old option files (no `quiet_substeps`) load without quiet steps, and such options
    /// serialise as before.
    #[test]
    fn quiet_substeps_are_optional_in_json() {
        let json = r#"{"multirate":{"substeps":20,"muscle_substeps":8}}"#;
        let scheme: Scheme = serde_json::from_str(json).unwrap();
        assert_eq!(
            scheme,
            Scheme::Multirate {
                substeps: 20,
                muscle_substeps: 8,
                quiet_substeps: None
            }
        );
        assert_eq!(serde_json::to_string(&scheme).unwrap(), json);
    }

    /// Quiet steps with the general count are no quiet steps, bit for bit; the default's
    /// 5 change the walk (so the quiet steps are taken at all).
    #[test]
    fn quiet_steps_with_the_general_count_change_nothing() {
        let walk = |quiet_substeps| {
            let options = SimOptions {
                scheme: Scheme::Multirate {
                    substeps: 20,
                    muscle_substeps: 8,
                    quiet_substeps,
                },
                record_interval: None,
                ..SimOptions::default()
            };
            let mut w = Walker::new(Model::default(), options).unwrap();
            w.advance(1.5);
            w.state().x
        };
        let uniform = walk(None);
        assert_eq!(walk(Some(20)), uniform);
        assert_ne!(walk(Some(5)), uniform);
    }

    /// `I + h·W·C` of the damped rows, for random positive definite W and positive C, is solved
    /// without pivoting to the accuracy of a pivoted LU, for every block size it meets.
    #[test]
    fn unpivoted_solve_matches_a_pivoted_lu_on_damped_row_systems() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for n in 1..=4 {
            for _ in 0..200 {
                let a = SMatrix::<f64, 4, 4>::from_fn(|_, _| rng.random_range(-1.0..1.0));
                let w = a * a.transpose() * rng.random_range(0.01..100.0)
                    + SMatrix::<f64, 4, 4>::identity() * 1e-6;
                let c: [f64; 4] = core::array::from_fn(|_| rng.random_range(1.0..1e5));
                let h = rng.random_range(1e-6..1e-3);
                let mut m = [[0.0; 4]; 4];
                let mut dense = SMatrix::<f64, 4, 4>::identity();
                for i in 0..n {
                    for j in 0..n {
                        m[i][j] = h * w[(i, j)] * c[j] + f64::from(u8::from(i == j));
                        dense[(i, j)] = m[i][j];
                    }
                }
                let rhs: [f64; 4] = core::array::from_fn(|i| {
                    if i < n {
                        rng.random_range(-1.0..1.0)
                    } else {
                        0.0
                    }
                });
                let mut v = rhs;
                solve_unpivoted(n, &mut m, &mut v).expect("positive pivots");
                let lu = dense.lu().solve(&SVector::from(rhs)).unwrap();
                for i in 0..n {
                    assert!(
                        (v[i] - lu[i]).abs() <= 1e-9 * (1.0 + lu[i].abs()),
                        "{n}: {v:?} {lu}"
                    );
                }
            }
        }
        let mut singular = [[0.0; 4]; 4];
        assert!(solve_unpivoted(2, &mut singular, &mut [1.0; 4]).is_none());
    }
}
