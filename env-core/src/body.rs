//! Planar multibody skeleton: (q, q̇) → point kinematics, Jacobians, mass matrix, gravity and
//! velocity-product forces.
//!
//! docs/model.md §1. The tree is rooted at the left ball (planar joint x, y, γ_F) and runs
//! left foot → shank → thigh-low → (sheet) → thigh-high → HAT → right thigh-high → (sheet) →
//! thigh-low → shank → foot. Generalised coordinates are the joint angles of §1.4 themselves, so
//! a joint torque is directly the generalised force on its coordinate.
//!
//! Every point is `root + Σ_t c_t(q)·e(γ_t)` where each absolute angle γ_t is a fixed linear
//! combination of q and each length c_t is constant or affine in a sheet coordinate. That gives
//! positions, velocities, Jacobians and the velocity-product ("bias") accelerations in closed form:
//! `p̈ = J q̈ + Σ_t (2 ċ_t γ̇_t e⊥ − c_t γ̇_t² e)`.

use nalgebra::{SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};

use crate::params::{BodyParams, GRAVITY};

mod hip_frame;
pub use hip_frame::HipFrame;

/// Number of generalised coordinates (3 root + 6 revolute + 2 prismatic sheets, docs/model.md §1.1).
pub const NQ: usize = 11;
/// A generalised vector (coordinates, velocities, forces).
pub type VecQ = SVector<f64, NQ>;
/// A generalised matrix (mass matrix).
pub type MatQ = SMatrix<f64, NQ, NQ>;
/// A point Jacobian: world (x, y) velocity per generalised velocity.
pub type PointJacobian = SMatrix<f64, 2, NQ>;

/// Indices of the generalised coordinates.
pub mod coord {
    /// Left ball x (m).
    pub const X: usize = 0;
    /// Left ball y (m).
    pub const Y: usize = 1;
    /// Left foot direction γ_F (rad, heel→ball, counter-clockwise from +x).
    pub const FOOT_L: usize = 2;
    /// Left ankle angle φ_a (rad).
    pub const ANKLE_L: usize = 3;
    /// Left knee angle φ_k (rad).
    pub const KNEE_L: usize = 4;
    /// Left sheet compression s (m).
    pub const SHEET_L: usize = 5;
    /// Left hip angle φ_h (rad).
    pub const HIP_L: usize = 6;
    /// Right hip angle (rad).
    pub const HIP_R: usize = 7;
    /// Right sheet compression (m).
    pub const SHEET_R: usize = 8;
    /// Right knee angle (rad).
    pub const KNEE_R: usize = 9;
    /// Right ankle angle (rad).
    pub const ANKLE_R: usize = 10;
}

/// A leg.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Leg {
    /// Left leg (the initial stance leg, carrying the root).
    Left,
    /// Right leg.
    Right,
}

impl Leg {
    /// Both legs, left first (index order of every per-leg array).
    pub const BOTH: [Leg; 2] = [Leg::Left, Leg::Right];
    /// 0 for left, 1 for right.
    pub const fn index(self) -> usize {
        self as usize
    }
    /// The other leg.
    pub const fn other(self) -> Leg {
        match self {
            Leg::Left => Leg::Right,
            Leg::Right => Leg::Left,
        }
    }
    /// Coordinate indices of this leg's ankle, knee and hip angles.
    pub const fn joints(self) -> [usize; 3] {
        match self {
            Leg::Left => [coord::ANKLE_L, coord::KNEE_L, coord::HIP_L],
            Leg::Right => [coord::ANKLE_R, coord::KNEE_R, coord::HIP_R],
        }
    }
    /// Coordinate index of this leg's sheet compression.
    pub const fn sheet(self) -> usize {
        match self {
            Leg::Left => coord::SHEET_L,
            Leg::Right => coord::SHEET_R,
        }
    }
}

/// Absolute segment directions (docs/model.md §1.4), each a fixed ±1 combination of coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(usize)]
enum Angle {
    FootL,
    ShankL,
    ThighL,
    Hat,
    ThighR,
    ShankR,
    FootR,
}

const N_ANGLES: usize = 7;

