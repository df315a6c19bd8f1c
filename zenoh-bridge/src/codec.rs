//! Wire codec of protocol v2 (`PROTOCOL.md`): bytes ↔ [`Message`] (header + named, typed,
//! shaped fields; every number little-endian).
//!
//! Decoding never panics: malformed, truncated, oversized or wrong-version input gives a
//! [`DecodeError`] that says what and where. The layout is simple enough to decode with numpy
//! alone (`vppwalker.wire` does), which is the point of not using a serde format here.

use thiserror::Error;

/// First four bytes of every message.
pub const MAGIC: [u8; 4] = *b"VPPB";
/// Protocol version this crate speaks.
pub const VERSION: u8 = 2;
/// Header length in bytes.
pub const HEADER_LEN: usize = 20;
/// Largest message accepted by the decoder (bytes).
pub const MAX_MESSAGE: usize = 64 << 20;
/// Most fields in one message.
pub const MAX_FIELDS: u32 = 256;
/// Most dimensions of one field.
pub const MAX_NDIM: u8 = 4;
/// Longest field name.
pub const MAX_NAME: u8 = 63;

/// Message kinds (header byte 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// `info` query (no fields).
    InfoRequest = 1,
    /// `info` reply: field `info` (JSON text).
    InfoReply = 2,
    /// `reset` query.
    ResetRequest = 3,
    /// `reset` reply: `obs`.
    ResetReply = 4,
    /// `step` query: `session`, `actions`.
    StepRequest = 5,
    /// `step` reply: the batch buffers.
    StepReply = 6,
    /// `eval` query: `params`, optional `seconds`, `task`, `model`, `sim`, `objective`.
    EvalRequest = 7,
    /// `eval` reply: `cost`, `metrics`, `metric_names`, `outcome`, `outcome_names`, `fall`,
    /// `metrics_error`.
    EvalReply = 8,
    /// Rollout publication: a trajectory chunk.
    Chunk = 9,
    /// Rollout publication: an episode summary.
    Episode = 10,
    /// `reset` key with `close = 1`: drop a session (reply `Ack`).
    Ack = 11,
    /// `eval` query of the whole-archive study: `params`, `stepdown`, optional `model`, `sim`,
    /// `objective` (as `EvalRequest`).
    MeasureRequest = 12,
    /// `measure` reply: `measures`, `measure_names`.
    MeasureReply = 13,
    /// Error reply: `code`, `message`.
    Error = 127,
}

impl Kind {
    /// All kinds, for decoding.
    pub const ALL: [Kind; 14] = [
        Kind::InfoRequest,
        Kind::InfoReply,
        Kind::ResetRequest,
        Kind::ResetReply,
        Kind::StepRequest,
        Kind::StepReply,
        Kind::EvalRequest,
        Kind::EvalReply,
        Kind::Chunk,
        Kind::Episode,
        Kind::Ack,
        Kind::MeasureRequest,
        Kind::MeasureReply,
        Kind::Error,
    ];

    fn from_u8(b: u8) -> Option<Kind> {
        Kind::ALL.iter().copied().find(|k| *k as u8 == b)
    }
}

/// Error codes of [`Kind::Error`] replies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum ErrorCode {
    /// The request did not decode (bad magic, truncated, bad field).
    Malformed = 1,
    /// The request's protocol version is not [`VERSION`].
    Version = 2,
    /// A valid message of the wrong kind for this key.
    WrongKind = 3,
    /// A field is missing or has the wrong type or shape.
    BadRequest = 4,
    /// The env rejected the request (action out of bounds, bad seed list, ...).
    Env = 5,
    /// Unknown session: `reset` first.
    NoSession = 6,
    /// A server-side failure.
    Internal = 7,
    /// The session is another client's: its token was issued on another client key, or it
    /// names another step stream.
    Forbidden = 8,
    /// A per-client limit is reached (sessions, eval work in flight).
    Limit = 9,
}

impl ErrorCode {
    /// All codes.
    pub const ALL: [ErrorCode; 9] = [
        ErrorCode::Malformed,
        ErrorCode::Version,
        ErrorCode::WrongKind,
        ErrorCode::BadRequest,
        ErrorCode::Env,
        ErrorCode::NoSession,
        ErrorCode::Internal,
        ErrorCode::Forbidden,
        ErrorCode::Limit,
    ];

