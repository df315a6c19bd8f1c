//! The whole-archive study behind Fig. 4: every archived steady gait of the given run
//! directories → its largest recovered step-down (1 cm steps to the first failure, docs/metrics.md
//! §6) and its collision fraction under both weightings (§3.2) → one CSV row per gait.
//! Paper Fig. 4 ("every stored viable gait of both runs").
//!
//! **Resumable.** Rows are appended to the CSV as gaits finish, each keyed by the hash of the
//! gait's full model; a rerun reads the hashes already there and skips them, so an interrupted
//! study goes on where it stopped. Gaits with the same model (the same candidate archived by two
//! runs, or a rerun) count once.
//!
//! **Unmeasurable gaits are rows too.** A gait is walked again under its own run's settings
//! (engine and analysis from the run's checkpoint), but today's code may still differ from the
//! one the run used (an engine fix, the contact debounce): when the re-walk's metrics cannot be
//! computed (e.g. a stride without single support), the gait gets a row with NaN in every
//! measured column, so the study goes on, a rerun does not retry it, and the count is reported
//! ([`StudySummary::unmeasured`]).
//!
//! **Deterministic.** Gaits are taken in archive order (runs in the order given, records in file
//! order), in batches walked in parallel on the current rayon pool and written in that order, and
//! every walk is deterministic: the CSV is the same file for any thread count.

use std::io::Write;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::archive::{Archive, ArchiveRecord, ARCHIVE_FILE, CHECKPOINT_FILE};
use super::config::{Checkpoint, RunConfig};
use super::objective::walk_recorded;
use super::objective::{EpisodeMetrics, ObjectiveOptions};
use super::reproduce::model_of;
use super::OptimizeError;
use crate::analysis::{analyze, stepdown_to_first_failure, StepDownOptions, StepDownReport};
use crate::metrics::CollisionWeighting;
use crate::progress::Progress;
use crate::{Model, SimOptions};

/// The CSV header (one source of truth for writer, reader and docs/metrics.md §6).
pub const STUDY_HEADER: &str = "hash,run,generation,index,r2,r2_lsq,collision_fraction,collision_fraction_uniform,max_stepdown_m,first_failure_m,speed_mps,step_length_m,cot_mech,mos_range_m";

/// Names of the measured columns of a study row, in [`STUDY_HEADER`] order after the four
/// identity columns (`hash`, `run`, `generation`, `index`): the columns of [`GaitMeasures::row`]
/// and of the `measures` table of the bridge's `MeasureReply`.
pub const MEASURE_NAMES: [&str; 10] = [
    "r2",
    "r2_lsq",
    "collision_fraction",
    "collision_fraction_uniform",
    "max_stepdown_m",
    "first_failure_m",
    "speed_mps",
    "step_length_m",
    "cot_mech",
    "mos_range_m",
];

/// What the study measures of one gait: its flat walk and its step-down to the first failure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaitMeasures {
    /// R² of the run's estimator (re-measured; equal to the archived value).
    pub r2: f64,
    /// Least-squares R² (estimator B).
    pub r2_lsq: f64,
    /// CF with |F|·|v| weights (docs/metrics.md §3.2, the default).
    pub collision_fraction: f64,
    /// CF with uniform weights.
    pub collision_fraction_uniform: f64,
    /// Largest step-down recovered before the first failure (m).
    pub max_stepdown_m: f64,
    /// First height not recovered (m); none when every height up to the cap was.
    pub first_failure_m: Option<f64>,
    /// Mean speed (m/s).
    pub speed_mps: f64,
    /// Mean step length (m).
    pub step_length_m: f64,
    /// Mechanical cost of transport.
    pub cot_mech: f64,
    /// MoS range of the steadiness test (m).
    pub mos_range_m: f64,
}

impl GaitMeasures {
    /// The measures of a gait whose re-walk could not be analysed (see the module doc): NaN
    /// everywhere, no first failure.
    pub const UNMEASURED: GaitMeasures = GaitMeasures {
        r2: f64::NAN,
        r2_lsq: f64::NAN,
        collision_fraction: f64::NAN,
        collision_fraction_uniform: f64::NAN,
        max_stepdown_m: f64::NAN,
        first_failure_m: None,
        speed_mps: f64::NAN,
        step_length_m: f64::NAN,
        cot_mech: f64::NAN,
        mos_range_m: f64::NAN,
    };