/// γ_k = γ_{k-1} + sign·q[coord]; the chain of docs/model.md §1.5.
const ANGLE_CHAIN: [(usize, f64); N_ANGLES] = [
    (coord::FOOT_L, 1.0),   // γ_F,L
    (coord::ANKLE_L, 1.0),  // γ_S = γ_F + φ_a
    (coord::KNEE_L, -1.0),  // γ_T = γ_S − φ_k
    (coord::HIP_L, 1.0),    // γ_H = γ_T + φ_h
    (coord::HIP_R, -1.0),   // γ_T,R = γ_H − φ_h,R
    (coord::KNEE_R, 1.0),   // γ_S,R = γ_T,R + φ_k,R
    (coord::ANKLE_R, -1.0), // γ_F,R = γ_S,R − φ_a,R
];

/// Named points of the skeleton. The first nine are the bodies' centres of mass.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(usize)]
pub enum Point {
    /// Left foot COM.
    FootL,
    /// Left shank COM.
    ShankL,
    /// Left thigh-low COM.
    ThighLowL,
    /// Left thigh-high COM.
    ThighHighL,
    /// HAT COM.
    Hat,
    /// Right thigh-high COM.
    ThighHighR,
    /// Right thigh-low COM.
    ThighLowR,
    /// Right shank COM.
    ShankR,
    /// Right foot COM.
    FootR,
    /// Left heel contact point.
    HeelL,
    /// Left ball contact point (the root).
    BallL,
    /// Right heel contact point.
    HeelR,
    /// Right ball contact point.
    BallR,
    /// Left ankle.
    AnkleL,
    /// Left knee.
    KneeL,
    /// Hip (both hips coincide).
    Hip,
    /// Right knee.
    KneeR,
    /// Right ankle.
    AnkleR,
}

/// Number of named points.
pub const N_POINTS: usize = 18;
/// Number of bodies (points 0..9 are their COMs).
pub const N_BODIES: usize = 9;

impl Point {
    /// Contact points in the order of every per-contact array: left heel, left ball, right heel,
    /// right ball (docs/model.md §2).
    pub const CONTACTS: [Point; 4] = [Point::HeelL, Point::BallL, Point::HeelR, Point::BallR];
}

/// One vector of a point's chain: `(length + sheet_coef·q[sheet]) · e(angle)`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Term {
    angle: Angle,
    length: f64,
    sheet: Option<(usize, f64)>,
}

const MAX_TERMS: usize = 6;

#[derive(Clone, Copy, Debug)]
struct PointDef {
    terms: [Term; MAX_TERMS],
    len: usize,
}

/// How [`Skeleton::kinematics`] reaches a point: from the point whose chain is the longest
/// proper prefix of its own (or from the root), adding the remaining terms. The chains share
/// their prefixes (the left ankle, knee and hip lead to everything above them), so each point
/// costs one term instead of its whole chain, with the very same additions in the same order.
#[derive(Clone, Copy, Debug)]
struct Step {
    point: usize,
    parent: Option<usize>,
    from_term: usize,
}

/// The nonzero entries (coordinate, ±1) of one row ∂γ/∂q, and how many there are.
impl Term {
    /// The term's length and its rate: constant, or affine in a sheet coordinate.
    fn length_and_rate(&self, q: &VecQ, qd: &VecQ) -> (f64, f64) {
        match self.sheet {
            Some((s, coef)) => (self.length + coef * q[s], coef * qd[s]),
            None => (self.length, 0.0),
        }
    }
}

/// The absolute angles γ of [`ANGLE_CHAIN`] and their rates at (q, q̇).
fn absolute_angles(q: &VecQ, qd: &VecQ) -> ([f64; N_ANGLES], [f64; N_ANGLES]) {
    let mut gamma = [0.0; N_ANGLES];
    let mut gamma_dot = [0.0; N_ANGLES];
    let (mut g, mut gd) = (0.0, 0.0);
    for (k, (c, sign)) in ANGLE_CHAIN.iter().enumerate() {
        g += sign * q[*c];
        gd += sign * qd[*c];
        gamma[k] = g;
        gamma_dot[k] = gd;
    }
    (gamma, gamma_dot)
}

type AngleRow = ([(usize, f64); N_ANGLES], usize);

