//! PROTOCOL.md against a real server: its tables (kinds, symbols, the field table of every kind,
//! the `info` JSON keys, the error codes) are parsed, and every message a server inside this
//! process sends (info, reset, step over the queryable and the step stream with a same-step
//! autoreset, eval, measure, error replies, pings, rollout chunks and episodes) is checked against them:
//! each field documented for its kind, with the documented dtype and dimensions (the symbols
//! resolved from `info`), each field the document says is always sent present, each documented
//! field seen at least once. Request fields are checked the other way: each documented dtype is
//! accepted, every other one is `bad_request`, and a required field is required.
//!
//! The server listens on a free loopback port with scouting off (`server::spawn`); the client
//! connects to it explicitly.

mod common;

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::time::{Duration, Instant};

use env_core::env::{EnvSpec, GAIT_STAT_NAMES};
use vpp_bridge::client::{discover, open_client};
use vpp_bridge::codec::{Data, Dtype, ErrorCode, Kind, Message};
use vpp_bridge::keys::{ClientKeys, ServerKeys};
use vpp_bridge::server::{spawn, ServerOptions};
use zenoh::qos::CongestionControl;
use zenoh::query::ConsolidationMode;
use zenoh::{Session, Wait};

use common::free_port;

const DOC: &str = include_str!("../PROTOCOL.md");
const NS: &str = "protodoc";
const ENVS: usize = 2;
const CHUNK_STEPS: usize = 4;
/// Steps of the same-step session at most.
const MAX_STEPS: usize = 400;

// ---- the document ---------------------------------------------------------------------------

