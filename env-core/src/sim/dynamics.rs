//! One derivative evaluation and the integration schemes.
//!
//! Pipeline per evaluation (MuJoCo's order): kinematics → contact forces → MTU
//! geometry → muscle contraction → joint torques and soft limits → sheet forces → equations of
//! motion. Discrete states (friction modes, contact flags, stimulations) are inputs and stay fixed
//! inside a step; they change only between steps (docs/model.md §7.3).

use nalgebra::{SVector, Vector2};

use crate::body::{coord, Kinematics, Leg, MatQ, Point, Skeleton, VecQ, NQ};
use crate::contact::{ContactPoint, Ground};
use crate::muscle::{contractions, joint_torques, GeometryLaw, LegGeometry, MtuLaw};
use crate::params::{JointLimitParams, Model, ThighModel};

/// Number of muscles (7 per leg).
pub const NM: usize = 14;
/// Continuous state size: q, q̇, activations, fibre lengths.
pub const NX: usize = 2 * NQ + 2 * NM;
/// The continuous state `[q (11), q̇ (11), A (14), l_ce (14)]`; muscle `m` of leg `l` is at
/// `l·7 + m`.
pub type StateVec = SVector<f64, NX>;

pub(crate) const QD: usize = NQ;
pub(crate) const ACT: usize = 2 * NQ;
pub(crate) const LCE: usize = 2 * NQ + NM;

/// Read the generalised coordinates.
pub fn q_of(x: &StateVec) -> VecQ {
    x.fixed_rows::<NQ>(0).into_owned()
}
/// Read the generalised velocities.
pub fn qd_of(x: &StateVec) -> VecQ {
    x.fixed_rows::<NQ>(QD).into_owned()
}
/// Activation of muscle `k` (0..14).
pub fn activation(x: &StateVec, k: usize) -> f64 {
    x[ACT + k]
}
/// Fibre length of muscle `k` (m).
pub fn fibre_length(x: &StateVec, k: usize) -> f64 {
    x[LCE + k]
}

/// Assemble a continuous state.
pub fn pack(q: &VecQ, qd: &VecQ, act: &[f64; NM], lce: &[f64; NM]) -> StateVec {
    let mut x = StateVec::zeros();
    x.fixed_rows_mut::<NQ>(0).copy_from(q);
    x.fixed_rows_mut::<NQ>(QD).copy_from(qd);
    for k in 0..NM {
        x[ACT + k] = act[k];
        x[LCE + k] = lce[k];
    }
    x
}

/// Which force elements act; all on by default. Switching some off gives the passive skeleton
/// for tests of the multibody part alone (energy conservation, free fall).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Subsystems {
    /// Muscle forces on the skeleton (the muscle states still evolve).
    pub muscles: bool,
    /// Ground contact forces.
    pub contact: bool,
    /// Joint soft limits.
    pub joint_limits: bool,
}

impl Default for Subsystems {
    fn default() -> Self {
        Self {
            muscles: true,
            contact: true,
            joint_limits: true,
        }
    }
}

/// Derived constants, computed once per model.
#[derive(Clone, Debug)]
pub struct Plant {
    /// The parameter set.
    pub model: Model,
    /// Active force elements.
    pub subsystems: Subsystems,
    /// Point chains and inertias.
    pub skeleton: Skeleton,
    /// F_max per muscle of one leg (N).
    pub fmax: [f64; 7],
    /// Sheet stiffness k_p (N/m).
    pub sheet_k: f64,
    /// The muscle law's constants per muscle of one leg (docs/model.md §5.3).
    pub(crate) law: [MtuLaw; 7],
    /// The muscle geometry's constants (docs/model.md §4).
    pub(crate) geometry: GeometryLaw,
}

impl Plant {
    /// Derive the constants of a model.
    pub fn new(model: Model, subsystems: Subsystems) -> Self {
        let skeleton = Skeleton::new(&model.body);
        let fmax = core::array::from_fn(|i| model.muscles.mtu[i].f_max);
        let sheet_k = model.body.sheet_stiffness();
        let law = core::array::from_fn(|i| MtuLaw::new(&model.muscles, &model.muscles.mtu[i]));
        Self {
            law,
            geometry: GeometryLaw::new(&model.muscles),
            model,
            subsystems,
            skeleton,
            fmax,
            sheet_k,
        }
    }

