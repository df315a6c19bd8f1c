//! The hip-rooted coordinates of the multirate macro step (docs/model.md §8.4).
//!
//! The walker's state is rooted at the left ball (x, y, γ_F: [`coord`]). In those coordinates
//! the generalised gravity and velocity-product forces on the root and the left-leg joints are
//! moments of the whole body about the left ball. While the left foot swings they change at the
//! rate of the swing itself (a few thousand N m/s), so holding them over a macro step H is a
//! first-order error in H. A scratch build that held them over 200 µs windows of the fine
//! scheme slowed the gait by 1-2 %, and held for the right leg alone it moved nothing
//! (docs/model.md §8.5). Rooted at the hip, the same forces are the legs' own moments, and the
//! root carries the constant weight.
//!
//! `z` keeps every joint and sheet coordinate of `q` in its slot; the root slots hold the hip
//! (x, y) and the HAT angle γ_H instead of the ball and γ_F. The map `q(z)` is nonlinear only in
//! the ball position (the hip minus the left leg's chain), so its Jacobian `P = ∂q/∂z` is the
//! identity except in those three rows.

use nalgebra::{SMatrix, Vector2};

use super::{
    absolute_angles, coord, Angle, Kinematics, MatQ, Point, Skeleton, VecQ, ANGLE_CHAIN, NQ,
};

/// The root slots of `q` and `z`: (x, y, angle).
const ROOT: [usize; 3] = [coord::X, coord::Y, coord::FOOT_L];

/// `γ_F` from the coordinates that chain it to the HAT: `γ_F = γ_H − Σ` of the left leg's joint
/// terms of [`ANGLE_CHAIN`], i.e. the coefficients of γ_F in `z` (the γ_H slot first).
fn foot_angle_from_hat() -> [(usize, f64); 4] {
    let mut terms = [(coord::FOOT_L, 1.0); 4];
    for (term, (c, sign)) in terms[1..]
        .iter_mut()
        .zip(&ANGLE_CHAIN[1..=Angle::Hat as usize])
    {
        *term = (*c, -sign);
    }
    terms
}

/// `P = ∂q/∂z` at one posture, kept as its three root rows minus the identity's.
#[derive(Clone, Copy, Debug)]
pub struct HipFrame {
    delta: SMatrix<f64, 3, NQ>,
}

impl HipFrame {
    /// The map at the posture of `kin` (its hip Jacobian is the left leg's chain).
    pub fn at(kin: &Kinematics) -> Self {
        let hip = kin.jac(Point::Hip);
        let foot = foot_angle_from_hat();
        let mut delta = SMatrix::<f64, 3, NQ>::zeros();
        for (c, s) in foot {
            delta[(2, c)] = s;
        }
        delta[(2, coord::FOOT_L)] -= 1.0;
        // ball = hip − chain(q): ∂ball/∂z_c = −(∂chain/∂q_c + ∂chain/∂γ_F · ∂γ_F/∂z_c).
        for r in 0..2 {
            for (c, s) in foot {
                let direct = if c == coord::FOOT_L { 0.0 } else { hip[(r, c)] };
                delta[(r, c)] = -(direct + hip[(r, coord::FOOT_L)] * s);
            }
            delta[(r, coord::SHEET_L)] = -hip[(r, coord::SHEET_L)];
        }
        Self { delta }
    }

    /// `m ← Pᵀ·m·P`: a matrix of the ball-rooted coordinates (mass, inertia) in hip-rooted ones.
    ///
    /// `M·P` then `Pᵀ·(M·P)`, each as three rank-one updates by the rows of `P − I`. Those rows
    /// have at most five nonzeros of eleven (the left leg's chain and sheet), and only they are
    /// visited: a zero term adds nothing, so this is the dense update's sum in its order. Each
    /// update reads a root column (then row) as it was before the updates: those few entries are
    /// kept aside, and the matrix is updated where it stays (two intermediate matrices of 968
    /// bytes cost a copy each, docs/model.md §8.5).
    pub fn congruence_in_place(&self, m: &mut MatQ) {
        let columns = ROOT.map(|c| m.column(c).into_owned());
        for (k, column) in columns.iter().enumerate() {
            for (j, d) in self.nonzeros(k) {
                for i in 0..NQ {
                    m[(i, j)] += column[i] * d;
                }
            }
        }
        let rows = ROOT.map(|c| m.row(c).into_owned());
        for (k, row) in rows.iter().enumerate() {
            for (i, d) in self.nonzeros(k) {
                for j in 0..NQ {
                    m[(i, j)] += d * row[j];
                }
            }
        }
    }