    /// The code of an error reply's `code` field, if known.
    pub fn from_code(code: u32) -> Option<ErrorCode> {
        ErrorCode::ALL.iter().copied().find(|c| *c as u32 == code)
    }

    /// Its name in `PROTOCOL.md` (`malformed`, `bad_request`, ...).
    pub fn name(self) -> &'static str {
        match self {
            ErrorCode::Malformed => "malformed",
            ErrorCode::Version => "version",
            ErrorCode::WrongKind => "wrong_kind",
            ErrorCode::BadRequest => "bad_request",
            ErrorCode::Env => "env",
            ErrorCode::NoSession => "no_session",
            ErrorCode::Internal => "internal",
            ErrorCode::Forbidden => "forbidden",
            ErrorCode::Limit => "limit",
        }
    }
}

/// Element type codes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Dtype {
    /// float32.
    F32 = 1,
    /// float64.
    F64 = 2,
    /// uint8 (also booleans, 0/1).
    U8 = 3,
    /// uint32.
    U32 = 4,
    /// uint64.
    U64 = 5,
    /// int64.
    I64 = 6,
    /// UTF-8 text; shape `[byte length]`.
    Str = 7,
}

impl Dtype {
    fn from_u8(b: u8) -> Option<Dtype> {
        use Dtype::*;
        [F32, F64, U8, U32, U64, I64, Str]
            .into_iter()
            .find(|d| *d as u8 == b)
    }
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Dtype::U8 | Dtype::Str => 1,
            Dtype::F32 | Dtype::U32 => 4,
            Dtype::F64 | Dtype::U64 | Dtype::I64 => 8,
        }
    }
}

/// The data of one field.
#[derive(Clone, Debug, PartialEq)]
pub enum Data {
    /// float32 elements.
    F32(Vec<f32>),
    /// float64 elements.
    F64(Vec<f64>),
    /// uint8 elements.
    U8(Vec<u8>),
    /// uint32 elements.
    U32(Vec<u32>),
    /// uint64 elements.
    U64(Vec<u64>),
    /// int64 elements.
    I64(Vec<i64>),
    /// Text.
    Str(String),
}

impl Data {
    /// The element type.
    pub fn dtype(&self) -> Dtype {
        match self {
            Data::F32(_) => Dtype::F32,
            Data::F64(_) => Dtype::F64,
            Data::U8(_) => Dtype::U8,
            Data::U32(_) => Dtype::U32,
            Data::U64(_) => Dtype::U64,
            Data::I64(_) => Dtype::I64,
            Data::Str(_) => Dtype::Str,
        }
    }
    /// Number of elements (bytes for text).
    pub fn len(&self) -> usize {
        match self {
            Data::F32(v) => v.len(),
            Data::F64(v) => v.len(),
            Data::U8(v) => v.len(),
            Data::U32(v) => v.len(),
            Data::U64(v) => v.len(),
            Data::I64(v) => v.len(),
            Data::Str(s) => s.len(),
        }
    }
    /// No elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A named, shaped array.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// Name: 1..=63 bytes of `[a-z0-9_]`.
    pub name: String,
    /// Shape (row-major); empty for a scalar. Text has shape `[byte length]`.
    pub shape: Vec<u32>,
    /// Elements.
    pub data: Data,
}

/// One protocol message.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    /// What it is.
    pub kind: Kind,
    /// Request id (echoed by the reply) or publication sequence number.
    pub seq: u64,
    /// Fields in order.
    pub fields: Vec<Field>,
}

