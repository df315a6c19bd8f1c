//! `vpp`: the VppWalker command line.
//!
//! `vpp simulate` runs the Geyer & Herr walker and prints a gait summary; `vpp evaluate` adds
//! the gait metrics of docs/metrics.md §2–§4; `vpp stepdown` runs the step-down protocol of
//! docs/metrics.md §6; `vpp optimize` and `vpp reproduce` run the CMA-ES and the study
//! (docs/metrics.md §5-§7); `vpp bench` measures the integration schemes against the reference
//! (docs/model.md §8.5); `vpp params` prints parameter files. The engine returns data; this
//! file parses the flags and prints.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use env_core::analysis::{
    simulate_with_metrics, stepdown_with, AnalysisOptions, GaitMetrics, StepDownOptions,
    StepDownReport, StrideMetrics, DEFAULT_SKIP_SECONDS,
};
use env_core::body::Leg;
use env_core::optimize::reproduce::{reproduce, Budget, ReproduceOptions, Summary};
use env_core::optimize::run::{run, RunSummary};
use env_core::optimize::study::{measure, paper_table, splice_table_into, LocalMeasurer};
use env_core::optimize::OptimizeError;
use env_core::sim::{StepDownAt, Terrain};
use env_core::{GaitSummary, Model, ModelError, Walker};
use vpp_cli::bench::{bench, BenchOptions};
use vpp_cli::figures::{draw_figures, draw_run_plot, FigureArgs};
use vpp_cli::integrator::IntegratorArgs;
use vpp_cli::optimize::{print_run, with_threads, OptimizeArgs, RunArgs};
use vpp_cli::progress::Reporter;
use vpp_cli::study::{archive_study, print_study, ArchiveStudyArgs};

#[derive(Parser)]
#[command(
    name = "vpp",
    version,
    about = "Geyer & Herr (2010) neuromuscular reflex walker"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a walk and print its gait summary.
    Simulate(SimulateArgs),
    /// Simulate a walk and print its summary with the gait metrics (IP/R², collision fraction,
    /// margin of stability; docs/metrics.md §2–§4).
    Evaluate(EvaluateArgs),
    /// Run the step-down protocol (docs/metrics.md §6): drops in steps of `--increment`
    /// (1 cm) until `--max-height`.
    Stepdown(StepdownArgs),
    /// Optimise reflex parameters with CMA-ES and the staged objective (docs/metrics.md §5, §7);
    /// resumes from DIR/checkpoint.json when present.
    Optimize(OptimizeArgs),
    /// The whole study: default gait, both optimisation runs, step-down and collision fraction
    /// of the archived gaits, DIR/summary.json (paper table and Fig. 4 data).
    Reproduce(ReproduceArgs),
    /// Every integration scheme on the default gait in one run: real-time factor on one
    /// thread and the errors against the RK4 reference (speed, step length, stride time, R²,
    /// collision fraction; docs/model.md §8.5), then a 16-env batch on 1 and 2 threads.
    Bench(BenchArgs),
    /// Fig. 4 from the whole archive: every archived steady gait of the run directories →
    /// step-down to the first failure (1 cm steps) and CF under both weightings → one CSV row
    /// each; resumable (docs/metrics.md §6).
    ArchiveStudy(ArchiveStudyArgs),
    /// The paper's table side by side: each gait's R², speed, step length, CF (both
    /// weightings), step-down to the first failure and CoT, ours beside the paper's; printed
    /// and spliced into each --readme between <!-- paper-table --> and <!-- /paper-table -->.
    PaperTable(PaperTableArgs),
    /// Print a parameter file.
    Params {
        /// The default parameter set (the authors' Simulink values, docs/model.md).
        #[arg(long, conflicts_with = "paper")]
        default: bool,
        /// Default model with the reflex values SCONE attributes to the 2010 paper.
        #[arg(long)]
        paper: bool,
    },
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// Parameter file (JSON, as printed by `vpp params --default`); default parameters if absent.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Simulated time (s).
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// `flat`, or `stepdown:H[@T]`: the ground drops by H m just ahead of the left foot at its
    /// first touchdown after T s (default 10 s).
    #[arg(long, default_value = "flat", value_parser = parse_terrain)]
    terrain: Terrain,
    /// Write the trajectory to FILE.csv or FILE.json.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    integrator: IntegratorArgs,
}