/// Geometry and inertia of the skeleton, derived once from [`BodyParams`].
#[derive(Clone, Debug)]
pub struct Skeleton {
    points: [PointDef; N_POINTS],
    body_angle: [Angle; N_BODIES],
    /// Body masses (kg), in [`Point`] order of the first nine points.
    pub mass: [f64; N_BODIES],
    /// Body inertias about their COMs (kg m²).
    pub inertia: [f64; N_BODIES],
    /// Total mass (kg).
    pub total_mass: f64,
    /// Rows of ∂γ/∂q for the seven absolute angles.
    angle_rows: [[f64; NQ]; N_ANGLES],
    /// The nonzero entries of each row of `angle_rows`, in coordinate order.
    angle_nonzero: [AngleRow; N_ANGLES],
    /// Per body, how many coordinates its COM Jacobian and angle row can depend on: the
    /// coordinates are numbered along the chain from the root (docs/model.md §1.2), so a body's
    /// are the first ones, and the rest of its mass-matrix contribution is zero.
    body_coords: [usize; N_BODIES],
    /// The order in which the points' chains are evaluated, parents first.
    order: [Step; N_POINTS],
}

/// Evaluation order of the point chains: each point after the point whose chain is the longest
/// proper prefix of its own (its parent), roots first (see [`Step`]).
fn chain_order(points: &[PointDef; N_POINTS]) -> [Step; N_POINTS] {
    let steps: [Step; N_POINTS] = core::array::from_fn(|i| {
        let def = &points[i];
        let parent = (0..N_POINTS)
            .filter(|&j| {
                let other = &points[j];
                j != i && other.len < def.len && other.terms[..other.len] == def.terms[..other.len]
            })
            .max_by_key(|&j| points[j].len);
        Step {
            point: i,
            parent,
            from_term: parent.map_or(0, |j| points[j].len),
        }
    });
    // Parents have shorter chains, so ordering by chain length puts them first.
    let mut order = steps;
    order.sort_by_key(|s| points[s.point].len);
    order
}

impl Skeleton {
    /// Build the point chains and inertias of docs/model.md §1.2-§1.5.
    pub fn new(p: &BodyParams) -> Self {
        let t = |angle, length| Term {
            angle,
            length,
            sheet: None,
        };
        let ts = |angle, length, sheet, coef| Term {
            angle,
            length,
            sheet: Some((sheet, coef)),
        };
        let lt = p.thigh_length;
        let high_com = p.thigh_high_com_from_hip();
        // Left leg from the root (left ball B).
        let ankle_l = t(Angle::FootL, -p.ankle_to_ball);
        let knee_l = t(Angle::ShankL, p.shank_length);
        let hip_l = ts(Angle::ThighL, -lt, coord::SHEET_L, 1.0); // −(l − s)·e(γ_T)
                                                                 // Right leg from the hip.
        let knee_r = ts(Angle::ThighR, lt, coord::SHEET_R, -1.0); // +(l − s)·e(γ_T,R)
        let ankle_r = t(Angle::ShankR, -p.shank_length);
        let chain = |head: &[Term], tail: Term| {
            let mut terms = [t(Angle::FootL, 0.0); MAX_TERMS];
            terms[..head.len()].copy_from_slice(head);
            terms[head.len()] = tail;
            PointDef {
                terms,
                len: head.len() + 1,
            }
        };
        let root_only = PointDef {
            terms: [t(Angle::FootL, 0.0); MAX_TERMS],
            len: 0,
        };
        let to_hip = [ankle_l, knee_l, hip_l];
        let to_knee_r = [ankle_l, knee_l, hip_l, knee_r];
        let to_ankle_r = [ankle_l, knee_l, hip_l, knee_r, ankle_r];
        let foot_com_r = p.ankle_to_ball - p.foot_com_to_ball; // ahead of the ankle
        let heel_r = p.foot_length - p.ankle_to_ball; // behind the ankle
        let points = [
            chain(&[], t(Angle::FootL, -p.foot_com_to_ball)),
            chain(&[ankle_l], t(Angle::ShankL, p.shank_com)),
            chain(&[ankle_l, knee_l], t(Angle::ThighL, -p.thigh_low_com())),
            chain(&to_hip, t(Angle::ThighL, high_com)),
            chain(&to_hip, t(Angle::Hat, p.hat_com)),
            chain(&to_hip, t(Angle::ThighR, high_com)),
            chain(&to_knee_r, t(Angle::ThighR, -p.thigh_low_com())),
            chain(&to_ankle_r, t(Angle::ShankR, p.shank_com)),
            chain(&to_ankle_r, t(Angle::FootR, foot_com_r)),
            chain(&[], t(Angle::FootL, -p.foot_length)),
            root_only,
            chain(&to_ankle_r, t(Angle::FootR, -heel_r)),
            chain(&to_ankle_r, t(Angle::FootR, p.ankle_to_ball)),
            chain(&[], ankle_l),
            chain(&[ankle_l], knee_l),
            chain(&[ankle_l, knee_l], hip_l),
            chain(&to_hip, knee_r),
            chain(&to_knee_r, ankle_r),
        ];
        let mut angle_rows = [[0.0; NQ]; N_ANGLES];
        let mut row: [f64; NQ] = [0.0; NQ];
        for (k, (c, sign)) in ANGLE_CHAIN.iter().enumerate() {
            row[*c] = *sign;
            angle_rows[k] = row;
        }
        let (m_lo, m_hi) = (p.thigh_low_mass(), p.thigh_high_mass());
        let (i_lo, i_hi) = (p.thigh_low_inertia(), p.thigh_high_inertia());
        Self {
            body_angle: [
                Angle::FootL,
                Angle::ShankL,
                Angle::ThighL,
                Angle::ThighL,
                Angle::Hat,
                Angle::ThighR,
                Angle::ThighR,
                Angle::ShankR,
                Angle::FootR,
            ],
            mass: [
                p.foot_mass,
                p.shank_mass,
                m_lo,
                m_hi,
                p.hat_mass,
                m_hi,
                m_lo,
                p.shank_mass,
                p.foot_mass,
            ],
            inertia: [
                p.foot_inertia,
                p.shank_inertia,
                i_lo,
                i_hi,
                p.hat_inertia,
                i_hi,
                i_lo,
                p.shank_inertia,
                p.foot_inertia,
            ],
            total_mass: p.total_mass(),
            angle_nonzero: angle_rows.map(|row| {
                let mut nz = [(0, 0.0); N_ANGLES];
                let mut n = 0;
                for (c, r) in row.iter().enumerate().filter(|(_, r)| **r != 0.0) {
                    nz[n] = (c, *r);
                    n += 1;
                }
                (nz, n)
            }),
            angle_rows,
            body_coords: [0; N_BODIES],
            order: chain_order(&points),
            points,
        }
        .with_body_coords()
    }