    /// Soft-limit bounds (lower, upper) of a limited coordinate (docs/model.md §3.1).
    pub(crate) fn limit_bounds(&self, c: usize) -> (Option<f64>, Option<f64>) {
        let l = &self.model.limits;
        match c {
            coord::ANKLE_L | coord::ANKLE_R => (Some(l.ankle_low), Some(l.ankle_up)),
            coord::KNEE_L | coord::KNEE_R => (None, Some(l.knee_up)),
            coord::HIP_L | coord::HIP_R => (None, Some(l.hip_up)),
            _ => (None, None),
        }
    }

    /// Thigh sheet force at compression `s` and rate `sd` (docs/model.md §1.3): `F = −k·s·(1 +
    /// sgn(s)·ṡ/v_max)`, unclipped, with its damping −∂F/∂ṡ and stiffness −∂F/∂s (clipped at 0)
    /// for the implicit solve. Multiplies by `1 / v_max`, off the substeps' chain, as the ground
    /// laws do (`contact::vertical_force`).
    pub(crate) fn sheet_law(&self, s: f64, sd: f64) -> (f64, f64, f64) {
        let inv_v = 1.0 / self.model.body.sheet_v_max;
        let gate = 1.0 + s.signum() * sd * inv_v;
        (
            -self.sheet_k * s * gate,
            self.sheet_k * s.abs() * inv_v,
            (self.sheet_k * gate).max(0.0),
        )
    }

    pub(crate) fn rigid_thighs(&self) -> bool {
        self.model.body.thigh == ThighModel::RigidThigh
    }
}

/// Everything one evaluation produces (all zero by default: a buffer for
/// [`Plant::complete_evaluation`]).
#[derive(Clone, Debug, Default)]
pub struct Evaluation {
    /// Kinematics at the evaluated state.
    pub kin: Kinematics,
    /// Joint-space mass matrix.
    pub mass: MatQ,
    /// Total generalised force (gravity, velocity products, contact, muscles, limits, sheets).
    pub force: VecQ,
    /// −∂force/∂q̇ of the stiff joint-limit and sheet laws (diagonal), for implicit damping.
    pub damping: VecQ,
    /// −∂force/∂q of the same laws (diagonal, clipped at 0).
    pub stiffness: VecQ,
    /// The joint-limit part of `force`, `damping` and `stiffness` (the multirate scheme moves
    /// the limits onto its fine clock).
    pub limit: StiffTerms,
    /// The thigh sheets' part of the same (the multirate scheme moves them onto its fine clock
    /// too; zero for rigid thighs).
    pub sheet: StiffTerms,
    /// Fibre velocities dl_ce/dt (m/s).
    pub lce_rate: [f64; NM],
    /// MTU forces (N).
    pub mtu_force: [f64; NM],
    /// MTU lengths (m).
    pub mtu_length: [f64; NM],
    /// Muscle geometry per leg (lengths and lever arms).
    pub geometry: [LegGeometry; 2],
    /// Ground forces on heel L, ball L, heel R, ball R (N).
    pub contact_force: [Vector2<f64>; 4],
}

/// The generalised forces of a stiff one-coordinate law (joint limits, thigh sheets) and their
/// implicit-solve coefficients, per generalised coordinate.
#[derive(Clone, Debug, Default)]
pub struct StiffTerms {
    /// Generalised forces (N m or N).
    pub force: VecQ,
    /// −∂torque/∂q̇.
    pub damping: VecQ,
    /// −∂torque/∂q.
    pub stiffness: VecQ,
}

/// The coordinates that have soft limits (docs/model.md §3.1): ankle, knee, hip of each leg.
pub const LIMITED: [usize; 6] = [
    coord::ANKLE_L,
    coord::KNEE_L,
    coord::HIP_L,
    coord::ANKLE_R,
    coord::KNEE_R,
    coord::HIP_R,
];

