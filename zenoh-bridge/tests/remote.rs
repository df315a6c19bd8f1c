//! The Rust clients against real `vpp-bridge serve` processes on loopback (free ports, scouting
//! off): a CMA-ES run farmed out to two servers writes the files of a local run, so does an
//! archive study (the CSV of a local study), a
//! server killed mid-generation loses its share to the other, a remote batch steps like a
//! local `BatchEnv` over the step queryable and the step stream, the step stream answers bad
//! messages with error replies, and a killed server is an error at once.
//!
//! Nothing here asserts a wall time: a test that waits for an event (an error, a reply) waits
//! for it with a generous bound (`common::await_event`) and fails when it does not come.

mod common;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use env_core::env::AutoresetMode;
use env_core::optimize::config::RunConfig;
use env_core::optimize::objective::Task;
use env_core::optimize::run::{run, run_with, CandidateBatch, CandidateEvaluator, LocalEvaluator};
use env_core::optimize::space::ParamSpace;
use env_core::optimize::OptimizeError;
use env_core::Model;
use vpp_bridge::client::{discover, open_client, ClientError, RemoteBatchEnv, Server, StepPath};
use vpp_bridge::codec::{Data, ErrorCode, Kind, Message};
use vpp_bridge::farm::{RemoteEvaluator, Servers};
use vpp_bridge::keys::ClientKeys;
use zenoh::qos::CongestionControl;
use zenoh::{Session, Wait};

use common::{await_event, free_port, free_ports, steps_like_local};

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
    serve_with(namespace, name, port, envs, &[])
}