    /// Fill `body_coords` from the point chains: a body depends on the root, on every coordinate
    /// in the angle rows of its chain's terms and its own angle, and on the sheets in its chain.
    fn with_body_coords(mut self) -> Self {
        for b in 0..N_BODIES {
            let mut used = [false; NQ];
            used[coord::X] = true;
            used[coord::Y] = true;
            let def = &self.points[b];
            let angles = def.terms[..def.len]
                .iter()
                .map(|t| t.angle)
                .chain([self.body_angle[b]]);
            for a in angles {
                for (c, r) in self.angle_rows[a as usize].iter().enumerate() {
                    used[c] |= *r != 0.0;
                }
            }
            for t in &def.terms[..def.len] {
                if let Some((s, _)) = t.sheet {
                    used[s] = true;
                }
            }
            let n = used.iter().take_while(|u| **u).count();
            assert!(
                used[n..].iter().all(|u| !u),
                "body {b} depends on a coordinate beyond its chain's prefix"
            );
            self.body_coords[b] = n;
        }
        self
    }

    /// Positions, velocities, Jacobians and bias accelerations of every named point at (q, q̇).
    pub fn kinematics(&self, q: &VecQ, qd: &VecQ) -> Kinematics {
        let mut kin = Kinematics::default();
        self.kinematics_into(q, qd, &mut kin);
        kin
    }

