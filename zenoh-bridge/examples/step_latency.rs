//! Round-trip latency of a remote batched step, side by side with the local step it wraps.
//!
//! A server (its own Zenoh session, real TCP on loopback) runs in this process; a client session
//! connects to it. Each iteration times, in turn: the local `BatchEnv::step` of 16 walkers,
//! the same step through [`RemoteBatchEnv`] (same seed, same actions, so the server does the
//! same physics), and a bare Zenoh `get` with payloads of the step's sizes. The per-iteration
//! difference remote − local is the overhead of going over the wire (codec, copies, Zenoh,
//! TCP, thread hand-offs). A pub/sub ping-pong of the same sizes follows, for reference.
//!
//! Typical usage (release, nothing else running):
//!
//! ```text
//! cargo run --release -p zenoh-bridge --example step_latency -- --steps 1000
//! ```

use std::time::{Duration, Instant};

use clap::Parser;
use env_core::env::{AutoresetMode, BatchEnv, EnvSpec};
use vpp_bridge::client::{discover, open_client, RemoteBatchEnv, Server};
use vpp_bridge::codec::{Data, Kind, Message};
use vpp_bridge::config::SessionOptions;
use vpp_bridge::server::{serve, ServerOptions};
use zenoh::qos::CongestionControl;
use zenoh::query::ConsolidationMode;
use zenoh::Wait;

#[derive(Parser)]
struct Args {
    /// Timed iterations (each one local step, one remote step, one bare get).
    #[arg(long, default_value_t = 1000)]
    steps: usize,
    /// Untimed iterations first.
    #[arg(long, default_value_t = 50)]
    warmup: usize,
    /// Walkers per batch.
    #[arg(long, default_value_t = 16)]
    envs: usize,
    /// Loopback port of the server.
    #[arg(long, default_value_t = 17581)]
    port: u16,
}

fn percentiles(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.99))
}

fn us(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

/// The 1-minute load average: on a shared machine, what the timings are worth.
fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

fn main() {
    let args = Args::parse();
    let load_before = loadavg();
    let endpoint = format!("tcp/127.0.0.1:{}", args.port);
    let server_session = zenoh::open(
        SessionOptions {
            listen: vec![endpoint.clone()],
            ..Default::default()
        }
        .build()
        .unwrap(),
    )
    .wait()
    .unwrap();
    let spec = EnvSpec::default().validate().unwrap();
    let opts = ServerOptions {
        namespace: "bench".into(),
        name: "s0".into(),
        num_envs: args.envs,
        spec: spec.clone(),
        threads: Some(1),
        chunk_steps: 0,
        max_sessions: 4,
        step_workers: 1,
    };
    let s = server_session.clone();
    std::thread::spawn(move || serve(&s, opts));

    let client = open_client(vec![endpoint]).unwrap();
    discover(&client, "bench", 1, Duration::from_secs(10)).unwrap();
    let server = Server::new(&client, "bench", "s0", Duration::from_secs(10)).unwrap();
    let mut remote = RemoteBatchEnv::connect(server).unwrap();
    let mut local = BatchEnv::new(spec, args.envs, AutoresetMode::NextStep, Some(1)).unwrap();
    remote.reset(AutoresetMode::NextStep, Some(1)).unwrap();
    local.reset(Some(1)).unwrap();
    let (n, a) = (args.envs, local.act_dim());

    // Bare round trip with the step's sizes: an echo queryable answering a reply-sized payload.
    let request = Message::new(Kind::StepRequest, 1)
        .with("session", vec![], Data::U64(vec![1]))
        .with(
            "actions",
            vec![n as u32, a as u32],
            Data::F32(vec![0.0; n * a]),
        )
        .encode()
        .unwrap();
    let actions = vec![0.0f32; n * a];
    remote.step(&actions).unwrap();
    let reply_len = remote.reply_bytes;
    local.step(&actions).unwrap();
    let echo = server_session
        .declare_queryable("bench/echo")
        .callback(move |q| {
            let _ = q
                .reply("bench/echo", vec![0u8; reply_len])
                .express(true)
                .wait();
        })
        .wait()
        .unwrap();
    let querier = client
        .declare_querier("bench/echo")
        .congestion_control(CongestionControl::Block)
        .express(true)
        .consolidation(ConsolidationMode::None)
        .wait()
        .unwrap();
    let bare_get = || {
        let t = Instant::now();
        let replies = querier.get().payload(request.clone()).wait().unwrap();
        let r = replies.recv().unwrap();
        assert!(r.result().is_ok());
        t.elapsed()
    };

    let (mut t_local, mut t_remote, mut t_diff, mut t_get) = (vec![], vec![], vec![], vec![]);
    for i in 0..args.warmup + args.steps {
        let actions: Vec<f32> = (0..n * a)
            .map(|j| (0.3 * ((i * 7 + j) as f32).sin()).clamp(-1.0, 1.0))
            .collect();
        let t = Instant::now();
        local.step(&actions).unwrap();
        let dl = t.elapsed();
        let t = Instant::now();
        remote.step(&actions).unwrap();
        let dr = t.elapsed();
        let dg = bare_get();
        assert_eq!(
            remote.buffers.obs, local.buffers.obs,
            "remote == local at {i}"
        );
        if i >= args.warmup {
            t_local.push(us(dl));
            t_remote.push(us(dr));
            t_diff.push(us(dr) - us(dl));
            t_get.push(us(dg));
        }
    }

    // Pub/sub ping-pong with the same sizes (the server side answers in the callback).
    let pong = server_session
        .declare_publisher("bench/pong")
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .unwrap();
    let _ping_sub = server_session
        .declare_subscriber("bench/ping")
        .callback(move |_| {
            let _ = pong.put(vec![0u8; reply_len]).wait();
        })
        .wait()
        .unwrap();
    let ping = client
        .declare_publisher("bench/ping")
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .unwrap();
    let pongs = client.declare_subscriber("bench/pong").wait().unwrap();
    while !ping.matching_status().wait().unwrap().matching() {
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(200));
    let mut t_pubsub = vec![];
    for i in 0..args.warmup + args.steps {
        let t = Instant::now();
        ping.put(request.clone()).wait().unwrap();
        pongs.recv().unwrap();
        if i >= args.warmup {
            t_pubsub.push(us(t.elapsed()));
        }
    }
    drop(echo);

    println!(
        "batch of {n} walkers, {} timed iterations, request {} B, reply {reply_len} B, load \
         average before/after {load_before} / {}",
        args.steps,
        request.len(),
        loadavg()
    );
    println!("{:<44} {:>10} {:>10}", "", "p50 (us)", "p99 (us)");
    for (name, v) in [
        ("local BatchEnv::step", t_local),
        ("remote step (RemoteBatchEnv, Rust client)", t_remote),
        ("overhead = remote - local (paired)", t_diff),
        ("bare zenoh get, same payload sizes", t_get),
        ("bare zenoh pub/sub ping-pong, same sizes", t_pubsub),
    ] {
        let (p50, p99) = percentiles(v);
        println!("{name:<44} {p50:>10.1} {p99:>10.1}");
    }
    remote.close().unwrap();
}