/// Soft-limit torque (docs/model.md §3.2) with its damping and stiffness for the implicit solve
/// (by `1 / w_max`, as the ground laws, `contact::vertical_force`).
pub(crate) fn limit_torque(
    phi: f64,
    rate: f64,
    low: Option<f64>,
    up: Option<f64>,
    l: &JointLimitParams,
) -> (f64, f64, f64) {
    let (c, inv_w) = (l.stiffness, 1.0 / l.w_max);
    if let Some(up) = up.filter(|up| phi > *up) {
        let gate = 1.0 + rate * inv_w;
        if gate > 0.0 {
            let pen = phi - up;
            return (-c * pen * gate, c * pen * inv_w, c * gate);
        }
    } else if let Some(low) = low.filter(|low| phi < *low) {
        let gate = 1.0 - rate * inv_w;
        if gate > 0.0 {
            let pen = low - phi;
            return (c * pen * gate, c * pen * inv_w, c * gate);
        }
    }
    (0.0, 0.0, 0.0)
}

impl Plant {
    /// Evaluate the dynamics at continuous state `x`, given the discrete state.
    pub fn evaluate(
        &self,
        x: &StateVec,
        ground: &Ground,
        contacts: &[ContactPoint; 4],
    ) -> Evaluation {
        let mut ev = Evaluation::default();
        self.evaluate_into(x, ground, contacts, &mut ev);
        ev
    }

    /// [`Plant::evaluate`] into `ev` (every field overwritten): for a caller that evaluates at
    /// every step and keeps the ~6 KB buffer (the env, for its observation and reward).
    pub fn evaluate_into(
        &self,
        x: &StateVec,
        ground: &Ground,
        contacts: &[ContactPoint; 4],
        ev: &mut Evaluation,
    ) {
        self.skeleton
            .kinematics_into(&q_of(x), &qd_of(x), &mut ev.kin);
        self.complete_evaluation(x, ground, contacts, ev);
    }

    /// [`Plant::evaluate`] in place: `ev.kin` already holds the kinematics at `x` (a walker needs
    /// them before the contact update that this evaluation reads), and every other field is
    /// overwritten. A walker keeps one `Evaluation` across its steps, so its ~6 KB are filled
    /// where they stay instead of being built and moved (docs/model.md §8.5).
    pub fn complete_evaluation(
        &self,
        x: &StateVec,
        ground: &Ground,
        contacts: &[ContactPoint; 4],
        ev: &mut Evaluation,
    ) {
        let m = &self.model;
        let kin = &ev.kin;
        let q = q_of(x);
        let qd = qd_of(x);
        let mut force = self.skeleton.gravity_minus_bias(kin);
        let mut damping = VecQ::zeros();
        let mut stiffness = VecQ::zeros();
        let mut limit = StiffTerms::default();
        let mut sheet = StiffTerms::default();

        // Contact (docs/model.md §2).
        let mut contact_force = [Vector2::zeros(); 4];
        for (k, point) in Point::CONTACTS
            .iter()
            .enumerate()
            .filter(|_| self.subsystems.contact)
        {
            let f = contacts[k].force(&m.ground, ground, kin.pos(*point), kin.vel(*point));
            contact_force[k] = f;
            force += kin.jac(*point).transpose() * f;
        }

        // Muscles (docs/model.md §4-§5) and joint soft limits (docs/model.md §3).
        let mut lce_rate = [0.0; NM];
        let mut mtu_force = [0.0; NM];
        let mut mtu_length = [0.0; NM];
        let geometry = Leg::BOTH.map(|leg| self.geometry.leg(leg.joints().map(|j| q[j])));
        for k in 0..NM {
            mtu_length[k] = geometry[k / 7].length[k % 7];
        }
        let activation = core::array::from_fn(|k| x[ACT + k]);
        let fibre = core::array::from_fn(|k| x[LCE + k]);
        contractions(
            &self.law,
            &activation,
            &fibre,
            &mtu_length,
            &mut mtu_force,
            &mut lce_rate,
            |_, exponent| exponent.exp(),
        );
        for leg in Leg::BOTH {
            let joints = leg.joints();
            let geo = &geometry[leg.index()];
            let f = core::array::from_fn(|m| mtu_force[leg.index() * 7 + m]);
            let torque = if self.subsystems.muscles {
                joint_torques(geo, &f)
            } else {
                [0.0; 3]
            };
            let l = &m.limits;
            let bounds = joints.map(|c| self.limit_bounds(c));
            for (j, (&jq, (low, up))) in joints.iter().zip(bounds).enumerate() {
                let (tl, d, s) = if self.subsystems.joint_limits {
                    limit_torque(q[jq], qd[jq], low, up, l)
                } else {
                    (0.0, 0.0, 0.0)
                };
                force[jq] += torque[j] + tl;
                damping[jq] += d;
                stiffness[jq] += s;
                limit.force[jq] = tl;
                limit.damping[jq] = d;
                limit.stiffness[jq] = s;
            }
        }

        self.skeleton.mass_matrix_into(kin, &mut ev.mass);
        if !self.rigid_thighs() {
            for leg in Leg::BOTH {
                let sc = leg.sheet();
                let (f, d, k) = self.sheet_law(q[sc], qd[sc]);
                force[sc] += f;
                damping[sc] += d;
                stiffness[sc] += k;
                sheet.force[sc] = f;
                sheet.damping[sc] = d;
                sheet.stiffness[sc] = k;
            }
        }
        ev.force = force;
        ev.damping = damping;
        ev.stiffness = stiffness;
        ev.limit = limit;
        ev.sheet = sheet;
        ev.lce_rate = lce_rate;
        ev.mtu_force = mtu_force;
        ev.mtu_length = mtu_length;
        ev.geometry = geometry;
        ev.contact_force = contact_force;
    }

