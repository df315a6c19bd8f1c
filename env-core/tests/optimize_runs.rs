//! Optimisation runs with tiny budgets (issue 4): thread-count independence, checkpoint and
//! resume, the archive (the `vpp optimize` command is tested with the binary, in `cli/tests`).
//! Walks are short (6 s, analysed from 2 s) so the whole file stays in CI time.

use std::path::{Path, PathBuf};

use env_core::optimize::archive::{Archive, ARCHIVE_FILE, CHECKPOINT_FILE, LOG_FILE};
use env_core::optimize::config::{Checkpoint, RunConfig};
use env_core::optimize::objective::{Outcome, Score, Stage, Task};
use env_core::optimize::run::{
    run, run_with, CandidateBatch, CandidateEvaluator, CandidateResult, GenerationReport, Optimizer,
};
use env_core::optimize::OptimizeError;
use env_core::Model;

/// A fresh, empty directory under the target dir.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("optimize_runs_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Four candidates of three hip parameters, 6 s walks analysed from 2 s.
fn tiny(generations: usize) -> RunConfig {
    let mut c = RunConfig::new(Task::PAPER_MAX_R2);
    c.params = vec!["k_p".into(), "g_glu".into(), "theta_ref".into()];
    c.lambda = Some(4);
    c.sigma0 = 0.01;
    c.generations = generations;
    c.seed = 7;
    c.objective.sim_seconds = 6.0;
    c.objective.analysis.skip_seconds = 2.0;
    // The start of a walk is not steady by the 0.75 cm rule; a looser test lets such short
    // walks reach stage 3, so the archive and best.json of these runs are not empty.
    c.objective.analysis.steadiness.max_range = 0.2;
    c
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// Every candidate of every generation, for comparing runs.
#[derive(Default)]
struct Collect(Vec<CandidateResult>, Vec<GenerationReport>);

impl env_core::optimize::run::GenerationObserver for Collect {
    fn on_generation(&mut self, report: &GenerationReport, candidates: &[CandidateResult]) {
        self.0.extend_from_slice(candidates);
        self.1.push(report.clone());
    }
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap()
}

/// The rows of a run's log without the wall-clock column (the last), which differs between runs.
fn log_rows(dir: &Path) -> Vec<String> {
    read(dir, LOG_FILE)
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

#[test]
fn one_thread_and_two_threads_give_bit_identical_runs() {
    let (d1, d2) = (scratch("threads1"), scratch("threads2"));
    let (mut c1, mut c2) = (Collect::default(), Collect::default());
    let s1 = in_pool(1, || run(&tiny(2), &d1, &mut c1)).unwrap();
    let s2 = in_pool(2, || run(&tiny(2), &d2, &mut c2)).unwrap();
    assert_eq!(c1.0.len(), 8);
    // Bitwise: the candidates, outcomes and costs compare with == on f64.
    assert_eq!(c1.0, c2.0);
    assert_eq!(s1.best_cost.to_bits(), s2.best_cost.to_bits());
    assert_eq!(s1.evaluations, 8);
    let strip_wall = |dir: &Path| {
        let mut c = Checkpoint::load(&dir.join(CHECKPOINT_FILE)).unwrap();
        c.wall_seconds = 0.0;
        c
    };
    assert_eq!(strip_wall(&d1), strip_wall(&d2));
    assert_eq!(read(&d1, ARCHIVE_FILE), read(&d2, ARCHIVE_FILE));
    assert_eq!(read(&d1, "best.json"), read(&d2, "best.json"));
}

#[test]
fn a_resumed_run_continues_exactly_where_it_stopped() {
    let (straight, resumed) = (scratch("straight"), scratch("resumed"));
    let mut all = Collect::default();
    run(&tiny(2), &straight, &mut all).unwrap();
    let mut first = Collect::default();
    run(&tiny(1), &resumed, &mut first).unwrap();
    // An interrupted second generation left a half-written archive line behind.
    let partial = format!(
        "{}\n",
        read(&resumed, ARCHIVE_FILE).lines().next().unwrap_or("")
    );
    if partial.len() > 1 {
        let fake = partial.replace("\"generation\":0", "\"generation\":1");
        let text = read(&resumed, ARCHIVE_FILE) + &fake;
        std::fs::write(resumed.join(ARCHIVE_FILE), text).unwrap();
    }
    let mut second = Collect::default();
    let s = run(&tiny(2), &resumed, &mut second).unwrap();
    assert_eq!(s.generations, 2);
    assert_eq!(s.evaluations, 8);
    assert_eq!(
        second.0,
        all.0[4..].to_vec(),
        "the second generation differs after resume"
    );
    assert_eq!(read(&straight, ARCHIVE_FILE), read(&resumed, ARCHIVE_FILE));
    assert_eq!(log_rows(&straight), log_rows(&resumed));
    assert_eq!(read(&straight, "best.json"), read(&resumed, "best.json"));

    // Resuming a finished run evaluates nothing more.
    let mut none = Collect::default();
    let again = run(&tiny(2), &resumed, &mut none).unwrap();
    assert!(none.0.is_empty());
    assert_eq!(again.best_cost.to_bits(), s.best_cost.to_bits());
}

#[test]
fn a_checkpoint_of_other_settings_is_refused_with_the_difference() {
    let dir = scratch("mismatch");
    let opt = Optimizer::new(tiny(1)).unwrap();
    opt.checkpoint(0.0)
        .save(&dir.join(CHECKPOINT_FILE))
        .unwrap();
    let mut other = tiny(1);
    other.seed = 8;
    let mut ignore = |_: &GenerationReport| {};
    let e = run(&other, &dir, &mut ignore).unwrap_err();
    assert!(
        matches!(e, OptimizeError::CheckpointMismatch { what: "seed", .. }),
        "{e}"
    );
    assert!(
        e.to_string().contains('7') && e.to_string().contains('8'),
        "{e}"
    );
    // A tampered replay is caught by the mean/sigma check.
    let mut c = Optimizer::new(tiny(1)).unwrap().checkpoint(0.0);
    c.fitness_bits.push(vec![1.0f64.to_bits(); 4]);
    let e = Optimizer::resume(tiny(2), &c, &dir.join(CHECKPOINT_FILE)).unwrap_err();
    assert!(e.to_string().contains("replayed"), "{e}");
}

#[test]
fn archive_holds_exactly_the_steady_candidates_and_round_trips() {
    let dir = scratch("archive");
    let mut all = Collect::default();
    run(&tiny(2), &dir, &mut all).unwrap();
    let records = Archive::read(&dir.join(ARCHIVE_FILE)).unwrap();
    let steady: Vec<&CandidateResult> = all
        .0
        .iter()
        .filter(|c| c.score.stage == Stage::Steady)
        .collect();
    assert_eq!(records.len(), steady.len());
    assert!(!records.is_empty(), "no steady candidate to archive");
    for (r, c) in records.iter().zip(steady) {
        assert_eq!(r.params, c.params);
        assert_eq!(Some(&r.metrics), c.outcome.metrics.as_ref());
        assert_eq!(r.cost.to_bits(), c.score.cost.to_bits());
        assert!(r.cost < 1000.0);
    }
    // Writing the records again gives the same file.
    let copy = dir.join("copy.jsonl");
    Archive::open(&copy).unwrap().append(&records).unwrap();
    assert_eq!(read(&dir, ARCHIVE_FILE), read(&dir, "copy.jsonl"));
    // best.json is a full model file with the best candidate's parameters.
    let best = Model::load(&dir.join("best.json")).unwrap();
    let winner = all
        .0
        .iter()
        .min_by(|a, b| a.score.cost.total_cmp(&b.score.cost))
        .unwrap();
    for (name, v) in &winner.params {
        assert_eq!(
            best.reflex.get(name).unwrap().to_bits(),
            v.to_bits(),
            "{name}"
        );
    }
    // Reports: one per generation, counts add up to λ.
    assert_eq!(all.1.len(), 2);
    assert!(all.1.iter().all(|g| g.stages.iter().sum::<usize>() == 4));
}

/// Every candidate "falls at once": a flat landscape, on which the flat-fitness rule stops the
/// CMA-ES after a few generations (docs/metrics.md §7.3). No walks, so the test is instant.
struct FlatEvaluator;

impl CandidateEvaluator for FlatEvaluator {
    fn evaluate(
        &mut self,
        batch: &CandidateBatch<'_>,
    ) -> Result<Vec<(Outcome, Score)>, OptimizeError> {
        let outcome = Outcome {
            sim_seconds: 0.0,
            fall: None,
            distance_m: 0.0,
            metrics: None,
            metrics_error: Some("flat".into()),
        };
        let score = Score {
            cost: 3000.0,
            stage: Stage::Fell,
            task_term: None,
        };
        Ok(vec![(outcome, score); batch.models.len()])
    }
}

#[test]
fn ipop_restarts_double_the_population_and_replay_on_resume() {
    let mut config = tiny(40);
    config.restarts = 2;
    let (straight, resumed) = (scratch("ipop_straight"), scratch("ipop_resumed"));
    let mut all = Collect::default();
    let s = run_with(&config, &straight, &mut all, &mut FlatEvaluator).unwrap();
    assert_eq!(s.restarts, 2, "{:?}", s.stopped);
    // Ended by a stopping rule once the restarts were spent, not by the generation budget.
    assert!(s.generations < 40 && !s.stopped.is_empty(), "{s:?}");
    // Generation sizes: λ = 4, then doubled at each restart (the flat rule fires after one
    // generation on this landscape).
    let mut done = 0;
    let sizes: Vec<usize> = all
        .1
        .iter()
        .map(|r| {
            let size = r.evaluations - done;
            done = r.evaluations;
            size
        })
        .collect();
    assert_eq!(sizes, vec![4, 8, 16]);
    assert_eq!(all.1.last().map(|r| (r.restarts, r.lambda)), Some((2, 16)));
    assert_eq!(s.evaluations, all.0.len());
    // Stop half-way (after the first restart) and resume: the replay restarts at the same
    // generation and the run ends identically.
    let first_restart = all.1.iter().position(|r| r.restarts == 1).unwrap();
    let mut part = config.clone();
    part.generations = first_restart + 2;
    assert!(part.generations < s.generations);
    run_with(&part, &resumed, &mut Collect::default(), &mut FlatEvaluator).unwrap();
    let resume = |c: &RunConfig| run_with(c, &resumed, &mut Collect::default(), &mut FlatEvaluator);
    let again = resume(&config).unwrap();
    assert_eq!(
        (again.generations, again.evaluations, again.restarts),
        (s.generations, s.evaluations, s.restarts)
    );
    assert_eq!(log_rows(&straight), log_rows(&resumed));
    // Another restart budget is another run: its checkpoint is refused.
    config.restarts = 3;
    let err = resume(&config).unwrap_err();
    assert!(err.to_string().contains("restarts"), "{err}");
}

/// A smooth bowl in the reflex parameters, so that the step size shrinks as CMA-ES converges.
struct BowlEvaluator;

impl CandidateEvaluator for BowlEvaluator {
    fn evaluate(
        &mut self,
        batch: &CandidateBatch<'_>,
    ) -> Result<Vec<(Outcome, Score)>, OptimizeError> {
        let mut flat = FlatEvaluator.evaluate(batch)?;
        for ((_, score), model) in flat.iter_mut().zip(batch.models) {
            let r = &model.reflex;
            score.cost =
                (r.k_p - 2.0).powi(2) + (r.g_glu - 0.5).powi(2) + (r.theta_ref - 0.1).powi(2);
        }
        Ok(flat)
    }
}

#[test]
fn tol_x_makes_a_converging_run_restart_and_stop_and_is_a_setting_of_the_checkpoint() {
    // pycma's tol_x (1e-11) never fires within the budget on this bowl ...
    let mut config = tiny(30);
    config.restarts = 1;
    let dir = scratch("tol_x_default");
    let s = run_with(&config, &dir, &mut Collect::default(), &mut BowlEvaluator).unwrap();
    assert_eq!((s.generations, s.restarts), (30, 0), "{:?}", s.stopped);
    // ... a tol_x of a fifth of sigma0 restarts the run once, then stops it.
    config.tol_x = Some(0.002);
    config.generations = 400;
    let dir = scratch("tol_x_loose");
    let s = run_with(&config, &dir, &mut Collect::default(), &mut BowlEvaluator).unwrap();
    assert_eq!(s.restarts, 1, "{:?}", s.stopped);
    assert!(s.generations < 400, "{s:?}");
    assert!(
        s.stopped.iter().any(|why| why.contains("TolX")),
        "{:?}",
        s.stopped
    );
    // Another tol_x is another run: the checkpoint refuses it, naming the setting.
    config.tol_x = Some(0.003);
    let err = run_with(&config, &dir, &mut Collect::default(), &mut BowlEvaluator).unwrap_err();
    assert!(err.to_string().contains("tol_x"), "{err}");
    // Out of range (at σ₀ or not finite): refused before anything runs.
    for (bad, dir, says) in [
        (config.sigma0, "tol_x_big", "sigma0"),
        (f64::NAN, "tol_x_bad", "tol_x"),
    ] {
        config.tol_x = Some(bad);
        let err = run_with(
            &config,
            &scratch(dir),
            &mut Collect::default(),
            &mut BowlEvaluator,
        )
        .unwrap_err();
        assert!(err.to_string().contains(says), "{err}");
    }
}

#[test]
fn archive_study_writes_one_row_per_archived_gait_and_resumes() {
    use env_core::analysis::StepDownOptions;
    use env_core::optimize::study::{study, StudyOptions, STUDY_HEADER};
    let dir = scratch("study_run");
    run(&tiny(1), &dir, &mut Collect::default()).unwrap();
    let archived = Archive::read(&dir.join(ARCHIVE_FILE)).unwrap();
    assert!(!archived.is_empty(), "the tiny run archived nothing");
    let csv = dir.join("study.csv");
    let options = StudyOptions {
        stepdown: StepDownOptions {
            max_height: 0.02,
            drop_after_s: 3.0,
            walk_on_s: 2.0,
            ..Default::default()
        },
        limit: Some(1),
    };
    let silent = env_core::progress::Silent;
    let first = study(std::slice::from_ref(&dir), &csv, &options, &silent).unwrap();
    assert_eq!((first.added, first.done), (1, 1));
    let all = StudyOptions {
        limit: None,
        ..options
    };
    let rest = in_pool(2, || study(std::slice::from_ref(&dir), &csv, &all, &silent)).unwrap();
    assert_eq!(rest.done, rest.gaits);
    assert_eq!(rest.added, rest.gaits - 1);
    let text = read(&dir, "study.csv");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], STUDY_HEADER);
    assert_eq!(lines.len(), 1 + rest.gaits);
    // Re-measured R² equals the archived one (walks are deterministic); both CFs in [0, 1].
    let first_row: Vec<&str> = lines[1].split(',').collect();
    assert_eq!(first_row[4].parse::<f64>().unwrap(), archived[0].metrics.r2);
    for k in [6, 7] {
        let cf: f64 = first_row[k].parse().unwrap();
        assert!((0.0..=1.0).contains(&cf), "{cf}");
    }
    // Nothing is left to do: a rerun adds nothing and leaves the file as it was.
    let again = study(std::slice::from_ref(&dir), &csv, &all, &silent).unwrap();
    assert_eq!(again.added, 0);
    assert_eq!(read(&dir, "study.csv"), text);
}