    /// [`Skeleton::kinematics`] written over `kin`, whatever it held: every field of every point
    /// is overwritten. A walker keeps one buffer across its steps, so the ~4 KB of Jacobians are
    /// neither zeroed first nor moved afterwards (docs/model.md §8.5).
    pub fn kinematics_into(&self, q: &VecQ, qd: &VecQ, kin: &mut Kinematics) {
        let (gamma, gamma_dot) = absolute_angles(q, qd);
        let dir: [Vector2<f64>; N_ANGLES] =
            core::array::from_fn(|k| Vector2::new(gamma[k].cos(), gamma[k].sin()));
        kin.gamma = gamma;
        kin.gamma_dot = gamma_dot;
        for step in &self.order {
            let i = step.point;
            match step.parent {
                Some(p) => {
                    kin.pos[i] = kin.pos[p];
                    kin.vel[i] = kin.vel[p];
                    kin.jac[i] = kin.jac[p];
                    kin.bias[i] = kin.bias[p];
                }
                None => {
                    kin.pos[i] = Vector2::new(q[coord::X], q[coord::Y]);
                    kin.vel[i] = Vector2::new(qd[coord::X], qd[coord::Y]);
                    kin.jac[i] = PointJacobian::zeros();
                    kin.jac[i][(0, coord::X)] = 1.0;
                    kin.jac[i][(1, coord::Y)] = 1.0;
                    kin.bias[i] = Vector2::zeros();
                }
            }
            let def = &self.points[i];
            for term in &def.terms[step.from_term..def.len] {
                let a = term.angle as usize;
                let e = dir[a];
                let e_perp = Vector2::new(-e.y, e.x);
                let jac = &mut kin.jac[i];
                if let Some((s, coef)) = term.sheet {
                    jac[(0, s)] += coef * e.x;
                    jac[(1, s)] += coef * e.y;
                }
                let (c, c_dot) = term.length_and_rate(q, qd);
                let w = gamma_dot[a];
                kin.pos[i] += c * e;
                kin.vel[i] += c_dot * e + (c * w) * e_perp;
                kin.bias[i] += (2.0 * c_dot * w) * e_perp - (c * w * w) * e;
                let (nz, n) = &self.angle_nonzero[a];
                for &(j, r) in &nz[..*n] {
                    jac[(0, j)] += c * r * e_perp.x;
                    jac[(1, j)] += c * r * e_perp.y;
                }
            }
        }
    }

    /// Joint-space mass matrix `M = Σ_b m_b J_bᵀ J_b + I_b a_bᵀ a_b` (symmetric positive definite).
    ///
    /// Accumulated on the upper triangle only and mirrored: this is the hottest loop of a step.
    /// Each body touches the leading block of its coordinates (`body_coords`), one contiguous
    /// column segment at a time, a loop the compiler vectorises.
    pub fn mass_matrix(&self, kin: &Kinematics) -> MatQ {
        let mut m = MatQ::zeros();
        self.mass_matrix_into(kin, &mut m);
        m
    }

    /// [`Skeleton::mass_matrix`] written into `m` (every entry overwritten): the evaluation
    /// keeps its matrix where it stays, rather than building one and moving its 968 bytes.
    pub fn mass_matrix_into(&self, kin: &Kinematics, m: &mut MatQ) {
        // The slice, not nalgebra's element iterator, which does not unroll.
        m.as_mut_slice().fill(0.0);
        for b in 0..N_BODIES {
            let (mass, inertia) = (self.mass[b], self.inertia[b]);
            // Column-major 2×NQ: the x and y rows of coordinate r are entries 2r and 2r + 1.
            let j = kin.jac[b].as_slice();
            let a = &self.angle_rows[self.body_angle[b] as usize];
            let n = self.body_coords[b];
            for c in 0..n {
                let (jx, jy, ac) = (mass * j[2 * c], mass * j[2 * c + 1], inertia * a[c]);
                let column = &mut m.as_mut_slice()[c * NQ..c * NQ + c + 1];
                for (r, entry) in column.iter_mut().enumerate() {
                    *entry += jx * j[2 * r] + jy * j[2 * r + 1] + ac * a[r];
                }
            }
        }
        for c in 0..NQ {
            for r in 0..c {
                m[(c, r)] = m[(r, c)];
            }
        }
    }

    /// Generalised gravity force minus the velocity-product terms: `Σ_b J_bᵀ m_b (g − p̈_bias)`.
    /// (Angular bias terms vanish because every absolute angle is linear in q.)
    pub fn gravity_minus_bias(&self, kin: &Kinematics) -> VecQ {
        let mut f = VecQ::zeros();
        for b in 0..N_BODIES {
            let acc = Vector2::new(0.0, -GRAVITY) - kin.bias[b];
            f += kin.jac[b].transpose() * (self.mass[b] * acc);
        }
        f
    }

    /// Whole-body centre of mass position and velocity.
    pub fn com(&self, kin: &Kinematics) -> (Vector2<f64>, Vector2<f64>) {
        let (mut p, mut v) = (Vector2::zeros(), Vector2::zeros());
        for b in 0..N_BODIES {
            p += self.mass[b] * kin.pos[b];
            v += self.mass[b] * kin.vel[b];
        }
        (p / self.total_mass, v / self.total_mass)
    }