/// A markdown table and the heading above it.
struct Table {
    heading: String,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

fn cells(line: &str) -> Vec<String> {
    let inner = line.trim().trim_start_matches('|');
    let inner = inner.strip_suffix('|').unwrap_or(inner);
    inner.split('|').map(|c| c.trim().to_string()).collect()
}

fn tables(doc: &str) -> Vec<Table> {
    let mut out: Vec<Table> = Vec::new();
    let mut heading = String::new();
    let mut in_table = false;
    for line in doc.lines() {
        let t = line.trim();
        if t.starts_with('#') {
            heading = t.trim_start_matches('#').trim().to_string();
        }
        if !t.starts_with('|') {
            in_table = false;
            continue;
        }
        let row = cells(t);
        if !in_table {
            out.push(Table {
                heading: heading.clone(),
                header: row,
                rows: Vec::new(),
            });
            in_table = true;
        } else if !row
            .iter()
            .all(|c| c.chars().all(|ch| ch == '-' || ch == ':'))
        {
            out.last_mut().expect("a table").rows.push(row);
        }
    }
    out
}

/// The spans between backticks of `s`, in order.
fn ticked(s: &str) -> Vec<String> {
    s.split('`')
        .enumerate()
        .filter(|(i, _)| i % 2 == 1)
        .map(|(_, t)| t.to_string())
        .collect()
}

/// The one backticked name of a table cell.
fn name_of(cell: &str) -> String {
    match ticked(cell).as_slice() {
        [n] => n.clone(),
        _ => panic!("PROTOCOL.md: cell {cell:?} should hold one `name`"),
    }
}

#[derive(Clone, Debug, PartialEq)]
enum Dim {
    Lit(u32),
    Sym(String),
}

/// A documented type: `f32[N, O]`, `u64/u32/u8`, `text`.
#[derive(Clone, Debug)]
struct Type {
    dtypes: Vec<Dtype>,
    /// `None` for text.
    dims: Option<Vec<Dim>>,
}

fn dtype_of(name: &str) -> Dtype {
    match name {
        "f32" => Dtype::F32,
        "f64" => Dtype::F64,
        "u8" => Dtype::U8,
        "u32" => Dtype::U32,
        "u64" => Dtype::U64,
        "i64" => Dtype::I64,
        "text" => Dtype::Str,
        _ => panic!("PROTOCOL.md: unknown dtype {name:?}"),
    }
}

fn dims_of(s: &str) -> Vec<Dim> {
    s.split(',')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .map(|d| match d.parse() {
            Ok(n) => Dim::Lit(n),
            Err(_) => Dim::Sym(d.to_string()),
        })
        .collect()
}

fn type_of(cell: &str) -> Type {
    let [t] = ticked(cell).try_into().unwrap_or_else(|v: Vec<String>| {
        panic!("PROTOCOL.md: type cell {cell:?} should hold one `type`, has {v:?}")
    });
    let (base, dims) = match t.split_once('[') {
        Some((b, rest)) => (
            b,
            dims_of(
                rest.strip_suffix(']')
                    .unwrap_or_else(|| panic!("{t:?}: no ]")),
            ),
        ),
        None => (t.as_str(), Vec::new()),
    };
    let dtypes: Vec<Dtype> = base.split('/').map(dtype_of).collect();
    let text = dtypes.contains(&Dtype::Str);
    assert!(
        !text || (dtypes.len() == 1 && dims.is_empty()),
        "PROTOCOL.md: {t:?}: text takes no other dtype and no dims"
    );
    Type {
        dtypes,
        dims: (!text).then_some(dims),
    }
}

#[derive(Clone, Debug)]
struct FieldDoc {
    name: String,
    ty: Type,
    /// `always` / `required` (true) or `optional` (false).
    always: bool,
}

#[derive(Debug)]
struct KindRow {
    code: u8,
    direction: String,
    fields: Vec<String>,
}

struct Doc {
    kinds: BTreeMap<String, KindRow>,
    /// Field tables by kind name; "Every reply" for the fields of every reply.
    fields: HashMap<String, Vec<FieldDoc>>,
    /// symbol → meaning.
    symbols: BTreeMap<String, String>,
    /// `info` JSON key → JSON type.
    info: BTreeMap<String, String>,
    /// error code → name.
    errors: BTreeMap<u32, String>,
}

const EVERY_REPLY: &str = "Every reply";

impl Doc {
    fn parse(doc: &str) -> Doc {
        let mut d = Doc {
            kinds: BTreeMap::new(),
            fields: HashMap::new(),
            symbols: BTreeMap::new(),
            info: BTreeMap::new(),
            errors: BTreeMap::new(),
        };
        for t in tables(doc) {
            let header: Vec<&str> = t.header.iter().map(String::as_str).collect();
            match header.as_slice() {
                ["kind", "code", "direction", "fields"] => {
                    for r in &t.rows {
                        let fields = if r[3] == "–" {
                            Vec::new()
                        } else {
                            r[3].split(',').map(name_of).collect()
                        };
                        let code = r[1].parse().unwrap_or_else(|e| panic!("{r:?}: {e}"));
                        let row = KindRow {
                            code,
                            direction: r[2].clone(),
                            fields,
                        };
                        assert!(d.kinds.insert(r[0].clone(), row).is_none(), "{r:?} twice");
                    }
                }
                ["symbol", "meaning"] => {
                    for r in &t.rows {
                        d.symbols.insert(r[0].clone(), r[1].clone());
                    }
                }
                ["field", "type", "presence", "content"] => {
                    let kind = match ticked(&t.heading).as_slice() {
                        [k] => k.clone(),
                        _ if t.heading == EVERY_REPLY => EVERY_REPLY.to_string(),
                        _ => panic!("PROTOCOL.md: field table under {:?}", t.heading),
                    };
                    let fields = t
                        .rows
                        .iter()
                        .map(|r| FieldDoc {
                            name: name_of(&r[0]),
                            ty: type_of(&r[1]),
                            always: match r[2].as_str() {
                                "always" | "required" => true,
                                "optional" => false,
                                p => panic!("PROTOCOL.md: {kind}.{}: presence {p:?}", r[0]),
                            },
                        })
                        .collect();
                    assert!(d.fields.insert(kind.clone(), fields).is_none(), "{kind}");
                }
                ["key", "JSON type", "content"] => {
                    for r in &t.rows {
                        let [ty] = ticked(&r[1]).try_into().expect("one `type`");
                        d.info.insert(name_of(&r[0]), ty);
                    }
                }
                ["code", "name", "when"] => {
                    for r in &t.rows {
                        d.errors.insert(r[0].parse().expect("a code"), r[1].clone());
                    }
                }
                _ => {}
            }
        }
        d
    }

    fn kind(&self, kind: Kind) -> (&str, &KindRow) {
        let name = format!("{kind:?}");
        let (n, row) = self
            .kinds
            .get_key_value(&name)
            .unwrap_or_else(|| panic!("PROTOCOL.md: kind {name} not in the kinds table"));
        (n.as_str(), row)
    }

