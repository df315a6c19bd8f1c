//! Distributed CMA-ES speed-up: the same generations walked locally, by one server and by two,
//! side by side in one process, as wall seconds per generation.
//!
//! Each server is a `vpp-bridge serve` child process (its own rayon pool, its own Zenoh
//! session on a loopback port), as in a real deployment. On one machine the servers share its
//! cores with each other and with nothing else (the local run goes first, alone), so the
//! speed-up only shows when each server has cores of its own; on 2 cores expect about 1x. The
//! three runs must agree bit for bit; the example checks the best cost.
//!
//! Typical usage (after `cargo build --release -p zenoh-bridge`):
//!
//! ```text
//! cargo run --release -p zenoh-bridge --example farm_speedup -- --lambda 8 --seconds 10 --generations 2
//! ```

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use clap::Parser;
use env_core::optimize::config::RunConfig;
use env_core::optimize::objective::Task;
use env_core::optimize::run::{run_with, CandidateEvaluator, GenerationReport, LocalEvaluator};
use vpp_bridge::client::{discover, open_client};
use vpp_bridge::farm::{RemoteEvaluator, Servers};

#[derive(Parser)]
struct Args {
    /// Population size.
    #[arg(long, default_value_t = 8)]
    lambda: usize,
    /// Simulated seconds per walk.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Generations per run.
    #[arg(long, default_value_t = 2)]
    generations: usize,
    /// First loopback port (servers use this and the next one).
    #[arg(long, default_value_t = 17591)]
    port: u16,
    /// The `vpp-bridge` binary (default: next to this example's directory).
    #[arg(long)]
    bridge: Option<PathBuf>,
}

struct Serve(Child);

impl Drop for Serve {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn main() {
    let args = Args::parse();
    let bridge = args.bridge.clone().unwrap_or_else(|| {
        let exe = std::env::current_exe().unwrap();
        exe.parent().unwrap().parent().unwrap().join("vpp-bridge")
    });
    let mut config = RunConfig::new(Task::PAPER_MAX_R2);
    config.lambda = Some(args.lambda);
    config.generations = args.generations;
    config.objective.sim_seconds = args.seconds;
    let ports = [args.port, args.port + 1];
    let _servers: Vec<Serve> = ports
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let child = Command::new(&bridge)
                .args(["serve", "--namespace", "speed", "--name", &format!("s{i}")])
                .args([
                    "--listen",
                    &format!("tcp/127.0.0.1:{p}"),
                    "--chunk-steps",
                    "0",
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap_or_else(|e| panic!("{}: {e} (build it first)", bridge.display()));
            Serve(child)
        })
        .collect();
    let session =
        open_client(ports.iter().map(|p| format!("tcp/127.0.0.1:{p}")).collect()).unwrap();
    discover(&session, "speed", 2, Duration::from_secs(10)).unwrap();

    let tmp = std::env::temp_dir().join(format!("vpp-speed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let named = |names: &[&str]| {
        RemoteEvaluator::new(
            &session,
            "speed",
            Servers::Named(names.iter().map(|s| s.to_string()).collect()),
            Duration::from_secs(600),
        )
    };
    let mut evaluators: Vec<(&str, Box<dyn CandidateEvaluator>)> = vec![
        ("local (rayon, all cores)", Box::new(LocalEvaluator)),
        ("1 server", Box::new(named(&["s0"]))),
        ("2 servers", Box::new(named(&["s0", "s1"]))),
    ];
    println!(
        "lambda {}, {} s walks, {} generations, {} cores, load {}",
        args.lambda,
        args.seconds,
        args.generations,
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    let mut reference = None;
    let mut local_per_gen = 0.0;
    for (i, (name, evaluator)) in evaluators.iter_mut().enumerate() {
        let mut quiet = |_: &GenerationReport| {};
        let t = Instant::now();
        let summary = run_with(
            &config,
            &tmp.join(i.to_string()),
            &mut quiet,
            evaluator.as_mut(),
        )
        .unwrap();
        let per_gen = t.elapsed().as_secs_f64() / args.generations as f64;
        let best = summary.best_cost.to_bits();
        assert_eq!(
            *reference.get_or_insert(best),
            best,
            "{name}: another result"
        );
        if i == 0 {
            local_per_gen = per_gen;
        }
        println!(
            "{name:<26} {per_gen:>8.2} s/generation   speed-up vs local {:>5.2}x",
            local_per_gen / per_gen
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
