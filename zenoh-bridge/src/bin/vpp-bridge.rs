//! `vpp-bridge serve`: serve VppWalker environments and reflex evaluation over Zenoh.
//!
//! Typical usage (loopback only, multicast and gossip scouting off unless a config file says
//! otherwise):
//!
//! ```text
//! vpp-bridge serve --envs 16 --name s0 --listen tcp/127.0.0.1:7447
//! vpp-bridge serve --envs 16 --action-mode reflex --namespace lab --config zenoh.json5
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use env_core::env::{ActionMode, EnvSpec};
use vpp_bridge::config::SessionOptions;
use vpp_bridge::server::{serve, ServerOptions};
use vpp_bridge::BridgeError;
use zenoh::Wait;

#[derive(Parser)]
#[command(
    name = "vpp-bridge",
    version,
    about = "VppWalker over Zenoh (protocol v1)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Serve a batched env (info/reset/step), reflex evaluation (eval) and rollouts.
    Serve(ServeArgs),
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
    /// Zenoh JSON5 config file (replaces the loopback defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Listen endpoint(s); default tcp/127.0.0.1:7447 when no --config is given.
    #[arg(long)]
    listen: Vec<String>,
    /// Connect endpoint(s), e.g. a zenohd router.
    #[arg(long)]
    connect: Vec<String>,
    /// Zenoh mode: peer, client or router (a bridge that routes for others).
    #[arg(long)]
    mode: Option<String>,
    /// BatchEnv threads per session (1 = sequential).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Control steps per trajectory chunk (0 = no rollout publication).
    #[arg(long, default_value_t = 50)]
    chunk_steps: usize,
    /// Client sessions kept at most (least recently used evicted).
    #[arg(long, default_value_t = 16)]
    max_sessions: usize,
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
    let config = SessionOptions {
        config_file: args.config.clone(),
        listen: args.listen.clone(),
        connect: args.connect.clone(),
        mode: args.mode.clone(),
    }
    .build()?;
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| BridgeError::Zenoh(e.to_string()))?;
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
        step_workers: args.step_workers,
    };
    serve(&session, opts)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Serve(args) => run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("vpp-bridge: {e}");
            ExitCode::FAILURE
        }
    }
}
