//! The error type of the gait optimisation (objective, parameter space, archive, runs).

use thiserror::Error;

use super::cmaes::CmaesError;
use crate::error::ModelError;

/// Everything that can go wrong in an optimisation run. Messages quote the offending values.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum OptimizeError {
    /// The model or a simulation option was rejected.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The CMA-ES rejected its input.
    #[error(transparent)]
    Cmaes(#[from] CmaesError),
    /// An option of the objective or the run is out of range.
    #[error("invalid option {name} = {value}: {reason}")]
    InvalidOption {
        /// The option.
        name: &'static str,
        /// Its value, as given.
        value: String,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// The optimised parameter set is empty or names a parameter twice.
    #[error("parameter set {names:?}: {reason}")]
    ParameterSet {
        /// The names given.
        names: Vec<String>,
        /// What is wrong with them.
        reason: &'static str,
    },
    /// A file could not be read or written.
    #[error("i/o error on {path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's message.
        message: String,
    },
    /// A checkpoint, archive or log line could not be parsed.
    #[error("cannot parse {path} (line {line}): {message}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line number (0 for a whole-file JSON document).
        line: usize,
        /// The parser's message.
        message: String,
    },
    /// A [`super::run::CandidateEvaluator`] failed (e.g. no server left to walk a share of a
    /// generation on); the message says which candidates and why.
    #[error("candidate evaluation failed: {0}")]
    Evaluation(String),
    /// A checkpoint was written by a run with other settings than the one resuming it.
    #[error("checkpoint {path} belongs to another run: {what} differs (checkpoint {checkpoint}, now {now})")]
    CheckpointMismatch {
        /// The checkpoint file.
        path: String,
        /// The setting that differs.
        what: &'static str,
        /// Its value in the checkpoint.
        checkpoint: String,
        /// Its value in the resuming run.
        now: String,
    },
}

impl OptimizeError {
    pub(crate) fn io(path: &std::path::Path, e: std::io::Error) -> Self {
        Self::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
}