    /// Load signal per leg before filtering (m of sheet compression): the sheet coordinate, or for
    /// rigid thighs the constraint force on the locked coordinate over k_p (docs/model.md §6.3).
    /// The accelerations (one more factorisation) are needed only for rigid thighs; `None` if
    /// the mass matrix is not positive definite there.
    pub fn load_signal(&self, x: &StateVec, ev: &Evaluation) -> Option<[f64; 2]> {
        let qdd = if self.rigid_thighs() {
            accelerations(self, ev)?
        } else {
            VecQ::zeros()
        };
        Some(Leg::BOTH.map(|leg| {
            let sc = leg.sheet();
            if self.rigid_thighs() {
                let inertial: f64 = (0..NQ).map(|j| ev.mass[(sc, j)] * qdd[j]).sum();
                let applied = ev.force[sc];
                // λ = (M q̈)_s − Q_s keeps s̈ = 0; a compression s_eq = −λ/k_p would hold it.
                (applied - inertial) / self.sheet_k
            } else {
                x[sc]
            }
        }))
    }
}

/// Cholesky factor of a generalised matrix with some coordinates held at zero (their rows and
/// columns replaced by the identity, their right-hand sides zeroed).
///
/// The factor is nalgebra's, computed in place ([`factor_in_place`]). The triangular
/// substitutions are written out here for one reason: each is a chain of eleven dependent steps,
/// and nalgebra's divide by the diagonal at every step, which put a divider latency on the chain
/// (the substitutions took about a seventh of the default scheme's wall time). The solver keeps
/// the inverses of the diagonal and multiplies by them instead: 1.08 times the default's
/// real-time factor (docs/model.md §8.5).
pub(crate) struct LockedSolver {
    /// The lower factor L of A = L·Lᵀ (the upper triangle is zero).
    l: MatQ,
    /// 1 / L_ii.
    inv_diag: [f64; NQ],
    locked: &'static [usize],
}

impl LockedSolver {
    /// Factor `a`; `None` if it is not positive definite.
    pub(crate) fn new(mut a: MatQ, locked: &'static [usize]) -> Option<Self> {
        for &c in locked {
            a.row_mut(c).fill(0.0);
            a.column_mut(c).fill(0.0);
            a[(c, c)] = 1.0;
        }
        factor_in_place(&mut a).then(|| Self {
            inv_diag: core::array::from_fn(|i| 1.0 / a[(i, i)]),
            l: a,
            locked,
        })
    }

    /// Solve for one right-hand side.
    pub(crate) fn solve(&self, rhs: VecQ) -> VecQ {
        let [x] = self.solve_each([rhs]);
        x
    }

    /// Solve for two right-hand sides, each exactly as [`LockedSolver::solve`] would.
    pub(crate) fn solve_pair(&self, a: VecQ, b: VecQ) -> (VecQ, VecQ) {
        let [a, b] = self.solve_each([a, b]);
        (a, b)
    }