    /// The documented fields of a message of `kind` (with those of every reply for a reply).
    fn fields_of(&self, kind: Kind) -> Vec<FieldDoc> {
        let (name, row) = self.kind(kind);
        let mut v = self.fields.get(name).cloned().unwrap_or_default();
        if row.direction == "reply" {
            v.extend(self.fields.get(EVERY_REPLY).cloned().unwrap_or_default());
        }
        v
    }
}

// ---- the checks of messages against it -----------------------------------------------------

/// What the messages the server sent showed.
#[derive(Default)]
struct Seen {
    kinds: BTreeSet<String>,
    fields: BTreeSet<(String, String)>,
}

struct Checker {
    doc: Doc,
    /// Symbol values from `info`.
    syms: BTreeMap<String, u32>,
    seen: Seen,
}

impl Checker {
    /// `msg` (from `ctx`) has only documented fields, each of a documented dtype and shape, and
    /// every field documented as always sent.
    fn check(&mut self, ctx: &str, msg: &Message) {
        let docs = self.doc.fields_of(msg.kind);
        let (kind_name, row) = self.doc.kind(msg.kind);
        let kind_name = kind_name.to_string();
        assert!(
            row.direction == "reply" || row.direction == "publication",
            "{ctx}: the server sent a {kind_name}, documented as a {}",
            row.direction
        );
        self.seen.kinds.insert(kind_name.clone());
        let mut k: Option<u32> = None;
        for f in &msg.fields {
            let d = docs.iter().find(|d| d.name == f.name).unwrap_or_else(|| {
                panic!(
                    "{ctx}: the server sends field {:?} in a {kind_name}, PROTOCOL.md does not \
                     list it",
                    f.name
                )
            });
            let dtype = f.data.dtype();
            assert!(
                d.ty.dtypes.contains(&dtype),
                "{ctx}: {kind_name}.{} is {dtype:?}, PROTOCOL.md says {:?}",
                f.name,
                d.ty.dtypes
            );
            match &d.ty.dims {
                None => assert_eq!(f.shape.len(), 1, "{ctx}: text {kind_name}.{}", f.name),
                Some(dims) => {
                    assert_eq!(
                        f.shape.len(),
                        dims.len(),
                        "{ctx}: {kind_name}.{} has shape {:?}, PROTOCOL.md says {dims:?}",
                        f.name,
                        f.shape
                    );
                    for (&got, want) in f.shape.iter().zip(dims) {
                        let want = match want {
                            Dim::Lit(n) => *n,
                            Dim::Sym(s) if s == "K" => *k.get_or_insert(got),
                            Dim::Sym(s) => *self.syms.get(s).unwrap_or_else(|| {
                                panic!("PROTOCOL.md: symbol {s} of {kind_name}.{} unknown", f.name)
                            }),
                        };
                        assert_eq!(
                            got, want,
                            "{ctx}: {kind_name}.{} has shape {:?}, PROTOCOL.md says {dims:?} \
                             ({:?})",
                            f.name, f.shape, self.syms
                        );
                    }
                }
            }
            self.seen.fields.insert((kind_name.clone(), f.name.clone()));
        }
        for d in docs.iter().filter(|d| d.always) {
            assert!(
                msg.field(&d.name).is_some(),
                "{ctx}: PROTOCOL.md says a {kind_name} always has {:?}; this one does not: \
                 {:?}",
                d.name,
                msg.fields.iter().map(|f| &f.name).collect::<Vec<_>>()
            );
        }
    }

