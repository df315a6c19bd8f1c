//! Trajectory recorder: samples of the walker's state and outputs at a fixed interval, stored
//! column-wise (struct of arrays) so metrics and numpy read channels without copying rows.
//! Exports to CSV (one column per scalar) and JSON (one array per channel).

use std::io::Write;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::dynamics::{self, Evaluation, Plant, NM};
use super::State;
use crate::body::{Point, NQ};
use crate::contact::{centre_of_pressure, Friction};

/// Recorded samples, one entry per sample in every channel.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Time (s).
    pub time: Vec<f64>,
    /// Generalised coordinates (docs/model.md §7.3 item 1; order of `body::coord`).
    pub q: Vec<[f64; NQ]>,
    /// Generalised velocities.
    pub qd: Vec<[f64; NQ]>,
    /// Whole-body CoM position (x, y) (m).
    pub com: Vec<[f64; 2]>,
    /// Whole-body CoM velocity (m/s).
    pub com_vel: Vec<[f64; 2]>,
    /// Hip position (x, y) (m).
    pub hip: Vec<[f64; 2]>,
    /// Contact point positions: heel L, ball L, heel R, ball R, each (x, y) (m).
    pub contact_pos: Vec<[f64; 8]>,
    /// Ground forces on the same points, each (Fx, Fy) (N).
    pub contact_force: Vec<[f64; 8]>,
    /// Contact flags of the four points.
    pub contact: Vec<[bool; 4]>,
    /// Sliding flags of the four points (false while sticking or airborne).
    pub sliding: Vec<[bool; 4]>,
    /// Ground reaction force per foot: left (Fx, Fy), right (Fx, Fy) (N).
    pub grf: Vec<[f64; 4]>,
    /// Centre of pressure per foot: left (x, y), right (x, y) (m); NaN while the foot is unloaded.
    pub cop: Vec<[f64; 4]>,
    /// Delayed stance flags of the controller (left, right).
    pub stance: Vec<[bool; 2]>,
    /// Muscle activations (left SOL..HFL, right SOL..HFL).
    pub activation: Vec<[f64; NM]>,
    /// Muscle stimulations applied over the step.
    pub stimulation: Vec<[f64; NM]>,
    /// Fibre lengths (m).
    pub fibre_length: Vec<[f64; NM]>,
    /// MTU forces (N).
    pub mtu_force: Vec<[f64; NM]>,
}

/// The recorder writes a foot's CoP whenever the foot carries any vertical load (N): the offline
/// analysis applies its own contact threshold (docs/metrics.md §2.1, a fraction of body weight)
/// and so must see every CoP that exists; NaN marks the samples without one.
pub const COP_MIN_LOAD: f64 = 0.0;

/// Per-foot GRF and CoP from the heel and ball forces (docs/model.md §2.2 item 5).
fn foot_grf_cop(
    (heel, heel_force): (Vector2<f64>, Vector2<f64>),
    (ball, ball_force): (Vector2<f64>, Vector2<f64>),
) -> ([f64; 2], [f64; 2]) {
    let f = heel_force + ball_force;
    let cop = centre_of_pressure(heel, heel_force, ball, ball_force, COP_MIN_LOAD)
        .map_or([f64::NAN, f64::NAN], |c| [c.x, c.y]);
    ([f.x, f.y], cop)
}

