//! Ground contact: (point position, velocity, friction state, terrain) → contact force; and the
//! stick/slide friction state machine updated between integration steps.
//!
//! docs/model.md §2. The vertical force is a nonlinear spring-damper that only pushes;
//! the horizontal force is a stiction spring anchored where the point stuck, or Coulomb sliding.
//! The friction mode and anchor are discrete states: they change only at step boundaries
//! ([`ContactPoint::update`]), never inside the stages of a Runge-Kutta step.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::params::GroundParams;

/// Ground height profile under the walker.
///
/// A step-down is a vertical edge at `edge_x`: the ground is at 0 before it and at `−drop`
/// beyond it (docs/metrics.md §6). The vertical face of the edge exerts no force.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ground {
    /// Position of the edge (m); `None` is flat ground.
    pub edge_x: Option<f64>,
    /// Height of the drop beyond the edge (m, positive = down).
    pub drop: f64,
}

impl Ground {
    /// Flat ground at y = 0.
    pub const FLAT: Ground = Ground {
        edge_x: None,
        drop: 0.0,
    };

    /// Ground height at `x` (m).
    pub fn height(&self, x: f64) -> f64 {
        match self.edge_x {
            Some(edge) if x >= edge => -self.drop,
            _ => 0.0,
        }
    }
}

/// Friction mode of one contact point (docs/model.md §2.2, item 3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Friction {
    /// Held by the stiction spring at `anchor`.
    #[default]
    Stick,
    /// Coulomb sliding.
    Slide,
}

/// How the stick/slide transitions are triggered.
///
/// The model's description words both transitions as rising-edge events of their conditions
/// (docs/model.md §2.2): with `Edge`,
/// a point that starts sliding while already slower than `v_limit` keeps sliding until it has
/// once been faster. `Level` tests the plain condition at every step. Measured here (20 s, window
/// 10-20 s, 20 µs): `Level` walks 1.370 m/s, 0.767 m steps, 1.164 s strides, which is the
/// decoding's prototype gait (docs/model.md §8.5) and the paper's default gait (1.36 m/s, 0.77 m); `Edge` walks
/// 1.312 m/s, 0.770 m, 1.207 s. Which one the authors' variable-step solver realises is
/// UNVERIFIED; `Level` is the default because it reproduces the documented gait.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionTrigger {
    /// Transitions on rising edges of the conditions.
    Edge,
    /// Transitions whenever the condition holds (default).
    #[default]
    Level,
}

/// Discrete state of one contact point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactPoint {
    /// Kinematic contact flag `y ≤ y_g` (the skin sensor of the controller).
    pub in_contact: bool,
    /// Friction mode while in contact.
    pub mode: Friction,
    /// Stiction anchor x (m).
    pub anchor: f64,
    /// Last value of the stick→slide condition (for edge detection).
    over_limit: bool,
    /// Last value of the slide→stick condition.
    slow: bool,
}

/// Vertical ground force `F_y = k·δ·max(0, 1 − ẏ/v_max)` for penetration δ ≥ 0 (docs/model.md §2.2 item 2).
///
/// The laws of this module multiply by `1 / v_max` rather than divide by `v_max`: the
/// reciprocal of a parameter is ready at once, while a division of the velocity would put the
/// divider's latency on the chain of contact substeps (docs/model.md §8.5).
pub fn vertical_force(g: &GroundParams, penetration: f64, vy: f64) -> f64 {
    if penetration <= 0.0 {
        return 0.0;
    }
    g.k_y * penetration * (1.0 - vy * (1.0 / g.v_y_max)).max(0.0)
}

/// The vertical law at penetration δ as a spring and a damper, `F_y = max(0, s − c·ẏ)` with
/// `s = k·δ` and `c = k·δ/v_max` ((0, 0) above the ground): the form in which the multirate
/// substeps take the damping implicitly (docs/model.md §8.4).
pub fn vertical_spring_damper(g: &GroundParams, penetration: f64) -> (f64, f64) {
    if penetration <= 0.0 {
        return (0.0, 0.0);
    }
    let spring = g.k_y * penetration;
    (spring, spring * (1.0 / g.v_y_max))
}