    /// The nonzero entries `(column, value)` of row `k` of `P − I`.
    fn nonzeros(&self, k: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        (0..NQ)
            .map(move |j| (j, self.delta[(k, j)]))
            .filter(|(_, d)| *d != 0.0)
    }

    /// `Pᵀ·f`: a generalised force of the ball-rooted coordinates in hip-rooted ones.
    pub fn force(&self, f: &VecQ) -> VecQ {
        let mut out = *f;
        for (k, &c) in ROOT.iter().enumerate() {
            out += self.delta.row(k).transpose() * f[c];
        }
        out
    }

    /// `G·P`: rows of ball-rooted velocity maps (point Jacobians) in hip-rooted ones.
    pub fn rows<const R: usize>(&self, g: &SMatrix<f64, R, NQ>) -> SMatrix<f64, R, NQ> {
        let mut out = *g;
        for (k, &c) in ROOT.iter().enumerate() {
            out += g.column(c) * self.delta.row(k);
        }
        out
    }

    /// The velocity-product acceleration that `q̈ = P·z̈ + Ṗ·ż` adds to the ball: minus the
    /// hip's own (the hip is the ball plus the chain, whose bias is the hip's).
    pub fn ball_bias(kin: &Kinematics) -> Vector2<f64> {
        -kin.bias[Point::Hip as usize]
    }

    /// `(z, ż)` of the state `(q, q̇)` whose kinematics is `kin`.
    pub fn hip_rooted(kin: &Kinematics, q: &VecQ, qd: &VecQ) -> (VecQ, VecQ) {
        let (mut z, mut zd) = (*q, *qd);
        let (hip, hip_vel) = (kin.pos(Point::Hip), kin.vel(Point::Hip));
        let hat = Angle::Hat as usize;
        for (slot, value, rate) in [
            (coord::X, hip.x, hip_vel.x),
            (coord::Y, hip.y, hip_vel.y),
            (coord::FOOT_L, kin.gamma[hat], kin.gamma_dot[hat]),
        ] {
            z[slot] = value;
            zd[slot] = rate;
        }
        (z, zd)
    }
}

impl Skeleton {
    /// `(q, q̇)` of hip-rooted `(z, ż)`: γ_F from γ_H and the left joints, the ball as the hip
    /// minus the left leg's chain at the new posture.
    pub fn ball_rooted(&self, z: &VecQ, zd: &VecQ) -> (VecQ, VecQ) {
        let (mut q, mut qd) = (*z, *zd);
        let foot = foot_angle_from_hat();
        q[coord::FOOT_L] = foot.iter().map(|&(c, s)| s * z[c]).sum();
        qd[coord::FOOT_L] = foot.iter().map(|&(c, s)| s * zd[c]).sum();
        let (chain, chain_vel) = self.chain_from_root(Point::Hip, &q, &qd);
        q[coord::X] = z[coord::X] - chain.x;
        q[coord::Y] = z[coord::Y] - chain.y;
        qd[coord::X] = zd[coord::X] - chain_vel.x;
        qd[coord::Y] = zd[coord::Y] - chain_vel.y;
        (q, qd)
    }