    /// Every reply and publication kind was seen, and every field documented for them.
    fn check_coverage(&self) {
        for (name, row) in &self.doc.kinds {
            if row.direction == "request" {
                continue;
            }
            assert!(
                self.seen.kinds.contains(name),
                "the test never got a {name} to check"
            );
            let kind = Kind::ALL
                .into_iter()
                .find(|k| *k as u8 == row.code)
                .expect("a kind");
            for d in self.doc.fields_of(kind) {
                assert!(
                    self.seen.fields.contains(&(name.clone(), d.name.clone())),
                    "PROTOCOL.md lists {name}.{}, but no {name} the server sent had it",
                    d.name
                );
            }
        }
    }
}

// ---- talking to the server -----------------------------------------------------------------

/// One query, its one reply: an ordinary reply (never a Zenoh error reply), decoded.
fn query(session: &Session, key: &str, msg: &Message) -> Message {
    let replies = session
        .get(key)
        .payload(msg.encode().expect("request encodes"))
        .congestion_control(CongestionControl::Block)
        .consolidation(ConsolidationMode::None)
        .timeout(Duration::from_secs(20))
        .wait()
        .expect("query");
    let reply = replies.recv().unwrap_or_else(|_| panic!("{key}: no reply"));
    let sample = reply.result().unwrap_or_else(|e| {
        panic!(
            "{key}: a Zenoh error reply ({:?}); PROTOCOL.md: errors are ordinary replies",
            e.payload().try_to_string()
        )
    });
    let m = Message::decode(&sample.payload().to_bytes()).expect("reply decodes");
    assert!(replies.recv().is_err(), "{key}: more than one reply");
    assert_eq!(m.seq, msg.seq, "{key}: the reply echoes the request's seq");
    m
}

fn error_of(m: &Message) -> Option<(ErrorCode, String)> {
    (m.kind == Kind::Error).then(|| {
        let code = m.scalar_u64("code").expect("u32 code").expect("code");
        let text = m.text("message").expect("text").unwrap_or("").to_string();
        (
            ErrorCode::from_code(code as u32).expect("a known code"),
            text,
        )
    })
}

fn text_field(m: &Message, name: &str) -> String {
    m.text(name)
        .expect("text")
        .unwrap_or_else(|| panic!("{name}"))
        .to_string()
}

fn flags(m: &Message, name: &str) -> Vec<u8> {
    match &m.field(name).unwrap_or_else(|| panic!("{name}")).data {
        Data::U8(v) => v.clone(),
        d => panic!("{name}: {d:?}"),
    }
}

fn f32s(m: &Message, name: &str) -> Vec<f32> {
    match &m.field(name).unwrap_or_else(|| panic!("{name}")).data {
        Data::F32(v) => v.clone(),
        d => panic!("{name}: {d:?}"),
    }
}

/// `values` as a field of `dtype` (text: their decimal digits).
fn as_dtype(dtype: Dtype, values: &[f64]) -> Data {
    match dtype {
        Dtype::F32 => Data::F32(values.iter().map(|&v| v as f32).collect()),
        Dtype::F64 => Data::F64(values.to_vec()),
        Dtype::U8 => Data::U8(values.iter().map(|&v| v as u8).collect()),
        Dtype::U32 => Data::U32(values.iter().map(|&v| v as u32).collect()),
        Dtype::U64 => Data::U64(values.iter().map(|&v| v as u64).collect()),
        Dtype::I64 => Data::I64(values.iter().map(|&v| v as i64).collect()),
        Dtype::Str => Data::Str(format!("{values:?}")),
    }
}

const ALL_DTYPES: [Dtype; 7] = [
    Dtype::F32,
    Dtype::F64,
    Dtype::U8,
    Dtype::U32,
    Dtype::U64,
    Dtype::I64,
    Dtype::Str,
];

#[test]
fn protocol_md_describes_what_a_real_server_sends_and_accepts() {
    let started = Instant::now();
    let doc = Doc::parse(DOC);

    // The kinds and error codes are the codec's.
    for kind in Kind::ALL {
        let (_, row) = doc.kind(kind);
        assert_eq!(row.code, kind as u8, "PROTOCOL.md: code of {kind:?}");
    }
    assert_eq!(
        doc.kinds.len(),
        Kind::ALL.len(),
        "kinds table: {:?}",
        doc.kinds
    );
    let codes: BTreeMap<u32, String> = ErrorCode::ALL
        .iter()
        .map(|c| (*c as u32, c.name().to_string()))
        .collect();
    assert_eq!(doc.errors, codes, "PROTOCOL.md error codes");
    // The kinds table's field lists are those of the field tables.
    for (name, row) in &doc.kinds {
        let table: Vec<String> = doc
            .fields
            .get(name)
            .map(|v| v.iter().map(|f| f.name.clone()).collect())
            .unwrap_or_default();
        assert_eq!(row.fields, table, "PROTOCOL.md: fields of {name}");
    }

    // A server with short episodes (same-step autoresets within a few steps) and short chunks.
    let spec = EnvSpec {
        max_episode_seconds: 1.0,
        ..EnvSpec::default()
    };
    let opts = ServerOptions {
        namespace: NS.into(),
        name: "s0".into(),
        num_envs: ENVS,
        spec: spec.validate().expect("spec"),
        threads: Some(1),
        chunk_steps: CHUNK_STEPS,
        max_sessions: 16,
        max_sessions_per_client: 16,
        max_eval_seconds: 0.0,
        step_workers: 1,
    };
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let (server_session, _server) = spawn(vec![endpoint.clone()], opts).expect("server");
    let client = open_client(vec![endpoint]).expect("client");
    discover(&client, NS, 1, Duration::from_secs(10)).expect("server up");
    let server_keys = ServerKeys::new(NS, "s0").expect("keys");
    let keys = server_keys.client("doc").expect("client keys");
    let rollouts = client
        .declare_subscriber(vpp_bridge::keys::all_rollouts(NS))
        .with(zenoh::handlers::FifoChannel::new(1 << 14))
        .wait()
        .expect("rollout subscriber");

    // info: the JSON keys and their types, then the symbols.
    let reply = query(
        &client,
        &server_keys.info(),
        &Message::new(Kind::InfoRequest, 1),
    );
    let info: serde_json::Value =
        serde_json::from_str(reply.text("info").expect("text").expect("info")).expect("JSON");
    let info = info.as_object().expect("info is an object").clone();
    let sent: BTreeSet<&String> = info.keys().collect();
    let listed: BTreeSet<&String> = doc.info.keys().collect();
    assert_eq!(sent, listed, "info JSON keys: sent vs PROTOCOL.md");
    let mut syms: BTreeMap<String, u32> = BTreeMap::new();
    for (sym, meaning) in &doc.symbols {
        let Some(key) = ticked(meaning)
            .into_iter()
            .find_map(|t| t.strip_prefix("info.").map(str::to_string))
        else {
            continue;
        };
        let v = &info[&key];
        let value = match v {
            serde_json::Value::Array(a) => a.len() as u64,
            v => v.as_u64().unwrap_or_else(|| panic!("info.{key} = {v}")),
        };
        syms.insert(sym.clone(), value as u32);
        if let Some(n) = meaning
            .split_whitespace()
            .next()
            .and_then(|w| w.parse::<u64>().ok())
        {
            assert_eq!(
                n, value,
                "PROTOCOL.md: {sym} = {n}, the server's info.{key}: {v}"
            );
        }
        // "`info.x`: `a`, `b`, ...": the names of the list, in order.
        let listed = meaning.split_once(&format!("`info.{key}`:"));
        if let (Some(list), Some((_, after))) = (v.as_array(), listed) {
            let names: Vec<String> = ticked(after);
            let sent: Vec<String> = list
                .iter()
                .map(|x| x.as_str().expect("names").to_string())
                .collect();
            assert_eq!(names, sent, "PROTOCOL.md: the names of {sym} (info.{key})");
        }
    }
    assert_eq!(syms.get("G").copied(), Some(GAIT_STAT_NAMES.len() as u32));
    for (key, ty) in &doc.info {
        check_json_type(&format!("info.{key}"), &info[key], ty, &syms);
    }
    let mut c = Checker {
        doc,
        syms,
        seen: Seen::default(),
    };
    c.check("info", &reply);
    let (n, a, o) = (ENVS, c.syms["A"] as usize, c.syms["O"] as usize);
    let obs_names = info["obs_names"].as_array().expect("names").len();
    assert_eq!(obs_names, o, "obs_names has O entries");

    // Errors are ordinary replies of kind 127 (`query` asserts it is no Zenoh error reply).
    let both = Message::new(Kind::ResetRequest, 2)
        .with("seed", vec![], Data::U64(vec![3]))
        .with("seeds", vec![n as u32], Data::U64(vec![5; n]));
    let reply = query(&client, &keys.reset(), &both);
    c.check("seed with seeds", &reply);
    let (code, text) = error_of(&reply).expect("seed and seeds together are an error");
    assert_eq!(code, ErrorCode::BadRequest, "{text}");
    assert!(text.contains("send one of them"), "{text}");

    // Same-step session 1: env 0 pushed to fall (all stimulations down), env 1 left to its
    // reflexes; episodes of 1 s. Steps until some reply has final rows of both kinds.
    let reset = |token: Option<&[u8]>, mode: u8, seq: u64| {
        let m = Message::new(Kind::ResetRequest, seq)
            .with("autoreset", vec![], Data::U8(vec![mode]))
            .with("seed", vec![], Data::U64(vec![3]));
        match token {
            Some(t) => m.with("session", vec![t.len() as u32], Data::U8(t.to_vec())),
            None => m,
        }
    };
    let reply = query(&client, &keys.reset(), &reset(None, 1, 3));
    c.check("reset", &reply);
    assert_eq!(reply.kind, Kind::ResetReply, "{:?}", error_of(&reply));
    let (token1, key1) = (flags(&reply, "session"), text_field(&reply, "key"));
    let mut actions = vec![0.0f32; n * a];
    actions[..a].fill(-1.0);
    let step = |token: &[u8], seq: u64, actions: &[f32]| {
        Message::new(Kind::StepRequest, seq)
            .with(
                "session",
                vec![token.len() as u32],
                Data::U8(token.to_vec()),
            )
            .with(
                "actions",
                vec![n as u32, a as u32],
                Data::F32(actions.to_vec()),
            )
    };
    let mut ended_before = vec![false; n];
    let (mut mixed_final, mut steps) = (false, 0);
    while steps < MAX_STEPS && !(mixed_final && steps > 2 * CHUNK_STEPS) {
        let reply = query(
            &client,
            &keys.step(),
            &step(&token1, 10 + steps as u64, &actions),
        );
        steps += 1;
        c.check(&format!("step {steps}"), &reply);
        assert_eq!(reply.kind, Kind::StepReply, "{:?}", error_of(&reply));
        if reply.field("has_final").is_some() {
            let has = flags(&reply, "has_final");
            let fin = f32s(&reply, "final_obs");
            for (i, row) in fin.chunks(o).enumerate() {
                if has[i] == 0 {
                    assert!(
                        row.iter().all(|&x| x == 0.0),
                        "step {steps}: final_obs row {i} without has_final is not zero: {row:?}"
                    );
                    mixed_final |= ended_before[i];
                } else {
                    assert!(row.iter().any(|&x| x != 0.0), "final_obs row {i}");
                }
            }
            for (e, &h) in ended_before.iter_mut().zip(&has) {
                *e |= h != 0;
            }
        }
    }
    assert!(
        mixed_final,
        "in {steps} steps no reply had a final_obs row of an env that did not end after one \
         that had: the zero rows went untested"
    );
    // A reset closes the open chunk early: its K is below chunk_steps.
    let reply = query(&client, &keys.reset(), &reset(Some(&token1), 1, 300));
    c.check("second reset", &reply);
    assert_eq!(
        text_field(&reply, "key"),
        key1,
        "a reset with the token keeps the session"
    );

    // The step stream: a ping, a step, an error, all with server_ns.
    let reply = query(&client, &keys.reset(), &reset(None, 0, 301));
    assert_eq!(reply.kind, Kind::ResetReply);
    let (token2, key2) = (flags(&reply, "session"), text_field(&reply, "key"));
    assert_ne!((&token1, &key1), (&token2, &key2), "a new session");
    let stream_replies = client
        .declare_subscriber(keys.stream_reply(&key2))
        .wait()
        .expect("stream subscriber");
    let stream_requests = client
        .declare_publisher(keys.stream_request(&key2))
        .congestion_control(CongestionControl::Block)
        .wait()
        .expect("stream publisher");
    let exchange = |msg: &Message| -> Message {
        let deadline = Instant::now() + Duration::from_secs(10);
        let bytes = msg.encode().expect("encodes");
        while Instant::now() < deadline {
            stream_requests.put(bytes.clone()).wait().expect("put");
            if let Ok(Some(s)) = stream_replies.recv_timeout(Duration::from_millis(100)) {
                let m = Message::decode(&s.payload().to_bytes()).expect("decodes");
                if m.seq == msg.seq {
                    return m;
                }
            }
        }
        panic!("no stream reply to {:?}", msg.kind);
    };
    let reply = exchange(&Message::new(Kind::InfoRequest, 400));
    assert_eq!(reply.kind, Kind::Ack);
    c.check("stream ping", &reply);
    let stream_step = step(&token2, 401, &vec![0.0; n * a]);
    let reply = exchange(&stream_step);
    c.check("stream step", &reply);
    assert_eq!(reply.kind, Kind::StepReply, "{:?}", error_of(&reply));
    let reply = exchange(&Message::new(Kind::EvalRequest, 402));
    c.check("stream error", &reply);
    assert_eq!(error_of(&reply).map(|e| e.0), Some(ErrorCode::WrongKind));

    // Eval: a 6 s walk of the env model's reflexes; a 5 s one is an error (the 5 s skip).
    let defaults: Vec<f64> = info["reflex_defaults"]
        .as_array()
        .expect("defaults")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect();
    let eval = |seconds: f64, seq: u64| {
        Message::new(Kind::EvalRequest, seq)
            .with("params", vec![1, 27], Data::F64(defaults.clone()))
            .with("seconds", vec![], Data::F64(vec![seconds]))
    };
    let reply = query(&client, &keys.eval(), &eval(6.0, 500));
    c.check("eval", &reply);
    assert_eq!(reply.kind, Kind::EvalReply, "{:?}", error_of(&reply));
    let reply = query(&client, &keys.eval(), &eval(5.0, 501));
    c.check("eval of 5 s", &reply);
    let (code, text) = error_of(&reply).expect("5 s is too short");
    assert_eq!(code, ErrorCode::BadRequest);
    assert!(
        c.doc_mentions(&text),
        "PROTOCOL.md should quote the error of a walk within the skip: {text}"
    );

    // Measure: the same walk and one 1 cm step-down; the 6 s walk has no metrics, so the row
    // is NaN (the measured case is remote.rs's study test).
    let measure = Message::new(Kind::MeasureRequest, 502)
        .with("params", vec![1, 27], Data::F64(defaults.clone()))
        .with("seconds", vec![], Data::F64(vec![6.0]))
        .with_str(
            "stepdown",
            r#"{"max_height": 0.01, "drop_after_s": 6, "walk_on_s": 2}"#,
        );
    let reply = query(&client, &keys.eval(), &measure);
    c.check("measure", &reply);
    assert_eq!(reply.kind, Kind::MeasureReply, "{:?}", error_of(&reply));

    // Request fields: every documented dtype accepted, every other one bad_request; a required
    // field required.
    check_request_fields(&mut c, &client, &keys, n, a);

    // Close: an Ack (which also publishes the open chunk of session 1, if any).
    let close = Message::new(Kind::ResetRequest, 900)
        .with("session", vec![16], Data::U8(token1.clone()))
        .with("close", vec![], Data::U8(vec![1]));
    let reply = query(&client, &keys.reset(), &close);
    c.check("close", &reply);
    assert_eq!(reply.kind, Kind::Ack);

    // Rollouts: chunks (K ≤ chunk_steps, one below it after the reset) and episodes.
    let mut chunk_rows = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut episodes = 0;
    while Instant::now() < deadline {
        match rollouts.recv_timeout(Duration::from_millis(200)) {
            Ok(Some(s)) => {
                let m = Message::decode(&s.payload().to_bytes()).expect("decodes");
                c.check(&format!("rollout {}", s.key_expr()), &m);
                match m.kind {
                    Kind::Chunk => chunk_rows.push(m.field("t").expect("t").shape[0]),
                    Kind::Episode => episodes += 1,
                    k => panic!("{k:?} on the rollout keys"),
                }
                let key = text_field(&m, "key");
                assert!(
                    key.len() == 16 && key.bytes().all(|b| b.is_ascii_hexdigit()),
                    "{key}: a key id is 16 hex digits"
                );
                assert!(
                    s.key_expr()
                        .as_str()
                        .starts_with(&format!("{}/rollouts/{key}/", keys.base)),
                    "{}: under the session's key id",
                    s.key_expr()
                );
            }
            _ if !chunk_rows.is_empty() && episodes > 0 => break,
            _ => {}
        }
    }
    assert!(episodes > 0, "no episode summary");
    assert!(
        chunk_rows
            .iter()
            .all(|&k| (1..=CHUNK_STEPS as u32).contains(&k)),
        "{chunk_rows:?}"
    );
    assert!(
        chunk_rows.iter().any(|&k| k < CHUNK_STEPS as u32),
        "no chunk cut short by a reset: {chunk_rows:?}"
    );

    eprintln!(
        "checked: {} same-step steps, chunks of {chunk_rows:?} rows, {episodes} episodes, \
         kinds {:?}, {} fields",
        steps,
        c.seen.kinds,
        c.seen.fields.len()
    );
    c.check_coverage();
    let _ = server_session.close().wait();
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "{:?}",
        started.elapsed()
    );
}