    /// Whether the re-walk was analysed (an [`GaitMeasures::UNMEASURED`] row has NaN R²).
    pub fn is_measured(&self) -> bool {
        !self.r2.is_nan()
    }

    /// The columns of [`MEASURE_NAMES`]; `first_failure_m` is NaN when there is none.
    pub fn row(&self) -> [f64; MEASURE_NAMES.len()] {
        [
            self.r2,
            self.r2_lsq,
            self.collision_fraction,
            self.collision_fraction_uniform,
            self.max_stepdown_m,
            self.first_failure_m.unwrap_or(f64::NAN),
            self.speed_mps,
            self.step_length_m,
            self.cot_mech,
            self.mos_range_m,
        ]
    }

    /// The measures of a [`GaitMeasures::row`] (bit for bit).
    ///
    /// # Errors
    /// A row that does not have one value per [`MEASURE_NAMES`] column.
    pub fn from_row(row: &[f64]) -> Result<Self, String> {
        let r: [f64; MEASURE_NAMES.len()] = row.try_into().map_err(|_| {
            format!(
                "a measures row has {} values, not {} ({})",
                row.len(),
                MEASURE_NAMES.len(),
                MEASURE_NAMES.join(", ")
            )
        })?;
        Ok(Self {
            r2: r[0],
            r2_lsq: r[1],
            collision_fraction: r[2],
            collision_fraction_uniform: r[3],
            max_stepdown_m: r[4],
            first_failure_m: (!r[5].is_nan()).then_some(r[5]),
            speed_mps: r[6],
            step_length_m: r[7],
            cot_mech: r[8],
            mos_range_m: r[9],
        })
    }

    fn of(m: &Measured) -> Self {
        Self {
            r2: m.metrics.r2,
            r2_lsq: m.metrics.r2_lsq,
            collision_fraction: m.metrics.collision_fraction,
            collision_fraction_uniform: m.collision_fraction_uniform,
            max_stepdown_m: m.stepdown.max_recovered_m,
            first_failure_m: m.stepdown.first_failure_m,
            speed_mps: m.metrics.speed_mps,
            step_length_m: m.metrics.step_length_m,
            cot_mech: m.metrics.cot_mech,
            mos_range_m: m.metrics.mos_range_m,
        }
    }
}

/// One gait of the study: which archived candidate, and its measures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyRow {
    /// [`model_hash`] of the gait's full model.
    pub hash: String,
    /// The run directory's name.
    pub run: String,
    /// Generation of the candidate in its run.
    pub generation: usize,
    /// Its index in the generation.
    pub index: usize,
    /// What was measured ([`GaitMeasures::UNMEASURED`] when the re-walk could not be analysed).
    #[serde(flatten)]
    pub measures: GaitMeasures,
}

impl StudyRow {
    fn csv(&self) -> String {
        let m = &self.measures;
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            self.hash,
            self.run,
            self.generation,
            self.index,
            m.r2,
            m.r2_lsq,
            m.collision_fraction,
            m.collision_fraction_uniform,
            m.max_stepdown_m,
            m.first_failure_m.map_or(String::new(), |v| v.to_string()),
            m.speed_mps,
            m.step_length_m,
            m.cot_mech,
            m.mos_range_m
        )
    }
}

/// Options of [`study`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StudyOptions {
    /// The step-down protocol; default cap 0.10 m in 0.01 m steps (docs/metrics.md §6).
    pub stepdown: StepDownOptions,
    /// Study at most this many new gaits in this call (none: all); the rest wait for a rerun.
    pub limit: Option<usize>,
}

/// What [`study`] did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudySummary {
    /// Distinct archived gaits found in the run directories.
    pub gaits: usize,
    /// Rows in the CSV after this call.
    pub done: usize,
    /// Rows added by this call.
    pub added: usize,
    /// Rows added by this call with NaN metrics: the gait's re-walk could not be analysed.
    pub unmeasured: usize,
    /// Wall-clock seconds of this call.
    pub wall_seconds: f64,
}