/// Stiction spring force `−k·Δx·(1 + sgn(Δx)·ẋ/v_max)`, applied only while `F_y > 0` (unclipped).
pub fn stick_force(g: &GroundParams, dx: f64, vx: f64, fy: f64) -> f64 {
    if fy <= 0.0 {
        return 0.0;
    }
    -g.k_x * dx * (1.0 + dx.signum() * vx * (1.0 / g.v_x_max))
}

/// Sliding force `−μ_slide·F_y·sgn(ẋ)`.
pub fn slide_force(g: &GroundParams, vx: f64, fy: f64) -> f64 {
    if vx == 0.0 {
        0.0
    } else {
        -g.mu_slide * fy * vx.signum()
    }
}

/// Centre of pressure of a foot from the forces on its heel and ball (docs/model.md §2.2 item 5):
/// `heel + r·(ball − heel)` with `r = F_y,ball/(F_y,heel + F_y,ball)`, which on flat ground is the
/// F_y-weighted mean of the two points. `None` while the foot's vertical load is at most
/// `min_load` (N): without load there is no CoP, and each caller says how much load its use of
/// the CoP needs.
pub fn centre_of_pressure(
    heel: Vector2<f64>,
    heel_force: Vector2<f64>,
    ball: Vector2<f64>,
    ball_force: Vector2<f64>,
    min_load: f64,
) -> Option<Vector2<f64>> {
    let load = heel_force.y + ball_force.y;
    (load > min_load).then(|| heel + (ball_force.y / load) * (ball - heel))
}

impl ContactPoint {
    /// Ground force on this point at world position `p` and velocity `v` (docs/model.md §2.2 items 2-4).
    /// The vertical force follows the geometry continuously; the horizontal force exists only
    /// while the discrete contact flag is set.
    pub fn force(
        &self,
        g: &GroundParams,
        ground: &Ground,
        p: Vector2<f64>,
        v: Vector2<f64>,
    ) -> Vector2<f64> {
        let fy = vertical_force(g, ground.height(p.x) - p.y, v.y);
        if !self.in_contact {
            return Vector2::new(0.0, fy);
        }
        let fx = match self.mode {
            Friction::Stick => stick_force(g, p.x - self.anchor, v.x, fy),
            Friction::Slide => slide_force(g, v.x, fy),
        };
        Vector2::new(fx, fy)
    }