impl Checker {
    /// The document contains `text` (with line breaks as spaces).
    fn doc_mentions(&self, text: &str) -> bool {
        let flat: String = DOC.split_whitespace().collect::<Vec<_>>().join(" ");
        flat.contains(text)
    }
}

/// One value of a request field and the request it goes into.
struct Probe {
    key: String,
    /// The request without the field.
    base: Message,
    /// The field's valid value (as numbers) and shape.
    value: Vec<f64>,
    shape: Vec<u32>,
    /// A request to send before each probe (a reset for a step).
    before: Option<Message>,
}

fn check_request_fields(c: &mut Checker, client: &Session, keys: &ClientKeys, n: usize, a: usize) {
    let opened = query(
        client,
        &keys.reset(),
        &Message::new(Kind::ResetRequest, 999),
    );
    let token7 = flags(&opened, "session");
    let t7: Vec<f64> = token7.iter().map(|&b| f64::from(b)).collect();
    let session =
        |kind: Kind| Message::new(kind, 0).with("session", vec![16], Data::U8(token7.clone()));
    let reset7 = session(Kind::ResetRequest);
    let seeds = reset7
        .clone()
        .with("seeds", vec![n as u32], Data::U64(vec![9; n]));
    let step7 = session(Kind::StepRequest).with(
        "actions",
        vec![n as u32, a as u32],
        Data::F32(vec![0.0; n * a]),
    );
    let empty_eval = || Message::new(Kind::EvalRequest, 0);
    let empty_measure = || Message::new(Kind::MeasureRequest, 0).with_str("stepdown", "{}");
    let no_params = || Data::F64(Vec::new());
    let probe = |kind: Kind, field: &str| -> Probe {
        let without = |m: &Message| {
            let mut m = m.clone();
            m.fields.retain(|f| f.name != field);
            m
        };
        let p = |key: String, base: Message, value: Vec<f64>, shape: Vec<u32>| Probe {
            key,
            base: without(&base),
            value,
            shape,
            before: None,
        };
        match (kind, field) {
            (Kind::ResetRequest, "session") => {
                p(keys.reset(), reset7.clone(), t7.clone(), vec![16])
            }
            (Kind::ResetRequest, "autoreset") => p(keys.reset(), reset7.clone(), vec![1.0], vec![]),
            (Kind::ResetRequest, "seed") => p(keys.reset(), reset7.clone(), vec![3.0], vec![]),
            (Kind::ResetRequest, "seeds") => {
                p(keys.reset(), reset7.clone(), vec![4.0; n], vec![n as u32])
            }
            (Kind::ResetRequest, "seeds_set") => {
                p(keys.reset(), seeds.clone(), vec![1.0; n], vec![n as u32])
            }
            // 2: a reset (1 would close session 7, which the probes after this one reset).
            (Kind::ResetRequest, "close") => p(keys.reset(), reset7.clone(), vec![2.0], vec![]),
            (Kind::StepRequest, "session") => Probe {
                before: Some(reset7.clone()),
                ..p(keys.step(), step7.clone(), t7.clone(), vec![16])
            },
            (Kind::StepRequest, "actions") => Probe {
                before: Some(reset7.clone()),
                ..p(
                    keys.step(),
                    step7.clone(),
                    vec![0.0; n * a],
                    vec![n as u32, a as u32],
                )
            },
            (Kind::EvalRequest, "params") => p(keys.eval(), empty_eval(), vec![], vec![0, 27]),
            (Kind::EvalRequest, "seconds") => p(
                keys.eval(),
                empty_eval().with("params", vec![0, 27], no_params()),
                vec![6.0],
                vec![],
            ),
            (Kind::MeasureRequest, "params") => {
                p(keys.eval(), empty_measure(), vec![], vec![0, 27])
            }
            (Kind::MeasureRequest, "seconds") => p(
                keys.eval(),
                empty_measure().with("params", vec![0, 27], no_params()),
                vec![6.0],
                vec![],
            ),
            _ => panic!(
                "PROTOCOL.md documents request field {kind:?}.{field}: add a probe for it here"
            ),
        }
    };
    let requests: Vec<Kind> = Kind::ALL
        .into_iter()
        .filter(|k| c.doc.kind(*k).1.direction == "request")
        .collect();
    let mut seq = 1000;
    for kind in requests {
        for d in c.doc.fields_of(kind) {
            if d.ty.dims.is_none() {
                continue; // text fields: their content is checked elsewhere
            }
            let pr = probe(kind, &d.name);
            let mut send = |msg: Message, what: &str| -> Message {
                if let Some(b) = &pr.before {
                    let mut b = b.clone();
                    seq += 1;
                    b.seq = seq;
                    let r = query(client, &keys.reset(), &b);
                    assert_eq!(r.kind, Kind::ResetReply, "{what}: {:?}", error_of(&r));
                }
                let mut msg = msg;
                seq += 1;
                msg.seq = seq;
                let r = query(client, &pr.key, &msg);
                c.check(what, &r);
                r
            };
            for dtype in ALL_DTYPES {
                let m = pr.base.clone().with(
                    &d.name,
                    if dtype == Dtype::Str {
                        vec![format!("{:?}", pr.value).len() as u32]
                    } else {
                        pr.shape.clone()
                    },
                    as_dtype(dtype, &pr.value),
                );
                let what = format!("{kind:?}.{} as {dtype:?}", d.name);
                let r = send(m, &what);
                if d.ty.dtypes.contains(&dtype) {
                    assert!(
                        error_of(&r).is_none(),
                        "{what}: PROTOCOL.md says it is accepted; {:?}",
                        error_of(&r)
                    );
                } else {
                    assert_eq!(
                        error_of(&r).map(|e| e.0),
                        Some(ErrorCode::BadRequest),
                        "{what}: PROTOCOL.md says it is not accepted"
                    );
                }
            }
            if d.always {
                let what = format!("{kind:?} without {}", d.name);
                let r = send(pr.base.clone(), &what);
                assert_eq!(
                    error_of(&r).map(|e| e.0),
                    Some(ErrorCode::BadRequest),
                    "{what}: PROTOCOL.md says it is required"
                );
            } else {
                let what = format!("{kind:?} without {}", d.name);
                let r = send(pr.base.clone(), &what);
                assert!(
                    error_of(&r).is_none(),
                    "{what}: optional; {:?}",
                    error_of(&r)
                );
            }
        }
    }
}

