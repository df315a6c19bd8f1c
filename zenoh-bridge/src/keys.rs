//! Key expressions of protocol v1: everything of one server lives under
//! `vpp/<namespace>/<server>/`.

use crate::BridgeError;

/// Prefix of every key.
pub const ROOT: &str = "vpp";

/// The keys of one server.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ServerKeys {
    /// `vpp/<ns>/<server>`.
    pub base: String,
}

impl ServerKeys {
    /// Keys of `server` in `namespace`; both must be one non-empty key chunk of
    /// `[A-Za-z0-9_-]` (no `/`, `*`, `$`, `?`, `#`).
    pub fn new(namespace: &str, server: &str) -> Result<Self, BridgeError> {
        for (what, v) in [("namespace", namespace), ("server name", server)] {
            if v.is_empty()
                || !v
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
            {
                return Err(BridgeError::Config(format!(
                    "{what} {v:?} must be a non-empty [A-Za-z0-9_-] string"
                )));
            }
        }
        Ok(Self {
            base: format!("{ROOT}/{namespace}/{server}"),
        })
    }
    /// Queryable: spaces, versions, config.
    pub fn info(&self) -> String {
        format!("{}/info", self.base)
    }
    /// Queryable: open/reset (or close) a session's batch.
    pub fn reset(&self) -> String {
        format!("{}/reset", self.base)
    }
    /// Queryable: step a session's batch.
    pub fn step(&self) -> String {
        format!("{}/step", self.base)
    }
    /// Queryable: evaluate reflex parameter sets.
    pub fn eval(&self) -> String {
        format!("{}/eval", self.base)
    }
    /// Subscriber (server side): step requests of every session over the step stream, the
    /// low-latency pub/sub path (`PROTOCOL.md` "Step stream").
    pub fn stream_requests(&self) -> String {
        format!("{}/stream/*/request", self.base)
    }
    /// Publisher (client side): step requests of session `id` over the step stream.
    pub fn stream_request(&self, id: u64) -> String {
        format!("{}/stream/{id}/request", self.base)
    }
    /// Publisher (server side) / subscriber (client side): the replies of session `id`.
    pub fn stream_reply(&self, id: u64) -> String {
        format!("{}/stream/{id}/reply", self.base)
    }
    /// The session id of a step-stream request key (`None` if `key` is not one of this
    /// server's stream request keys or its id is not a u64).
    pub fn stream_session_of(&self, key: &str) -> Option<u64> {
        key.strip_prefix(&self.base)?
            .strip_prefix("/stream/")?
            .strip_suffix("/request")?
            .parse()
            .ok()
    }
    /// Publisher: trajectory chunks.
    pub fn chunks(&self) -> String {
        format!("{}/rollouts/chunk", self.base)
    }
    /// Publisher: episode summaries.
    pub fn episodes(&self) -> String {
        format!("{}/rollouts/episode", self.base)
    }
    /// Liveliness token announcing the server.
    pub fn alive(&self) -> String {
        format!("{}/alive", self.base)
    }
}

/// Liveliness selector matching every server of a namespace.
pub fn discover(namespace: &str) -> String {
    format!("{ROOT}/{namespace}/*/alive")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stream_request_key_gives_back_its_session() {
        let k = ServerKeys::new("ns", "s0").unwrap();
        assert_eq!(k.stream_session_of(&k.stream_request(42)), Some(42));
        assert_eq!(k.stream_session_of(&k.stream_reply(42)), None);
        assert_eq!(k.stream_session_of("vpp/ns/s0/stream/x/request"), None);
        assert_eq!(k.stream_session_of("vpp/ns/s1/stream/1/request"), None);
    }
}