    /// Kinetic plus gravitational potential energy of the skeleton (J).
    pub fn mechanical_energy(&self, kin: &Kinematics) -> f64 {
        (0..N_BODIES)
            .map(|b| {
                let w = kin.gamma_dot[self.body_angle[b] as usize];
                0.5 * self.mass[b] * kin.vel[b].norm_squared()
                    + 0.5 * self.inertia[b] * w * w
                    + self.mass[b] * GRAVITY * kin.pos[b].y
            })
            .sum()
    }
}

/// Kinematic quantities at one (q, q̇), indexed by [`Point`].
#[derive(Clone, Debug)]
pub struct Kinematics {
    /// Absolute angles γ: left foot, left shank, left thigh, HAT, right thigh, right shank,
    /// right foot (rad).
    pub gamma: [f64; N_ANGLES],
    /// Their rates (rad/s).
    pub gamma_dot: [f64; N_ANGLES],
    /// World positions (m).
    pub pos: [Vector2<f64>; N_POINTS],
    /// World velocities (m/s).
    pub vel: [Vector2<f64>; N_POINTS],
    /// Point Jacobians ∂p/∂q.
    pub jac: [PointJacobian; N_POINTS],
    /// Velocity-product accelerations `J̇ q̇`.
    pub bias: [Vector2<f64>; N_POINTS],
}

impl Default for Kinematics {
    /// All zero: a buffer for [`Skeleton::kinematics_into`].
    fn default() -> Self {
        Self {
            gamma: [0.0; N_ANGLES],
            gamma_dot: [0.0; N_ANGLES],
            pos: [Vector2::zeros(); N_POINTS],
            vel: [Vector2::zeros(); N_POINTS],
            jac: [PointJacobian::zeros(); N_POINTS],
            bias: [Vector2::zeros(); N_POINTS],
        }
    }
}

impl Kinematics {
    /// Position of a named point.
    pub fn pos(&self, p: Point) -> Vector2<f64> {
        self.pos[p as usize]
    }
    /// Velocity of a named point.
    pub fn vel(&self, p: Point) -> Vector2<f64> {
        self.vel[p as usize]
    }
    /// Jacobian of a named point.
    pub fn jac(&self, p: Point) -> &PointJacobian {
        &self.jac[p as usize]
    }
    /// Trunk pitch θ = π/2 − γ_H (rad, forward lean positive, docs/model.md §1.4) and its rate.
    pub fn trunk_pitch(&self) -> (f64, f64) {
        let h = Angle::Hat as usize;
        (
            std::f64::consts::FRAC_PI_2 - self.gamma[h],
            -self.gamma_dot[h],
        )
    }
}

