//! `vpp-bridge serve`: serve VppWalker environments and reflex evaluation over Zenoh.
//! `vpp-bridge optimize`: `vpp optimize` with each generation walked by the `eval` of the
//! servers (same options, same output directory).
//! `vpp-bridge archive-study`: `vpp archive-study` with the archived gaits walked by the
//! servers (same options, same CSV).
//!
//! Typical usage (loopback only, multicast and gossip scouting off unless a config file says
//! otherwise):
//!
//! ```text
//! vpp-bridge serve --envs 16 --name s0 --listen tcp/127.0.0.1:7447
//! vpp-bridge serve --envs 16 --action-mode reflex --namespace lab --config zenoh.json5
//! vpp-bridge optimize --task max_r2 --out runs/ip --connect tcp/127.0.0.1:7447 \
//!     --connect tcp/127.0.0.1:7448 --expect 2
//! vpp-bridge archive-study runs/ip runs/non_ip --out study.csv --connect tcp/127.0.0.1:7447
//! vpp-bridge router --listen tcp/127.0.0.1:7447
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use std::time::Duration;

use clap::{Parser, Subcommand};
use env_core::env::{ActionMode, EnvSpec};
use env_core::optimize::run::{run_with, RunSummary};
use env_core::optimize::study::StudySummary;
use vpp_bridge::config::SessionOptions;
use vpp_bridge::farm::{RemoteEvaluator, Servers};
use vpp_bridge::server::{serve, ServerOptions};
use vpp_bridge::BridgeError;
use vpp_cli::figures::draw_run_plot;
use vpp_cli::optimize::{print_run, with_threads, OptimizeArgs};
use vpp_cli::progress::Reporter;
use vpp_cli::study::{archive_study, print_study, ArchiveStudyArgs};
use zenoh::{Session, Wait};

#[derive(Parser)]
#[command(
    name = "vpp-bridge",
    version,
    about = "VppWalker over Zenoh (protocol v2)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Serve a batched env (info/reset/step), reflex evaluation (eval) and rollouts.
    Serve(ServeArgs),
    /// `vpp optimize` with the candidates of each generation walked by the `eval` queryables
    /// of the servers of a namespace (same options and output directory; the run is
    /// bit-identical to a local one with the same seed).
    Optimize(Box<OptimizeRemoteArgs>),
    /// `vpp archive-study` with the archived gaits walked by the servers of a namespace
    /// (`MeasureRequest` on their `eval` queryables; the CSV is the same file as a local
    /// study's).
    ArchiveStudy(Box<ArchiveStudyRemoteArgs>),
    /// A Zenoh router and nothing else: servers and learners on other hosts meet through it
    /// (`--listen`, default tcp/127.0.0.1:7447; TLS and access control from --config). Runs
    /// until killed.
    Router(RouterArgs),
}

#[derive(Parser)]
struct RouterArgs {
    #[command(flatten)]
    net: NetArgs,
}

/// Opens a router session and keeps it until the process is killed: routing is all Zenoh's.
fn router(args: RouterArgs) -> Result<(), BridgeError> {
    let mut net = args.net;
    net.mode = Some(net.mode.unwrap_or_else(|| "router".into()));
    if net.mode.as_deref() != Some("router") {
        return Err(BridgeError::Config(format!(
            "vpp-bridge router takes --mode router only, not {:?}",
            net.mode
        )));
    }
    let session = net.open(false)?;
    eprintln!("vpp-bridge: routing as {}", session.zid());
    loop {
        std::thread::park();
    }
}

/// Zenoh session options shared by every command.
#[derive(clap::Args)]
struct NetArgs {
    /// Zenoh JSON5 config file (replaces the loopback defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Listen endpoint(s). Without --config, `serve` listens on tcp/127.0.0.1:7447 by default
    /// and `optimize` nowhere.
    #[arg(long)]
    listen: Vec<String>,
    /// Connect endpoint(s): a zenohd router, or (for `optimize`) each server.
    #[arg(long)]
    connect: Vec<String>,
    /// Zenoh mode: peer, client or router (a bridge that routes for others).
    #[arg(long)]
    mode: Option<String>,
}