#[derive(clap::Args)]
struct EvaluateArgs {
    /// Parameter file (JSON, as printed by `vpp params --default`); default parameters if absent.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Simulated time (s).
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Start of the analysis window (s); the first seconds are aperiodic (docs/model.md §8.5).
    #[arg(long, default_value_t = DEFAULT_SKIP_SECONDS)]
    skip: f64,
    /// Print the summary and metrics as one JSON object.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    integrator: IntegratorArgs,
}

#[derive(clap::Args)]
struct StepdownArgs {
    /// Parameter file (JSON); default parameters if absent.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Largest drop tried (m).
    #[arg(long, default_value_t = StepDownOptions::default().max_height)]
    max_height: f64,
    /// Height increment (m).
    #[arg(long, default_value_t = StepDownOptions::default().increment)]
    increment: f64,
    /// The edge is placed at the first left touchdown after this time (s).
    #[arg(long, default_value_t = StepDownOptions::default().drop_after_s)]
    drop_after: f64,
    /// Walking time after the edge that counts as recovered (s).
    #[arg(long, default_value_t = StepDownOptions::default().walk_on_s)]
    walk_on: f64,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
    /// No progress bar or lines on stderr.
    #[arg(long)]
    quiet: bool,
    #[command(flatten)]
    integrator: IntegratorArgs,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Simulated time of every walk (s).
    #[arg(long, default_value_t = BenchOptions::default().seconds)]
    seconds: f64,
    /// Unrecorded walks per scheme for its real-time factor, and batch runs per thread count
    /// (the best counts).
    #[arg(long, default_value_t = BenchOptions::default().repeats)]
    repeats: usize,
    /// Control steps of the batch measurement per thread count.
    #[arg(long, default_value_t = BenchOptions::default().batch_steps)]
    batch_steps: usize,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct ReproduceArgs {
    /// Output directory: non_ip/, ip/ (run directories) and summary.json.
    #[arg(long)]
    out: PathBuf,
    /// `small` (3 generations, 4 gaits), `medium` (40, 20), `full` (300, all) or a number of
    /// generations per run.
    #[arg(long, default_value = "small")]
    budget: String,
    /// Largest step-down tried per gait (m), in steps of 1 cm.
    #[arg(long, default_value_t = StepDownOptions::default().max_height)]
    max_stepdown: f64,
    #[command(flatten)]
    figures: FigureArgs,
    #[command(flatten)]
    common: RunArgs,
}

#[derive(clap::Args)]
struct PaperTableArgs {
    /// NAME=FILE, one per row in order (NAME default, ip, non_ip or cf gets the paper's values
    /// beside it); FILE `gh2010` is the default model.
    #[arg(long = "gait", required = true, value_parser = parse_gait)]
    gaits: Vec<(String, String)>,
    /// Files to splice the table into (between the marker lines).
    #[arg(long)]
    readme: Vec<PathBuf>,
    /// Largest step-down tried (m), 1 cm steps to the first failure.
    #[arg(long, default_value_t = StepDownOptions::default().max_height)]
    max_stepdown: f64,
    /// Worker threads (default: all cores). The table does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// The engine every gait walks under (the non-IP R² moves by tens with the integrator, so
    /// the study's table is made under the RK4 reference: `--scheme rk4`).
    #[command(flatten)]
    integrator: IntegratorArgs,
}

fn parse_gait(s: &str) -> Result<(String, String), String> {
    s.split_once('=')
        .map(|(n, f)| (n.to_string(), f.to_string()))
        .ok_or_else(|| format!("{s:?} must be NAME=FILE"))
}

fn paper_table_command(args: &PaperTableArgs) -> Result<String, OptimizeError> {
    use rayon::prelude::*;
    let stepdown = StepDownOptions {
        max_height: args.max_stepdown,
        ..Default::default()
    };
    let objective = env_core::optimize::objective::ObjectiveOptions::default();
    let sim = args.integrator.options();
    let rows = with_threads(args.threads, || {
        args.gaits
            .par_iter()
            .map(|(name, file)| {
                let model = match file.as_str() {
                    "gh2010" => Model::default(),
                    f => Model::load(std::path::Path::new(f))?,
                };
                let m = measure(&model, &sim, &objective, &stepdown)?;
                Ok((name.clone(), m))
            })
            .collect::<Result<Vec<_>, OptimizeError>>()
    })?;
    let table = paper_table(&rows);
    for path in &args.readme {
        splice_table_into(path, &table)?;
    }
    Ok(table)
}

/// `vpp evaluate --json`: the `simulate` summary, the headline metrics, and all metrics.
#[derive(serde::Serialize)]
struct Evaluation {
    #[serde(flatten)]
    summary: GaitSummary,
    r2: Option<f64>,
    ip_x_m: Option<f64>,
    ip_z_m: Option<f64>,
    r2_lsq: Option<f64>,
    collision_fraction: Option<f64>,
    mos_range_m: Option<f64>,
    steady: Option<bool>,
    heel_strikes: Option<usize>,
    metrics_error: Option<String>,
    metrics: Option<GaitMetrics>,
}

fn load_model(params: &Option<PathBuf>) -> Result<Model, ModelError> {
    match params {
        Some(path) => Model::load(path),
        None => Ok(Model::default()),
    }
}

fn evaluate(args: &EvaluateArgs) -> Result<Evaluation, ModelError> {
    let analysis = AnalysisOptions {
        skip_seconds: args.skip,
        ..Default::default()
    };
    let mut ignore = |_: &StrideMetrics| {};
    let e = simulate_with_metrics(
        load_model(&args.params)?,
        args.integrator.options(),
        &analysis,
        args.seconds,
        &mut ignore,
    )?;
    let m = e.metrics.as_ref();
    Ok(Evaluation {
        summary: e.summary.clone(),
        r2: m.map(|m| m.r2),
        ip_x_m: m.map(|m| m.ip_x_m),
        ip_z_m: m.map(|m| m.ip_z_m),
        r2_lsq: m.map(|m| m.r2_lsq),
        collision_fraction: m.map(|m| m.collision_fraction),
        mos_range_m: m.map(|m| m.mos_range_m),
        steady: m.map(|m| m.steady),
        heel_strikes: m.map(|m| m.heel_strikes),
        metrics_error: e.metrics_error,
        metrics: e.metrics,
    })
}

fn print_evaluation(e: &Evaluation) {
    print_table(&e.summary);
    let Some(m) = &e.metrics else {
        println!(
            "metrics         n/a: {}",
            e.metrics_error.as_deref().unwrap_or("")
        );
        return;
    };
    println!(
        "analysed        {:.1} s to {:.1} s ({} heel strikes, {} strides)",
        m.window_start_s,
        m.window_end_s,
        m.heel_strikes,
        m.strides.len()
    );
    let f = |v: f64, digits: usize| format!("{v:.digits$}");
    let rows = [
        ("R² (estimator A, pooled)", f(m.r2, 3), "0.83"),
        ("R² (least squares, pooled)", f(m.r2_lsq, 3), ""),
        ("R² (A, mean per phase)", f(m.r2_phase_mean, 3), ""),
        ("IP x rel. CoM (m)", f(m.ip_x_m, 3), ""),
        ("IP z rel. CoM (m)", f(m.ip_z_m, 3), ""),
        ("collision fraction", f(m.collision_fraction, 3), ""),
        ("MoS range (m)", f(m.mos_range_m, 5), "< 0.0075"),
        ("steady", m.steady.to_string(), ""),
        ("speed (m/s)", f(m.speed_mps, 3), "1.36"),
        ("step length (m)", f(m.step_length_m, 3), "0.77"),
        ("stride time (s)", f(m.stride_time_s, 3), ""),
        ("cadence (steps/min)", f(m.cadence_spm, 1), ""),
        ("mechanical CoT", f(m.cot_mech, 4), ""),
    ];
    println!(
        "{:<30} {:>12} {:>12}",
        "GRF-based metric", "VppWalker", "paper/rule"
    );
    for (name, ours, paper) in rows {
        println!("{name:<30} {ours:>12} {paper:>12}");
    }
}

fn run_stepdown(args: &StepdownArgs) -> Result<StepDownReport, ModelError> {
    let options = StepDownOptions {
        max_height: args.max_height,
        increment: args.increment,
        drop_after_s: args.drop_after,
        walk_on_s: args.walk_on,
        ..Default::default()
    };
    let progress = Reporter::new("stepdown", args.quiet);
    let report = stepdown_with(
        &load_model(&args.params)?,
        &args.integrator.options(),
        &options,
        &progress,
    );
    progress.finish();
    report
}

fn optimize(args: &OptimizeArgs) -> Result<RunSummary, OptimizeError> {
    let config = args.config()?;
    let task = config.objective.task.name();
    let progress = Reporter::new(task, args.common.quiet);
    progress.start_run(&format!("{task} generations"), config.generations as u64, 0);
    let summary = with_threads(args.common.threads, || {
        run(&config, &args.out, &mut &progress)
    });
    progress.finish();
    summary
}

fn reproduce_study(args: &ReproduceArgs) -> Result<Summary, OptimizeError> {
    let options = ReproduceOptions {
        budget: args.budget.parse::<Budget>()?,
        seed: args.common.seed,
        sim_seconds: args.common.seconds,
        stepdown: StepDownOptions {
            max_height: args.max_stepdown,
            ..Default::default()
        },
        ..Default::default()
    };
    let progress = Reporter::new("reproduce", args.common.quiet);
    let summary = with_threads(args.common.threads, || {
        reproduce(&args.out, &options, &mut &progress, &progress)
    });
    progress.finish();
    summary
}

fn print_summary(s: &Summary) {
    println!(
        "{:<8} {:>10} {:>12} {:>10} {:>8} {:>12}",
        "gait", "R²", "speed (m/s)", "step (m)", "CF", "step-down (m)"
    );
    for row in &s.table {
        match &row.metrics {
            Some(m) => println!(
                "{:<8} {:>10.3} {:>12.3} {:>10.3} {:>8.3} {:>12.2}",
                row.gait,
                m.r2,
                m.speed_mps,
                m.step_length_m,
                m.collision_fraction,
                row.max_stepdown_m
            ),
            None => println!("{:<8} no steady gait", row.gait),
        }
    }
    if let Some([lo, hi]) = s.archive_r2_range {
        println!("archive R² range {lo:.3} to {hi:.3} (paper: -835.08 to 0.93)");
    }
    println!(
        "archived {} + {} gaits, {} in Fig. 4; wall time {:.0} s",
        s.archived[0],
        s.archived[1],
        s.fig4.len(),
        s.wall_seconds
    );
}

fn print_stepdown(r: &StepDownReport) {
    println!(
        "{:>10} {:>10} {:>10}  fall",
        "drop (m)", "recovered", "edge (s)"
    );
    for t in &r.trials {
        let edge = t.edge_time_s.map_or("-".to_string(), |e| format!("{e:.2}"));
        let fall = t
            .fall_reason
            .as_ref()
            .map_or(String::new(), |f| format!("{f} at {:.2} s", t.sim_seconds));
        println!(
            "{:>10.3} {:>10} {edge:>10}  {fall}",
            t.height_m, t.recovered
        );
    }
    println!(
        "largest recovered step-down: {:.3} m   (paper: 0.03 m)",
        r.max_recovered_m
    );
    if !r.recovered_above_failure_m.is_empty() {
        println!(
            "recovered above the first failure: {:?} m",
            r.recovered_above_failure_m
        );
    }
    println!("wall time {:.1} s", r.wall_seconds);
}

/// Prints `value` as JSON or with `table`, or the error; the exit code.
fn report<T: serde::Serialize, E: std::fmt::Display>(
    result: Result<T, E>,
    json: bool,
    table: fn(&T),
) -> ExitCode {
    match result {
        Ok(v) if json => {
            println!("{}", serde_json::to_string(&v).expect("report serialises"));
            ExitCode::SUCCESS
        }
        Ok(v) => {
            table(&v);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("vpp: {e}");
            ExitCode::from(2)
        }
    }
}

fn parse_terrain(s: &str) -> Result<Terrain, String> {
    if s == "flat" {
        return Ok(Terrain::Flat);
    }
    let rest = s
        .strip_prefix("stepdown:")
        .ok_or_else(|| format!("terrain {s:?} is neither `flat` nor `stepdown:H[@T]`"))?;
    let (h, t) = rest.split_once('@').unwrap_or((rest, "10"));
    let num = |v: &str, what: &str| {
        v.parse::<f64>()
            .map_err(|_| format!("step-down {what} {v:?} is not a number"))
    };
    Ok(Terrain::StepDown {
        height: num(h, "height")?,
        at: StepDownAt::TouchdownAfter {
            time: num(t, "time")?,
            leg: Leg::Left,
            margin: 0.05,
        },
    })
}

fn simulate(args: SimulateArgs) -> Result<GaitSummary, ModelError> {
    let model = load_model(&args.params)?;
    let mut options = args.integrator.options();
    options.terrain = args.terrain;
    if args.out.is_none() {
        options.record_interval = None;
    }
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        return Err(ModelError::Options(format!(
            "--seconds {} must be positive",
            args.seconds
        )));
    }
    let mut walker = Walker::new(model, options)?;
    let summary = walker.run(args.seconds);
    if let Some(out) = &args.out {
        walker.trajectory().save(out)?;
    }
    Ok(summary)
}