/// A stable 64-bit FNV-1a hash of the model's JSON text, as 16 hex digits: the key of a gait.
pub fn model_hash(model: &Model) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in model.to_json().bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// One archived gait with what it needs to be walked again.
struct Gait {
    run: String,
    config: RunConfig,
    record: ArchiveRecord,
    model: Model,
    hash: String,
}

/// Every archived gait of `dirs` (each a run directory with `checkpoint.json` and
/// `archive.jsonl`), in archive order, without repeats.
fn gaits_of(dirs: &[PathBuf]) -> Result<Vec<Gait>, OptimizeError> {
    let mut gaits: Vec<Gait> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for dir in dirs {
        let config = Checkpoint::load(&dir.join(CHECKPOINT_FILE))?.config;
        let run = dir
            .file_name()
            .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into());
        let path = dir.join(ARCHIVE_FILE);
        let records = if path.exists() {
            Archive::read(&path)?
        } else {
            Vec::new()
        };
        for record in records {
            let model = model_of(&config.base, &record)?;
            let hash = model_hash(&model);
            if seen.insert(hash.clone()) {
                gaits.push(Gait {
                    run: run.clone(),
                    config: config.clone(),
                    record,
                    model,
                    hash,
                });
            }
        }
    }
    Ok(gaits)
}

/// The hashes already in the CSV at `path` (none if it does not exist).
fn done_hashes(path: &Path) -> Result<std::collections::HashSet<String>, OptimizeError> {
    match std::fs::read_to_string(path) {
        Ok(text) => Ok(text
            .lines()
            .skip(1)
            .filter_map(|l| l.split(',').next())
            .filter(|h| h.len() == 16)
            .map(str::to_string)
            .collect()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Default::default()),
        Err(e) => Err(OptimizeError::io(path, e)),
    }
}

/// A gait measured as the study and the paper's table need it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measured {
    /// Metrics of the flat walk, CF with |F|·|v| weights.
    pub metrics: EpisodeMetrics,
    /// CF of the same walk with uniform weights.
    pub collision_fraction_uniform: f64,
    /// Step-down to the first failure.
    pub stepdown: StepDownReport,
}

/// Walks `model` on flat ground for `objective.sim_seconds` (both CF weightings from one
/// trajectory), then runs the step-down protocol to the first failure (docs/metrics.md §6).
///
/// # Errors
/// Simulation errors, or metrics that cannot be computed (e.g. the walker fell).
pub fn measure(
    model: &Model,
    sim: &SimOptions,
    objective: &ObjectiveOptions,
    stepdown: &StepDownOptions,
) -> Result<Measured, OptimizeError> {
    let (walker, _) = walk_recorded(model, sim, objective.sim_seconds)?;
    let mut analysis = objective.analysis;
    analysis.collision_weighting = CollisionWeighting::ForceTimesSpeed;
    let metrics_error = |e: crate::metrics::MetricsError| OptimizeError::Evaluation(e.to_string());
    let weighted =
        analyze(walker.trajectory(), walker.model(), &analysis).map_err(metrics_error)?;
    analysis.collision_weighting = CollisionWeighting::Uniform;
    let uniform = analyze(walker.trajectory(), walker.model(), &analysis).map_err(metrics_error)?;
    Ok(Measured {
        metrics: EpisodeMetrics::of(&weighted, objective.estimator),
        collision_fraction_uniform: uniform.collision_fraction,
        stepdown: stepdown_to_first_failure(model, sim, stepdown)?,
    })
}

/// [`measure`] as the study records it: the gait's [`GaitMeasures`], or
/// [`GaitMeasures::UNMEASURED`] when the metrics of its re-walk cannot be computed (see the
/// module doc); other errors (a simulation error) are errors. A server walking a study's share
/// calls this too, so a remote row is the local row bit for bit.
///
/// # Errors
/// Simulation errors and invalid options.
pub fn measure_gait(
    model: &Model,
    sim: &SimOptions,
    objective: &ObjectiveOptions,
    stepdown: &StepDownOptions,
) -> Result<GaitMeasures, OptimizeError> {
    match measure(model, sim, objective, stepdown) {
        Ok(measured) => Ok(GaitMeasures::of(&measured)),
        Err(OptimizeError::Evaluation(_)) => Ok(GaitMeasures::UNMEASURED),
        Err(e) => Err(e),
    }
}