    /// Solve for `K` right-hand sides, their backward substitutions side by side
    /// ([`LockedSolver::backward_each`]).
    fn solve_each<const K: usize>(&self, mut rhs: [VecQ; K]) -> [VecQ; K] {
        for r in &mut rhs {
            self.zero_locked(r);
            self.forward(r);
        }
        self.backward_each(&mut rhs);
        rhs
    }

    /// Zero the locked coordinates of a right-hand side (their rows are the identity's).
    fn zero_locked(&self, b: &mut VecQ) {
        for &c in self.locked {
            b[c] = 0.0;
        }
    }

    /// `b ← L⁻¹·b`, column by column: once `x_i` is known, every later row loses its share at once
    /// (independent updates, where a row-by-row dot product would chain them).
    fn forward(&self, b: &mut VecQ) {
        for i in 0..NQ {
            let x = b[i] * self.inv_diag[i];
            b[i] = x;
            for r in i + 1..NQ {
                b[r] -= x * self.l[(r, i)];
            }
        }
    }

    /// `b ← L⁻ᵀ·b` for several right-hand sides side by side. Each row's dot
    /// product waits for the row below it, a chain of dependent subtractions; two independent
    /// chains interleaved take about the time of one (docs/model.md §8.5). Each right-hand side
    /// sees the operations of a backward substitution of its own, in the same order.
    fn backward_each<const K: usize>(&self, b: &mut [VecQ; K]) {
        for i in (0..NQ).rev() {
            let mut x: [f64; K] = core::array::from_fn(|k| b[k][i]);
            for r in i + 1..NQ {
                let l = self.l[(r, i)];
                for (xk, bk) in x.iter_mut().zip(b.iter()) {
                    *xk -= l * bk[r];
                }
            }
            for (xk, bk) in x.iter().zip(b.iter_mut()) {
                bk[i] = xk * self.inv_diag[i];
            }
        }
    }
}

/// `a ← L` of `a = L·Lᵀ` (the upper triangle zeroed); false if `a` is not positive definite.
///
/// nalgebra's `Cholesky::new`, operation for operation (left-looking: column j loses
/// `L_jk·L[j.., k]` for each earlier column k, then takes the square root of its diagonal and is
/// divided by it), so the factor is the same to the bit. It is written out only to factor where
/// the matrix stays: nalgebra takes and returns it by value, two copies of 968 bytes a step.
fn factor_in_place(a: &mut MatQ) -> bool {
    let entries = a.as_mut_slice();
    for j in 0..NQ {
        let (before, from_j) = entries.split_at_mut(j * NQ);
        let column = &mut from_j[j..NQ];
        for k in 0..j {
            let earlier = &before[k * NQ + j..(k + 1) * NQ];
            let l_jk = earlier[0];
            for (e, l) in column.iter_mut().zip(earlier) {
                *e -= l_jk * l;
            }
        }
        // nalgebra's test: a zero, negative or NaN pivot has no (real) square root.
        if column[0].is_nan() || column[0] <= 0.0 {
            return false;
        }
        let pivot = column[0].sqrt();
        column[0] = pivot;
        for e in &mut column[1..] {
            *e /= pivot;
        }
    }
    for j in 1..NQ {
        entries[j * NQ..j * NQ + j].fill(0.0);
    }
    true
}

/// The space spanned by the rows of a matrix B (the fast rows of the multirate step) under a
/// [`LockedSolver`]'s A: its inverse inertia `W = B·A⁻¹·Bᵀ` through one forward substitution
/// (with A = L·Lᵀ it is `ZᵀZ` for `Z = L⁻¹Bᵀ`), and `Z` itself, with which
/// [`RowSpace::solve_pair`] maps forces of that space back by the backward substitution alone.
///
/// Made empty by [`RowSpace::new`] on a [`RowSpaceStorage`] the caller keeps from step to
/// step, then filled by [`RowSpace::span`].
pub(crate) struct RowSpace<'a, const R: usize> {
    solver: &'a LockedSolver,
    storage: &'a mut RowSpaceStorage<R>,
    /// The active rows, in order (the first `n`).
    active: [usize; R],
    n: usize,
}

