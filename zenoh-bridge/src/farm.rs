//! Distributed CMA-ES: a generation's candidates → contiguous shares over the `eval`
//! queryables of several servers → outcomes in candidate order (env-core's
//! [`CandidateEvaluator`], so `run_with` writes the files of a local run).
//!
//! Each generation: find the servers (the named ones, or those whose liveliness token is up in
//! the namespace), split the candidates into contiguous blocks over them in name order, send
//! every block at once and collect the replies. A server that does not answer (killed, closed,
//! hung past the timeout) or answers `internal` loses its share, which is split again over the
//! servers still answering; the generation fails only when none is left. Any other error reply
//! (a bad request, a model the server rejects) fails the generation at once: it would fail the
//! same everywhere. The split decides only where a candidate is walked, never its outcome (a
//! walk is deterministic and the request carries every setting), so retries and the number of
//! servers cannot change a run.

use std::time::Duration;

use env_core::optimize::objective::{Outcome, Score};
use env_core::optimize::run::{CandidateBatch, CandidateEvaluator};
use env_core::optimize::study::{GaitMeasurer, GaitMeasures, StudyBatch};
use env_core::optimize::OptimizeError;
use env_core::params::ReflexParams;
use env_core::Model;
use zenoh::Session;

use crate::client::{discover, ClientError, Pending, Server};
use crate::codec::{ErrorCode, Message};
use crate::eval::{self, EvalSettings};
use crate::measure::{self, MeasureSettings};

/// Which servers walk the candidates.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Servers {
    /// Every server alive in the namespace at each generation; waits for at least `expect`
    /// before the first one.
    Discover {
        /// Servers to wait for before the first generation (≥ 1).
        expect: usize,
    },
    /// These servers, in this order.
    Named(Vec<String>),
}

/// A share of a generation that had to be walked elsewhere.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Lost {
    /// Generation, counted from the first one this evaluator walked.
    pub generation: usize,
    /// The server that lost it.
    pub server: String,
    /// Candidate indices of the share.
    pub candidates: Vec<usize>,
    /// Why.
    pub why: String,
}

/// Farms each generation out to `vpp-bridge serve` processes; see the module note.
pub struct RemoteEvaluator {
    session: Session,
    namespace: String,
    servers: Servers,
    /// How long a share may take before its server counts as lost.
    pub timeout: Duration,
    /// How long discovery waits for the expected servers.
    pub discovery_timeout: Duration,
    generation: usize,
    /// Shares re-sent to other servers so far.
    pub lost: Vec<Lost>,
    /// Prints a line on stderr when a share is lost (off in tests).
    pub verbose: bool,
    /// The client name on the servers (`None`: the session's id, see [`Server::client`]); with
    /// access control, the name the credentials allow.
    pub client: Option<String>,
}

impl std::fmt::Debug for RemoteEvaluator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RemoteEvaluator")
            .field("namespace", &self.namespace)
            .field("servers", &self.servers)
            .field("timeout", &self.timeout)
            .finish()
    }
}

/// Contiguous blocks of `items` over `n` workers, the first `len % n` one longer (numpy's
/// `array_split`, as the Python evaluator splits).
pub fn split<T: Clone>(items: &[T], n: usize) -> Vec<Vec<T>> {
    let n = n.max(1);
    let (q, r) = (items.len() / n, items.len() % n);
    let mut out = Vec::with_capacity(n);
    let mut at = 0;
    for i in 0..n {
        let len = q + usize::from(i < r);
        out.push(items[at..at + len].to_vec());
        at += len;
    }
    out
}

impl RemoteEvaluator {
    /// An evaluator on `session` for the servers of `namespace`; a share may take up to
    /// `timeout`.
    pub fn new(session: &Session, namespace: &str, servers: Servers, timeout: Duration) -> Self {
        Self {
            session: session.clone(),
            namespace: namespace.to_string(),
            servers,
            timeout,
            discovery_timeout: Duration::from_secs(10),
            generation: 0,
            lost: Vec::new(),
            verbose: false,
            client: None,
        }
    }