/// Gaits of one run to measure with the run's settings. The models differ from `base` in
/// their reflex parameters only (archived candidates are `base` with a reflex vector), so a
/// remote measurer can send `base` once and a reflex vector per gait.
#[derive(Debug, Clone, Copy)]
pub struct StudyBatch<'a> {
    /// The run's base model.
    pub base: &'a Model,
    /// The gaits' full models, in study order.
    pub models: &'a [&'a Model],
    /// The run's simulation options.
    pub sim: &'a SimOptions,
    /// The run's objective (walk length and analysis).
    pub objective: &'a ObjectiveOptions,
    /// The study's step-down protocol.
    pub stepdown: &'a StepDownOptions,
}

/// Who walks the study's gaits: [`LocalMeasurer`] on this process's rayon pool, or the bridge's
/// remote measurer over `vpp-bridge serve` processes. Either gives the same rows (every walk is
/// deterministic), so only the wall time depends on the choice.
pub trait GaitMeasurer {
    /// Gaits handed over at once: enough to keep every worker busy, few enough that an
    /// interrupted study loses little.
    fn batch_size(&self) -> usize;

    /// [`measure_gait`] of each model of `batch`, in order.
    ///
    /// # Errors
    /// A simulation error of any gait, or (remote) no worker left to walk the batch.
    fn measure(&mut self, batch: &StudyBatch<'_>) -> Result<Vec<GaitMeasures>, OptimizeError>;
}

/// Measures on the current rayon pool, two gaits per thread at a time.
#[derive(Debug, Clone, Copy, Default)]
pub struct LocalMeasurer;

impl GaitMeasurer for LocalMeasurer {
    fn batch_size(&self) -> usize {
        2 * rayon::current_num_threads().max(1)
    }

    fn measure(&mut self, batch: &StudyBatch<'_>) -> Result<Vec<GaitMeasures>, OptimizeError> {
        batch
            .models
            .par_iter()
            .map(|m| {
                measure_gait(m, batch.sim, batch.objective, batch.stepdown)
                    .map_err(|e| OptimizeError::Evaluation(format!("gait {}: {e}", model_hash(m))))
            })
            .collect()
    }
}

/// The paper's values for one row of its table (**\[paper\]**; `None` where it gives none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperGait {
    /// Row name (`default`, `ip`, `non_ip`, `cf`).
    pub gait: &'static str,
    /// R².
    pub r2: Option<f64>,
    /// Speed (m/s).
    pub speed_mps: Option<f64>,
    /// Step length (m).
    pub step_length_m: Option<f64>,
    /// Largest step-down recovered (m).
    pub stepdown_m: Option<f64>,
}

/// The paper's numbers (Results; docs/metrics.md §8): default R² 0.83 at 1.36 m/s, 0.77 m,
/// 3 cm; IP 0.93 at 1.25 m/s, 0.78 m; non-IP −835.08 at 1.24 m/s, 0.80 m. It gives no CF or
/// CoT per gait and no numbers for the third (CF) run's gait.
pub const PAPER_GAITS: [PaperGait; 4] = [
    PaperGait {
        gait: "default",
        r2: Some(0.83),
        speed_mps: Some(1.36),
        step_length_m: Some(0.77),
        stepdown_m: Some(0.03),
    },
    PaperGait {
        gait: "ip",
        r2: Some(0.93),
        speed_mps: Some(1.25),
        step_length_m: Some(0.78),
        stepdown_m: None,
    },
    PaperGait {
        gait: "non_ip",
        r2: Some(-835.08),
        speed_mps: Some(1.24),
        step_length_m: Some(0.80),
        stepdown_m: None,
    },
    PaperGait {
        gait: "cf",
        r2: None,
        speed_mps: None,
        step_length_m: None,
        stepdown_m: None,
    },
];

