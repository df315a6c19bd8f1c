//! `vpp`: the VppWalker command line.
//!
//! `vpp simulate` runs the Geyer & Herr walker and prints a gait summary; `vpp params` prints
//! parameter files.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use env_core::body::Leg;
use env_core::sim::{Scheme, StepDownAt, Terrain};
use env_core::{GaitSummary, Model, ModelError, SimOptions, Walker};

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
    /// Print a parameter file.
    Params {
        /// The spec's default column (the authors' Simulink values).
        #[arg(long, conflicts_with = "paper")]
        default: bool,
        /// Default model with the reflex values SCONE attributes to the 2010 paper.
        #[arg(long)]
        paper: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum SchemeArg {
    /// Semi-implicit Euler (production default).
    SemiImplicitEuler,
    /// Classical RK4 (the reference oracle).
    Rk4,
    /// Multirate: macro step `--step`, `--substeps` contact substeps.
    Multirate,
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
    /// Integration scheme.
    #[arg(long, value_enum)]
    scheme: Option<SchemeArg>,
    /// Integration step (s); the scheme's default if absent.
    #[arg(long)]
    step: Option<f64>,
    /// Contact substeps per step of the multirate scheme.
    #[arg(long, default_value_t = 25)]
    substeps: u32,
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
    let model = match &args.params {
        Some(path) => Model::load(path)?,
        None => Model::default(),
    };
    let mut options = match args.scheme {
        Some(SchemeArg::Rk4) => SimOptions::reference(),
        Some(SchemeArg::Multirate) => SimOptions {
            scheme: Scheme::Multirate {
                substeps: args.substeps,
            },
            step: 0.5e-3,
            ..SimOptions::default()
        },
        _ => SimOptions::default(),
    };
    if let Some(step) = args.step {
        options.step = step;
    }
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
            match simulate(args) {
                Ok(s) if json => {
                    println!("{}", serde_json::to_string(&s).expect("summary serialises"));
                    ExitCode::SUCCESS
                }
                Ok(s) => {
                    print_table(&s);
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("vpp: {e}");
                    ExitCode::from(2)
                }
            }
        }
    }
}