impl Trajectory {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// No samples recorded.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    pub(crate) fn record(&mut self, plant: &Plant, state: &State, ev: &Evaluation) {
        let kin = &ev.kin;
        let x = &state.x;
        let (com, com_vel) = plant.skeleton.com(kin);
        let pts = Point::CONTACTS.map(|p| kin.pos(p));
        let f = ev.contact_force;
        let (grf_l, cop_l) = foot_grf_cop((pts[0], f[0]), (pts[1], f[1]));
        let (grf_r, cop_r) = foot_grf_cop((pts[2], f[2]), (pts[3], f[3]));
        let hip = kin.pos(Point::Hip);
        self.time.push(state.time);
        self.q.push(dynamics::q_of(x).into());
        self.qd.push(dynamics::qd_of(x).into());
        self.com.push([com.x, com.y]);
        self.com_vel.push([com_vel.x, com_vel.y]);
        self.hip.push([hip.x, hip.y]);
        self.contact_pos
            .push(core::array::from_fn(|i| pts[i / 2][i % 2]));
        self.contact_force
            .push(core::array::from_fn(|i| f[i / 2][i % 2]));
        self.contact.push(state.contacts.map(|c| c.in_contact));
        self.sliding.push(
            state
                .contacts
                .map(|c| c.in_contact && c.mode == Friction::Slide),
        );
        self.grf.push([grf_l[0], grf_l[1], grf_r[0], grf_r[1]]);
        self.cop.push([cop_l[0], cop_l[1], cop_r[0], cop_r[1]]);
        self.stance.push(state.reflex.stance);
        self.activation
            .push(core::array::from_fn(|k| dynamics::activation(x, k)));
        self.stimulation.push(state.stimulation);
        self.fibre_length
            .push(core::array::from_fn(|k| dynamics::fibre_length(x, k)));
        self.mtu_force.push(ev.mtu_force);
    }

    /// Column names of the CSV export, in order.
    pub fn csv_header() -> Vec<String> {
        let mut h = vec!["time".to_string()];
        let coords = [
            "x", "y", "foot_l", "ankle_l", "knee_l", "sheet_l", "hip_l", "hip_r", "sheet_r",
            "knee_r", "ankle_r",
        ];
        h.extend(coords.iter().map(|c| format!("q_{c}")));
        h.extend(coords.iter().map(|c| format!("qd_{c}")));
        h.extend(["com_x", "com_y", "com_vx", "com_vy", "hip_x", "hip_y"].map(String::from));
        let points = ["heel_l", "ball_l", "heel_r", "ball_r"];
        for p in points {
            h.push(format!("{p}_x"));
            h.push(format!("{p}_y"));
        }
        for p in points {
            h.push(format!("{p}_fx"));
            h.push(format!("{p}_fy"));
        }
        h.extend(points.iter().map(|p| format!("{p}_contact")));
        h.extend(points.iter().map(|p| format!("{p}_sliding")));
        h.extend(
            [
                "grf_l_x", "grf_l_y", "grf_r_x", "grf_r_y", "cop_l_x", "cop_l_y", "cop_r_x",
                "cop_r_y",
            ]
            .map(String::from),
        );
        h.extend(["stance_l", "stance_r"].map(String::from));
        for prefix in ["act", "stim", "lce", "force"] {
            h.extend((0..NM).map(|k| format!("{prefix}_{}", super::muscle_name(k))));
        }
        h
    }

    /// Write the CSV export.
    pub fn write_csv(&self, mut out: impl Write) -> std::io::Result<()> {
        writeln!(out, "{}", Self::csv_header().join(","))?;
        let b = |v: bool| if v { 1.0 } else { 0.0 };
        for i in 0..self.len() {
            let mut row: Vec<f64> = vec![self.time[i]];
            row.extend(self.q[i]);
            row.extend(self.qd[i]);
            row.extend(self.com[i]);
            row.extend(self.com_vel[i]);
            row.extend(self.hip[i]);
            row.extend(self.contact_pos[i]);
            row.extend(self.contact_force[i]);
            row.extend(self.contact[i].map(b));
            row.extend(self.sliding[i].map(b));
            row.extend(self.grf[i]);
            row.extend(self.cop[i]);
            row.extend(self.stance[i].map(b));
            row.extend(self.activation[i]);
            row.extend(self.stimulation[i]);
            row.extend(self.fibre_length[i]);
            row.extend(self.mtu_force[i]);
            let text: Vec<String> = row.iter().map(|v| v.to_string()).collect();
            writeln!(out, "{}", text.join(","))?;
        }
        Ok(())
    }

    /// Write the JSON export (one array per channel; NaN is written as `null`).
    pub fn write_json(&self, out: impl Write) -> std::io::Result<()> {
        serde_json::to_writer(out, self).map_err(std::io::Error::other)
    }

    /// Write CSV or JSON by the file extension (`.csv` or `.json`).
    pub fn save(&self, path: &std::path::Path) -> Result<(), crate::error::ModelError> {
        let io =
            |e: std::io::Error| crate::error::ModelError::Io(format!("{}: {e}", path.display()));
        let file = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => self.write_csv(file).map_err(io),
            Some("json") => self.write_json(file).map_err(io),
            other => Err(crate::error::ModelError::Options(format!(
                "trajectory file must end in .csv or .json, not {other:?}"
            ))),
        }
    }
}