/// `v` has the documented JSON type `ty` (`integer`, `number`, `string`, `bool`, `object`,
/// `string[X]`, `number[X]`; X a literal, a symbol or empty for any length).
fn check_json_type(what: &str, v: &serde_json::Value, ty: &str, syms: &BTreeMap<String, u32>) {
    let scalar = |t: &str, v: &serde_json::Value| match t {
        "integer" => v.is_u64() || v.is_i64(),
        "number" => v.is_number(),
        "string" => v.is_string(),
        "bool" => v.is_boolean(),
        "object" => v.is_object(),
        _ => panic!("PROTOCOL.md: JSON type {ty:?} of {what}"),
    };
    match ty.split_once('[') {
        None => assert!(scalar(ty, v), "{what} = {v} is not a {ty} (PROTOCOL.md)"),
        Some((elem, len)) => {
            let a = v
                .as_array()
                .unwrap_or_else(|| panic!("{what} = {v} is not an array (PROTOCOL.md: {ty})"));
            assert!(
                a.iter().all(|x| scalar(elem, x)),
                "{what}: elements not {elem}"
            );
            let len = len.trim_end_matches(']');
            if !len.is_empty() {
                let want = len
                    .parse::<u32>()
                    .ok()
                    .or_else(|| syms.get(len).copied())
                    .unwrap_or_else(|| panic!("PROTOCOL.md: length {len:?} of {what}"));
                assert_eq!(a.len() as u32, want, "{what}: length (PROTOCOL.md: {ty})");
            }
        }
    }
}