/// Why bytes are not a valid message of this version.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum DecodeError {
    /// Fewer bytes than needed.
    #[error("truncated message: need {need} bytes at offset {at}, have {have}")]
    Truncated {
        /// Offset of the item being read.
        at: usize,
        /// Bytes it needs.
        need: usize,
        /// Bytes left.
        have: usize,
    },
    /// The first four bytes are not `VPPB`.
    #[error("bad magic {0:02x?}, expected \"VPPB\"")]
    Magic([u8; 4]),
    /// Another protocol version.
    #[error("protocol version {got}, this side speaks {VERSION}")]
    Version {
        /// Version in the message.
        got: u8,
    },
    /// Unknown kind byte.
    #[error("unknown message kind {0}")]
    Kind(u8),
    /// Reserved flags set.
    #[error("reserved flags {0:#06x} must be 0")]
    Flags(u16),
    /// A limit is exceeded.
    #[error("{what} = {got} exceeds the limit {limit}")]
    Limit {
        /// Which quantity.
        what: &'static str,
        /// Its value.
        got: u64,
        /// Its limit.
        limit: u64,
    },
    /// A field is malformed.
    #[error("field {index} ({name:?}): {problem}")]
    Field {
        /// Position of the field.
        index: usize,
        /// Its name as far as it decoded.
        name: String,
        /// What is wrong.
        problem: String,
    },
    /// Bytes after the last field.
    #[error("{0} trailing bytes after the last field")]
    Trailing(usize),
}

/// Why a decoded message lacks what a request or reply of its kind needs.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum FieldError {
    /// The field is absent.
    #[error("missing field {0:?}")]
    Missing(String),
    /// The field has another type or shape.
    #[error("field {name:?} is {got}, expected {expected}")]
    Type {
        /// Field name.
        name: String,
        /// What it is.
        got: String,
        /// What it should be.
        expected: String,
    },
}

impl Message {
    /// A message without fields.
    pub fn new(kind: Kind, seq: u64) -> Self {
        Self {
            kind,
            seq,
            fields: Vec::new(),
        }
    }

    /// An error reply.
    pub fn error(seq: u64, code: ErrorCode, message: impl Into<String>) -> Self {
        Self::new(Kind::Error, seq)
            .with("code", vec![], Data::U32(vec![code as u32]))
            .with_str("message", message)
    }

    /// Append a field (builder style). The shape is the caller's to get right;
    /// [`Message::encode`] checks it.
    pub fn with(mut self, name: &str, shape: Vec<u32>, data: Data) -> Self {
        self.push(name, shape, data);
        self
    }
    /// Append a text field.
    pub fn with_str(self, name: &str, text: impl Into<String>) -> Self {
        let s: String = text.into();
        let n = s.len() as u32;
        self.with(name, vec![n], Data::Str(s))
    }
    /// Append a field.
    pub fn push(&mut self, name: &str, shape: Vec<u32>, data: Data) {
        self.fields.push(Field {
            name: name.to_string(),
            shape,
            data,
        });
    }

    /// The field called `name`.
    pub fn field(&self, name: &str) -> Option<&Field> {
        self.fields.iter().find(|f| f.name == name)
    }

    /// Encode. Fails (instead of writing a message the peer cannot read) when a name, shape or
    /// size breaks the protocol's rules.
    pub fn encode(&self) -> Result<Vec<u8>, DecodeError> {
        let mut out = Vec::with_capacity(HEADER_LEN + self.fields.len() * 32);
        out.extend_from_slice(&MAGIC);
        out.push(VERSION);
        out.push(self.kind as u8);
        out.extend_from_slice(&0u16.to_le_bytes());
        out.extend_from_slice(&self.seq.to_le_bytes());
        if self.fields.len() > MAX_FIELDS as usize {
            return Err(DecodeError::Limit {
                what: "fields",
                got: self.fields.len() as u64,
                limit: u64::from(MAX_FIELDS),
            });
        }
        out.extend_from_slice(&(self.fields.len() as u32).to_le_bytes());
        for (index, f) in self.fields.iter().enumerate() {
            let bad = |problem: String| DecodeError::Field {
                index,
                name: f.name.clone(),
                problem,
            };
            check_name(f.name.as_bytes()).map_err(bad)?;
            if f.shape.len() > MAX_NDIM as usize {
                return Err(bad(format!("{} dimensions > {MAX_NDIM}", f.shape.len())));
            }
            let count = elements(&f.shape).ok_or_else(|| bad("shape overflows".into()))?;
            if count != f.data.len() as u64 || (f.data.dtype() == Dtype::Str && f.shape.len() != 1)
            {
                return Err(bad(format!(
                    "shape {:?} does not fit {} elements of {:?}",
                    f.shape,
                    f.data.len(),
                    f.data.dtype()
                )));
            }
            out.push(f.name.len() as u8);
            out.extend_from_slice(f.name.as_bytes());
            out.push(f.data.dtype() as u8);
            out.push(f.shape.len() as u8);
            for d in &f.shape {
                out.extend_from_slice(&d.to_le_bytes());
            }
            match &f.data {
                Data::F32(v) => v
                    .iter()
                    .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
                Data::F64(v) => v
                    .iter()
                    .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
                Data::U8(v) => out.extend_from_slice(v),
                Data::U32(v) => v
                    .iter()
                    .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
                Data::U64(v) => v
                    .iter()
                    .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
                Data::I64(v) => v
                    .iter()
                    .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
                Data::Str(s) => out.extend_from_slice(s.as_bytes()),
            }
        }
        if out.len() > MAX_MESSAGE {
            return Err(DecodeError::Limit {
                what: "message bytes",
                got: out.len() as u64,
                limit: MAX_MESSAGE as u64,
            });
        }
        Ok(out)
    }

