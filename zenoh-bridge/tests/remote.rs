//! The Rust clients against real `vpp-bridge serve` processes on loopback (free ports, scouting
//! off): a CMA-ES run farmed out to two servers writes the files of a local run, a
//! server killed mid-generation loses its share to the other, a remote batch steps like a
//! local `BatchEnv` over the step queryable and the step stream, the step stream answers bad
//! messages with error replies, and a killed server is an error at once.
//!
//! Nothing here asserts a wall time: a test that waits for an event (an error, a reply) waits
//! for it with a generous bound (`common::await_event`) and fails when it does not come.

mod common;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use env_core::env::{AutoresetMode, BatchEnv, EnvSpec};
use env_core::optimize::config::RunConfig;
use env_core::optimize::objective::Task;
use env_core::optimize::run::{run, run_with, CandidateBatch, CandidateEvaluator, LocalEvaluator};
use env_core::optimize::space::ParamSpace;
use env_core::optimize::OptimizeError;
use env_core::Model;
use vpp_bridge::client::{discover, open_client, ClientError, RemoteBatchEnv, Server, StepPath};
use vpp_bridge::codec::{Data, ErrorCode, Kind, Message};
use vpp_bridge::farm::{RemoteEvaluator, Servers};
use vpp_bridge::keys::ServerKeys;
use zenoh::qos::CongestionControl;
use zenoh::{Session, Wait};

use common::{await_event, free_port, free_ports};

/// Longest wait for an event that should come at once (an error, not a timeout): far above any
/// machine's normal delay, far below [`PATIENT`].
const EVENT_BOUND: Duration = Duration::from_secs(60);
/// A client timeout the tests never wait out: an error that arrives is the client noticing the
/// event, not its timeout expiring.
const PATIENT: Duration = Duration::from_secs(3600);

/// A `vpp-bridge serve` child, killed when dropped.
struct Serve(Child);

