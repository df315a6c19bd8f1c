//! Spinal reflex controller: (sensor samples, controller memory) → muscle stimulations.
//!
//! docs/model.md §6. Afferent signals pass through exact transport delays (5/10/20 ms)
//! held in history buffers sampled at the integration step; the stance/swing phase comes from the
//! contact flags delayed by 10 ms; double support marks the trailing leg for swing initiation; the
//! take-off trunk error is held through swing. The controller runs once per integration step
//! (between steps), and its stimulations are held over the step.

use serde::{Deserialize, Serialize};

use crate::params::{ControllerStructure, Muscle, ReflexParams};

/// A multi-channel pure transport delay: `y(t) = x(t − D)`, and 0 until the buffer has filled
/// (Simulink's default initial output, docs/model.md §6.1). Samples arrive once per step `dt`; a delay
/// that is not a whole number of steps is linearly interpolated between the two nearest samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DelayLine<const C: usize> {
    #[serde(with = "serde_rows")]
    buffer: Vec<[f64; C]>,
    head: usize,
    filled: usize,
    whole_steps: usize,
    fraction: f64,
}

impl<const C: usize> DelayLine<C> {
    /// A delay of `delay` seconds sampled every `dt` seconds.
    pub fn new(delay: f64, dt: f64) -> Self {
        let steps = delay / dt;
        let mut whole_steps = steps.floor() as usize;
        let mut fraction = steps - whole_steps as f64;
        if fraction > 1.0 - 1e-9 {
            whole_steps += 1;
            fraction = 0.0;
        } else if fraction < 1e-9 {
            fraction = 0.0;
        }
        Self {
            buffer: vec![[0.0; C]; whole_steps + 2],
            head: 0,
            filled: 0,
            whole_steps,
            fraction,
        }
    }

    /// Same delay and buffer as `other` (whatever the samples held): built for the same delay
    /// and step.
    pub fn same_structure(&self, other: &Self) -> bool {
        self.buffer.len() == other.buffer.len()
            && self.whole_steps == other.whole_steps
            && self.fraction.to_bits() == other.fraction.to_bits()
    }

    /// Store the sample of the current step and return the delayed value for this step.
    pub fn push(&mut self, x: [f64; C]) -> [f64; C] {
        let n = self.buffer.len();
        self.head = (self.head + 1) % n;
        self.buffer[self.head] = x;
        self.filled = (self.filled + 1).min(n);
        let at = |back: usize| -> [f64; C] {
            if back < self.filled {
                self.buffer[(self.head + n - back) % n]
            } else {
                [0.0; C]
            }
        };
        let a = at(self.whole_steps);
        if self.fraction == 0.0 {
            return a;
        }
        let b = at(self.whole_steps + 1);
        core::array::from_fn(|i| (1.0 - self.fraction) * a[i] + self.fraction * b[i])
    }
}

mod serde_rows {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer, const C: usize>(
        rows: &[[f64; C]],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        let v: Vec<Vec<f64>> = rows.iter().map(|r| r.to_vec()).collect();
        v.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>, const C: usize>(
        d: D,
    ) -> Result<Vec<[f64; C]>, D::Error> {
        let v: Vec<Vec<f64>> = Vec::deserialize(d)?;
        v.into_iter()
            .map(|r| {
                <[f64; C]>::try_from(r).map_err(|_| serde::de::Error::custom("wrong channel count"))
            })
            .collect()
    }
}

/// Undelayed sensor readings of one leg, sampled at the start of a step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LegSensors {
    /// MTU forces (N), [`Muscle::ALL`] order.
    pub force: [f64; 7],
    /// Normalised fibre lengths l̃ = l_ce/l_opt.
    pub fibre_length: [f64; 7],
    /// Knee angle (rad) and rate (rad/s).
    pub knee: (f64, f64),
    /// Heel or ball on the ground.
    pub contact: bool,
    /// Load signal before filtering: sheet compression, or its rigid-thigh equivalent (m).
    pub load: f64,
}

/// Everything the controller reads at one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sensors {
    /// Per leg, left then right.
    pub legs: [LegSensors; 2],
    /// Trunk pitch θ (rad, forward positive) and its rate.
    pub trunk: (f64, f64),
}

/// What the reflex laws see after the delays (per leg).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DelayedLeg {
    /// Normalised SOL force F_SOL/F_max (20 ms).
    pub f_sol: f64,
    /// Normalised GAS force (20 ms).
    pub f_gas: f64,
    /// [l̃_TA − l_off,TA]+ (20 ms).
    pub ta_stretch: f64,
    /// Normalised VAS force (10 ms).
    pub f_vas: f64,
    /// Knee-hyperextension signal Δφ_k (10 ms).
    pub knee_overext: f64,
    /// Stance flag: contact delayed 10 ms.
    pub stance: bool,
    /// Normalised HAM force (5 ms).
    pub f_ham: f64,
    /// Normalised GLU force (5 ms).
    pub f_glu: f64,
    /// [l̃_HAM − l_off,HAM]+ (5 ms).
    pub ham_stretch: f64,
    /// [l̃_HFL − l_off,HFL]+ (5 ms).
    pub hfl_stretch: f64,
    /// Leg load L = max(0, s̃)/ΔTh_ref (filtered, 5 ms).
    pub load: f64,
}