    /// Decode one message; `bytes` must hold exactly one.
    pub fn decode(bytes: &[u8]) -> Result<Message, DecodeError> {
        if bytes.len() > MAX_MESSAGE {
            return Err(DecodeError::Limit {
                what: "message bytes",
                got: bytes.len() as u64,
                limit: MAX_MESSAGE as u64,
            });
        }
        let mut r = Reader { bytes, pos: 0 };
        let magic: [u8; 4] = r.array()?;
        if magic != MAGIC {
            return Err(DecodeError::Magic(magic));
        }
        let version = r.u8()?;
        if version != VERSION {
            return Err(DecodeError::Version { got: version });
        }
        let kind_byte = r.u8()?;
        let kind = Kind::from_u8(kind_byte).ok_or(DecodeError::Kind(kind_byte))?;
        let flags = u16::from_le_bytes(r.array()?);
        if flags != 0 {
            return Err(DecodeError::Flags(flags));
        }
        let seq = u64::from_le_bytes(r.array()?);
        let nfields = u32::from_le_bytes(r.array()?);
        if nfields > MAX_FIELDS {
            return Err(DecodeError::Limit {
                what: "fields",
                got: u64::from(nfields),
                limit: u64::from(MAX_FIELDS),
            });
        }
        let mut fields = Vec::with_capacity(nfields as usize);
        for index in 0..nfields as usize {
            fields.push(r.field(index)?);
        }
        if r.pos != bytes.len() {
            return Err(DecodeError::Trailing(bytes.len() - r.pos));
        }
        Ok(Message { kind, seq, fields })
    }

    // ---- typed access for request handlers -------------------------------------------------

    fn get(&self, name: &str) -> Result<&Field, FieldError> {
        self.field(name)
            .ok_or_else(|| FieldError::Missing(name.to_string()))
    }