    /// The servers to use now, in split order.
    pub fn servers(&self) -> Result<Vec<Server>, ClientError> {
        let names = match &self.servers {
            Servers::Named(names) => names.clone(),
            Servers::Discover { expect } => {
                let expect = if self.generation == 0 { *expect } else { 1 };
                discover(
                    &self.session,
                    &self.namespace,
                    expect,
                    self.discovery_timeout,
                )?
            }
        };
        names
            .iter()
            .map(|n| {
                let s = Server::new(&self.session, &self.namespace, n, self.timeout)?;
                match &self.client {
                    Some(c) => s.as_client(c),
                    None => Ok(s),
                }
            })
            .collect()
    }

    /// Sends the `k` items (candidates or gaits) in shares to `servers`, each share as the
    /// message `request` makes of its item indices, decodes each reply with `decode` (the
    /// reply, the share's length) and re-sends lost shares; returns the results in item order.
    fn farm<R>(
        &mut self,
        k: usize,
        mut servers: Vec<Server>,
        request: impl Fn(&[usize]) -> Message,
        decode: impl Fn(&Message, usize) -> Result<Vec<R>, String>,
    ) -> Result<Vec<R>, String> {
        let mut results: Vec<Option<R>> = (0..k).map(|_| None).collect();
        let mut todo: Vec<usize> = (0..k).collect();
        while !todo.is_empty() {
            if servers.is_empty() {
                let lost: Vec<String> = self
                    .lost
                    .iter()
                    .filter(|l| l.generation == self.generation)
                    .map(|l| format!("{}: {}", l.server, l.why))
                    .collect();
                return Err(format!(
                    "items {todo:?} of batch {}: no server left in namespace {:?} ({})",
                    self.generation,
                    self.namespace,
                    lost.join("; ")
                ));
            }
            let shares = split(&todo, servers.len());
            let sent: Vec<(usize, Vec<usize>, Result<Pending, ClientError>)> = shares
                .into_iter()
                .enumerate()
                .filter(|(_, share)| !share.is_empty())
                .map(|(s, share)| {
                    let server = &servers[s];
                    let pending = server.send(&server.client_keys.eval(), &request(&share));
                    (s, share, pending)
                })
                .collect();
            let mut again = Vec::new();
            let mut dead = Vec::new();
            for (s, share, pending) in sent {
                let reply = pending.and_then(Pending::receive);
                let decoded = match reply {
                    Ok(msg) => decode(&msg, share.len())
                        .map_err(|e| format!("server {}: {e}", servers[s].name)),
                    Err(
                        e @ (ClientError::Gone { .. }
                        | ClientError::Remote {
                            code: Some(ErrorCode::Internal),
                            ..
                        }),
                    ) => {
                        let lost = Lost {
                            generation: self.generation,
                            server: servers[s].name.clone(),
                            candidates: share.clone(),
                            why: e.to_string(),
                        };
                        if self.verbose {
                            eprintln!(
                                "vpp-bridge: server {} lost items {:?} of batch {} ({}); \
                                 re-sending them",
                                lost.server, lost.candidates, lost.generation, lost.why
                            );
                        }
                        self.lost.push(lost);
                        again.extend(share);
                        dead.push(s);
                        continue;
                    }
                    Err(e) => Err(e.to_string()),
                };
                for (c, r) in share.into_iter().zip(decoded?) {
                    results[c] = Some(r);
                }
            }
            servers = servers
                .into_iter()
                .enumerate()
                .filter(|(s, _)| !dead.contains(s))
                .map(|(_, server)| server)
                .collect();
            again.sort_unstable();
            todo = again;
        }
        Ok(results.into_iter().flatten().collect())
    }