fn print_table(s: &GaitSummary) {
    let opt =
        |v: Option<f64>, unit: &str| v.map_or("n/a".to_string(), |v| format!("{v:.4} {unit}"));
    println!("fell            {}", s.fell);
    if let Some(r) = &s.fall_reason {
        println!("fall reason     {r}");
    }
    println!("simulated       {:.3} s", s.sim_seconds);
    println!("distance        {:.3} m", s.distance_m);
    println!(
        "window          {:.1} s to end ({} touchdowns)",
        s.window_start_s, s.touchdowns
    );
    println!(
        "speed           {}   (paper: 1.36 m/s)",
        opt(s.speed_mps, "m/s")
    );
    println!(
        "step length     {}   (paper: 0.77 m)",
        opt(s.step_length_m, "m")
    );
    println!("stride time     {}", opt(s.stride_time_s, "s"));
    println!(
        "wall time       {:.3} s ({:.1}x real time)",
        s.wall_seconds, s.realtime_factor
    );
}

fn main() -> ExitCode {
    vpp_cli::end_quietly_on_closed_stdout();
    let cli = Cli::parse();
    match cli.command {
        Command::Params { paper, .. } => {
            let model = if paper {
                Model::gh2010_paper_reflexes()
            } else {
                Model::default()
            };
            println!("{}", model.to_json());
            ExitCode::SUCCESS
        }
        Command::Simulate(args) => {
            let json = args.json;
            report(simulate(args), json, print_table)
        }
        Command::Bench(args) => {
            let options = BenchOptions {
                seconds: args.seconds,
                repeats: args.repeats,
                batch_steps: args.batch_steps,
            };
            report(bench(&options), args.json, vpp_cli::bench::print)
        }
        Command::Evaluate(args) => report(evaluate(&args), args.json, print_evaluation),
        Command::Stepdown(args) => report(run_stepdown(&args), args.json, print_stepdown),
        Command::Optimize(args) => {
            let code = report(optimize(&args), false, print_run);
            if code == ExitCode::SUCCESS {
                draw_run_plot(&args.figures, &args.out, args.common.quiet);
            }
            code
        }
        Command::ArchiveStudy(args) => {
            report(archive_study(&args, &mut LocalMeasurer), false, print_study)
        }
        Command::PaperTable(args) => report(paper_table_command(&args), false, |t: &String| {
            print!("{t}")
        }),
        Command::Reproduce(args) => {
            let code = report(reproduce_study(&args), false, print_summary);
            if code != ExitCode::SUCCESS || args.figures.no_figures {
                return code;
            }
            draw_figures(
                args.figures.python.as_deref(),
                &args.out,
                args.common.seconds,
                args.common.quiet,
            )
        }
    }
}