    /// A scalar u64 (`u64`, `u32` or `u8` accepted).
    pub fn scalar_u64(&self, name: &str) -> Result<Option<u64>, FieldError> {
        let Some(f) = self.field(name) else {
            return Ok(None);
        };
        let v = match (&f.data, f.shape.is_empty()) {
            (Data::U64(v), true) => v[0],
            (Data::U32(v), true) => u64::from(v[0]),
            (Data::U8(v), true) => u64::from(v[0]),
            _ => return Err(type_err(f, "an unsigned integer scalar")),
        };
        Ok(Some(v))
    }
    /// A scalar f64 (`f64` or `f32` accepted).
    pub fn scalar_f64(&self, name: &str) -> Result<Option<f64>, FieldError> {
        let Some(f) = self.field(name) else {
            return Ok(None);
        };
        match (&f.data, f.shape.is_empty()) {
            (Data::F64(v), true) => Ok(Some(v[0])),
            (Data::F32(v), true) => Ok(Some(f64::from(v[0]))),
            _ => Err(type_err(f, "a float scalar")),
        }
    }
    /// Text.
    pub fn text(&self, name: &str) -> Result<Option<&str>, FieldError> {
        match self.field(name) {
            None => Ok(None),
            Some(Field {
                data: Data::Str(s), ..
            }) => Ok(Some(s)),
            Some(f) => Err(type_err(f, "text")),
        }
    }
    /// A required f32 array of exactly `shape`.
    pub fn f32_array(&self, name: &str, shape: &[u32]) -> Result<&[f32], FieldError> {
        let f = self.get(name)?;
        match &f.data {
            Data::F32(v) if f.shape == shape => Ok(v),
            _ => Err(type_err(f, &format!("float32 {shape:?}"))),
        }
    }
    /// A required f64 array of exactly `shape`.
    pub fn f64_array(&self, name: &str, shape: &[u32]) -> Result<&[f64], FieldError> {
        let f = self.get(name)?;
        match &f.data {
            Data::F64(v) if f.shape == shape => Ok(v),
            _ => Err(type_err(f, &format!("float64 {shape:?}"))),
        }
    }
    /// A required f64 array with `cols` columns (any number of rows); returns (rows, data).
    pub fn f64_rows(&self, name: &str, cols: u32) -> Result<(usize, &[f64]), FieldError> {
        let f = self.get(name)?;
        match &f.data {
            Data::F64(v) if f.shape.len() == 2 && f.shape[1] == cols => {
                Ok((f.shape[0] as usize, v))
            }
            _ => Err(type_err(f, &format!("float64 [K, {cols}]"))),
        }
    }
    /// An optional u64 array of exactly `shape`.
    pub fn u64_array(&self, name: &str, shape: &[u32]) -> Result<Option<&[u64]>, FieldError> {
        match self.field(name) {
            None => Ok(None),
            Some(f) => match &f.data {
                Data::U64(v) if f.shape == shape => Ok(Some(v)),
                _ => Err(type_err(f, &format!("uint64 {shape:?}"))),
            },
        }
    }
    /// An optional u8 array of exactly `shape`.
    pub fn u8_array(&self, name: &str, shape: &[u32]) -> Result<Option<&[u8]>, FieldError> {
        match self.field(name) {
            None => Ok(None),
            Some(f) => match &f.data {
                Data::U8(v) if f.shape == shape => Ok(Some(v)),
                _ => Err(type_err(f, &format!("uint8 {shape:?}"))),
            },
        }
    }
}

fn type_err(f: &Field, expected: &str) -> FieldError {
    FieldError::Type {
        name: f.name.clone(),
        got: format!("{:?} {:?}", f.data.dtype(), f.shape),
        expected: expected.to_string(),
    }
}

fn check_name(name: &[u8]) -> Result<(), String> {
    if name.is_empty() || name.len() > MAX_NAME as usize {
        return Err(format!("name length {} not in 1..={MAX_NAME}", name.len()));
    }
    if !name
        .iter()
        .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || *b == b'_')
    {
        return Err("name must be [a-z0-9_]".into());
    }
    Ok(())
}

fn elements(shape: &[u32]) -> Option<u64> {
    shape
        .iter()
        .try_fold(1u64, |acc, &d| acc.checked_mul(u64::from(d)))
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        let have = self.bytes.len() - self.pos;
        if n > have {
            return Err(DecodeError::Truncated {
                at: self.pos,
                need: n,
                have,
            });
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let s = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
    fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1)?[0])
    }

    fn field(&mut self, index: usize) -> Result<Field, DecodeError> {
        let bad = |name: &str, problem: String| DecodeError::Field {
            index,
            name: name.to_string(),
            problem,
        };
        let len = self.u8()?;
        let raw = self.take(len as usize)?;
        check_name(raw).map_err(|p| bad(&String::from_utf8_lossy(raw), p))?;
        // check_name allows ASCII only, so this cannot fail; map rather than unwrap anyway.
        let name = std::str::from_utf8(raw)
            .map_err(|e| bad("?", e.to_string()))?
            .to_string();
        let code = self.u8()?;
        let dtype = Dtype::from_u8(code).ok_or_else(|| bad(&name, format!("dtype {code}")))?;
        let ndim = self.u8()?;
        if ndim > MAX_NDIM {
            return Err(bad(&name, format!("{ndim} dimensions > {MAX_NDIM}")));
        }
        if dtype == Dtype::Str && ndim != 1 {
            return Err(bad(
                &name,
                format!("text with {ndim} dimensions, expected 1"),
            ));
        }
        let mut shape = Vec::with_capacity(ndim as usize);
        for _ in 0..ndim {
            shape.push(u32::from_le_bytes(self.array()?));
        }
        let count = elements(&shape).ok_or_else(|| bad(&name, "shape overflows".into()))?;
        let nbytes = count
            .checked_mul(dtype.size() as u64)
            .filter(|n| *n <= MAX_MESSAGE as u64)
            .ok_or_else(|| bad(&name, format!("shape {shape:?} is too large")))?;
        let raw = self.take(nbytes as usize)?;
        let data = match dtype {
            Dtype::F32 => Data::F32(le(raw, f32::from_le_bytes)),
            Dtype::F64 => Data::F64(le(raw, f64::from_le_bytes)),
            Dtype::U8 => Data::U8(raw.to_vec()),
            Dtype::U32 => Data::U32(le(raw, u32::from_le_bytes)),
            Dtype::U64 => Data::U64(le(raw, u64::from_le_bytes)),
            Dtype::I64 => Data::I64(le(raw, i64::from_le_bytes)),
            Dtype::Str => Data::Str(
                String::from_utf8(raw.to_vec())
                    .map_err(|e| bad(&name, format!("text is not UTF-8: {e}")))?,
            ),
        };
        Ok(Field { name, shape, data })
    }
}

