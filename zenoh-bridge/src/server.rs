//! The `vpp-bridge serve` server: queryables `info` and, per client, `reset`, `step`, `eval`,
//! the step stream (the same step over pub/sub, for latency), a liveliness token and the
//! rollout publishers of each session (`PROTOCOL.md`).
//!
//! (request bytes) → decode → handler → (reply bytes). Every failure of a request becomes an
//! error reply with a code and a message quoting the bad value; nothing a peer sends can stop
//! the server. A client *session* (its own `BatchEnv` of `num_envs` walkers) is opened by a
//! reset and named by a token the server draws from the operating system's CSPRNG and sends
//! only in the reset reply, so only its opener can step, reset or close it. It is bound to the
//! client key chunk it was opened on (`…/client/<client>/…`), which the limits count: at most
//! `max_sessions_per_client` sessions and `max_eval_seconds` of eval work in flight per client,
//! and past `max_sessions` the least recently used session of the client holding the most is
//! evicted, so one client cannot push the others out.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Instant;

use env_core::body::{Point, NQ};
use env_core::contact::centre_of_pressure;
use env_core::env::{AutoresetMode, BatchEnv, RewardTerm, ValidSpec, GAIT_STATS};
use env_core::params::ReflexParams;
use env_core::sim::dynamics::{self, NM};
use env_core::sim::trajectory;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::query::Query;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use crate::codec::{Data, ErrorCode, Kind, Message, VERSION};
use crate::eval::{self, EvalSettings, METRIC_NAMES};
use crate::keys::{ClientKeys, ServerKeys};
use crate::measure::{self, MeasureSettings};
use crate::BridgeError;

/// Bytes of a session token (128 random bits).
pub const TOKEN_BYTES: usize = 16;

/// A session token: the capability to use one session.
type Token = [u8; TOKEN_BYTES];

/// What a server serves.
#[derive(Clone, Debug)]
pub struct ServerOptions {
    /// Namespace (second key chunk).
    pub namespace: String,
    /// Server name (third key chunk).
    pub name: String,
    /// Walkers per session.
    pub num_envs: usize,
    /// The env configuration every session uses.
    pub spec: ValidSpec,
    /// BatchEnv threads per session (1 = sequential, the fastest for small batches).
    pub threads: Option<usize>,
    /// Control steps per trajectory chunk; 0 disables rollout publication.
    pub chunk_steps: usize,
    /// Sessions kept at most (past it, the least recently used session of the client holding
    /// the most is evicted).
    pub max_sessions: usize,
    /// Sessions one client (key chunk `client/<client>`) may hold; a reset opening one more is
    /// error `limit`.
    pub max_sessions_per_client: usize,
    /// Simulated seconds of eval work (candidates × walk length) one client may have queued or
    /// running; 0 = no limit. A request when nothing of the client's is in flight is always
    /// admitted, so every valid request can run.
    pub max_eval_seconds: f64,
    /// Worker threads answering `reset`/`step`.
    pub step_workers: usize,
}

/// One client's batch.
struct ClientSession {
    /// Its key id (`stream/<key>/…`, `rollouts/<key>/…`): random, and not the token.
    key: String,
    /// Its rollout publishers, when the server publishes rollouts.
    rollouts: Option<Rollouts>,
    env: BatchEnv,
    last_used: Instant,
    /// Control steps since the session's last reset.
    steps: u64,
    /// Episode counter per env.
    episodes: Vec<u64>,
    chunk: Option<ChunkBuf>,
}

/// Rows of a trajectory chunk being filled (all envs of a session per row).
struct ChunkBuf {
    step0: u64,
    rows: usize,
    t: Vec<f64>,
    q: Vec<f64>,
    grf: Vec<f64>,
    cop: Vec<f64>,
    stim: Vec<f32>,
    reward: Vec<f64>,
    done: Vec<u8>,
}

impl ChunkBuf {
    fn new(step0: u64) -> Self {
        Self {
            step0,
            rows: 0,
            t: Vec::new(),
            q: Vec::new(),
            grf: Vec::new(),
            cop: Vec::new(),
            stim: Vec::new(),
            reward: Vec::new(),
            done: Vec::new(),
        }
    }

    /// Append the current state of every env of `env` as one row.
    fn push(&mut self, env: &BatchEnv) {
        let b = &env.buffers;
        for (i, e) in env.envs().iter().enumerate() {
            match e.walker() {
                Some(w) => {
                    let s = w.state();
                    let ev = w.plant().evaluate(&s.x, &s.ground, &s.contacts);
                    self.t.push(s.time);
                    self.q.extend(dynamics::q_of(&s.x).iter());
                    let pts = Point::CONTACTS.map(|p| ev.kin.pos(p));
                    let f = ev.contact_force;
                    for foot in 0..2 {
                        let (heel, ball) = (2 * foot, 2 * foot + 1);
                        let fy = f[heel].y + f[ball].y;
                        self.grf.extend([f[heel].x + f[ball].x, fy]);
                        // The recorder's load threshold: a chunk's cop is a recorded trajectory's.
                        let cop = centre_of_pressure(
                            pts[heel],
                            f[heel],
                            pts[ball],
                            f[ball],
                            trajectory::COP_MIN_LOAD,
                        );
                        self.cop
                            .extend(cop.map_or([f64::NAN, f64::NAN], |c| [c.x, c.y]));
                    }
                    self.stim.extend(s.stimulation.iter().map(|&v| v as f32));
                }
                None => {
                    self.t.push(f64::NAN);
                    self.q.extend([f64::NAN; NQ]);
                    self.grf.extend([f64::NAN; 4]);
                    self.cop.extend([f64::NAN; 4]);
                    self.stim.extend([f32::NAN; NM]);
                }
            }
            self.reward.push(b.reward[i]);
            self.done.push(u8::from(b.terminated[i] || b.truncated[i]));
        }
        self.rows += 1;
    }