/// Memory of the reflex controller (docs/model.md §7.3 item 2-3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReflexState {
    long: [DelayLine<3>; 2],
    mid: [DelayLine<3>; 2],
    short: [DelayLine<5>; 2],
    trunk: DelayLine<2>,
    /// Low-pass filtered load signal per leg (m), the filter state of docs/model.md §6.3.
    pub filtered_load: [f64; 2],
    filter_gain: f64,
    /// Delayed stance flags of the last step.
    pub stance: [bool; 2],
    /// Trailing-leg flags (docs/model.md §6.2).
    pub trailing: [bool; 2],
    /// Held take-off trunk error θ_TO per leg (rad).
    pub theta_takeoff: [f64; 2],
    /// The delayed signals of the last step (for observation and logging).
    pub delayed: [DelayedLeg; 2],
}

impl ReflexState {
    /// Empty delay lines (all 0), no stance, no trailing leg, θ_TO = 0 (docs/model.md §7.1).
    pub fn new(s: &ControllerStructure, dt: f64) -> Self {
        Self::with_hold_compensation(s, dt, 0.0)
    }

    /// As [`ReflexState::new`], with every delay line shortened by `hold`: a controller whose
    /// output is held over a step of length H adds a mean latency of H/2, which a caller can
    /// take back here so the mean sensor-to-stimulation latency stays the model's delay
    /// (docs/model.md §6.1).
    pub fn with_hold_compensation(s: &ControllerStructure, dt: f64, hold: f64) -> Self {
        let d = &s.delays;
        let delay = |v: f64| (v - hold).max(0.0);
        Self {
            long: core::array::from_fn(|_| DelayLine::new(delay(d.long), dt)),
            mid: core::array::from_fn(|_| DelayLine::new(delay(d.mid), dt)),
            short: core::array::from_fn(|_| DelayLine::new(delay(d.short), dt)),
            trunk: DelayLine::new(delay(d.short), dt),
            filtered_load: [0.0; 2],
            filter_gain: 1.0 - (-dt / s.load_filter_tau).exp(),
            stance: [false; 2],
            trailing: [false; 2],
            theta_takeoff: [0.0; 2],
            delayed: [DelayedLeg::default(); 2],
        }
    }

    /// Same delay lines and load filter as `other`: memory of a controller with the same
    /// delays, filter and step (what a restored walker state must match).
    pub fn same_structure(&self, other: &Self) -> bool {
        let lines = |a: &Self, b: &Self| {
            (0..2).all(|i| {
                a.long[i].same_structure(&b.long[i])
                    && a.mid[i].same_structure(&b.mid[i])
                    && a.short[i].same_structure(&b.short[i])
            }) && a.trunk.same_structure(&b.trunk)
        };
        lines(self, other) && self.filter_gain.to_bits() == other.filter_gain.to_bits()
    }

    /// One controller step: push this step's sensor samples through the delays, update the
    /// phase logic, and return the stimulations of both legs ([`Muscle::ALL`] order), clipped
    /// to [min_stimulation, 1].
    pub fn step(
        &mut self,
        p: &ReflexParams,
        s: &ControllerStructure,
        fmax: &[f64; 7],
        sensors: &Sensors,
    ) -> [[f64; 7]; 2] {
        use Muscle::*;
        let [theta, theta_dot] = self.trunk.push([sensors.trunk.0, sensors.trunk.1]);
        for (i, ls) in sensors.legs.iter().enumerate() {
            let norm = |m: Muscle| ls.force[m.index()] / fmax[m.index()];
            let stretch = |m: Muscle, off: f64| (ls.fibre_length[m.index()] - off).max(0.0);
            let (phi_k, phi_k_dot) = ls.knee;
            let overext = if phi_k > p.knee_offset && phi_k_dot > 0.0 {
                phi_k - p.knee_offset
            } else {
                0.0
            };
            let [f_sol, f_gas, ta_stretch] =
                self.long[i].push([norm(Sol), norm(Gas), stretch(Ta, p.l_off_ta)]);
            let [f_vas, knee_overext, contact] =
                self.mid[i].push([norm(Vas), overext, f64::from(u8::from(ls.contact))]);
            let [f_ham, f_glu, ham_stretch, hfl_stretch, load] = self.short[i].push([
                norm(Ham),
                norm(Glu),
                stretch(Ham, p.l_off_ham),
                stretch(Hfl, p.l_off_hfl),
                self.filtered_load[i],
            ]);
            self.filtered_load[i] += self.filter_gain * (ls.load - self.filtered_load[i]);
            self.delayed[i] = DelayedLeg {
                f_sol,
                f_gas,
                ta_stretch,
                f_vas,
                knee_overext,
                stance: contact > 0.5,
                f_ham,
                f_glu,
                ham_stretch,
                hfl_stretch,
                load: load.max(0.0) / s.delta_th_ref,
            };
        }
        self.update_phases();
        let e_theta = theta - p.theta_ref;
        let mut stim = [[0.0; 7]; 2];
        for (i, out) in stim.iter_mut().enumerate() {
            let d = self.delayed[i];
            let raw = if d.stance {
                self.theta_takeoff[i] = e_theta;
                let contra_load = self.delayed[1 - i].load;
                stance_laws(p, s, &d, self.trailing[i], contra_load, e_theta, theta_dot)
            } else {
                swing_laws(p, &d, self.theta_takeoff[i])
            };
            *out = raw.map(|x| x.clamp(s.min_stimulation, 1.0));
        }
        stim
    }

