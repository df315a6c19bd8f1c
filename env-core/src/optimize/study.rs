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

/// One gait of the study.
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

impl StudyRow {
    /// The row of a gait whose re-walk could not be analysed: its identity, NaN elsewhere.
    fn unmeasured(g: &Gait) -> Self {
        Self {
            hash: g.hash.clone(),
            run: g.run.clone(),
            generation: g.record.generation,
            index: g.record.index,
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
        }
    }

    fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            self.hash,
            self.run,
            self.generation,
            self.index,
            self.r2,
            self.r2_lsq,
            self.collision_fraction,
            self.collision_fraction_uniform,
            self.max_stepdown_m,
            self.first_failure_m
                .map_or(String::new(), |v| v.to_string()),
            self.speed_mps,
            self.step_length_m,
            self.cot_mech,
            self.mos_range_m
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

/// Walks one archived gait again ([`measure`] with its run's settings); a gait whose metrics
/// fail gets the row of [`StudyRow::unmeasured`] (see the module doc), other errors stop.
fn study_gait(g: &Gait, options: &StudyOptions) -> Result<StudyRow, OptimizeError> {
    let c = &g.config;
    let Measured {
        metrics: m,
        collision_fraction_uniform,
        stepdown: sd,
    } = match measure(&g.model, &c.sim, &c.objective, &options.stepdown) {
        Ok(measured) => measured,
        Err(OptimizeError::Evaluation(_)) => return Ok(StudyRow::unmeasured(g)),
        Err(e) => return Err(e),
    };
    Ok(StudyRow {
        hash: g.hash.clone(),
        run: g.run.clone(),
        generation: g.record.generation,
        index: g.record.index,
        r2: m.r2,
        r2_lsq: m.r2_lsq,
        collision_fraction: m.collision_fraction,
        collision_fraction_uniform,
        max_stepdown_m: sd.max_recovered_m,
        first_failure_m: sd.first_failure_m,
        speed_mps: m.speed_mps,
        step_length_m: m.step_length_m,
        cot_mech: m.cot_mech,
        mos_range_m: m.mos_range_m,
    })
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
/// (see the module doc). `progress` sees one phase, "archived gaits", counting the gaits still
/// to do.
///
/// # Errors
/// Unreadable run directories or CSV, invalid step-down options, simulation errors (naming the
/// gait). A gait whose metrics cannot be computed again is not an error: its row is NaN.
pub fn study(
    dirs: &[PathBuf],
    csv: &Path,
    options: &StudyOptions,
    progress: &dyn Progress,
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
    let batch = 2 * rayon::current_num_threads().max(1);
    let (mut added, mut unmeasured) = (0, 0);
    for chunk in todo.chunks(batch) {
        let rows = chunk
            .par_iter()
            .map(|g| {
                let row = study_gait(g, options).map_err(|e| {
                    OptimizeError::Evaluation(format!(
                        "gait {} ({} generation {} index {}): {e}",
                        g.hash, g.run, g.record.generation, g.record.index
                    ))
                });
                progress.advance(1);
                row
            })
            .collect::<Result<Vec<_>, _>>()?;
        let text: String = rows.iter().map(StudyRow::csv).collect();
        write(&text)?;
        added += rows.len();
        unmeasured += rows.iter().filter(|r| r.r2.is_nan()).count();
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