/// Generalised coordinates of the initial posture, and velocities of a whole-body translation
/// at the initial speed (docs/model.md §7.1).
pub fn initial_coordinates(init: &crate::params::InitialConditions) -> (VecQ, VecQ) {
    let mut q = VecQ::zeros();
    let [a, k, h] = init.left;
    q[coord::ANKLE_L] = a;
    q[coord::KNEE_L] = k;
    q[coord::HIP_L] = h;
    let [a, k, h] = init.right;
    q[coord::ANKLE_R] = a;
    q[coord::KNEE_R] = k;
    q[coord::HIP_R] = h;
    let mut qd = VecQ::zeros();
    qd[coord::X] = init.speed;
    (q, qd)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::InitialConditions;

    fn setup() -> (Skeleton, Kinematics) {
        let sk = Skeleton::new(&BodyParams::default());
        let (q, qd) = initial_coordinates(&InitialConditions::default());
        let kin = sk.kinematics(&q, &qd);
        (sk, kin)
    }

    /// docs/model.md §1.5 "Check: initial posture".
    #[test]
    fn initial_posture_matches_the_check_values() {
        let (_, kin) = setup();
        let expect = [
            (Point::KneeL, -0.1164, 0.4981),
            (Point::Hip, -0.1164, 0.9981),
            (Point::Hat, -0.0859, 1.3468),
            (Point::KneeR, 0.1704, 0.5885),
            (Point::AnkleR, 0.4204, 0.1555),
            (Point::HeelR, 0.3857, 0.1355),
            (Point::BallR, 0.5589, 0.2355),
            (Point::HeelL, -0.20, 0.0),
        ];
        for (p, x, y) in expect {
            let got = kin.pos(p);
            assert!(
                (got.x - x).abs() < 6e-5 && (got.y - y).abs() < 6e-5,
                "{p:?}: {got:?} vs ({x}, {y})"
            );
        }
        let deg = |k: usize| kin.gamma[k].to_degrees();
        assert!(
            (deg(1) - 85.0).abs() < 1e-9
                && (deg(2) + 90.0).abs() < 1e-9
                && (deg(3) - 85.0).abs() < 1e-9
        );
        assert!(
            (deg(4) + 55.0).abs() < 1e-9
                && (deg(5) - 120.0).abs() < 1e-9
                && (deg(6) - 30.0).abs() < 1e-9
        );
        let (theta, _) = kin.trunk_pitch();
        assert!((theta.to_degrees() - 5.0).abs() < 1e-9);
    }

    #[test]
    fn total_mass_is_80_kg_and_thigh_split_matches_the_check_values() {
        let sk = Skeleton::new(&BodyParams::default());
        assert!((sk.total_mass - 80.0).abs() < 1e-12);
        assert!((sk.mass.iter().sum::<f64>() - 80.0).abs() < 1e-12);
        let p = BodyParams::default();
        assert!(
            (p.thigh_low_mass() - 6.8).abs() < 1e-12 && (p.thigh_high_mass() - 1.7).abs() < 1e-12
        );
        assert!(
            (p.thigh_low_com() - 0.24).abs() < 1e-12
                && (p.thigh_high_com_from_hip() - 0.04).abs() < 1e-12
        );
        assert!(
            (p.thigh_low_inertia() - 0.0768).abs() < 1e-12
                && (p.thigh_high_inertia() - 0.0012).abs() < 1e-12
        );
        assert!((p.sheet_stiffness() - 104_967.0).abs() < 0.5);
    }

    /// Written over a buffer of another posture's values (and NaNs), the kinematics are those
    /// of a fresh buffer, bit for bit: no point or field is left over.
    #[test]
    fn kinematics_into_overwrites_every_field() {
        let sk = Skeleton::new(&BodyParams::default());
        let (q, qd) = initial_coordinates(&InitialConditions::default());
        let fresh = sk.kinematics(&q, &qd);
        let mut reused = sk.kinematics(&(q * 1.1), &(qd * -0.5));
        reused.jac.iter_mut().for_each(|j| j.fill(f64::NAN));
        reused.bias.iter_mut().for_each(|b| b.fill(f64::NAN));
        sk.kinematics_into(&q, &qd, &mut reused);
        assert_eq!(format!("{fresh:?}"), format!("{reused:?}"));
    }

    #[test]
    fn jacobians_and_bias_match_finite_differences() {
        let sk = Skeleton::new(&BodyParams::default());
        let (mut q, _) = initial_coordinates(&InitialConditions::default());
        q[coord::SHEET_L] = 0.004;
        q[coord::SHEET_R] = -0.002;
        let qd = VecQ::from_fn(|i, _| 0.3 * (i as f64 + 1.0).sin());
        let qdd = VecQ::from_fn(|i, _| 0.7 * (i as f64 * 1.7).cos());
        let h = 1e-6;
        let k0 = sk.kinematics(&q, &qd);
        // Position derivative along qd equals the velocity; acceleration equals J qdd + bias.
        let kp = sk.kinematics(&(q + h * qd + 0.5 * h * h * qdd), &(qd + h * qdd));
        let km = sk.kinematics(&(q - h * qd + 0.5 * h * h * qdd), &(qd - h * qdd));
        for i in 0..N_POINTS {
            let v_fd = (kp.pos[i] - km.pos[i]) / (2.0 * h);
            assert!((v_fd - k0.vel[i]).norm() < 1e-7, "point {i} velocity");
            assert!(
                (k0.jac[i] * qd - k0.vel[i]).norm() < 1e-12,
                "point {i} J qd"
            );
            let a_fd = (kp.vel[i] - km.vel[i]) / (2.0 * h);
            let a = k0.jac[i] * qdd + k0.bias[i];
            assert!(
                (a_fd - a).norm() < 1e-5,
                "point {i} acceleration {a_fd:?} vs {a:?}"
            );
        }
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        let (sk, kin) = setup();
        let m = sk.mass_matrix(&kin);
        assert!((m - m.transpose()).norm() < 1e-12);
        assert!(m.cholesky().is_some());
        // Translating the whole body: M[x,x] is the total mass.
        assert!((m[(coord::X, coord::X)] - 80.0).abs() < 1e-12);
    }
}