/// The 3.5 KB of `Z` and `W` behind a [`RowSpace`], kept by the walker from step to step.
/// A space writes its active columns whole and reads nothing else, so the columns of rows
/// that were active in an earlier step may hold that step's values. Zeroing the whole storage
/// every step was 3 % of the default scheme's wall time (`memset` in a profile); keeping it
/// bought 2.2 % (docs/model.md §8.5).
#[derive(Clone, Debug)]
pub(crate) struct RowSpaceStorage<const R: usize> {
    z: nalgebra::SMatrix<f64, NQ, R>,
    w: nalgebra::SMatrix<f64, R, R>,
}

impl<const R: usize> Default for RowSpaceStorage<R> {
    fn default() -> Self {
        Self {
            z: nalgebra::SMatrix::zeros(),
            w: nalgebra::SMatrix::zeros(),
        }
    }
}

impl<'a, const R: usize> RowSpace<'a, R> {
    /// The empty space of `solver` (no row yet) on `storage`, whatever it holds.
    pub(crate) fn new(solver: &'a LockedSolver, storage: &'a mut RowSpaceStorage<R>) -> Self {
        Self {
            solver,
            storage,
            active: [0; R],
            n: 0,
        }
    }

    /// Span the rows of `b` marked in `rows`; only those may be nonzero, and the substitutions
    /// and products run over them alone (the others would give exact zeros). Once per space:
    /// it adds to the empty space of [`RowSpace::new`]. Each active column of `Z` and `W` is
    /// written whole, `W`'s with zeros in the inactive rows.
    pub(crate) fn span(&mut self, b: &nalgebra::SMatrix<f64, R, NQ>, rows: &[bool; R]) {
        debug_assert_eq!(self.n, 0, "a row space is spanned once");
        let (solver, space) = (self.solver, self);
        for r in (0..R).filter(|r| rows[*r]) {
            let mut column = b.row(r).transpose();
            solver.zero_locked(&mut column);
            solver.forward(&mut column);
            space.storage.z.set_column(r, &column);
            space.storage.w.column_mut(r).fill(0.0);
            space.active[space.n] = r;
            space.n += 1;
        }
        let (z, w, active) = (
            &space.storage.z,
            &mut space.storage.w,
            &space.active[..space.n],
        );
        for (i, &r) in active.iter().enumerate() {
            for &c in &active[..=i] {
                let v = z.column(r).dot(&z.column(c));
                w[(r, c)] = v;
                w[(c, r)] = v;
            }
        }
    }

    /// Entry `(r, c)` of the inverse inertia `W` for an active column `c`.
    pub(crate) fn inverse_inertia(&self, r: usize, c: usize) -> f64 {
        self.debug_assert_active(c);
        self.storage.w[(r, c)]
    }

    /// Column `c` of the inverse inertia `W`, zero outside the active rows, for an active `c`.
    pub(crate) fn inverse_inertia_column(&self, c: usize) -> nalgebra::SVectorView<'_, f64, R> {
        self.debug_assert_active(c);
        self.storage.w.column(c)
    }

    /// Only the active columns of the storage belong to this space; the others may hold an
    /// earlier step's values.
    fn debug_assert_active(&self, c: usize) {
        debug_assert!(
            self.active[..self.n].contains(&c),
            "column {c} is not active"
        );
    }

    /// `W·f`, column by column over the active columns alone: the others are zero, and so is
    /// their share of the dense product (the multirate substeps take this product once per
    /// substep, with about half of the columns active in a walk). The columns are added in the
    /// order of the dense product, so the result is the same.
    pub(crate) fn inverse_inertia_times(
        &self,
        f: &nalgebra::SVector<f64, R>,
    ) -> nalgebra::SVector<f64, R> {
        self.active_columns_times(&self.storage.w, f)
    }

    /// `m·f` for `W` or `Z`, over the active columns alone (the others are zero in the space,
    /// whatever the storage holds), in the dense product's order.
    fn active_columns_times<const D: usize>(
        &self,
        m: &nalgebra::SMatrix<f64, D, R>,
        f: &nalgebra::SVector<f64, R>,
    ) -> nalgebra::SVector<f64, D> {
        let mut out = nalgebra::SVector::<f64, D>::zeros();
        for &c in &self.active[..self.n] {
            out.axpy(f[c], &m.column(c), 1.0);
        }
        out
    }

    /// `A⁻¹·Bᵀ·f` for two forces `f`, `g` of the space: `L⁻ᵀ·(Z·f)`, the forward half of each
    /// solve already done by the substitution that made `Z` (the multirate step maps its
    /// velocity and position impulses back together, [`LockedSolver::solve_pair`]).
    pub(crate) fn solve_pair(
        &self,
        f: &nalgebra::SVector<f64, R>,
        g: &nalgebra::SVector<f64, R>,
    ) -> (VecQ, VecQ) {
        let mut x = [
            self.active_columns_times(&self.storage.z, f),
            self.active_columns_times(&self.storage.z, g),
        ];
        self.solver.backward_each(&mut x);
        let [a, b] = x;
        (a, b)
    }
}