    fn message(&self, key: &str, n: usize) -> Message {
        let (k, n32) = (self.rows as u32, n as u32);
        Message::new(Kind::Chunk, 0)
            .with_str("key", key)
            .with("step0", vec![], Data::U64(vec![self.step0]))
            .with("t", vec![k, n32], Data::F64(self.t.clone()))
            .with("q", vec![k, n32, NQ as u32], Data::F64(self.q.clone()))
            .with("grf", vec![k, n32, 4], Data::F64(self.grf.clone()))
            .with("cop", vec![k, n32, 4], Data::F64(self.cop.clone()))
            .with(
                "stim",
                vec![k, n32, NM as u32],
                Data::F32(self.stim.clone()),
            )
            .with("reward", vec![k, n32], Data::F64(self.reward.clone()))
            .with("done", vec![k, n32], Data::U8(self.done.clone()))
    }
}

/// The rollout publishers of one session and their shared sequence counter (the session's
/// lock is held while publishing, so numbers follow wire order).
struct Rollouts {
    chunks: Publisher<'static>,
    episodes: Publisher<'static>,
    /// Next sequence number.
    seq: u64,
}

impl Rollouts {
    fn declare(session: &Session, keys: &ClientKeys, key: &str) -> Result<Self, Failure> {
        let publisher = |k: String| {
            session
                .declare_publisher(k)
                .congestion_control(CongestionControl::Block)
                .wait()
                .map_err(|e| Failure(ErrorCode::Internal, format!("rollout publisher: {e}")))
        };
        Ok(Self {
            chunks: publisher(keys.chunks(key))?,
            episodes: publisher(keys.episodes(key))?,
            seq: 0,
        })
    }

    fn publish(&mut self, to_chunks: bool, mut msg: Message) {
        msg.seq = self.seq;
        let bytes = match msg.encode() {
            Ok(b) => b,
            Err(e) => {
                eprintln!("vpp-bridge: rollout message not encodable: {e}");
                return;
            }
        };
        let p = if to_chunks {
            &self.chunks
        } else {
            &self.episodes
        };
        match p.put(bytes).wait() {
            Ok(()) => self.seq += 1,
            Err(e) => eprintln!("vpp-bridge: rollout put failed: {e}"),
        }
    }

    fn has_chunk_subscribers(&self) -> bool {
        self.chunks
            .matching_status()
            .wait()
            .map(|m| m.matching())
            .unwrap_or(true)
    }
}

/// A session in the table, with the client chunk it was opened on (the only one that may use
/// it) beside it, so counting a client's sessions locks none.
struct Entry {
    owner: String,
    slot: Arc<Mutex<ClientSession>>,
}

/// Shared state of a running server.
struct Shared {
    opts: ServerOptions,
    info: String,
    keys: ServerKeys,
    /// The Zenoh session rollout publishers are declared on (`None`: no rollouts).
    zenoh: Option<Session>,
    sessions: Mutex<HashMap<Token, Entry>>,
    /// Eval work in flight per client, in simulated milliseconds.
    eval_in_flight: Mutex<HashMap<String, u64>>,
}

/// Lock, recovering from a poisoned mutex (a panicking handler must not stop the server).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// A handler's failure, turned into an error reply.
#[derive(Debug)]
struct Failure(ErrorCode, String);

impl From<crate::codec::FieldError> for Failure {
    fn from(e: crate::codec::FieldError) -> Self {
        Failure(ErrorCode::BadRequest, e.to_string())
    }
}
impl From<env_core::env::SpecError> for Failure {
    fn from(e: env_core::env::SpecError) -> Self {
        Failure(ErrorCode::Env, e.to_string())
    }
}

/// A request handler: the server's state, the client chunk of the request's key (empty for
/// `info`) and the request.
type Handler = fn(&Shared, &str, &Message) -> Result<Message, Failure>;

/// A server inside this process (examples, benchmarks, embedding): opens a session listening
/// on `listen` with the bridge's loopback defaults ([`crate::config::SessionOptions`]) and runs
/// [`serve`] on it in a thread. Returns the session, for more declarations beside the server's.
///
/// # Errors
/// [`BridgeError::Config`] for a bad endpoint, [`BridgeError::Zenoh`] when the session cannot
/// open.
pub fn spawn(
    listen: Vec<String>,
    opts: ServerOptions,
) -> Result<(Session, std::thread::JoinHandle<Result<(), BridgeError>>), BridgeError> {
    let config = crate::config::SessionOptions {
        listen,
        ..Default::default()
    }
    .build()?;
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| BridgeError::Zenoh(e.to_string()))?;
    let s = session.clone();
    Ok((session, std::thread::spawn(move || serve(&s, opts))))
}

/// An admitted eval request, waiting for the eval worker.
struct EvalJob {
    query: Query,
    start: Instant,
    seq: u64,
    client: String,
    /// Its work, simulated milliseconds (released when answered).
    cost_ms: u64,
    work: EvalWork,
    params: Vec<f64>,
}

/// What an admitted request on the `eval` key asks for.
enum EvalWork {
    /// `EvalRequest`: walk and score each reflex vector (distributed CMA-ES).
    Eval(EvalSettings),
    /// `MeasureRequest`: the study's measures of each gait (the whole-archive study).
    Measure(MeasureSettings),
}

/// Admitted requests waiting for one worker, a queue per client, taken so that no client waits
/// behind another's backlog: the next request is the oldest of the client served longest ago
/// (a client with nothing queued forgets its turn, so it comes first when it asks again; ties
/// go by arrival). A client that just arrived thus waits at most for the request being walked,
/// however much work another client has queued (within its `max_eval_seconds`).
struct FairQueue<T> {
    /// Per client: the turn it was last served at (0: not since its queue was last empty) and
    /// its requests with their arrival numbers, oldest first.
    waiting: BTreeMap<String, (u64, VecDeque<(u64, T)>)>,
    /// Requests taken so far (the turn counter).
    turn: u64,
    /// Requests pushed so far (the arrival counter).
    arrived: u64,
    /// No more pushes will come: the worker ends when the queue is empty.
    closed: bool,
}

impl<T> Default for FairQueue<T> {
    fn default() -> Self {
        Self {
            waiting: BTreeMap::new(),
            turn: 0,
            arrived: 0,
            closed: false,
        }
    }
}

impl<T> FairQueue<T> {
    fn push(&mut self, client: &str, item: T) {
        self.arrived += 1;
        self.waiting
            .entry(client.to_string())
            .or_insert_with(|| (0, VecDeque::new()))
            .1
            .push_back((self.arrived, item));
    }

