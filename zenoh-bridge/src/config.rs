//! The Zenoh session configuration of the bridge: loopback-only by default.
//!
//! Without a config file the session is a peer that listens on exactly the given endpoint
//! (default `tcp/127.0.0.1:7447`) with multicast and gossip scouting off, so no traffic leaves
//! loopback. A standard Zenoh JSON5 config file (TLS, access control, routers,
//! `mode: "router"`) replaces those defaults; `--listen`/`--connect`/`--mode` given on the
//! command line are applied on top of it.

use crate::BridgeError;
use zenoh::Config;

/// Default listen endpoint.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// How to build the session config.
#[derive(Clone, Debug, Default)]
pub struct SessionOptions {
    /// A Zenoh JSON5 config file; `None` = the loopback defaults.
    pub config_file: Option<std::path::PathBuf>,
    /// Listen endpoints (override the file's). Empty with no file = [`DEFAULT_LISTEN`].
    pub listen: Vec<String>,
    /// Connect endpoints (override the file's).
    pub connect: Vec<String>,
    /// `peer`, `client` or `router` (overrides the file's).
    pub mode: Option<String>,
    /// A client of servers (`vpp-bridge optimize`): without a file or `listen` it listens
    /// nowhere instead of on [`DEFAULT_LISTEN`], so it never takes a server's port.
    pub client: bool,
}

fn insert(c: &mut Config, key: &str, json5: &str) -> Result<(), BridgeError> {
    c.insert_json5(key, json5)
        .map_err(|e| BridgeError::Config(format!("zenoh config {key} = {json5}: {e}")))
}

fn list(v: &[String]) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "[]".into())
}

impl SessionOptions {
    /// The Zenoh config.
    pub fn build(&self) -> Result<Config, BridgeError> {
        let mut c = match &self.config_file {
            Some(path) => Config::from_file(path).map_err(|e| {
                BridgeError::Config(format!("zenoh config file {}: {e}", path.display()))
            })?,
            None => {
                let mut c = Config::default();
                insert(&mut c, "mode", "\"peer\"")?;
                insert(&mut c, "scouting/multicast/enabled", "false")?;
                insert(&mut c, "scouting/gossip/enabled", "false")?;
                let listen = if self.listen.is_empty() && self.client {
                    Vec::new()
                } else if self.listen.is_empty() {
                    vec![DEFAULT_LISTEN.to_string()]
                } else {
                    self.listen.clone()
                };
                insert(&mut c, "listen/endpoints", &list(&listen))?;
                c
            }
        };
        if let Some(mode) = &self.mode {
            if !["peer", "client", "router"].contains(&mode.as_str()) {
                return Err(BridgeError::Config(format!(
                    "mode {mode:?} must be peer, client or router"
                )));
            }
            insert(&mut c, "mode", &format!("\"{mode}\""))?;
        }
        if !self.listen.is_empty() {
            insert(&mut c, "listen/endpoints", &list(&self.listen))?;
        }
        if !self.connect.is_empty() {
            insert(&mut c, "connect/endpoints", &list(&self.connect))?;
        }
        Ok(c)
    }
}
