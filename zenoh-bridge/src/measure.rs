//! Measurement of archived gaits for the whole-archive study (env-core `optimize::study`,
//! docs/metrics.md §6) on a server: (base model, K reflex vectors, the run's simulation and
//! objective settings, the step-down protocol) → K rows of env-core's `GaitMeasures`, and the
//! `MeasureRequest` / `MeasureReply` messages that carry them (`PROTOCOL.md`, kinds 12 and 13,
//! on the `eval` key).
//!
//! Each row is env-core's `measure_gait` of the gait, the function a local study calls, so a
//! row walked on a server is the local row bit for bit; the reply carries the rows as a float
//! table, so NaN (an unmeasured gait, no first failure) survives the wire.

use env_core::analysis::StepDownOptions;
use env_core::optimize::study::{measure_gait, GaitMeasures, MEASURE_NAMES};
use env_core::params::ReflexParams;
use env_core::{Model, SimOptions};
use rayon::prelude::*;

use crate::codec::{Kind, Message};
use crate::eval::{erased_json::Json, EvalSettings};

/// Everything a gait's measures depend on besides its reflex vector.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasureSettings {
    /// Model, simulation options and objective of the run the gaits come from.
    pub eval: EvalSettings,
    /// The study's step-down protocol.
    pub stepdown: StepDownOptions,
}

impl MeasureSettings {
    /// The settings of a `MeasureRequest`: those of an `EvalRequest` (its `model`, `sim` and
    /// `objective` fields, or the server's) and the required `stepdown` field.
    ///
    /// # Errors
    /// What is wrong with a field, in words a client can act on.
    pub fn of_request(
        msg: &Message,
        server_model: &Model,
        server_sim: &SimOptions,
    ) -> Result<Self, String> {
        let eval = EvalSettings::of_request(msg, server_model, server_sim)?;
        let text = msg
            .text("stepdown")
            .map_err(|e| e.to_string())?
            .ok_or("field \"stepdown\" (the step-down options JSON) is required")?;
        let stepdown: StepDownOptions =
            serde_json::from_str(text).map_err(|e| format!("field \"stepdown\": {e}"))?;
        stepdown
            .heights()
            .map_err(|e| format!("field \"stepdown\": {e}"))?;
        Ok(Self { eval, stepdown })
    }

    /// A `MeasureRequest` for `params` (rows of `ReflexParams::COUNT` values) that fixes every
    /// setting.
    pub fn request(&self, seq: u64, params: &[f64]) -> Message {
        self.eval
            .request_of(Kind::MeasureRequest, seq, params)
            .with_str("stepdown", self.stepdown.json())
    }

    /// Simulated seconds one gait costs at most: the flat walk, the step-down's approach and
    /// one walk-on per height (the server's work accounting).
    pub fn seconds_per_gait(&self) -> f64 {
        let heights = self.stepdown.heights().map_or(0, |h| h.len());
        self.eval.objective.sim_seconds
            + self.stepdown.drop_after_s
            + heights as f64 * self.stepdown.walk_on_s
    }

    /// The measures of each row of `params`, in parallel, in row order.
    ///
    /// # Errors
    /// A bad reflex vector or a simulation error (naming the row).
    pub fn measure_all(&self, params: &[f64]) -> Result<Vec<GaitMeasures>, String> {
        params
            .par_chunks(ReflexParams::COUNT)
            .enumerate()
            .map(|(i, row)| {
                let mut model = self.eval.base.clone();
                model.reflex = ReflexParams::from_slice(row).map_err(|e| e.to_string())?;
                measure_gait(&model, &self.eval.sim, &self.eval.objective, &self.stepdown)
                    .map_err(|e| format!("gait {i}: {e}"))
            })
            .collect()
    }
}

/// The `MeasureReply` of `rows` (without its header `seq`; the server sets it).
pub fn reply(rows: &[GaitMeasures]) -> Message {
    Message::new(Kind::MeasureReply, 0)
        .with(
            "measures",
            vec![rows.len() as u32, MEASURE_NAMES.len() as u32],
            crate::codec::Data::F64(rows.iter().flat_map(GaitMeasures::row).collect()),
        )
        .with_str("measure_names", MEASURE_NAMES.join(","))
}

/// The `k` rows of a `MeasureReply`.
///
/// # Errors
/// Another kind of message, a table of another shape or other columns.
pub fn measures_of_reply(msg: &Message, k: usize) -> Result<Vec<GaitMeasures>, String> {
    if msg.kind != Kind::MeasureReply {
        return Err(format!(
            "got a {:?} message, expected MeasureReply",
            msg.kind
        ));
    }
    let names = msg.text("measure_names").map_err(|e| e.to_string())?;
    if names != Some(MEASURE_NAMES.join(",").as_str()) {
        return Err(format!(
            "measure columns {names:?} are not {MEASURE_NAMES:?}"
        ));
    }
    let (rows, table) = msg
        .f64_rows("measures", MEASURE_NAMES.len() as u32)
        .map_err(|e| e.to_string())?;
    if rows != k {
        return Err(format!("{rows} measures rows for {k} gaits"));
    }
    table
        .chunks(MEASURE_NAMES.len())
        .map(GaitMeasures::from_row)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use env_core::optimize::objective::ObjectiveOptions;

    fn settings() -> MeasureSettings {
        MeasureSettings {
            eval: EvalSettings {
                base: Model::default(),
                sim: SimOptions::default(),
                objective: ObjectiveOptions::default(),
            },
            stepdown: StepDownOptions {
                max_height: 0.02,
                ..StepDownOptions::default()
            },
        }
    }

    #[test]
    fn a_request_decodes_to_its_settings_and_a_missing_or_bad_stepdown_is_an_error() {
        let s = settings();
        let params = Model::default().reflex.to_vec();
        let msg = Message::decode(&s.request(3, &params).encode().unwrap()).unwrap();
        let m = Model::default();
        let back = MeasureSettings::of_request(&msg, &m, &SimOptions::default()).unwrap();
        assert_eq!(back, s);
        let without = s.eval.request(3, &params);
        let err = MeasureSettings::of_request(&without, &m, &SimOptions::default()).unwrap_err();
        assert!(err.contains("stepdown"), "{err}");
        let bad = s
            .eval
            .request(3, &params)
            .with_str("stepdown", r#"{"increment": -1}"#);
        let err = MeasureSettings::of_request(&bad, &m, &SimOptions::default()).unwrap_err();
        assert!(err.contains("increment"), "{err}");
    }

    #[test]
    fn a_reply_carries_its_rows_bit_for_bit_nan_included() {
        let mut a = GaitMeasures::UNMEASURED;
        a.r2 = -835.08;
        a.first_failure_m = Some(0.01);
        let rows = [a, GaitMeasures::UNMEASURED];
        let msg = Message::decode(&reply(&rows).encode().unwrap()).unwrap();
        let back = measures_of_reply(&msg, 2).unwrap();
        assert_eq!(back[0].r2.to_bits(), a.r2.to_bits());
        assert_eq!(back[0].first_failure_m, Some(0.01));
        assert!(!back[1].is_measured() && back[1].first_failure_m.is_none());
        assert!(measures_of_reply(&msg, 3).is_err());
    }
}