impl NetArgs {
    fn open(&self, client: bool) -> Result<Session, BridgeError> {
        let config = SessionOptions {
            config_file: self.config.clone(),
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            mode: self.mode.clone(),
            client,
        }
        .build()?;
        zenoh::open(config)
            .wait()
            .map_err(|e| BridgeError::Zenoh(e.to_string()))
    }
}

#[derive(Parser)]
struct OptimizeRemoteArgs {
    #[command(flatten)]
    run: OptimizeArgs,
    #[command(flatten)]
    farm: FarmArgs,
}

#[derive(Parser)]
struct ArchiveStudyRemoteArgs {
    #[command(flatten)]
    study: ArchiveStudyArgs,
    #[command(flatten)]
    farm: FarmArgs,
}

/// Which servers walk the work of `optimize` and `archive-study`, and how to reach them.
#[derive(clap::Args)]
struct FarmArgs {
    /// Namespace of the servers: keys are vpp/<namespace>/<name>/eval.
    #[arg(long, default_value = "default")]
    namespace: String,
    /// Comma-separated server names (default: every server alive in the namespace, found by
    /// liveliness at each generation or batch).
    #[arg(long, value_delimiter = ',')]
    servers: Option<Vec<String>>,
    /// Servers to wait for before the first generation or batch (without --servers).
    #[arg(long, default_value_t = 1)]
    expect: usize,
    /// Client name on the servers (default: this Zenoh session's id). With access control:
    /// the user or certificate name the access-control list allows (keys
    /// vpp/<namespace>/<server>/client/<client>/...).
    #[arg(long)]
    client: Option<String>,
    /// Seconds a server may take for its share of a generation or batch before it counts as
    /// lost (its share then goes to the others).
    #[arg(long, default_value_t = 600.0)]
    timeout: f64,
    #[command(flatten)]
    net: NetArgs,
}

impl FarmArgs {
    /// The session and the evaluator over its servers (`verbose`: a line per lost share).
    fn evaluator(&self, verbose: bool) -> Result<(Session, RemoteEvaluator), BridgeError> {
        if !(self.timeout.is_finite() && self.timeout > 0.0) {
            return Err(BridgeError::Config(format!(
                "--timeout {} must be a positive number of seconds",
                self.timeout
            )));
        }
        let session = self.net.open(true)?;
        let servers = match &self.servers {
            Some(names) => Servers::Named(names.clone()),
            None => Servers::Discover {
                expect: self.expect.max(1),
            },
        };
        let mut evaluator = RemoteEvaluator::new(
            &session,
            &self.namespace,
            servers,
            Duration::from_secs_f64(self.timeout),
        );
        evaluator.verbose = verbose;
        evaluator.client = self.client.clone();
        Ok((session, evaluator))
    }
}

#[derive(Parser)]
struct ServeArgs {
    /// Walkers per client session.
    #[arg(long, default_value_t = 16)]
    envs: usize,
    /// Action mode: residual, reflex or stimulation.
    #[arg(long, default_value = "residual")]
    action_mode: String,
    /// Env spec JSON file (EnvSpec options); --action-mode overrides its action_mode.
    #[arg(long)]
    spec: Option<PathBuf>,
    /// Namespace: keys are vpp/<namespace>/<name>/...
    #[arg(long, default_value = "default")]
    namespace: String,
    /// Server name (default: s<pid>).
    #[arg(long)]
    name: Option<String>,
    #[command(flatten)]
    net: NetArgs,
    /// BatchEnv threads per session (1 = sequential).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Control steps per trajectory chunk (0 = no rollout publication).
    #[arg(long, default_value_t = 50)]
    chunk_steps: usize,
    /// Client sessions kept at most (past it, the least recently used session of the client
    /// holding the most is evicted).
    #[arg(long, default_value_t = 16)]
    max_sessions: usize,
    /// Sessions one client (key chunk client/<client>) may hold; one more is error `limit`.
    #[arg(long, default_value_t = 4)]
    max_sessions_per_client: usize,
    /// Simulated seconds of eval work (candidates x walk length) one client may have queued
    /// or running; more is error `limit` (0 = no limit). A request with nothing of its client
    /// in flight is always admitted.
    #[arg(long, default_value_t = 3600.0)]
    max_eval_seconds: f64,
    /// Threads answering step/reset queries.
    #[arg(long, default_value_t = 2)]
    step_workers: usize,
}