#[test]
fn archive_study_writes_nan_rows_for_gaits_whose_metrics_now_fail_and_goes_on() {
    use env_core::analysis::StepDownOptions;
    use env_core::optimize::study::{study, StudyOptions};
    let dir = scratch("study_unmeasured");
    run(&tiny(1), &dir, &mut Collect::default()).unwrap();
    // The same archive, analysed from 5.9 s of a 6 s walk: no stride left for the metrics (as
    // when today's code finds a stride without single support in an archived gait).
    let path = dir.join(CHECKPOINT_FILE);
    let mut checkpoint: Checkpoint = serde_json::from_str(&read(&dir, CHECKPOINT_FILE)).unwrap();
    checkpoint.config.objective.analysis.skip_seconds = 5.9;
    std::fs::write(&path, serde_json::to_string(&checkpoint).unwrap()).unwrap();
    let options = StudyOptions {
        stepdown: StepDownOptions {
            max_height: 0.01,
            drop_after_s: 2.0,
            walk_on_s: 1.0,
            ..Default::default()
        },
        limit: None,
    };
    let csv = dir.join("study.csv");
    let s = study(
        std::slice::from_ref(&dir),
        &csv,
        &options,
        &env_core::progress::Silent,
    )
    .unwrap();
    assert!(
        s.gaits > 0 && s.added == s.gaits && s.unmeasured == s.gaits,
        "{s:?}"
    );
    for line in read(&dir, "study.csv").lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells[4], "NaN", "{line}");
    }
    // Rows were written: a rerun does not try them again.
    let again = study(
        std::slice::from_ref(&dir),
        &csv,
        &options,
        &env_core::progress::Silent,
    )
    .unwrap();
    assert_eq!((again.added, again.unmeasured), (0, 0));
}