    /// The next request and its client (see the type's note), if any is waiting.
    fn pop(&mut self) -> Option<(String, T)> {
        let client = self
            .waiting
            .iter()
            .filter_map(|(c, (turn, q))| q.front().map(|(arrival, _)| ((*turn, *arrival), c)))
            .min()
            .map(|(_, c)| c.clone())?;
        self.turn += 1;
        let (turn, q) = self.waiting.get_mut(&client)?;
        *turn = self.turn;
        let (_, item) = q.pop_front()?;
        if q.is_empty() {
            self.waiting.remove(&client);
        }
        Some((client, item))
    }
}

/// Runs a server on `session` until the session closes. Blocks.
pub fn serve(session: &Session, opts: ServerOptions) -> Result<(), BridgeError> {
    let keys = ServerKeys::new(&opts.namespace, &opts.name)?;
    let z = |e: zenoh::Error| BridgeError::Zenoh(e.to_string());
    let shared = Arc::new(Shared {
        info: info_json(&opts, &keys),
        zenoh: (opts.chunk_steps > 0).then(|| session.clone()),
        opts,
        keys: keys.clone(),
        sessions: Mutex::new(HashMap::new()),
        eval_in_flight: Mutex::new(HashMap::new()),
    });
    // (key, handler, workers, whether the key names a client)
    let routes: [(String, Handler, usize, bool); 3] = [
        (keys.info(), handle_info, 1, false),
        (keys.resets(), handle_reset, 1, true),
        (
            keys.steps(),
            handle_step,
            shared.opts.step_workers.max(1),
            true,
        ),
    ];
    let mut threads = Vec::new();
    let mut queryables = Vec::new();
    for (key, handler, workers, per_client) in routes {
        let q = Arc::new(session.declare_queryable(key.clone()).wait().map_err(z)?);
        for _ in 0..workers {
            let (q, shared) = (q.clone(), shared.clone());
            threads.push(std::thread::spawn(move || {
                while let Ok(query) = q.recv() {
                    answer(&shared, &query, handler, per_client);
                }
            }));
        }
        queryables.push(q);
    }
    // Eval: one thread admits (decodes, checks the client's work in flight, answers refusals
    // at once), one walks the admitted requests, taken fairly across clients ([`FairQueue`]).
    let evals = session.declare_queryable(keys.evals()).wait().map_err(z)?;
    let queue = Arc::new((Mutex::new(FairQueue::<EvalJob>::default()), Condvar::new()));
    {
        let (shared, queue) = (shared.clone(), queue.clone());
        threads.push(std::thread::spawn(move || {
            while let Ok(query) = evals.recv() {
                if let Some(job) = admit_eval(&shared, &query) {
                    lock(&queue.0).push(&job.client.clone(), job);
                    queue.1.notify_one();
                }
            }
            lock(&queue.0).closed = true;
            queue.1.notify_one();
        }));
    }
    {
        let shared = shared.clone();
        threads.push(std::thread::spawn(move || loop {
            let job = {
                let mut q = lock(&queue.0);
                loop {
                    if let Some((_, job)) = q.pop() {
                        break Some(job);
                    }
                    if q.closed {
                        break None;
                    }
                    q = queue.1.wait(q).unwrap_or_else(|p| p.into_inner());
                }
            };
            match job {
                Some(job) => run_eval(&shared, job),
                None => break,
            }
        }));
    }
    // The step stream: the same step, over pub/sub (one Zenoh message each way, no query
    // bookkeeping), answered by as many workers as `step`.
    let stream = Arc::new(
        session
            .declare_subscriber(keys.stream_requests())
            .wait()
            .map_err(z)?,
    );
    for _ in 0..shared.opts.step_workers.max(1) {
        let (stream, shared, session) = (stream.clone(), shared.clone(), session.clone());
        threads.push(std::thread::spawn(move || {
            while let Ok(sample) = stream.recv() {
                answer_stream(&shared, &session, &sample);
            }
        }));
    }
    let _token = session
        .liveliness()
        .declare_token(keys.alive())
        .wait()
        .map_err(z)?;
    eprintln!(
        "vpp-bridge: serving {} ({} envs per session, protocol v{VERSION})",
        keys.base, shared.opts.num_envs
    );
    for t in threads {
        let _ = t.join();
    }
    Ok(())
}

/// The client chunk of a request key; a key whose client chunk is no valid name (a wildcard
/// selector, say) is `bad_request`: a session is never bound to a pattern.
fn client_of<'k>(shared: &Shared, key: &'k str) -> Result<&'k str, Failure> {
    shared.keys.client_of(key).ok_or_else(|| {
        Failure(
            ErrorCode::BadRequest,
            format!("key {key} names no client (…/client/<[A-Za-z0-9_-]+>/…)"),
        )
    })
}

/// Answers a query: [`respond`], then the reply (a reply takes the congestion control of its
/// query; the clients ask with `Block`). `per_client`: the key names a client, handed to the
/// handler (else it gets "").
fn answer(shared: &Shared, query: &Query, handler: Handler, per_client: bool) {
    let key = query.key_expr().as_str();
    let bytes = respond(query.payload().map(|p| p.to_bytes()).as_deref(), |msg| {
        let client = if per_client {
            client_of(shared, key)?
        } else {
            ""
        };
        handler(shared, client, msg)
    });
    send_reply(query, bytes);
}

fn send_reply(query: &Query, bytes: Vec<u8>) {
    // Express: a reply is one message somebody waits for, so it skips Zenoh's batching.
    if let Err(e) = query
        .reply(query.key_expr().clone(), bytes)
        .express(true)
        .wait()
    {
        eprintln!("vpp-bridge: reply to {} failed: {e}", query.key_expr());
    }
}

/// Answers one step-stream publication: [`respond`] with the client and session key of its
/// key, then a publication on that session's reply key (`PROTOCOL.md` "Step stream").
fn answer_stream(shared: &Shared, session: &Session, sample: &Sample) {
    let key = sample.key_expr().as_str();
    let Some((client, stream_key)) = shared.keys.stream_of(key) else {
        // The subscription is `client/*/stream/*/request`: only chunks that are no names get
        // here, and there is no reply key to answer on.
        eprintln!("vpp-bridge: step-stream key {key} names no client and session key");
        return;
    };
    let bytes = respond(Some(&*sample.payload().to_bytes()), |msg| {
        handle_stream(shared, client, stream_key, msg)
    });
    let reply_key = match shared.keys.client(client) {
        Ok(k) => k.stream_reply(stream_key),
        Err(_) => return,
    };
    if let Err(e) = session
        .put(reply_key, bytes)
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
    {
        eprintln!("vpp-bridge: step-stream reply on {key} failed: {e}");
    }
}