    /// Double support and the trailing-leg latches (docs/model.md §6.2): leg i becomes trailing when the
    /// other leg's stance flag rises while leg i is in stance; both reset when double support ends.
    fn update_phases(&mut self) {
        let was = self.stance;
        let now = [self.delayed[0].stance, self.delayed[1].stance];
        if was[0] && was[1] && !(now[0] && now[1]) {
            self.trailing = [false; 2];
        }
        for i in 0..2 {
            let j = 1 - i;
            if now[j] && !was[j] && now[i] {
                self.trailing[i] = true;
            }
        }
        self.stance = now;
    }
}

/// Stance reflexes of one leg (docs/model.md §6.4, "Stance"), before the final saturation.
fn stance_laws(
    p: &ReflexParams,
    s: &ControllerStructure,
    d: &DelayedLeg,
    trailing: bool,
    contra_load: f64,
    e_theta: f64,
    theta_dot: f64,
) -> [f64; 7] {
    let trail = f64::from(u8::from(trailing));
    let u = p.k_p * e_theta + p.k_d * theta_dot;
    let clip01 = |x: f64| x.clamp(0.0, 1.0);
    let extend = clip01((p.s0_bal + u.max(0.0)) * d.load);
    let flex = clip01((p.s0_bal + (-u).max(0.0)) * d.load);
    [
        p.s0_sol + p.g_sol * d.f_sol,
        p.s0_ta + p.g_ta * d.ta_stretch - p.g_sol_ta * d.f_sol,
        p.s0_gas + p.g_gas * d.f_gas,
        p.s0_vas + p.g_vas * d.f_vas - p.k_knee_overext * d.knee_overext - trail * contra_load,
        extend,
        s.glu_stance_factor * (extend - p.delta_s * trail),
        flex + p.delta_s * trail,
    ]
}

/// Swing reflexes of one leg (docs/model.md §6.4, "Swing"), before the final saturation.
fn swing_laws(p: &ReflexParams, d: &DelayedLeg, theta_takeoff: f64) -> [f64; 7] {
    [
        p.s0_sol,
        p.s0_ta + p.g_ta * d.ta_stretch,
        p.s0_gas,
        0.0,
        p.s0_ham + p.g_ham * d.f_ham,
        p.s0_glu + p.g_glu * d.f_glu,
        p.s0_hfl + p.k_lean * theta_takeoff + p.g_hfl * d.hfl_stretch - p.g_ham_hfl * d.ham_stretch,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_outputs_zero_until_full_then_the_sample_d_seconds_ago() {
        let mut d = DelayLine::<1>::new(0.005, 0.001);
        let out: Vec<f64> = (1..=8).map(|k| d.push([k as f64])[0]).collect();
        // Samples at t = 0, 1, ... ms; output at t = 5 ms is the sample at t = 0.
        assert_eq!(out, vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0]);
    }

    #[test]
    fn fractional_delay_interpolates() {
        let mut d = DelayLine::<1>::new(0.0025, 0.001);
        let out: Vec<f64> = (0..6).map(|k| d.push([10.0 * k as f64])[0]).collect();
        assert_eq!(out[4], 15.0); // x(4 ms − 2.5 ms) = x(1.5 ms)
    }

    fn run_phases(seq: &[[bool; 2]]) -> Vec<[bool; 2]> {
        let mut st = ReflexState::new(&ControllerStructure::default(), 0.001);
        seq.iter()
            .map(|now| {
                st.delayed[0].stance = now[0];
                st.delayed[1].stance = now[1];
                st.update_phases();
                st.trailing
            })
            .collect()
    }

    #[test]
    fn trailing_leg_is_the_one_in_stance_when_the_other_lands() {
        let tr = run_phases(&[
            [true, false],
            [true, true],
            [true, true],
            [false, true],
            [false, true],
        ]);
        assert_eq!(
            tr,
            vec![
                [false, false],
                [true, false],
                [true, false],
                [false, false],
                [false, false]
            ]
        );
        let tr = run_phases(&[[false, true], [true, true], [true, false]]);
        assert_eq!(tr, vec![[false, false], [false, true], [false, false]]);
    }
}
