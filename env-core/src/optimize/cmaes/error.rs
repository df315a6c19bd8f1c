//! The one error type of the CMA-ES module.

use thiserror::Error;

/// Everything that can go wrong when setting up or driving a CMA-ES.
///
/// Every message quotes the offending value(s). Bad input never panics: it ends up here.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CmaesError {
    /// The search space must have at least one dimension.
    #[error("dimension must be at least 1, got {dim}")]
    InvalidDimension {
        /// The dimension that was given.
        dim: usize,
    },
    /// The population size λ must be at least 2 (μ = ⌊λ/2⌋ ≥ 1).
    #[error("population size lambda must be at least 2, got {lambda}")]
    PopulationTooSmall {
        /// The population size that was given.
        lambda: usize,
    },
    /// The initial point does not have the dimension of the strategy parameters.
    #[error("x0 has {got} coordinates but the strategy parameters are for dimension {expected}")]
    X0Dimension {
        /// Dimension of the strategy parameters.
        expected: usize,
        /// Length of x0.
        got: usize,
    },
    /// A coordinate of the initial point is NaN or infinite.
    #[error("x0[{index}] = {value} is not finite")]
    NonFiniteX0 {
        /// Index of the coordinate.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The initial step size must be finite and strictly positive.
    #[error("sigma0 must be finite and > 0, got {sigma}")]
    InvalidSigma {
        /// The step size that was given.
        sigma: f64,
    },
    /// `tell` got a different number of f-values than there are candidates.
    #[error("got {got} fitness values for a generation of {expected} candidates")]
    FitnessLengthMismatch {
        /// λ, the number of candidates.
        expected: usize,
        /// Number of f-values passed.
        got: usize,
    },
    /// Every f-value of a generation is NaN: there is nothing to rank.
    #[error("all {lambda} fitness values are NaN; nothing to rank")]
    AllFitnessNan {
        /// λ, the number of candidates.
        lambda: usize,
    },
    /// The generation was asked before the last `tell`: its distribution is gone.
    #[error("generation was sampled at iteration {asked_at} but the optimizer is at iteration {current}")]
    StaleGeneration {
        /// Iteration at which `ask` produced it.
        asked_at: usize,
        /// Current iteration of the optimizer.
        current: usize,
    },
    /// Injected deviates: wrong number of vectors.
    #[error("expected {expected} deviate vectors (lambda), got {got}")]
    DeviateCount {
        /// λ.
        expected: usize,
        /// Number of vectors passed.
        got: usize,
    },
    /// Injected deviates: a vector of the wrong length.
    #[error("deviate vector {index} has length {got}, expected {expected}")]
    DeviateDimension {
        /// Index of the vector.
        index: usize,
        /// The search-space dimension.
        expected: usize,
        /// Its length.
        got: usize,
    },
    /// Injected deviates: a NaN or infinite value.
    #[error("deviate [{index}][{coord}] = {value} is not finite")]
    NonFiniteDeviate {
        /// Index of the vector.
        index: usize,
        /// Coordinate inside it.
        coord: usize,
        /// The value.
        value: f64,
    },
    /// Lower and upper bound vectors differ in length, or do not match the dimension.
    #[error("bounds have {lower} lower and {upper} upper values for dimension {dim}")]
    BoundsDimension {
        /// Number of lower bounds.
        lower: usize,
        /// Number of upper bounds.
        upper: usize,
        /// Dimension they must have.
        dim: usize,
    },
    /// A bound pair is not `lower < upper` (NaN counts as invalid).
    #[error("bounds[{index}]: need lower < upper, got lower = {lower}, upper = {upper}")]
    InvalidBounds {
        /// Coordinate index.
        index: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },
    /// A point (x0, or the argument of [`BoxBounds::inverse`](super::BoxBounds::inverse)) lies
    /// outside the box.
    #[error("point[{index}] = {value} lies outside its bounds [{lower}, {upper}]")]
    OutOfBounds {
        /// Coordinate index.
        index: usize,
        /// Value of the point there.
        value: f64,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
    /// An option has a value outside its domain.
    #[error("option {name} = {value} is invalid: {reason}")]
    InvalidOption {
        /// Name of the option.
        name: &'static str,
        /// Its value, formatted.
        value: String,
        /// What is required.
        reason: &'static str,
    },
    /// The covariance matrix has a NaN or infinite entry.
    #[error("covariance matrix has a non-finite entry C[{row}][{col}] = {value} at iteration {iteration}")]
    NonFiniteCovariance {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The entry.
        value: f64,
        /// Iteration of the update.
        iteration: usize,
    },
    /// The covariance matrix lost positive definiteness (numerically).
    #[error("covariance matrix is not positive definite at iteration {iteration}: smallest eigenvalue {min_eigenvalue}")]
    NotPositiveDefinite {
        /// Smallest eigenvalue found.
        min_eigenvalue: f64,
        /// Iteration of the update.
        iteration: usize,
    },
    /// The symmetric eigensolver did not converge.
    #[error("eigendecomposition of the {dim}x{dim} covariance matrix did not converge at iteration {iteration}")]
    EigenNoConvergence {
        /// Dimension.
        dim: usize,
        /// Iteration of the update.
        iteration: usize,
    },
}