/// Request bytes → the request, or the error reply of an undecodable one.
fn decode_request(payload: Option<&[u8]>) -> Result<Message, Message> {
    let Some(bytes) = payload else {
        return Err(Message::error(
            0,
            ErrorCode::Malformed,
            "empty request payload",
        ));
    };
    Message::decode(bytes).map_err(|e| {
        let code = match e {
            crate::codec::DecodeError::Version { .. } => ErrorCode::Version,
            _ => ErrorCode::Malformed,
        };
        // The request id sits at bytes 8..16 whenever the header arrived whole.
        let seq = bytes
            .get(8..16)
            .and_then(|s| s.try_into().ok())
            .map_or(0, u64::from_le_bytes);
        Message::error(seq, code, e.to_string())
    })
}

/// Runs `handler` on `msg`: its reply with the request's `seq`, or the error reply of its
/// failure or panic.
fn run_handler(
    msg: &Message,
    handler: impl FnOnce(&Message) -> Result<Message, Failure>,
) -> Message {
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| handler(msg)));
    match result {
        Ok(Ok(mut reply)) => {
            reply.seq = msg.seq;
            reply
        }
        Ok(Err(Failure(code, text))) => Message::error(msg.seq, code, text),
        Err(_) => Message::error(msg.seq, ErrorCode::Internal, "handler panicked"),
    }
}

/// A reply's bytes, with the server's time since `start` in its `server_ns`.
fn finish(mut reply: Message, start: Instant) -> Vec<u8> {
    let ns = u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX);
    reply.push("server_ns", vec![], Data::U64(vec![ns]));
    reply.encode().unwrap_or_else(|e| {
        Message::error(
            reply.seq,
            ErrorCode::Internal,
            format!("reply not encodable: {e}"),
        )
        .encode()
        .unwrap_or_default()
    })
}

/// Request bytes → reply bytes: decode, dispatch to `handler`, encode, with the server's time
/// for all of it in the reply's `server_ns` (so a client can split a round trip into the
/// server's work and the wire). Never panics out: a panic in a handler becomes an error reply.
fn respond(
    payload: Option<&[u8]>,
    handler: impl FnOnce(&Message) -> Result<Message, Failure>,
) -> Vec<u8> {
    let start = Instant::now();
    let reply = match decode_request(payload) {
        Err(e) => e,
        Ok(msg) => run_handler(&msg, handler),
    };
    finish(reply, start)
}

fn expect(msg: &Message, kind: Kind) -> Result<(), Failure> {
    expect_one_of(msg, &[kind])
}

/// [`expect`] for a key that takes several kinds.
fn expect_one_of(msg: &Message, kinds: &[Kind]) -> Result<(), Failure> {
    if !kinds.contains(&msg.kind) {
        let takes: Vec<String> = kinds.iter().map(|k| format!("{k:?}")).collect();
        return Err(Failure(
            ErrorCode::WrongKind,
            format!(
                "got a {:?} message, this key takes {}",
                msg.kind,
                takes.join(" or ")
            ),
        ));
    }
    Ok(())
}

fn info_json(opts: &ServerOptions, keys: &ServerKeys) -> String {
    let spec = &opts.spec;
    let (low, high) = spec.action_bounds();
    let (obs_low, obs_high) = spec.obs_bounds();
    serde_json::json!({
        "protocol": VERSION,
        "server": opts.name,
        "namespace": opts.namespace,
        "key": keys.base,
        "bridge_version": env!("CARGO_PKG_VERSION"),
        "num_envs": opts.num_envs,
        "obs_dim": spec.obs_dim(),
        "act_dim": spec.action_dim(),
        "action_low": low,
        "action_high": high,
        "obs_version": env_core::env::OBS_VERSION,
        "obs_names": env_core::env::obs_names(spec.obs_layout()),
        "obs_low": obs_low,
        "obs_high": obs_high,
        "dt": spec.spec.dt_ctrl,
        "reward_terms": RewardTerm::NAMES,
        "gait_stats": env_core::env::GAIT_STAT_NAMES,
        "end_reasons": env_core::env::EndReason::NAMES,
        "reflex_params": ReflexParams::NAMES,
        "reflex_defaults": spec.spec.model.reflex.to_vec(),
        "eval_metrics": METRIC_NAMES,
        "study_measures": env_core::optimize::study::MEASURE_NAMES,
        "chunk_steps": opts.chunk_steps,
        "max_sessions": opts.max_sessions,
        "max_sessions_per_client": opts.max_sessions_per_client,
        "max_eval_seconds": opts.max_eval_seconds,
        "step_stream": true,
        "spec": serde_json::from_str::<serde_json::Value>(&spec.spec.to_json()).unwrap_or_default(),
    })
    .to_string()
}

fn handle_info(shared: &Shared, _client: &str, msg: &Message) -> Result<Message, Failure> {
    expect(msg, Kind::InfoRequest)?;
    Ok(Message::new(Kind::InfoReply, 0).with_str("info", shared.info.clone()))
}

/// The session token of `msg` (`u8[16]`), if present.
fn token_of(msg: &Message) -> Result<Option<Token>, Failure> {
    Ok(msg
        .u8_array("session", &[TOKEN_BYTES as u32])?
        .map(|t| t.try_into().unwrap_or([0; TOKEN_BYTES])))
}

fn required_token(msg: &Message) -> Result<Token, Failure> {
    token_of(msg)?.ok_or_else(|| {
        Failure(
            ErrorCode::BadRequest,
            "missing field \"session\" (the token of the reset reply)".into(),
        )
    })
}

