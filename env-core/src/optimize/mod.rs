//! Black-box optimisers for the controller parameters (metrics-spec §7).
//!
//! [`cmaes`] is a built-in CMA-ES: ask/tell, pycma-style stopping rules, a box-bound
//! transform, IPOP restarts and a rayon-parallel [`cmaes::minimize`]. [`test_functions`]
//! holds the usual benchmark objectives.

#![deny(missing_docs)]

pub mod cmaes;
pub mod test_functions;