/// [`serve`] with more `vpp-bridge serve` options.
fn serve_with(namespace: &str, name: &str, port: u16, envs: usize, extra: &[&str]) -> Serve {
    let child = Command::new(env!("CARGO_BIN_EXE_vpp-bridge"))
        .args(["serve", "--namespace", namespace, "--name", name])
        .args(["--listen", &format!("tcp/127.0.0.1:{port}")])
        .args(["--envs", &envs.to_string(), "--chunk-steps", "0"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("vpp-bridge starts");
    Serve(child)
}

/// Two one-walker servers `s0` and `s1` of `namespace` on free ports (killed when dropped).
fn two_servers(namespace: &str) -> ([u16; 2], [Serve; 2]) {
    let ports = free_ports::<2>();
    let servers = [
        serve(namespace, "s0", ports[0], 1),
        serve(namespace, "s1", ports[1], 1),
    ];
    (ports, servers)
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
    let (ports, _servers) = two_servers("farm");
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

#[test]
fn an_archive_study_farmed_out_to_two_servers_writes_the_csv_of_a_local_study() {
    use env_core::analysis::StepDownOptions;
    use env_core::optimize::study::{study, study_with, StudyOptions};
    use env_core::progress::Silent;

    let (ports, _servers) = two_servers("study");
    let tmp = std::env::temp_dir().join(format!("vpp-farm-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let dir = tmp.join("run");
    let mut quiet = |_: &env_core::optimize::run::GenerationReport| {};
    let summary = run(&short_run(), &dir, &mut quiet).expect("local run");
    assert!(summary.archived >= 2, "{summary:?}");
    let options = StudyOptions {
        stepdown: StepDownOptions {
            max_height: 0.02,
            ..StepDownOptions::default()
        },
        limit: None,
    };
    let (local, remote) = (tmp.join("local.csv"), tmp.join("remote.csv"));
    let dirs = [dir];
    let here = study(&dirs, &local, &options, &Silent).expect("local study");

    let session = client(&ports);
    let mut farm = RemoteEvaluator::new(
        &session,
        "study",
        Servers::Discover { expect: 2 },
        Duration::from_secs(600),
    );
    let there = study_with(&dirs, &remote, &options, &Silent, &mut farm).expect("remote study");
    assert!(farm.lost.is_empty(), "{:?}", farm.lost);
    assert_eq!(
        (there.added, there.unmeasured),
        (here.added, here.unmeasured)
    );
    assert!(here.added >= 2 && here.unmeasured < here.added, "{here:?}");
    // Every row bit for bit (the CSV writes floats with round-trip digits).
    assert_eq!(read(&tmp, "remote.csv"), read(&tmp, "local.csv"));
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
    // Walks long enough that s1 is still on its share when it is killed 300 ms in, however fast
    // the engine gets (two 10 s walks took less than that once the default scheme sped up).
    let mut config = short_run();
    config.objective.sim_seconds = 60.0;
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
        // Each share is two 60 s walks (seconds of work): s1 is killed while walking its own.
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
    let (_s, _session, server) = one_server("env", free_port(), 4, Duration::from_secs(10));
    for path in [StepPath::Query, StepPath::Stream, StepPath::Auto] {
        let mut remote = RemoteBatchEnv::connect_with(server.clone(), path).expect("info");
        steps_like_local(&mut remote, 7, 40);
        remote.close().expect("close");
    }
}

/// Publishes `bytes` on the step-stream request key of session key `id` of `keys`' client
/// and returns the reply published on its reply key.
fn stream_exchange(session: &Session, keys: &ClientKeys, id: &str, bytes: Vec<u8>) -> Message {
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

/// Opens a session with a raw reset on `server` (as its client): (token, key id).
fn open_raw(server: &Server) -> (Vec<u8>, String) {
    let reply = server
        .request(
            &server.client_keys.reset(),
            &Message::new(Kind::ResetRequest, 0),
        )
        .expect("reset");
    let token = match reply.field("session").map(|f| &f.data) {
        Some(Data::U8(t)) => t.clone(),
        f => panic!("no token: {f:?}"),
    };
    let key = reply.text("key").unwrap().expect("key").to_string();
    (token, key)
}

fn step_msg(seq: u64, token: Option<&[u8]>, actions: Vec<f32>, rows: u32, a: u32) -> Message {
    let mut m =
        Message::new(Kind::StepRequest, seq).with("actions", vec![rows, a], Data::F32(actions));
    if let Some(t) = token {
        m.push("session", vec![t.len() as u32], Data::U8(t.to_vec()));
    }
    m
}

#[test]
fn the_step_stream_answers_bad_messages_with_errors_and_keeps_serving() {
    let envs = 2;
    let (_s, session, server) = one_server("bad", free_port(), envs, Duration::from_secs(10));
    let keys = server.client_keys.clone();
    let mut env = RemoteBatchEnv::connect_with(server.clone(), StepPath::Stream).expect("stream");
    env.reset(AutoresetMode::NextStep, Some(1)).expect("reset");
    let a = env.act_dim() as u32;
    let (token, me) = open_raw(&server);
    let (other_token, _) = open_raw(&server);
    let zeros = vec![0.0; envs * a as usize];
    // Requests with seq 0: their error replies also reach a reply subscriber that must skip
    // them as replies to older requests.
    let step = |token: Option<&[u8]>, actions: Vec<f32>, rows: u32| {
        step_msg(0, token, actions, rows, a)
            .encode()
            .expect("encodes")
    };
    let good = step_msg(5, Some(&token), zeros.clone(), envs as u32, a)
        .encode()
        .expect("encodes");
    let mut wrong_version = good.clone();
    wrong_version[4] = 1;
    let cases: Vec<(&str, &str, Vec<u8>, ErrorCode)> = vec![
        (
            "garbage",
            "1",
            b"not a message".to_vec(),
            ErrorCode::Malformed,
        ),
        (
            "truncated",
            "1",
            good[..good.len() - 3].to_vec(),
            ErrorCode::Malformed,
        ),
        ("empty", "1", vec![], ErrorCode::Malformed),
        ("version 1", "1", wrong_version, ErrorCode::Version),
        (
            "wrong kind",
            "1",
            Message::new(Kind::EvalRequest, 5).encode().unwrap(),
            ErrorCode::WrongKind,
        ),
        (
            "no token",
            &me,
            step(None, zeros.clone(), envs as u32),
            ErrorCode::BadRequest,
        ),
        (
            "unknown token",
            &me,
            step(Some(&[7u8; 16]), zeros.clone(), envs as u32),
            ErrorCode::NoSession,
        ),
        (
            "another session's token on this stream key",
            &me,
            step(Some(&other_token), zeros.clone(), envs as u32),
            ErrorCode::Forbidden,
        ),
        (
            "wrong action shape",
            &me,
            step(Some(&token), vec![0.0; a as usize], 1),
            ErrorCode::BadRequest,
        ),
        (
            "NaN action",
            &me,
            step(Some(&token), vec![f32::NAN; envs * a as usize], envs as u32),
            ErrorCode::Env,
        ),
    ];
    for (what, id, bytes, code) in cases {
        let reply = stream_exchange(&session, &keys, id, bytes);
        assert_eq!(error_code(&reply), Some(code), "{what}: {reply:?}");
    }
    // The good request steps, and the client's own session still steps.
    assert_eq!(
        stream_exchange(&session, &keys, &me, good).kind,
        Kind::StepReply
    );
    env.step(&zeros).expect("the server keeps serving");
    // A ping is answered with an Ack.
    let ping = Message::new(Kind::InfoRequest, 3).encode().unwrap();
    assert_eq!(stream_exchange(&session, &keys, "1", ping).kind, Kind::Ack);
}

#[test]
fn a_second_client_can_neither_step_reset_nor_close_anothers_session() {
    let envs = 2;
    let port = free_port();
    let (_s, _a_session, server_a) = one_server("own", port, envs, Duration::from_secs(10));
    let mut env = RemoteBatchEnv::connect(server_a.clone()).expect("A connects");
    env.reset(AutoresetMode::NextStep, Some(3))
        .expect("A resets");
    let actions = vec![0.1; envs * env.act_dim()];
    let first = env.step(&actions).expect("A steps").obs.clone();
    let a_key = env.session_key().expect("a session").to_string();

    // B: another Zenoh session, so another client chunk. It knows A's client name and key id
    // (both are in key expressions) but not A's token.
    let b_session = client(&[port]);
    let server_b = Server::new(&b_session, "own", "s0", Duration::from_secs(10)).expect("names");
    assert_ne!(server_b.client, server_a.client);
    let (b_token, _) = open_raw(&server_b);
    let a = env.act_dim() as u32;
    let zeros = || vec![0.0; envs * a as usize];
    // Its own token on A's keys (the stream of A's session, the queryables of A's name).
    let posing = server_b
        .clone()
        .as_client(&server_a.client)
        .expect("A's name");
    let on_a_stream = stream_exchange(
        &b_session,
        &posing.client_keys,
        &a_key,
        step_msg(0, Some(&b_token), zeros(), envs as u32, a)
            .encode()
            .unwrap(),
    );
    assert_eq!(error_code(&on_a_stream), Some(ErrorCode::Forbidden));
    let remote = |server: &Server, key: String, m: Message| match server.request(&key, &m) {
        Err(ClientError::Remote { code, .. }) => code,
        other => panic!("{other:?}"),
    };
    let step_key = posing.client_keys.step();
    let b_step = step_msg(0, Some(&b_token), zeros(), envs as u32, a);
    assert_eq!(
        remote(&posing, step_key, b_step),
        Some(ErrorCode::Forbidden)
    );
    // Guessed tokens name no session.
    for guess in [[0u8; 16], [0xff; 16]] {
        let m = step_msg(0, Some(&guess), zeros(), envs as u32, a);
        assert_eq!(
            remote(&posing, posing.client_keys.step(), m),
            Some(ErrorCode::NoSession)
        );
        let close = Message::new(Kind::ResetRequest, 0)
            .with("session", vec![16], Data::U8(guess.to_vec()))
            .with("close", vec![], Data::U8(vec![1]));
        let ack = posing
            .request(&posing.client_keys.reset(), &close)
            .expect("close");
        assert_eq!(ack.kind, Kind::Ack, "closing no session is no error");
    }
    // A's session is untouched: after a reset with the same seed it steps as before.
    env.reset(AutoresetMode::NextStep, Some(3))
        .expect("A resets again");
    assert_eq!(env.session_key(), Some(a_key.as_str()), "the same session");
    assert_eq!(env.step(&actions).expect("A steps").obs, first);
    env.close().expect("A closes");
}

#[test]
fn a_greedy_client_hits_its_caps_and_a_second_client_is_still_served() {
    let port = free_port();
    let _s = serve_with(
        "greedy",
        "s0",
        port,
        1,
        &[
            "--max-sessions",
            "4",
            "--max-sessions-per-client",
            "2",
            "--max-eval-seconds",
            "20",
        ],
    );
    let greedy_session = client(&[port]);
    discover(&greedy_session, "greedy", 1, Duration::from_secs(10)).expect("s0 up");
    let greedy = Server::new(&greedy_session, "greedy", "s0", Duration::from_secs(60)).unwrap();
    let other_session = client(&[port]);
    let other = Server::new(&other_session, "greedy", "s0", Duration::from_secs(60)).unwrap();

    // Sessions: the greedy client opens until refused; the other's session lives on.
    let mut theirs = RemoteBatchEnv::connect(other.clone()).expect("other connects");
    theirs
        .reset(AutoresetMode::NextStep, Some(1))
        .expect("other resets");
    let mut opened = Vec::new();
    let refused = loop {
        let mut env = RemoteBatchEnv::connect(greedy.clone()).expect("greedy connects");
        match env.reset(AutoresetMode::NextStep, Some(1)) {
            Ok(_) => opened.push(env),
            Err(e) => break e,
        }
        assert!(opened.len() <= 4, "no cap after {} sessions", opened.len());
    };
    assert_eq!(opened.len(), 2);
    assert!(
        matches!(
            &refused,
            ClientError::Remote {
                code: Some(ErrorCode::Limit),
                ..
            }
        ),
        "{refused}"
    );
    let actions = vec![0.0; theirs.num_envs() * theirs.act_dim()];
    theirs
        .step(&actions)
        .expect("the other client's session was not evicted");
    let mut second = RemoteBatchEnv::connect(other.clone()).expect("other connects again");
    second
        .reset(AutoresetMode::NextStep, Some(2))
        .expect("and opens a second session");

    // Eval: a candidate walking 6 s is 6 s of work, so the cap of 20 admits three at a time.
    let reflex = Model::default().reflex.to_vec();
    let eval = |k: usize| {
        Message::new(Kind::EvalRequest, 0)
            .with("params", vec![k as u32, 27], Data::F64(reflex.repeat(k)))
            .with("seconds", vec![], Data::F64(vec![6.0]))
    };
    let code = |r: &Result<Message, ClientError>| match r {
        Ok(m) => Some(m.kind),
        Err(ClientError::Remote {
            code: Some(ErrorCode::Limit),
            ..
        }) => None,
        Err(e) => panic!("{e}"),
    };
    let key = greedy.client_keys.eval();
    let backlog: Vec<_> = (0..3)
        .map(|_| greedy.send(&key, &eval(1)).expect("sent"))
        .collect();
    // A fourth is refused at once. One thread admits in arrival order, so the refusal also
    // says the three before it are admitted: one walking, two queued.
    let fourth = greedy.request(&key, &eval(1));
    assert_eq!(code(&fourth), None, "{fourth:?}");
    // The other client's request, sent now, is walked next: before the greedy client's third
    // (its second too, unless the first ended meanwhile), not behind the whole backlog.
    let order = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for (i, pending) in backlog.into_iter().enumerate() {
            let order = &order;
            scope.spawn(move || {
                let r = pending.receive();
                assert_eq!(code(&r), Some(Kind::EvalReply), "greedy {i}: {r:?}");
                order.lock().unwrap().push(format!("greedy {i}"));
            });
        }
        let r = other.request(&other.client_keys.eval(), &eval(1));
        assert_eq!(code(&r), Some(Kind::EvalReply), "the other client: {r:?}");
        order.lock().unwrap().push("other".to_string());
    });
    let order = order.into_inner().unwrap();
    let at = |who: &str| order.iter().position(|o| o == who).expect("answered");
    assert!(at("other") < at("greedy 2"), "{order:?}");
    // With nothing in flight, a request past the cap on its own (4 × 6 s) is admitted.
    let again = greedy.request(&key, &eval(4)).expect("admitted");
    assert_eq!(again.kind, Kind::EvalReply);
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