/// The markdown table of `rows` (gait name, measured) with the paper's values beside ours
/// ("ours / paper"; — where the paper gives none).
pub fn paper_table(rows: &[(String, Measured)]) -> String {
    let paper = |gait: &str| PAPER_GAITS.iter().find(|p| p.gait == gait).copied();
    let pair = |ours: String, theirs: Option<f64>, digits: usize| match theirs {
        Some(v) => format!("{ours} / {v:.digits$}"),
        None => format!("{ours} / —"),
    };
    let mut out = String::from(
        "| gait | R² (ours / paper) | speed m/s | step length m | CF \\|F\\|·\\|v\\| | CF uniform | step-down cm | CoT |\n|---|---|---|---|---|---|---|---|\n",
    );
    for (gait, m) in rows {
        let p = paper(gait);
        let e = &m.metrics;
        let sd = m.stepdown.max_recovered_m * 100.0;
        let capped = if m.stepdown.first_failure_m.is_none() {
            "≥"
        } else {
            ""
        };
        out.push_str(&format!(
            "| {gait} | {} | {} | {} | {:.3} | {:.3} | {} | {:.3} |\n",
            pair(format!("{:.3}", e.r2), p.and_then(|p| p.r2), 2),
            pair(
                format!("{:.3}", e.speed_mps),
                p.and_then(|p| p.speed_mps),
                2
            ),
            pair(
                format!("{:.3}", e.step_length_m),
                p.and_then(|p| p.step_length_m),
                2
            ),
            e.collision_fraction,
            m.collision_fraction_uniform,
            pair(
                format!("{capped}{sd:.0}"),
                p.and_then(|p| p.stepdown_m).map(|v| v * 100.0),
                0
            ),
            e.cot_mech,
        ));
    }
    out
}

/// [`splice_table`] on the file at `path`, rewritten in place.
///
/// # Errors
/// File errors and [`splice_table`]'s.
pub fn splice_table_into(path: &Path, table: &str) -> Result<(), OptimizeError> {
    let text = std::fs::read_to_string(path).map_err(|e| OptimizeError::io(path, e))?;
    super::archive::write_atomic(path, &splice_table(&text, table)?)
}

/// Replaces the text between the lines `<!-- paper-table -->` and `<!-- /paper-table -->` of
/// `text` with `table`.
///
/// # Errors
/// [`OptimizeError::InvalidOption`] when the markers are missing or out of order.
pub fn splice_table(text: &str, table: &str) -> Result<String, OptimizeError> {
    const OPEN: &str = "<!-- paper-table -->\n";
    const CLOSE: &str = "<!-- /paper-table -->";
    match (text.find(OPEN), text.find(CLOSE)) {
        (Some(a), Some(b)) if a + OPEN.len() <= b => {
            Ok(format!("{}{table}{}", &text[..a + OPEN.len()], &text[b..]))
        }
        _ => Err(OptimizeError::InvalidOption {
            name: "readme",
            value: "(file)".into(),
            reason: "needs the lines <!-- paper-table --> and <!-- /paper-table -->",
        }),
    }
}

/// Studies every archived gait of `dirs` not yet in the CSV at `csv` and appends their rows
/// (see the module doc), walking them on the current rayon pool ([`study_with`] and
/// [`LocalMeasurer`]).
///
/// # Errors
/// As [`study_with`].
pub fn study(
    dirs: &[PathBuf],
    csv: &Path,
    options: &StudyOptions,
    progress: &dyn Progress,
) -> Result<StudySummary, OptimizeError> {
    study_with(dirs, csv, options, progress, &mut LocalMeasurer)
}