fn run(args: ServeArgs) -> Result<(), BridgeError> {
    let mut spec = match &args.spec {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| BridgeError::Config(format!("spec file {}: {e}", p.display())))?;
            EnvSpec::from_json(&text)?
        }
        None => EnvSpec::default(),
    };
    if args.spec.is_none() || args.action_mode != "residual" {
        spec.action_mode = serde_json::from_value::<ActionMode>(serde_json::Value::String(
            args.action_mode.clone(),
        ))
        .map_err(|_| {
            BridgeError::Config(format!(
                "--action-mode {:?} must be residual, reflex or stimulation",
                args.action_mode
            ))
        })?;
    }
    let spec = spec.validate()?;
    if !(args.max_eval_seconds.is_finite() && args.max_eval_seconds >= 0.0) {
        return Err(BridgeError::Config(format!(
            "--max-eval-seconds {} must be a number of seconds >= 0",
            args.max_eval_seconds
        )));
    }
    let session = args.net.open(false)?;
    let opts = ServerOptions {
        namespace: args.namespace,
        name: args
            .name
            .unwrap_or_else(|| format!("s{}", std::process::id())),
        num_envs: args.envs,
        spec,
        threads: Some(args.threads.max(1)),
        chunk_steps: args.chunk_steps,
        max_sessions: args.max_sessions,
        max_sessions_per_client: args.max_sessions_per_client,
        max_eval_seconds: args.max_eval_seconds,
        step_workers: args.step_workers,
    };
    serve(&session, opts)
}

fn optimize(args: OptimizeRemoteArgs) -> Result<RunSummary, BridgeError> {
    let config = args.run.config()?;
    let (session, mut evaluator) = args.farm.evaluator(!args.run.common.quiet)?;
    let task = config.objective.task.name();
    let progress = Reporter::new(task, args.run.common.quiet);
    progress.start_run(&format!("{task} generations"), config.generations as u64, 0);
    let out = &args.run.out;
    let summary = with_threads(args.run.common.threads, || {
        run_with(&config, out, &mut &progress, &mut evaluator)
    });
    progress.finish();
    let summary = summary?;
    let _ = session.close().wait();
    Ok(summary)
}

fn archive_study_remote(args: ArchiveStudyRemoteArgs) -> Result<StudySummary, BridgeError> {
    let (session, mut evaluator) = args.farm.evaluator(!args.study.quiet)?;
    let summary = archive_study(&args.study, &mut evaluator)?;
    let _ = session.close().wait();
    Ok(summary)
}

fn main() -> ExitCode {
    vpp_cli::end_quietly_on_closed_stdout();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Serve(args) => run(args),
        Command::Optimize(args) => {
            let (figures, out, quiet) = (
                args.run.figures.clone(),
                args.run.out.clone(),
                args.run.common.quiet,
            );
            optimize(*args).map(|s| {
                print_run(&s);
                draw_run_plot(&figures, &out, quiet);
            })
        }
        Command::ArchiveStudy(args) => archive_study_remote(*args).map(|s| print_study(&s)),
        Command::Router(args) => router(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("vpp-bridge: {e}");
            ExitCode::FAILURE
        }
    }
}