/// `count` bytes from the operating system's CSPRNG.
fn random_bytes<const N: usize>() -> Result<[u8; N], Failure> {
    let mut b = [0u8; N];
    getrandom::fill(&mut b).map_err(|e| {
        Failure(
            ErrorCode::Internal,
            format!("no random bytes from the OS: {e}"),
        )
    })?;
    Ok(b)
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The session of `token` if `client` opened it: `no_session` when no session has it (never
/// issued, closed or evicted), `forbidden` when another client opened it.
fn owned(
    shared: &Shared,
    client: &str,
    token: &Token,
) -> Result<Arc<Mutex<ClientSession>>, Failure> {
    let map = lock(&shared.sessions);
    let e = map.get(token).ok_or_else(|| {
        Failure(
            ErrorCode::NoSession,
            "no session has this token (never issued, closed or evicted): reset without \
             \"session\" to open one"
                .into(),
        )
    })?;
    if e.owner != client {
        return Err(Failure(
            ErrorCode::Forbidden,
            format!("the session was opened by another client, not {client:?}"),
        ));
    }
    Ok(e.slot.clone())
}

/// Makes room for one more session of `client`: `limit` when it holds its share; past
/// `max_sessions`, evicts the least recently used session of the client holding the most.
fn make_room(
    shared: &Shared,
    map: &mut HashMap<Token, Entry>,
    client: &str,
) -> Result<(), Failure> {
    let per_client = shared.opts.max_sessions_per_client.max(1);
    let mut counts: HashMap<&str, usize> = HashMap::new();
    for e in map.values() {
        *counts.entry(e.owner.as_str()).or_default() += 1;
    }
    if counts.get(client).copied().unwrap_or(0) >= per_client {
        return Err(Failure(
            ErrorCode::Limit,
            format!(
                "client {client:?} holds {per_client} sessions, the most one client may \
                 (max_sessions_per_client): close one first"
            ),
        ));
    }
    while map.len() >= shared.opts.max_sessions.max(1) {
        let most = map.values().map(|e| e.owner.as_str()).fold(
            HashMap::<&str, usize>::new(),
            |mut c, o| {
                *c.entry(o).or_default() += 1;
                c
            },
        );
        let top = most.values().copied().max().unwrap_or(0);
        let victim = map
            .iter()
            .filter(|(_, e)| most.get(e.owner.as_str()) == Some(&top))
            .min_by_key(|(_, e)| lock(&e.slot).last_used)
            .map(|(t, _)| *t);
        match victim {
            Some(t) => map.remove(&t),
            None => break,
        };
    }
    Ok(())
}

fn handle_reset(shared: &Shared, client: &str, msg: &Message) -> Result<Message, Failure> {
    expect(msg, Kind::ResetRequest)?;
    let token = token_of(msg)?;
    let n = shared.opts.num_envs;
    if msg.scalar_u64("close")? == Some(1) {
        let token = required_token(msg)?;
        let old = {
            let mut map = lock(&shared.sessions);
            match map.get(&token) {
                None => None,
                Some(e) if e.owner != client => {
                    return Err(Failure(
                        ErrorCode::Forbidden,
                        format!("the session was opened by another client, not {client:?}"),
                    ))
                }
                Some(_) => map.remove(&token),
            }
        };
        if let Some(old) = old {
            flush_chunk(&mut lock(&old.slot));
        }
        return Ok(Message::new(Kind::Ack, 0));
    }
    let mode = match msg.scalar_u64("autoreset")?.unwrap_or(0) {
        0 => AutoresetMode::NextStep,
        1 => AutoresetMode::SameStep,
        2 => AutoresetMode::Disabled,
        m => {
            return Err(Failure(
                ErrorCode::BadRequest,
                format!("autoreset = {m} must be 0 (next step), 1 (same step) or 2 (disabled)"),
            ))
        }
    };
    let seeds: Vec<Option<u64>> = match msg.u64_array("seeds", &[n as u32])? {
        Some(_) if msg.field("seed").is_some() => {
            return Err(Failure(
                ErrorCode::BadRequest,
                "fields \"seed\" and \"seeds\" given together: send one of them (\"seed\": \
                 env i gets seed + i; \"seeds\": one seed per env, with \"seeds_set\")"
                    .into(),
            ))
        }
        Some(s) => {
            let mask = msg.u8_array("seeds_set", &[n as u32])?;
            s.iter()
                .enumerate()
                .map(|(i, &v)| (mask.is_none_or(|m| m[i] != 0)).then_some(v))
                .collect()
        }
        None => {
            let seed = msg.scalar_u64("seed")?;
            (0..n)
                .map(|i| seed.map(|s| s.wrapping_add(i as u64)))
                .collect()
        }
    };
    let (token, slot) = match token {
        Some(t) => {
            let slot = owned(shared, client, &t)?;
            {
                let mut s = lock(&slot);
                if s.env.autoreset_mode() != mode {
                    flush_chunk(&mut s);
                    s.env = BatchEnv::new(shared.opts.spec.clone(), n, mode, shared.opts.threads)?;
                    s.episodes = vec![0; n];
                }
            }
            (t, slot)
        }
        None => open_session(shared, client, mode)?,
    };
    let mut s = lock(&slot);
    flush_chunk(&mut s);
    s.env.reset_with(&seeds)?;
    s.last_used = Instant::now();
    s.steps = 0;
    let o = s.env.obs_dim() as u32;
    Ok(Message::new(Kind::ResetReply, 0)
        .with(
            "obs",
            vec![n as u32, o],
            Data::F32(s.env.buffers.obs.clone()),
        )
        .with(
            "session",
            vec![TOKEN_BYTES as u32],
            Data::U8(token.to_vec()),
        )
        .with_str("key", s.key.clone()))
}

/// A new session of `client`: a fresh token and key id, its rollout publishers, a place in
/// the table ([`make_room`]).
fn open_session(
    shared: &Shared,
    client: &str,
    mode: AutoresetMode,
) -> Result<(Token, Arc<Mutex<ClientSession>>), Failure> {
    let n = shared.opts.num_envs;
    // Refused before anything is built (checked again, atomically, by `make_room`).
    let held = lock(&shared.sessions)
        .values()
        .filter(|e| e.owner == client)
        .count();
    if held >= shared.opts.max_sessions_per_client.max(1) {
        make_room(shared, &mut lock(&shared.sessions), client)?;
    }
    let token: Token = random_bytes()?;
    let key = hex(&random_bytes::<8>()?);
    let env = BatchEnv::new(shared.opts.spec.clone(), n, mode, shared.opts.threads)?;
    let rollouts = match &shared.zenoh {
        Some(z) => {
            let keys = shared
                .keys
                .client(client)
                .map_err(|e| Failure(ErrorCode::BadRequest, e.to_string()))?;
            Some(Rollouts::declare(z, &keys, &key)?)
        }
        None => None,
    };
    let slot = Arc::new(Mutex::new(ClientSession {
        key,
        rollouts,
        env,
        last_used: Instant::now(),
        steps: 0,
        episodes: vec![0; n],
        chunk: None,
    }));
    let mut map = lock(&shared.sessions);
    make_room(shared, &mut map, client)?;
    map.insert(
        token,
        Entry {
            owner: client.to_string(),
            slot: slot.clone(),
        },
    );
    Ok((token, slot))
}

/// Publishes the open chunk of `s`, if it has rows.
fn flush_chunk(s: &mut ClientSession) {
    let n = s.env.len();
    if let (Some(c), Some(r)) = (s.chunk.take(), s.rollouts.as_mut()) {
        if c.rows > 0 {
            r.publish(true, c.message(&s.key, n));
        }
    }
}

fn bools(v: &[bool]) -> Data {
    Data::U8(v.iter().map(|&b| u8::from(b)).collect())
}

fn handle_step(shared: &Shared, client: &str, msg: &Message) -> Result<Message, Failure> {
    expect(msg, Kind::StepRequest)?;
    let token = required_token(msg)?;
    let slot = owned(shared, client, &token)?;
    step_session(shared, &slot, msg)
}

/// The step stream takes a `StepRequest` of a session of the key's client whose key id the
/// stream key names (another session's token is `forbidden`) and answers an `InfoRequest`
/// with an `Ack`: the ping a client sends until the path works both ways.
fn handle_stream(
    shared: &Shared,
    client: &str,
    stream_key: &str,
    msg: &Message,
) -> Result<Message, Failure> {
    match msg.kind {
        Kind::InfoRequest => Ok(Message::new(Kind::Ack, 0)),
        Kind::StepRequest => {
            let token = required_token(msg)?;
            let slot = owned(shared, client, &token)?;
            if lock(&slot).key != stream_key {
                return Err(Failure(
                    ErrorCode::Forbidden,
                    format!("the token is not that of the session of stream key {stream_key}"),
                ));
            }
            step_session(shared, &slot, msg)
        }
        k => Err(Failure(
            ErrorCode::WrongKind,
            format!("got a {k:?} message, the step stream takes StepRequest or InfoRequest"),
        )),
    }
}

/// Steps the session in `slot` with the `actions` of `msg`.
fn step_session(
    shared: &Shared,
    slot: &Mutex<ClientSession>,
    msg: &Message,
) -> Result<Message, Failure> {
    let mut s = lock(slot);
    let (n, a, o) = (s.env.len(), s.env.act_dim(), s.env.obs_dim());
    let actions = msg.f32_array("actions", &[n as u32, a as u32])?;
    s.env.step(actions)?;
    s.last_used = Instant::now();
    s.steps += 1;
    publish_rollouts(&shared.opts, &mut s);
    let b = &s.env.buffers;
    let (n32, o32) = (n as u32, o as u32);
    let mut m = Message::new(Kind::StepReply, 0)
        .with("obs", vec![n32, o32], Data::F32(b.obs.clone()))
        .with("reward", vec![n32], Data::F64(b.reward.clone()))
        .with("terminated", vec![n32], bools(&b.terminated))
        .with("truncated", vec![n32], bools(&b.truncated))
        .with("reason", vec![n32], Data::U8(b.reason.clone()))
        .with(
            "terms",
            vec![n32, RewardTerm::COUNT as u32],
            Data::F64(b.terms.clone()),
        )
        .with("stride_done", vec![n32], bools(&b.stride_done))
        .with("was_reset", vec![n32], bools(&b.was_reset))
        .with(
            "episode_return",
            vec![n32],
            Data::F64(b.episode_return.clone()),
        )
        .with(
            "episode_length",
            vec![n32],
            Data::U64(b.episode_length.clone()),
        )
        .with(
            "gait",
            vec![n32, GAIT_STATS as u32],
            Data::F64(b.gait.clone()),
        );
    if b.has_final.iter().any(|&h| h) {
        // The rows of envs that did not end in this step are zero (BatchBuffers::final_obs).
        m.push("has_final", vec![n32], bools(&b.has_final));
        m.push("final_obs", vec![n32, o32], Data::F32(b.final_obs.clone()));
    }
    Ok(m)
}

/// Records the step in the session's open chunk (opening one when somebody subscribes to its
/// chunk key) and publishes full chunks and the summaries of ended episodes.
fn publish_rollouts(opts: &ServerOptions, s: &mut ClientSession) {
    let ClientSession {
        env,
        chunk,
        episodes,
        rollouts,
        key,
        steps,
        ..
    } = s;
    let Some(r) = rollouts.as_mut() else {
        return;
    };
    if chunk.is_none() && r.has_chunk_subscribers() {
        *chunk = Some(ChunkBuf::new(*steps - 1));
    }
    if let Some(c) = chunk.as_mut() {
        c.push(env);
        if c.rows >= opts.chunk_steps {
            r.publish(true, c.message(key, env.len()));
            *chunk = None;
        }
    }
    let b = &env.buffers;
    for (i, episode) in episodes.iter_mut().enumerate() {
        if b.terminated[i] || b.truncated[i] {
            let m = Message::new(Kind::Episode, 0)
                .with_str("key", key.clone())
                .with("env", vec![], Data::U32(vec![i as u32]))
                .with("episode", vec![], Data::U64(vec![*episode]))
                .with(
                    "episode_return",
                    vec![],
                    Data::F64(vec![b.episode_return[i]]),
                )
                .with(
                    "episode_length",
                    vec![],
                    Data::U64(vec![b.episode_length[i]]),
                )
                .with(
                    "terminated",
                    vec![],
                    Data::U8(vec![u8::from(b.terminated[i])]),
                )
                .with("reason", vec![], Data::U8(vec![b.reason[i]]))
                .with(
                    "gait",
                    vec![GAIT_STATS as u32],
                    Data::F64(b.gait[i * GAIT_STATS..(i + 1) * GAIT_STATS].to_vec()),
                );
            *episode += 1;
            r.publish(false, m);
        }
    }
}

/// Decodes and admits an eval or measure request of the client of its key: answered at once when it is
/// bad or the client's work in flight plus its own would pass `max_eval_seconds`; else
/// counted in and handed to the eval worker.
fn admit_eval(shared: &Shared, query: &Query) -> Option<EvalJob> {
    let start = Instant::now();
    let payload = query.payload().map(|p| p.to_bytes());
    let msg = match decode_request(payload.as_deref()) {
        Ok(m) => m,
        Err(e) => {
            send_reply(query, finish(e, start));
            return None;
        }
    };
    let key = query.key_expr().as_str();
    let admitted = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let client = client_of(shared, key)?;
        expect_one_of(&msg, &[Kind::EvalRequest, Kind::MeasureRequest])?;
        let (k, params) = msg.f64_rows("params", ReflexParams::COUNT as u32)?;
        if k > eval::MAX_CANDIDATES {
            return Err(Failure(
                ErrorCode::BadRequest,
                format!(
                    "{k} candidates in one request (at most {})",
                    eval::MAX_CANDIDATES
                ),
            ));
        }
        let spec = &shared.opts.spec.spec;
        let bad = |e| Failure(ErrorCode::BadRequest, e);
        let (work, seconds_each) = if msg.kind == Kind::MeasureRequest {
            let settings =
                MeasureSettings::of_request(&msg, &spec.model, &spec.sim).map_err(bad)?;
            let seconds = settings.seconds_per_gait();
            (EvalWork::Measure(settings), seconds)
        } else {
            let settings = EvalSettings::of_request(&msg, &spec.model, &spec.sim).map_err(bad)?;
            let seconds = settings.objective.sim_seconds;
            (EvalWork::Eval(settings), seconds)
        };
        let seconds = k as f64 * seconds_each;
        // Simulated milliseconds, whole: sums and differences stay exact.
        let cost_ms = (seconds * 1000.0).ceil() as u64;
        let cap = shared.opts.max_eval_seconds;
        let mut in_flight = lock(&shared.eval_in_flight);
        let busy = in_flight.get(client).copied().unwrap_or(0);
        if cap > 0.0 && busy > 0 && (busy + cost_ms) as f64 > cap * 1000.0 {
            return Err(Failure(
                ErrorCode::Limit,
                format!(
                    "client {client:?} has {} s of eval work in flight; {} s more would pass \
                     max_eval_seconds = {cap}: wait for a reply first",
                    busy as f64 / 1000.0,
                    cost_ms as f64 / 1000.0
                ),
            ));
        }
        *in_flight.entry(client.to_string()).or_default() += cost_ms;
        Ok((client.to_string(), cost_ms, work, params.to_vec()))
    }));
    match admitted {
        Ok(Ok((client, cost_ms, work, params))) => Some(EvalJob {
            query: query.clone(),
            start,
            seq: msg.seq,
            client,
            cost_ms,
            work,
            params,
        }),
        Ok(Err(Failure(code, text))) => {
            send_reply(query, finish(Message::error(msg.seq, code, text), start));
            None
        }
        Err(_) => {
            let e = Message::error(msg.seq, ErrorCode::Internal, "eval admission panicked");
            send_reply(query, finish(e, start));
            None
        }
    }
}

