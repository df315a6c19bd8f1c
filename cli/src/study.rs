//! `vpp archive-study` and `vpp-bridge archive-study`: the flags and the run of the
//! whole-archive study (env-core `optimize::study`, docs/metrics.md §6), shared by the local
//! command and the one that walks the gaits on `vpp-bridge serve` processes.

use std::path::PathBuf;

use env_core::analysis::StepDownOptions;
use env_core::optimize::study::{study_with, GaitMeasurer, StudyOptions, StudySummary};
use env_core::optimize::OptimizeError;

use crate::optimize::with_threads;
use crate::progress::Reporter;

/// The flags of both archive-study commands.
#[derive(clap::Args)]
pub struct ArchiveStudyArgs {
    /// Run directories (each with checkpoint.json and archive.jsonl, as `vpp optimize` writes).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// The CSV to write or extend (gaits already in it are skipped).
    #[arg(long)]
    pub out: PathBuf,
    /// Largest step-down tried per gait (m), in steps of 1 cm; the paper's protocol stops at
    /// the first failure.
    #[arg(long, default_value_t = StepDownOptions::default().max_height)]
    pub max_stepdown: f64,
    /// Study at most this many new gaits now (the rest on a rerun).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Worker threads of gaits walked here (default: all cores). The CSV does not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress on stderr.
    #[arg(long)]
    pub quiet: bool,
}

impl ArchiveStudyArgs {
    /// The study's options.
    pub fn options(&self) -> StudyOptions {
        StudyOptions {
            stepdown: StepDownOptions {
                max_height: self.max_stepdown,
                ..Default::default()
            },
            limit: self.limit,
        }
    }
}

/// Runs the study of `args` with the gaits walked by `measurer`, progress on stderr.
///
/// # Errors
/// As env-core's `study_with`, and a `--threads` of 0.
pub fn archive_study(
    args: &ArchiveStudyArgs,
    measurer: &mut (impl GaitMeasurer + Send),
) -> Result<StudySummary, OptimizeError> {
    let options = args.options();
    let progress = Reporter::new("archive-study", args.quiet);
    let summary = with_threads(args.threads, || {
        study_with(&args.dirs, &args.out, &options, &progress, measurer)
    });
    progress.finish();
    summary
}

/// Prints what a study did.
pub fn print_study(s: &StudySummary) {
    println!("gaits           {}", s.gaits);
    println!("in the CSV      {} ({} added now)", s.done, s.added);
    println!(
        "unmeasured      {} of those added (metrics failed on the re-walk: NaN row)",
        s.unmeasured
    );
    println!("wall time       {:.1} s", s.wall_seconds);
}