impl Drop for Serve {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn serve(namespace: &str, name: &str, port: u16, envs: usize) -> Serve {
    let child = Command::new(env!("CARGO_BIN_EXE_vpp-bridge"))
        .args(["serve", "--namespace", namespace, "--name", name])
        .args(["--listen", &format!("tcp/127.0.0.1:{port}")])
        .args(["--envs", &envs.to_string(), "--chunk-steps", "0"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("vpp-bridge starts");
    Serve(child)
}

/// A client peer that listens nowhere and connects to the servers' ports.
fn client(ports: &[u16]) -> Session {
    open_client(ports.iter().map(|p| format!("tcp/127.0.0.1:{p}")).collect())
        .expect("session opens")
}

/// A short run that depends on every eval setting: a target speed other than the protocol's
/// 1.25 m/s default, a 4 s analysis skip instead of 5 s, a speed window. A server that ignored
/// the target speed would score every steady walk differently. 10 s walks: the default gait is
/// steady from then on, so the archive has entries to compare.
fn short_run() -> RunConfig {
    let mut c = RunConfig::new(Task::MaxR2 { target_speed: 1.3 });
    c.lambda = Some(4);
    c.generations = 2;
    c.seed = 11;
    c.objective.sim_seconds = 10.0;
    c.objective.analysis.skip_seconds = 4.0;
    c.objective.speed_window = Some([0.5, 2.5]);
    c
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

/// log.csv without its last column (wall-clock seconds).
fn log_without_wall(dir: &Path) -> Vec<String> {
    read(dir, "log.csv")
        .lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_string())
        .collect()
}

/// checkpoint.json without `wall_seconds`.
fn checkpoint_without_wall(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&read(dir, "checkpoint.json")).expect("checkpoint is JSON");
    v.as_object_mut()
        .expect("checkpoint is an object")
        .remove("wall_seconds");
    v
}

#[test]
fn a_run_farmed_out_to_two_servers_writes_the_files_of_a_local_run() {
    let ports = free_ports::<2>();
    let (_a, _b) = (
        serve("farm", "s0", ports[0], 1),
        serve("farm", "s1", ports[1], 1),
    );
    let tmp = std::env::temp_dir().join(format!("vpp-farm-{}", std::process::id()));
    let (local, remote) = (tmp.join("local"), tmp.join("remote"));
    let _ = std::fs::remove_dir_all(&tmp);
    let config = short_run();
    let mut quiet = |_: &env_core::optimize::run::GenerationReport| {};
    let summary = run(&config, &local, &mut quiet).expect("local run");

    let session = client(&ports);
    let mut farm = RemoteEvaluator::new(
        &session,
        "farm",
        Servers::Discover { expect: 2 },
        Duration::from_secs(60),
    );
    assert_eq!(farm.servers().expect("both servers up").len(), 2);
    let remote_summary = run_with(&config, &remote, &mut quiet, &mut farm).expect("remote run");
    assert!(farm.lost.is_empty(), "{:?}", farm.lost);

    assert!(
        summary.evaluations == 8 && summary.archived > 0,
        "{summary:?}"
    );
    assert_eq!(
        remote_summary.best_cost.to_bits(),
        summary.best_cost.to_bits()
    );
    assert_eq!(remote_summary.best, summary.best);
    for file in ["best.json", "archive.jsonl"] {
        assert_eq!(read(&remote, file), read(&local, file), "{file}");
    }
    assert_eq!(log_without_wall(&remote), log_without_wall(&local));
    assert_eq!(
        checkpoint_without_wall(&remote),
        checkpoint_without_wall(&local)
    );
    let _ = std::fs::remove_dir_all(&tmp);
}

/// Four candidates around the default gait.
fn candidates() -> Vec<Model> {
    let space = ParamSpace::default();
    let base = Model::default();
    let u0 = space.normalise(&base.reflex);
    (0..4)
        .map(|k| {
            let u: Vec<f64> = u0
                .iter()
                .enumerate()
                .map(|(i, x)| (x + 0.01 * ((i + k) % 3) as f64 - 0.01).clamp(0.0, 1.0))
                .collect();
            space.apply(&base, &u).expect("inside the box")
        })
        .collect()
}

fn debug_of(
    r: &[(
        env_core::optimize::objective::Outcome,
        env_core::optimize::objective::Score,
    )],
) -> String {
    // Debug prints floats with round-trip digits (and NaN as NaN), so equal text = equal bits.
    format!("{r:?}")
}

#[test]
fn a_server_killed_mid_generation_loses_its_share_to_the_other() {
    let config = short_run();
    let base = Model::default();
    let models = candidates();
    let batch = CandidateBatch {
        base: &base,
        models: &models,
        sim: &config.sim,
        objective: &config.objective,
    };
    let ports = free_ports::<2>();
    let a = serve("kill", "s0", ports[0], 1);
    let mut b = serve("kill", "s1", ports[1], 1);
    let session = client(&ports);
    discover(&session, "kill", 2, Duration::from_secs(10)).expect("both servers up");
    let mut farm = RemoteEvaluator::new(
        &session,
        "kill",
        Servers::Named(vec!["s0".into(), "s1".into()]),
        Duration::from_secs(60),
    );
    let remote = std::thread::scope(|scope| {
        let walk = scope.spawn(|| farm.evaluate(&batch));
        // Each share is two 10 s walks (seconds of work): s1 is killed while walking its own.
        std::thread::sleep(Duration::from_millis(300));
        let _ = b.0.kill();
        let _ = b.0.wait();
        walk.join().expect("no panic")
    })
    .expect("s0 walks the lost share too");
    assert_eq!(farm.lost.len(), 1, "{:?}", farm.lost);
    assert_eq!(farm.lost[0].server, "s1");
    assert_eq!(farm.lost[0].candidates, vec![2, 3]);
    let local = LocalEvaluator.evaluate(&batch).expect("local walks");
    assert_eq!(debug_of(&remote), debug_of(&local));

    // With s0 gone too, the next generation fails with an error naming the lost shares.
    drop(a);
    let err = farm.evaluate(&batch).unwrap_err();
    match &err {
        OptimizeError::Evaluation(m) => {
            assert!(m.contains("no server left") && m.contains("s0"), "{m}")
        }
        e => panic!("{e}"),
    }
}

#[test]
fn an_eval_without_servers_is_an_error_not_a_hang() {
    let session = client(&[free_port()]);
    // With an hour's timeout, only noticing that no server is there ends the wait in time.
    let mut farm = RemoteEvaluator::new(
        &session,
        "nobody",
        Servers::Named(vec!["ghost".into()]),
        PATIENT,
    );
    let result = await_event(
        "the error of an eval without servers",
        EVENT_BOUND,
        move || {
            let config = short_run();
            let models = candidates();
            let batch = CandidateBatch {
                base: &config.base,
                models: &models[..1],
                sim: &config.sim,
                objective: &config.objective,
            };
            farm.evaluate(&batch).map(|_| ())
        },
    );
    let err = result.unwrap_err().to_string();
    assert!(
        err.contains("ghost") && err.contains("no server left"),
        "{err}"
    );
}

/// Server `s0` of `namespace` with `envs` walkers per session on `port`, up and discovered,
/// and a client session with its request timeout.
fn one_server(
    namespace: &str,
    port: u16,
    envs: usize,
    timeout: Duration,
) -> (Serve, Session, Server) {
    let serve = serve(namespace, "s0", port, envs);
    let session = client(&[port]);
    discover(&session, namespace, 1, Duration::from_secs(10)).expect("server up");
    let server = Server::new(&session, namespace, "s0", timeout).expect("names");
    (serve, session, server)
}

#[test]
fn a_remote_batch_steps_like_a_local_one_over_both_step_paths() {
    let envs = 4;
    let (_s, _session, server) = one_server("env", free_port(), envs, Duration::from_secs(10));
    let mut remotes = [StepPath::Query, StepPath::Stream, StepPath::Auto]
        .map(|path| RemoteBatchEnv::connect_with(server.clone(), path).expect("info"));
    let mut local = BatchEnv::new(
        EnvSpec::default().validate().expect("default spec"),
        envs,
        AutoresetMode::NextStep,
        Some(1),
    )
    .expect("local batch");
    local.reset(Some(7)).expect("local reset");
    for remote in &mut remotes {
        assert_eq!(
            (remote.num_envs(), remote.obs_dim()),
            (envs, local.obs_dim())
        );
        let obs = remote
            .reset(AutoresetMode::NextStep, Some(7))
            .expect("reset")
            .to_vec();
        assert_eq!(obs, local.buffers.obs);
    }
    let a = local.act_dim();
    for t in 0..40 {
        let actions: Vec<f32> = (0..envs * a)
            .map(|i| (0.3 * ((t * 7 + i) as f32).sin()).clamp(-1.0, 1.0))
            .collect();
        local.step(&actions).expect("local step");
        let l = &local.buffers;
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for (path, remote) in remotes.iter_mut().enumerate() {
            let r = remote.step(&actions).expect("remote step");
            assert_eq!(r.obs, l.obs, "obs at step {t}, path {path}");
            assert_eq!(bits(&r.reward), bits(&l.reward), "reward at step {t}");
            assert_eq!(bits(&r.terms), bits(&l.terms));
            assert_eq!(bits(&r.gait), bits(&l.gait));
            assert_eq!(bits(&r.episode_return), bits(&l.episode_return));
            assert_eq!(r.episode_length, l.episode_length);
            assert_eq!((&r.terminated, &r.truncated), (&l.terminated, &l.truncated));
            assert_eq!(
                (&r.reason, &r.stride_done, &r.was_reset),
                (&l.reason, &l.stride_done, &l.was_reset)
            );
            assert!(remote.server_ns > 0, "the reply carries the server's time");
        }
    }
    for remote in remotes {
        remote.close().expect("close");
    }
}

/// Publishes `bytes` on the step-stream request key of session `id` and returns the reply
/// published on its reply key.
fn stream_exchange(session: &Session, keys: &ServerKeys, id: u64, bytes: Vec<u8>) -> Message {
    let replies = session
        .declare_subscriber(keys.stream_reply(id))
        .wait()
        .expect("subscriber");
    let requests = session
        .declare_publisher(keys.stream_request(id))
        .congestion_control(CongestionControl::Block)
        .wait()
        .expect("publisher");
    // Both subscriptions propagate asynchronously: publish until the reply comes.
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        requests.put(bytes.clone()).wait().expect("put");
        if let Ok(Some(sample)) = replies.recv_timeout(Duration::from_millis(100)) {
            return Message::decode(&sample.payload().to_bytes()).expect("the reply decodes");
        }
    }
    panic!("no reply on {}", keys.stream_reply(id));
}

fn error_code(m: &Message) -> Option<ErrorCode> {
    assert_eq!(m.kind, Kind::Error, "{m:?}");
    ErrorCode::from_code(m.scalar_u64("code").unwrap().unwrap() as u32)
}

#[test]
fn the_step_stream_answers_bad_messages_with_errors_and_keeps_serving() {
    let envs = 2;
    let (_s, session, server) = one_server("bad", free_port(), envs, Duration::from_secs(10));
    let keys = server.keys.clone();
    let mut env = RemoteBatchEnv::connect_with(server, StepPath::Stream).expect("stream");
    env.reset(AutoresetMode::NextStep, Some(1)).expect("reset");
    let a = env.act_dim() as u32;
    let me = env.session_id();
    // Requests with seq 0: their error replies also reach `env`'s reply subscriber, which must
    // skip them as replies to older requests.
    let step = |session_field: Option<u64>, actions: Vec<f32>, rows: u32| {
        let mut m =
            Message::new(Kind::StepRequest, 0).with("actions", vec![rows, a], Data::F32(actions));
        if let Some(s) = session_field {
            m.push("session", vec![], Data::U64(vec![s]));
        }
        m.encode().expect("encodes")
    };
    let good = Message::new(Kind::StepRequest, 5)
        .with(
            "actions",
            vec![envs as u32, a],
            Data::F32(vec![0.0; envs * a as usize]),
        )
        .encode()
        .expect("encodes");
    let mut wrong_version = good.clone();
    wrong_version[4] = 9;
    let cases: Vec<(&str, u64, Vec<u8>, ErrorCode)> = vec![
        (
            "garbage",
            1,
            b"not a message".to_vec(),
            ErrorCode::Malformed,
        ),
        (
            "truncated",
            1,
            good[..good.len() - 3].to_vec(),
            ErrorCode::Malformed,
        ),
        ("empty", 1, vec![], ErrorCode::Malformed),
        ("wrong version", 1, wrong_version, ErrorCode::Version),
        (
            "wrong kind",
            1,
            Message::new(Kind::EvalRequest, 5).encode().unwrap(),
            ErrorCode::WrongKind,
        ),
        ("unknown session", 99, good.clone(), ErrorCode::NoSession),
        (
            "session field of another session",
            me,
            step(Some(me + 1), vec![0.0; envs * a as usize], envs as u32),
            ErrorCode::BadRequest,
        ),
        (
            "wrong action shape",
            me,
            step(None, vec![0.0; a as usize], 1),
            ErrorCode::BadRequest,
        ),
        (
            "NaN action",
            me,
            step(None, vec![f32::NAN; envs * a as usize], envs as u32),
            ErrorCode::Env,
        ),
    ];
    // Session 1 is never reset: the cases on it fail before the session is looked up.
    for (what, id, bytes, code) in cases {
        let reply = stream_exchange(&session, &keys, id, bytes);
        assert_eq!(error_code(&reply), Some(code), "{what}: {reply:?}");
    }
    // The client's own session still steps.
    let actions = vec![0.0; envs * a as usize];
    env.step(&actions).expect("the server keeps serving");
    // A ping is answered with an Ack.
    let ping = Message::new(Kind::InfoRequest, 3).encode().unwrap();
    assert_eq!(stream_exchange(&session, &keys, 1, ping).kind, Kind::Ack);
}

#[test]
fn a_server_killed_mid_stream_is_an_error_at_once_not_a_hang() {
    // With an hour's request timeout, only noticing the server's end ends the wait in time.
    let (mut s, _session, server) = one_server("gone", free_port(), 2, PATIENT);
    let mut env = RemoteBatchEnv::connect_with(server, StepPath::Stream).expect("stream");
    env.reset(AutoresetMode::NextStep, Some(1)).expect("reset");
    let actions = vec![0.0; env.num_envs() * env.act_dim()];
    env.step(&actions).expect("a step");
    let _ = s.0.kill();
    let _ = s.0.wait();
    let result = await_event(
        "the error of a step to a killed server",
        EVENT_BOUND,
        move || env.step(&actions).map(|_| ()),
    );
    let err = result.expect_err("the server is gone");
    assert!(matches!(err, ClientError::Gone { .. }), "{err}");
}
