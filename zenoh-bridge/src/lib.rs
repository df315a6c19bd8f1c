//! # zenoh-bridge: VppWalker over Zenoh
//!
//! Serves env-core's batched environment and reflex evaluation to learners on other machines;
//! the wire protocol is `PROTOCOL.md`.
//!
//! | module | inputs → outputs |
//! |---|---|
//! | [`codec`] | bytes ↔ [`codec::Message`] (protocol v1: header + named little-endian arrays) |
//! | [`keys`] | namespace, server name → key expressions |
//! | [`config`] | command-line options or a Zenoh config file → loopback-safe `zenoh::Config` |
//! | [`eval`] | model + reflex vectors + sim/objective settings → outcomes, staged costs; eval messages |
//! | [`server`] | a Zenoh session + [`server::ServerOptions`] → queryables, liveliness, rollouts |
//! | [`client`] | requests to one server, discovery, [`client::RemoteBatchEnv`] (reset/step over the wire) |
//! | [`measure`] | model + reflex vectors + run settings + step-down protocol → the study's gait measures; measure messages |
//! | [`farm`] | a CMA-ES generation or a batch of archived gaits → shares over the `eval` of several servers → outcomes or measures in order |
//!
//! ```
//! use vpp_bridge::codec::{Data, Kind, Message};
//! let m = Message::new(Kind::StepRequest, 7)
//!     .with("session", vec![], Data::U64(vec![1]))
//!     .with("actions", vec![1, 2], Data::F32(vec![0.0, 0.5]));
//! let back = Message::decode(&m.encode()?)?;
//! assert_eq!(back, m);
//! # Ok::<(), vpp_bridge::codec::DecodeError>(())
//! ```

#![deny(missing_docs)]

pub mod client;
pub mod codec;
pub mod config;
pub mod eval;
pub mod farm;
pub mod keys;
pub mod measure;
pub mod server;

/// Errors of the bridge outside a single request (those become error replies).
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// Bad command-line option or config.
    #[error("configuration: {0}")]
    Config(String),
    /// The env spec is invalid.
    #[error(transparent)]
    Spec(#[from] env_core::env::SpecError),
    /// Zenoh failed (session, declarations).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// An optimisation run failed (settings, files, or a generation no server could walk).
    #[error(transparent)]
    Optimize(#[from] env_core::optimize::OptimizeError),
}