    /// Position and velocity of `point` relative to the root (the root's own motion left out):
    /// the terms of its chain alone, without the whole [`Skeleton::kinematics`].
    fn chain_from_root(&self, point: Point, q: &VecQ, qd: &VecQ) -> (Vector2<f64>, Vector2<f64>) {
        let def = &self.points[point as usize];
        let (gamma, gamma_dot) = absolute_angles(q, qd);
        let (mut pos, mut vel) = (Vector2::zeros(), Vector2::zeros());
        for term in &def.terms[..def.len] {
            let a = term.angle as usize;
            let e = Vector2::new(gamma[a].cos(), gamma[a].sin());
            let e_perp = Vector2::new(-e.y, e.x);
            let (c, c_dot) = term.length_and_rate(q, qd);
            pos += c * e;
            vel += c_dot * e + (c * gamma_dot[a]) * e_perp;
        }
        (pos, vel)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::initial_coordinates;
    use crate::params::{BodyParams, InitialConditions};

    /// A posture and motion away from every symmetry, sheets compressed.
    fn state() -> (Skeleton, VecQ, VecQ) {
        let sk = Skeleton::new(&BodyParams::default());
        let (mut q, mut qd) = initial_coordinates(&InitialConditions::default());
        for c in 0..NQ {
            q[c] += 0.03 * (c as f64 + 1.0).sin();
            qd[c] += 0.7 * (2.0 * c as f64 + 0.5).cos();
        }
        q[coord::SHEET_L] = 0.004;
        q[coord::SHEET_R] = 0.006;
        (sk, q, qd)
    }

    #[test]
    fn hip_rooted_coordinates_map_back_to_the_same_state() {
        let (sk, q, qd) = state();
        let kin = sk.kinematics(&q, &qd);
        let (z, zd) = HipFrame::hip_rooted(&kin, &q, &qd);
        assert!(
            (z[coord::X] - q[coord::X]).abs() > 0.05,
            "the root moved to the hip"
        );
        let (q2, qd2) = sk.ball_rooted(&z, &zd);
        assert!((q2 - q).amax() < 1e-12, "{}", q2 - q);
        assert!((qd2 - qd).amax() < 1e-12, "{}", qd2 - qd);
    }

    #[test]
    fn the_map_is_the_jacobian_of_q_of_z() {
        let (sk, q, qd) = state();
        let kin = sk.kinematics(&q, &qd);
        let frame = HipFrame::at(&kin);
        let (z, zd) = HipFrame::hip_rooted(&kin, &q, &qd);
        let eps = 1e-7;
        for c in 0..NQ {
            let mut zp = z;
            zp[c] += eps;
            let mut zm = z;
            zm[c] -= eps;
            let column = (sk.ball_rooted(&zp, &zd).0 - sk.ball_rooted(&zm, &zd).0) / (2.0 * eps);
            // Row r of P·e_c through the row map of a unit row: (e_rᵀ P) e_c.
            for r in 0..NQ {
                let mut row = SMatrix::<f64, 1, NQ>::zeros();
                row[r] = 1.0;
                let p_rc = frame.rows(&row)[c];
                assert!(
                    (p_rc - column[r]).abs() < 1e-6,
                    "P[{r},{c}] = {p_rc}, finite difference {}",
                    column[r]
                );
            }
        }
        // Velocities map by the same P: q̇ = P·ż.
        let mut qd_from_z = VecQ::zeros();
        for r in 0..NQ {
            let mut row = SMatrix::<f64, 1, NQ>::zeros();
            row[r] = 1.0;
            qd_from_z[r] = (frame.rows(&row) * zd)[0];
        }
        assert!((qd_from_z - qd).amax() < 1e-12);
    }

    #[test]
    fn congruence_and_force_are_the_dense_products_with_p() {
        let (sk, q, qd) = state();
        let kin = sk.kinematics(&q, &qd);
        let frame = HipFrame::at(&kin);
        let p = frame.rows(&MatQ::identity());
        let m = sk.mass_matrix(&kin);
        let dense = p.transpose() * m * p;
        let mut congruent = m;
        frame.congruence_in_place(&mut congruent);
        assert!((congruent - dense).amax() < 1e-12 * m.amax());
        let f = VecQ::from_fn(|c, _| (c as f64).cos() * 10.0);
        assert!((frame.force(&f) - p.transpose() * f).amax() < 1e-12);
    }

    #[test]
    fn ball_bias_closes_the_acceleration_of_the_ball() {
        // q̈ = P z̈ + Ṗ ż: with z̈ = 0 along the motion, the ball's acceleration is Ṗ ż.
        let (sk, q, qd) = state();
        let kin = sk.kinematics(&q, &qd);
        let (z, zd) = HipFrame::hip_rooted(&kin, &q, &qd);
        let dt = 1e-6;
        let (_, qd_plus) = sk.ball_rooted(&(z + dt * zd), &zd);
        let (_, qd_minus) = sk.ball_rooted(&(z - dt * zd), &zd);
        let ball_acc = Vector2::new(
            qd_plus[coord::X] - qd_minus[coord::X],
            qd_plus[coord::Y] - qd_minus[coord::Y],
        ) / (2.0 * dt);
        let expected = HipFrame::ball_bias(&kin);
        assert!(
            (ball_acc - expected).amax() < 1e-4 * expected.amax().max(1.0),
            "{ball_acc} vs {expected}"
        );
    }
}