/// Generalised accelerations `M⁻¹·Q` of an evaluation (locked coordinates give zero).
pub fn accelerations(plant: &Plant, ev: &Evaluation) -> Option<VecQ> {
    LockedSolver::new(ev.mass, locked_coordinates(plant)).map(|s| s.solve(ev.force))
}

/// Coordinates held fixed by the model (the sheets of rigid thighs).
pub fn locked_coordinates(plant: &Plant) -> &'static [usize] {
    if plant.rigid_thighs() {
        &[coord::SHEET_L, coord::SHEET_R]
    } else {
        &[]
    }
}

/// Activation dynamics `dA/dt = (S − A)/τ` (docs/model.md §5.3).
pub(crate) fn activation_rate(plant: &Plant, x: &StateVec, stim: &[f64; NM]) -> [f64; NM] {
    let tau = plant.model.muscles.tau;
    core::array::from_fn(|k| (stim[k] - x[ACT + k]) / tau)
}

/// Time derivative of the continuous state.
pub(crate) fn derivative(
    plant: &Plant,
    x: &StateVec,
    ev: &Evaluation,
    stim: &[f64; NM],
) -> Option<StateVec> {
    let qdd = accelerations(plant, ev)?;
    let act = activation_rate(plant, x, stim);
    let mut dx = StateVec::zeros();
    dx.fixed_rows_mut::<NQ>(0)
        .copy_from(&x.fixed_rows::<NQ>(QD));
    dx.fixed_rows_mut::<NQ>(QD).copy_from(&qdd);
    for k in 0..NM {
        dx[ACT + k] = act[k];
        dx[LCE + k] = ev.lce_rate[k];
    }
    Some(dx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// A random symmetric positive definite matrix with a spread of scales, like a mass matrix
    /// with implicit stiff terms on its diagonal.
    fn spd(rng: &mut rand_chacha::ChaCha8Rng) -> MatQ {
        let b = MatQ::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let mut a = b * b.transpose();
        for i in 0..NQ {
            a[(i, i)] += rng.random_range(1e-3..1e3);
        }
        a
    }

    /// Completed over a buffer of another state's evaluation, an evaluation is the one
    /// `evaluate` builds afresh, bit for bit.
    #[test]
    fn complete_evaluation_overwrites_every_field() {
        let plant = Plant::new(Model::default(), Subsystems::default());
        let (q, qd) = crate::body::initial_coordinates(&plant.model.initial);
        let x = pack(&q, &qd, &[0.3; NM], &[0.08; NM]);
        let mut contacts = [ContactPoint::default(); 4];
        contacts[1].in_contact = true;
        let ground = Ground::default();
        let fresh = plant.evaluate(&x, &ground, &contacts);
        let other = pack(&(q * 0.9), &(qd * 2.0), &[0.7; NM], &[0.05; NM]);
        let mut reused = plant.evaluate(&other, &ground, &[ContactPoint::default(); 4]);
        plant.skeleton.kinematics_into(&q, &qd, &mut reused.kin);
        plant.complete_evaluation(&x, &ground, &contacts, &mut reused);
        assert_eq!(format!("{fresh:?}"), format!("{reused:?}"));
    }

    /// The substitutions by inverse diagonals solve `A·x = b` to the accuracy of nalgebra's LU,
    /// with the locked coordinates zero; the row space's `W` and `solve_pair` agree with dense
    /// products of the same solves.
    #[test]
    fn locked_solves_match_a_dense_lu_and_the_row_space_agrees() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        const LOCKED: &[usize] = &[2, 7];
        for _ in 0..200 {
            let a = spd(&mut rng);
            let rhs = VecQ::from_fn(|_, _| rng.random_range(-10.0..10.0));
            let solver = LockedSolver::new(a, LOCKED).expect("positive definite");
            let x = solver.solve(rhs);
            let mut reduced = a;
            let mut reduced_rhs = rhs;
            for &c in LOCKED {
                reduced.row_mut(c).fill(0.0);
                reduced.column_mut(c).fill(0.0);
                reduced[(c, c)] = 1.0;
                reduced_rhs[c] = 0.0;
            }
            let lu = reduced.lu().solve(&reduced_rhs).expect("regular");
            for i in 0..NQ {
                assert!(
                    (x[i] - lu[i]).abs() <= 1e-9 * (1.0 + lu[i].abs()),
                    "{x} {lu}"
                );
            }
            for &c in LOCKED {
                assert_eq!(x[c], 0.0);
            }

            let b = nalgebra::SMatrix::<f64, 3, NQ>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            // Storage left by another step: the space must read only what it writes.
            let mut storage = RowSpaceStorage::<3> {
                z: nalgebra::SMatrix::repeat(f64::NAN),
                w: nalgebra::SMatrix::repeat(f64::NAN),
            };
            let mut space = RowSpace::new(&solver, &mut storage);
            space.span(&b, &[true, false, true]);
            let f = nalgebra::SVector::<f64, 3>::new(0.7, 0.0, -1.3);
            let g = nalgebra::SVector::<f64, 3>::new(-0.2, 0.0, 2.1);
            let (dense_f, dense_g) = (
                solver.solve(b.transpose() * f),
                solver.solve(b.transpose() * g),
            );
            let (mapped_f, mapped_g) = space.solve_pair(&f, &g);
            for i in 0..NQ {
                assert!((mapped_f[i] - dense_f[i]).abs() <= 1e-9 * (1.0 + dense_f[i].abs()));
                assert!((mapped_g[i] - dense_g[i]).abs() <= 1e-9 * (1.0 + dense_g[i].abs()));
            }
            // Two right-hand sides at once are each solved exactly as alone.
            let (ra, rb) = (
                VecQ::from_fn(|_, _| rng.random_range(-10.0..10.0)),
                VecQ::from_fn(|_, _| rng.random_range(-10.0..10.0)),
            );
            assert_eq!(
                solver.solve_pair(ra, rb),
                (solver.solve(ra), solver.solve(rb))
            );
            let columns: Vec<VecQ> = (0..NQ).map(|c| solver.solve(VecQ::ith(c, 1.0))).collect();
            let w = b * MatQ::from_columns(&columns) * b.transpose();
            let w_space =
                space.inverse_inertia_times(&nalgebra::SVector::<f64, 3>::new(1.0, 0.0, 1.0));
            for r in [0, 2] {
                let dense = w[(r, 0)] + w[(r, 2)];
                assert!((w_space[r] - dense).abs() <= 1e-9 * (1.0 + dense.abs()));
            }
            assert_eq!(w_space[1], 0.0);
            assert_eq!(space.inverse_inertia_column(0)[1], 0.0);
            assert!(
                (space.inverse_inertia(2, 0) - w[(2, 0)]).abs() <= 1e-9 * (1.0 + w[(2, 0)].abs())
            );
        }
        let mut not_pd = MatQ::identity();
        not_pd[(4, 4)] = -1.0;
        assert!(LockedSolver::new(not_pd, LOCKED).is_none());
    }

    /// The factorisation in place is nalgebra's Cholesky to the bit (the walks' bit-identity
    /// rests on it), and fails where nalgebra's does: a zero, negative or NaN pivot.
    #[test]
    fn factor_in_place_is_nalgebras_cholesky_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..500 {
            let a = spd(&mut rng);
            let mut l = a;
            assert!(factor_in_place(&mut l));
            assert_eq!(l, a.cholesky().expect("positive definite").unpack());
        }
        for bad in [0.0, -1e-3, f64::NAN] {
            let mut a = spd(&mut rng);
            // Column 6's pivot after the elimination of the columns before it is its Schur
            // complement; a diagonal of `bad` minus nothing makes it `bad`.
            a.row_mut(6).fill(0.0);
            a.column_mut(6).fill(0.0);
            a[(6, 6)] = bad;
            assert!(a.cholesky().is_none());
            assert!(!factor_in_place(&mut a), "pivot {bad}");
        }
    }
}