/// [`study`] with the gaits walked by `measurer`. `progress` sees one phase, "archived gaits",
/// counting the gaits still to do, advanced as each batch is written.
///
/// # Errors
/// Unreadable run directories or CSV, invalid step-down options, simulation errors (naming the
/// gait), a measurer that cannot walk a batch. A gait whose metrics cannot be computed again is
/// not an error: its row is NaN.
pub fn study_with(
    dirs: &[PathBuf],
    csv: &Path,
    options: &StudyOptions,
    progress: &dyn Progress,
    measurer: &mut dyn GaitMeasurer,
) -> Result<StudySummary, OptimizeError> {
    let started = std::time::Instant::now();
    options.stepdown.heights()?;
    let gaits = gaits_of(dirs)?;
    let done = done_hashes(csv)?;
    let mut todo: Vec<&Gait> = gaits.iter().filter(|g| !done.contains(&g.hash)).collect();
    if let Some(limit) = options.limit {
        todo.truncate(limit);
    }
    let fresh = !csv.exists();
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(csv)
        .map_err(|e| OptimizeError::io(csv, e))?;
    let mut write = |text: &str| {
        file.write_all(text.as_bytes())
            .and_then(|_| file.flush())
            .map_err(|e| OptimizeError::io(csv, e))
    };
    if fresh {
        write(&format!("{STUDY_HEADER}\n"))?;
    }
    progress.phase("archived gaits", todo.len() as u64);
    let batch_size = measurer.batch_size().max(1);
    let (mut added, mut unmeasured) = (0, 0);
    // Batches never mix runs: a batch walks with one run's settings.
    for run in todo.chunk_by(|a, b| a.run == b.run) {
        let config = &run[0].config;
        for chunk in run.chunks(batch_size) {
            let models: Vec<&Model> = chunk.iter().map(|g| &g.model).collect();
            let measures = measurer
                .measure(&StudyBatch {
                    base: &config.base,
                    models: &models,
                    sim: &config.sim,
                    objective: &config.objective,
                    stepdown: &options.stepdown,
                })
                .map_err(|e| {
                    let (first, last) = (&chunk[0].record, &chunk[chunk.len() - 1].record);
                    OptimizeError::Evaluation(format!(
                    "run {}, the gaits from generation {} index {} to generation {} index {}: {e}",
                    chunk[0].run, first.generation, first.index, last.generation, last.index
                ))
                })?;
            if measures.len() != chunk.len() {
                return Err(OptimizeError::Evaluation(format!(
                    "the measurer returned {} rows for {} gaits",
                    measures.len(),
                    chunk.len()
                )));
            }
            unmeasured += measures.iter().filter(|m| !m.is_measured()).count();
            let text: String = chunk
                .iter()
                .zip(measures)
                .map(|(g, measures)| {
                    StudyRow {
                        hash: g.hash.clone(),
                        run: g.run.clone(),
                        generation: g.record.generation,
                        index: g.record.index,
                        measures,
                    }
                    .csv()
                })
                .collect();
            write(&text)?;
            added += chunk.len();
            progress.advance(chunk.len() as u64);
        }
    }
    Ok(StudySummary {
        gaits: gaits.len(),
        done: done.len() + added,
        added,
        unmeasured,
        wall_seconds: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_spliced_between_the_markers_and_missing_markers_are_errors() {
        let text = "a\n<!-- paper-table -->\nold\n<!-- /paper-table -->\nb\n";
        let got = splice_table(text, "| new |\n").unwrap();
        assert_eq!(
            got,
            "a\n<!-- paper-table -->\n| new |\n<!-- /paper-table -->\nb\n"
        );
        assert_eq!(splice_table(&got, "| new |\n").unwrap(), got);
        assert!(splice_table("no markers", "x").is_err());
    }

    #[test]
    fn the_header_ends_with_the_measure_names_and_rows_round_trip_bit_for_bit() {
        assert_eq!(
            STUDY_HEADER,
            format!("hash,run,generation,index,{}", MEASURE_NAMES.join(","))
        );
        let m = GaitMeasures {
            r2: -0.1,
            r2_lsq: 0.3,
            collision_fraction: 0.4,
            collision_fraction_uniform: 0.5,
            max_stepdown_m: 0.02,
            first_failure_m: Some(0.03),
            speed_mps: 1.2,
            step_length_m: 0.7,
            cot_mech: 0.08,
            mos_range_m: 1e-3,
        };
        assert_eq!(GaitMeasures::from_row(&m.row()).unwrap(), m);
        let none = GaitMeasures {
            first_failure_m: None,
            ..m
        };
        assert_eq!(GaitMeasures::from_row(&none.row()).unwrap(), none);
        let unmeasured = GaitMeasures::from_row(&GaitMeasures::UNMEASURED.row()).unwrap();
        assert!(!unmeasured.is_measured() && unmeasured.first_failure_m.is_none());
        assert!(GaitMeasures::from_row(&m.row()[..9]).is_err());
    }

    #[test]
    fn model_hashes_differ_with_any_parameter_and_are_stable() {
        let a = Model::default();
        let mut b = a.clone();
        b.reflex
            .set("k_p", b.reflex.get("k_p").unwrap() + 1e-12)
            .unwrap();
        assert_eq!(model_hash(&a), model_hash(&a.clone()));
        assert_ne!(model_hash(&a), model_hash(&b));
        assert_eq!(model_hash(&a).len(), 16);
    }
}