fn le<T, const N: usize>(raw: &[u8], f: fn([u8; N]) -> T) -> Vec<T> {
    raw.chunks_exact(N)
        .map(|c| {
            let mut a = [0u8; N];
            a.copy_from_slice(c);
            f(a)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Message {
        Message::new(Kind::StepReply, 42)
            .with(
                "obs",
                vec![2, 3],
                Data::F32(vec![1.0, -2.5, 3.0, 0.0, 1e-9, 7.0]),
            )
            .with("reward", vec![2], Data::F64(vec![0.5, f64::NAN]))
            .with("terminated", vec![2], Data::U8(vec![0, 1]))
            .with("session", vec![], Data::U64(vec![u64::MAX]))
            .with_str("note", "héllo")
    }

    #[test]
    fn header_is_twenty_bytes_little_endian() {
        let b = Message::new(Kind::InfoRequest, 0x0102).encode().unwrap();
        assert_eq!(b.len(), HEADER_LEN);
        assert_eq!(&b[..4], b"VPPB");
        assert_eq!(b[4], VERSION);
        assert_eq!(b[5], Kind::InfoRequest as u8);
        assert_eq!(&b[8..10], &[0x02, 0x01]);
    }

    #[test]
    fn round_trip_keeps_every_field() {
        let m = sample();
        let d = Message::decode(&m.encode().unwrap()).unwrap();
        assert_eq!(d.kind, m.kind);
        assert_eq!(d.seq, 42);
        assert_eq!(d.fields.len(), m.fields.len());
        assert_eq!(d.f32_array("obs", &[2, 3]).unwrap()[1], -2.5);
        assert_eq!(d.text("note").unwrap(), Some("héllo"));
        assert_eq!(d.scalar_u64("session").unwrap(), Some(u64::MAX));
    }

    #[test]
    fn wrong_version_is_reported_as_such() {
        let mut b = sample().encode().unwrap();
        for v in [1, VERSION + 1] {
            b[4] = v;
            assert_eq!(Message::decode(&b), Err(DecodeError::Version { got: v }));
        }
    }

    #[test]
    fn every_truncation_is_an_error() {
        let b = sample().encode().unwrap();
        for n in 0..b.len() {
            assert!(
                Message::decode(&b[..n]).is_err(),
                "prefix of {n} bytes decoded"
            );
        }
    }

    #[test]
    fn huge_shape_is_rejected_without_allocating() {
        let mut b = Message::new(Kind::StepRequest, 1).encode().unwrap();
        b[16..20].copy_from_slice(&1u32.to_le_bytes());
        b.extend_from_slice(&[1, b'a', Dtype::F64 as u8, 2]);
        b.extend_from_slice(&u32::MAX.to_le_bytes());
        b.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            Message::decode(&b),
            Err(DecodeError::Field { .. })
        ));
    }

    #[test]
    fn encode_refuses_inconsistent_shape() {
        let m = Message::new(Kind::StepRequest, 1).with("a", vec![3], Data::F32(vec![1.0]));
        assert!(m.encode().is_err());
    }
}