    /// The reflex vectors of `models` as rows, after checking that each differs from `base` in
    /// its reflex parameters only (what a request can carry: the base once, a vector each).
    fn reflex_rows(base: &Model, models: &[&Model]) -> Result<Vec<f64>, OptimizeError> {
        for (k, m) in models.iter().enumerate() {
            let mut same = (*m).clone();
            same.reflex = base.reflex.clone();
            if same != *base {
                return Err(OptimizeError::Evaluation(format!(
                    "model {k} differs from the base model outside the reflex parameters; \
                     a request cannot carry it"
                )));
            }
        }
        Ok(models.iter().flat_map(|m| m.reflex.to_vec()).collect())
    }

    /// The rows of `params` for the item indices of a share.
    fn share_rows(params: &[f64], share: &[usize]) -> Vec<f64> {
        share
            .iter()
            .flat_map(|&c| params[c * ReflexParams::COUNT..(c + 1) * ReflexParams::COUNT].iter())
            .copied()
            .collect()
    }

    /// [`RemoteEvaluator::farm`] of one batch on the servers of now, counted as a batch.
    fn farm_batch<R>(
        &mut self,
        params: &[f64],
        request: impl Fn(&[f64]) -> Message,
        decode: impl Fn(&Message, usize) -> Result<Vec<R>, String>,
    ) -> Result<Vec<R>, OptimizeError> {
        let servers = self
            .servers()
            .map_err(|e| OptimizeError::Evaluation(e.to_string()))?;
        let k = params.len() / ReflexParams::COUNT;
        let result = self.farm(
            k,
            servers,
            |share| request(&Self::share_rows(params, share)),
            decode,
        );
        self.generation += 1;
        result.map_err(OptimizeError::Evaluation)
    }
}

impl CandidateEvaluator for RemoteEvaluator {
    fn evaluate(
        &mut self,
        batch: &CandidateBatch<'_>,
    ) -> Result<Vec<(Outcome, Score)>, OptimizeError> {
        let settings = EvalSettings {
            base: batch.base.clone(),
            sim: batch.sim.clone(),
            objective: batch.objective.clone(),
        };
        let models: Vec<&Model> = batch.models.iter().collect();
        let params = Self::reflex_rows(batch.base, &models)?;
        self.farm_batch(
            &params,
            |rows| settings.request(0, rows),
            |msg, k| eval::outcomes_of_reply(msg, k, &settings.objective),
        )
    }
}

/// The whole-archive study with the gaits walked by the servers (`vpp-bridge archive-study`):
/// each batch goes out as `MeasureRequest` shares, like a generation's candidates.
impl GaitMeasurer for RemoteEvaluator {
    fn batch_size(&self) -> usize {
        // Enough for every server's threads; the servers are not known before the batch.
        64
    }

    fn measure(&mut self, batch: &StudyBatch<'_>) -> Result<Vec<GaitMeasures>, OptimizeError> {
        let settings = MeasureSettings {
            eval: EvalSettings {
                base: batch.base.clone(),
                sim: batch.sim.clone(),
                objective: batch.objective.clone(),
            },
            stepdown: *batch.stepdown,
        };
        let params = Self::reflex_rows(batch.base, batch.models)?;
        self.farm_batch(
            &params,
            |rows| settings.request(0, rows),
            measure::measures_of_reply,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::split;

    #[test]
    fn split_is_contiguous_covers_everything_and_front_loads_the_remainder() {
        let items: Vec<usize> = (0..11).collect();
        let blocks = split(&items, 3);
        assert_eq!(
            blocks,
            vec![vec![0, 1, 2, 3], vec![4, 5, 6, 7], vec![8, 9, 10]]
        );
        assert_eq!(split(&items[..2], 3), vec![vec![0], vec![1], vec![]]);
        assert_eq!(split(&items[..0], 2), vec![Vec::<usize>::new(), vec![]]);
    }
}