/// Walks an admitted eval request, releases its work from its client's count and answers it.
fn run_eval(shared: &Shared, job: EvalJob) {
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match &job.work {
        EvalWork::Eval(settings) => settings.evaluate_all(&job.params).map(|r| eval::reply(&r)),
        EvalWork::Measure(settings) => settings
            .measure_all(&job.params)
            .map(|rows| measure::reply(&rows)),
    }));
    let mut reply = match result {
        Ok(Ok(reply)) => reply,
        Ok(Err(e)) => Message::error(job.seq, ErrorCode::Env, e),
        Err(_) => Message::error(job.seq, ErrorCode::Internal, "eval panicked"),
    };
    reply.seq = job.seq;
    // Released before the reply goes out: a client that sends its next request on receiving
    // this reply finds the work already gone from its count.
    {
        let mut in_flight = lock(&shared.eval_in_flight);
        if let Some(busy) = in_flight.get_mut(&job.client) {
            *busy = busy.saturating_sub(job.cost_ms);
            if *busy == 0 {
                in_flight.remove(&job.client);
            }
        }
    }
    send_reply(&job.query, finish(reply, job.start));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A server's state without Zenoh: handlers run on it directly.
    fn shared(num_envs: usize) -> Shared {
        limited(num_envs, 4, 4)
    }

    fn limited(num_envs: usize, max_sessions: usize, per_client: usize) -> Shared {
        let opts = ServerOptions {
            namespace: "test".into(),
            name: "s0".into(),
            num_envs,
            spec: env_core::env::EnvSpec::default()
                .validate()
                .expect("default spec"),
            threads: Some(1),
            chunk_steps: 0,
            max_sessions,
            max_sessions_per_client: per_client,
            max_eval_seconds: 0.0,
            step_workers: 1,
        };
        Shared {
            info: String::new(),
            keys: ServerKeys::new(&opts.namespace, &opts.name).expect("keys"),
            opts,
            zenoh: None,
            sessions: Mutex::new(HashMap::new()),
            eval_in_flight: Mutex::new(HashMap::new()),
        }
    }

    fn reset_request(fields: &[(&str, Vec<u32>, Data)]) -> Message {
        fields.iter().fold(
            Message::new(Kind::ResetRequest, 1),
            |m, (name, shape, data)| m.with(name, shape.clone(), data.clone()),
        )
    }

    #[test]
    fn seed_and_seeds_together_are_a_bad_request_not_a_silent_choice() {
        let s = shared(2);
        let seed = ("seed", vec![], Data::U64(vec![3]));
        let seeds = ("seeds", vec![2], Data::U64(vec![5, 6]));
        let Err(Failure(code, text)) =
            handle_reset(&s, "c", &reset_request(&[seed.clone(), seeds.clone()]))
        else {
            panic!("seed and seeds together were accepted");
        };
        assert_eq!(code, ErrorCode::BadRequest);
        assert!(text.contains("send one of them"), "{text}");
        assert!(
            lock(&s.sessions).is_empty(),
            "a rejected reset made a session"
        );
        // Either alone is fine, and seeds = [seed, seed + 1] is the same reset as seed.
        let obs = |m: Message| match m.field("obs").map(|f| &f.data) {
            Some(Data::F32(v)) => v.clone(),
            other => panic!("no obs: {other:?}"),
        };
        let by_seed = obs(handle_reset(&s, "c", &reset_request(&[seed])).expect("seed"));
        let pair = ("seeds", vec![2], Data::U64(vec![3, 4]));
        let by_seeds = obs(handle_reset(&s, "c", &reset_request(&[pair])).expect("seeds"));
        assert_eq!(by_seed, by_seeds);
        assert!(handle_reset(&s, "c", &reset_request(&[seeds])).is_ok());
    }

    fn token(m: &Message) -> Vec<u8> {
        match m.field("session").map(|f| &f.data) {
            Some(Data::U8(v)) if v.len() == TOKEN_BYTES => v.clone(),
            other => panic!("no token: {other:?} in {m:?}"),
        }
    }

    fn with_token(kind: Kind, token: &[u8]) -> Message {
        Message::new(kind, 2).with(
            "session",
            vec![TOKEN_BYTES as u32],
            Data::U8(token.to_vec()),
        )
    }

    fn step(s: &Shared, client: &str, token: &[u8]) -> Result<Message, Failure> {
        let a = s.opts.spec.action_dim() as u32;
        let n = s.opts.num_envs as u32;
        let m = with_token(Kind::StepRequest, token).with(
            "actions",
            vec![n, a],
            Data::F32(vec![0.0; (n * a) as usize]),
        );
        handle_step(s, client, &m)
    }

    fn code(r: Result<Message, Failure>) -> ErrorCode {
        match r {
            Err(Failure(c, _)) => c,
            Ok(m) => panic!("accepted: {:?}", m.kind),
        }
    }

    #[test]
    fn only_the_client_that_opened_a_session_steps_resets_or_closes_it() {
        let s = shared(1);
        let opened = handle_reset(&s, "alice", &reset_request(&[])).expect("reset");
        let t = token(&opened);
        let key = opened.text("key").expect("text").expect("key").to_string();
        assert_eq!(key.len(), 16, "a 64-bit key id in hex: {key}");
        assert!(!key.contains(&hex(&t[..8])), "the key id is not the token");
        let other = token(&handle_reset(&s, "alice", &reset_request(&[])).expect("reset"));
        assert_ne!(t, other, "every session its own token");

        assert_eq!(code(step(&s, "bob", &t)), ErrorCode::Forbidden);
        let reset = with_token(Kind::ResetRequest, &t);
        assert_eq!(code(handle_reset(&s, "bob", &reset)), ErrorCode::Forbidden);
        let close = with_token(Kind::ResetRequest, &t).with("close", vec![], Data::U8(vec![1]));
        assert_eq!(code(handle_reset(&s, "bob", &close)), ErrorCode::Forbidden);
        let mut forged = t.clone();
        forged[0] ^= 1;
        assert_eq!(code(step(&s, "alice", &forged)), ErrorCode::NoSession);
        let on_stream = with_token(Kind::StepRequest, &t);
        let other_key = "0000000000000000";
        assert_eq!(
            code(handle_stream(&s, "alice", other_key, &on_stream)),
            ErrorCode::Forbidden,
            "a token on the stream key of another session"
        );

        // None of that touched alice's session: it steps, resets with its token, closes.
        assert_eq!(step(&s, "alice", &t).expect("step").kind, Kind::StepReply);
        handle_reset(&s, "alice", &reset).expect("reset with the token");
        assert_eq!(
            handle_reset(&s, "alice", &close).expect("close").kind,
            Kind::Ack
        );
        assert_eq!(code(step(&s, "alice", &t)), ErrorCode::NoSession);
    }

    #[test]
    fn a_greedy_client_hits_its_cap_and_evicts_only_its_own_sessions() {
        let s = limited(1, 4, 3);
        let bob = token(&handle_reset(&s, "bob", &reset_request(&[])).expect("bob"));
        let greedy: Vec<Vec<u8>> = (0..3)
            .map(|_| token(&handle_reset(&s, "greedy", &reset_request(&[])).expect("greedy")))
            .collect();
        assert_eq!(
            code(handle_reset(&s, "greedy", &reset_request(&[]))),
            ErrorCode::Limit
        );
        // The server is full (4): a new client's session evicts the greediest client's least
        // recently used one, not bob's.
        step(&s, "greedy", &greedy[0]).expect("greedy[0] used last");
        let carol = token(&handle_reset(&s, "carol", &reset_request(&[])).expect("carol"));
        assert_eq!(lock(&s.sessions).len(), 4);
        assert_eq!(step(&s, "bob", &bob).expect("bob").kind, Kind::StepReply);
        assert_eq!(
            step(&s, "carol", &carol).expect("carol").kind,
            Kind::StepReply
        );
        assert_eq!(code(step(&s, "greedy", &greedy[1])), ErrorCode::NoSession);
        assert!(step(&s, "greedy", &greedy[0]).is_ok() && step(&s, "greedy", &greedy[2]).is_ok());
    }

    #[test]
    fn the_eval_queue_serves_a_newcomer_before_another_clients_backlog() {
        let mut q = FairQueue::default();
        for job in ["g1", "g2", "g3"] {
            q.push("greedy", job);
        }
        assert_eq!(q.pop(), Some(("greedy".into(), "g1")));
        // Arriving while g1 walks, with g2 and g3 queued: next, not last.
        q.push("other", "o1");
        q.push("other", "o2");
        let order: Vec<_> = std::iter::from_fn(|| q.pop()).map(|(_, j)| j).collect();
        assert_eq!(
            order,
            ["o1", "g2", "o2", "g3"],
            "alternating, each client in order"
        );
        assert!(q.waiting.is_empty(), "no client left behind");
        // Two newcomers: arrival order.
        q.push("b", "b1");
        q.push("a", "a1");
        assert_eq!(q.pop(), Some(("b".into(), "b1")));
    }
}