    /// Discrete update between integration steps: contact flag, touchdown reset, stick/slide
    /// transitions (docs/model.md §2.2 item 3). At touchdown the point enters stick with the anchor at
    /// the touchdown x, then the stick→slide test runs normally (docs/model.md §2.2).
    ///
    /// Touchdowns and lift-offs are not reported here: the walker's gait events are changes of
    /// a *leg's* contact (heel or ball), which it finds by comparing the flags across steps, so
    /// it also sees the changes the multirate scheme makes at its substeps.
    ///
    /// Returns the ground force after the update, [`ContactPoint::force`] at the same position and
    /// velocity: the update computes the vertical force and, while sticking, the stiction force
    /// the law returns, and the multirate substeps need both at every active point.
    pub fn update(
        &mut self,
        g: &GroundParams,
        ground: &Ground,
        trigger: FrictionTrigger,
        p: Vector2<f64>,
        v: Vector2<f64>,
    ) -> Vector2<f64> {
        let touching = p.y <= ground.height(p.x);
        if !touching {
            *self = ContactPoint::default();
            return Vector2::zeros();
        }
        if !self.in_contact {
            *self = ContactPoint {
                in_contact: true,
                mode: Friction::Stick,
                anchor: p.x,
                over_limit: false,
                slow: false,
            };
        }
        let fy = vertical_force(g, ground.height(p.x) - p.y, v.y);
        let over = stick_force(g, p.x - self.anchor, v.x, fy).abs() > g.mu_stick * fy.abs();
        let slow = v.x.abs() < g.v_limit;
        let fires = |now: bool, before: bool| match trigger {
            FrictionTrigger::Edge => now && !before,
            FrictionTrigger::Level => now,
        };
        match self.mode {
            Friction::Stick if fires(over, self.over_limit) => self.mode = Friction::Slide,
            Friction::Slide if fires(slow, self.slow) => {
                self.mode = Friction::Stick;
                self.anchor = p.x;
            }
            _ => {}
        }
        // Re-evaluate the stick condition against a new anchor so a fresh stick is not "over".
        let fx = match self.mode {
            Friction::Stick => {
                let fx = stick_force(g, p.x - self.anchor, v.x, fy);
                self.over_limit = fx.abs() > g.mu_stick * fy.abs();
                fx
            }
            Friction::Slide => {
                self.over_limit = over;
                slide_force(g, v.x, fy)
            }
        };
        self.slow = slow;
        Vector2::new(fx, fy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn g() -> GroundParams {
        GroundParams::default()
    }

    /// One discrete update of `c` on flat ground with default constants.
    fn at(c: &mut ContactPoint, trigger: FrictionTrigger, p: Vector2<f64>, v: Vector2<f64>) {
        c.update(&g(), &Ground::FLAT, trigger, p, v);
    }

    /// The force an update returns is the force law's at the same point after the update:
    /// in the air, at touchdown, sticking, breaking into a slide and sliding.
    #[test]
    fn an_update_returns_the_force_of_the_updated_state() {
        let g = g();
        let mut c = ContactPoint::default();
        let path = [
            (Vector2::new(0.0, 0.01), Vector2::new(0.3, -0.5)),
            (Vector2::new(0.001, -0.002), Vector2::new(0.2, -0.3)),
            (Vector2::new(0.0012, -0.003), Vector2::new(0.01, -0.05)),
            (Vector2::new(0.02, -0.001), Vector2::new(0.8, 0.0)),
            (Vector2::new(0.03, -0.001), Vector2::new(0.5, 0.01)),
            (Vector2::new(0.03, -0.001), Vector2::new(0.0, 0.0)),
        ];
        let mut modes = Vec::new();
        for (p, v) in path {
            let returned = c.update(&g, &Ground::FLAT, FrictionTrigger::Level, p, v);
            assert_eq!(
                returned,
                c.force(&g, &Ground::FLAT, p, v),
                "{c:?} at {p} {v}"
            );
            modes.push((c.in_contact, c.mode));
        }
        assert!(modes.contains(&(true, Friction::Slide)), "{modes:?}");
        assert!(modes.contains(&(true, Friction::Stick)), "{modes:?}");
        assert!(modes.contains(&(false, Friction::Stick)), "{modes:?}");
    }

    #[test]
    fn the_spring_damper_form_is_the_vertical_law() {
        let g = g();
        for (pen, vy) in [
            (0.01, 0.0),
            (0.003, -0.02),
            (0.002, 0.01),
            (0.004, 0.05),
            (-0.01, -1.0),
        ] {
            let (s, c) = vertical_spring_damper(&g, pen);
            let law = vertical_force(&g, pen, vy);
            assert!(
                ((s - c * vy).max(0.0) - law).abs() < 1e-9 * (1.0 + law),
                "{pen} {vy}"
            );
        }
    }

    #[test]
    fn vertical_force_is_spring_when_still_and_zero_when_rising_fast() {
        let g = g();
        assert!((vertical_force(&g, 0.01, 0.0) - 784.8).abs() < 1e-9);
        assert_eq!(vertical_force(&g, 0.01, 0.05), 0.0);
        assert!(vertical_force(&g, 0.01, -0.03) > 1.9 * 784.8);
        assert_eq!(vertical_force(&g, -0.01, -1.0), 0.0);
    }

    #[test]
    fn touchdown_enters_stick_at_the_touchdown_x() {
        let mut c = ContactPoint::default();
        at(
            &mut c,
            FrictionTrigger::Edge,
            Vector2::new(0.3, -1e-4),
            Vector2::new(0.0, -0.1),
        );
        assert!(c.in_contact);
        assert_eq!((c.mode, c.anchor), (Friction::Stick, 0.3));
        at(
            &mut c,
            FrictionTrigger::Edge,
            Vector2::new(0.3, 1e-4),
            Vector2::new(0.0, 0.1),
        );
        assert_eq!(c, ContactPoint::default(), "lift-off resets the point");
    }

    #[test]
    fn stick_switches_to_slide_just_above_mu_stick() {
        let g = g();
        let pen = 0.005;
        let fy = vertical_force(&g, pen, 0.0);
        // Static stick force k_x·Δx crosses μ_stick·F_y at Δx* = μ_stick·F_y/k_x.
        let dx_star = g.mu_stick * fy / g.k_x;
        for (dx, expect) in [
            (0.99 * dx_star, Friction::Stick),
            (1.01 * dx_star, Friction::Slide),
        ] {
            let mut c = ContactPoint::default();
            at(
                &mut c,
                FrictionTrigger::Edge,
                Vector2::new(0.0, -pen),
                Vector2::zeros(),
            );
            at(
                &mut c,
                FrictionTrigger::Edge,
                Vector2::new(dx, -pen),
                Vector2::zeros(),
            );
            assert_eq!(c.mode, expect, "dx = {dx}, threshold {dx_star}");
        }
    }

    #[test]
    fn slide_switches_to_stick_below_v_limit_on_a_rising_edge() {
        let pen = 0.005;
        let mut c = ContactPoint::default();
        at(
            &mut c,
            FrictionTrigger::Edge,
            Vector2::new(0.0, -pen),
            Vector2::new(1.0, 0.0),
        );
        // Far past the anchor: slides.
        at(
            &mut c,
            FrictionTrigger::Edge,
            Vector2::new(0.1, -pen),
            Vector2::new(1.0, 0.0),
        );
        assert_eq!(c.mode, Friction::Slide);
        at(
            &mut c,
            FrictionTrigger::Edge,
            Vector2::new(0.11, -pen),
            Vector2::new(0.011, 0.0),
        );
        assert_eq!(c.mode, Friction::Slide, "0.011 m/s is above v_limit");
        at(
            &mut c,
            FrictionTrigger::Edge,
            Vector2::new(0.12, -pen),
            Vector2::new(0.009, 0.0),
        );
        assert_eq!((c.mode, c.anchor), (Friction::Stick, 0.12));
    }

    #[test]
    fn edge_trigger_keeps_a_slow_slip_sliding_but_level_does_not() {
        let pen = 0.005;
        for (trigger, expect) in [
            (FrictionTrigger::Edge, Friction::Slide),
            (FrictionTrigger::Level, Friction::Stick),
        ] {
            let mut c = ContactPoint::default();
            let slow = Vector2::new(0.001, 0.0);
            at(&mut c, trigger, Vector2::new(0.0, -pen), slow);
            at(&mut c, trigger, Vector2::new(0.1, -pen), slow); // slips while slow
            assert_eq!(c.mode, Friction::Slide);
            at(&mut c, trigger, Vector2::new(0.1, -pen), slow);
            assert_eq!(c.mode, expect, "{trigger:?}");
        }
    }

    /// A point mass resting on the ground settles at the static penetration m·g/k_y, and a
    /// horizontally pushed one held by stiction settles at Δx = F/k_x.
    #[test]
    fn a_statically_loaded_point_settles_at_the_springs_penetration() {
        let g = g();
        let (mass, push, h) = (40.0, 100.0, 1e-5);
        let (mut p, mut v) = (Vector2::new(0.0, 0.0), Vector2::zeros());
        let mut c = ContactPoint::default();
        // The stick spring creeps to rest with time constant Δx*/v_x_max ≈ 0.42 s: run 8 s.
        for _ in 0..800_000 {
            c.update(&g, &Ground::FLAT, FrictionTrigger::Level, p, v);
            let f = c.force(&g, &Ground::FLAT, p, v)
                + Vector2::new(push, -mass * crate::params::GRAVITY);
            v += h * f / mass;
            p += h * v;
        }
        let expect_y = mass * crate::params::GRAVITY / g.k_y;
        assert!(
            (-p.y - expect_y).abs() < 1e-6 * expect_y.max(1.0),
            "penetration {} vs {expect_y}",
            -p.y
        );
        assert_eq!(c.mode, Friction::Stick);
        assert!(
            (p.x - c.anchor - push / g.k_x).abs() < 1e-6,
            "stick offset {}",
            p.x - c.anchor
        );
    }

    #[test]
    fn step_down_ground_is_lower_beyond_the_edge() {
        let ground = Ground {
            edge_x: Some(1.0),
            drop: 0.03,
        };
        assert_eq!(ground.height(0.99), 0.0);
        assert_eq!(ground.height(1.0), -0.03);
    }
}
