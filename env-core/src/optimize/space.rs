//! The optimised parameters: a named subset of [`ReflexParams`] ↔ normalised CMA-ES
//! coordinates. docs/model.md §9.4 (the paper optimised 12 control parameters but does not list
//! them); docs/metrics.md §7.3 (box bounds by the pycma transform).
//!
//! Coordinate i is u_i = (p_i − lo_i)/(hi_i − lo_i) with [lo_i, hi_i] = `ReflexParams::BOUNDS`,
//! so every coordinate lives in [0, 1] and one σ fits all (the raw defaults of the hip
//! parameters span two orders of magnitude, from 0.05 to 4). The CMA-ES runs with [`BoxBounds`] [0, 1]ⁿ, so
//! every candidate maps back to a parameter inside its bounds.

use serde::{Deserialize, Serialize};

use super::cmaes::BoxBounds;
use super::OptimizeError;
use crate::params::{Model, ReflexParams, HIP_PARAMETERS};

/// A named subset of the reflex parameters with its bounds (the CMA-ES search space).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamSpace {
    names: Vec<String>,
    indices: Vec<usize>,
}

impl Default for ParamSpace {
    fn default() -> Self {
        Self::new(HIP_PARAMETERS).expect("the hip parameters are reflex parameters")
    }
}

impl ParamSpace {
    /// The space of `names` (fields of [`ReflexParams`], in the order given).
    ///
    /// # Errors
    /// [`OptimizeError::ParameterSet`] for an empty or repeated set,
    /// [`OptimizeError::Model`] for an unknown name.
    pub fn new<S: AsRef<str>>(names: impl IntoIterator<Item = S>) -> Result<Self, OptimizeError> {
        let names: Vec<String> = names.into_iter().map(|s| s.as_ref().to_string()).collect();
        if names.is_empty() {
            return Err(OptimizeError::ParameterSet {
                names,
                reason: "is empty",
            });
        }
        let indices = names
            .iter()
            .map(|n| ReflexParams::index_of(n))
            .collect::<Result<Vec<_>, _>>()?;
        let mut sorted = indices.clone();
        sorted.sort_unstable();
        if sorted.windows(2).any(|w| w[0] == w[1]) {
            return Err(OptimizeError::ParameterSet {
                names,
                reason: "names a parameter twice",
            });
        }
        Ok(Self { names, indices })
    }

    /// Number of optimised parameters n.
    pub fn dim(&self) -> usize {
        self.names.len()
    }

    /// The parameter names, in coordinate order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// [lo, hi] of each parameter (`ReflexParams::BOUNDS`).
    pub fn bounds(&self) -> Vec<[f64; 2]> {
        self.indices
            .iter()
            .map(|&i| ReflexParams::BOUNDS[i])
            .collect()
    }

    /// The CMA-ES box [0, 1]ⁿ of the normalised coordinates.
    pub fn box_bounds(&self) -> BoxBounds {
        BoxBounds::new(vec![0.0; self.dim()], vec![1.0; self.dim()])
            .expect("the unit box is a valid box")
    }

    /// The parameter values of `reflex` in coordinate order.
    pub fn values(&self, reflex: &ReflexParams) -> Vec<f64> {
        let all = reflex.to_vec();
        self.indices.iter().map(|&i| all[i]).collect()
    }

    /// Normalised coordinates of `reflex` (each in [0, 1] for a valid parameter set).
    pub fn normalise(&self, reflex: &ReflexParams) -> Vec<f64> {
        self.values(reflex)
            .iter()
            .zip(self.bounds())
            .map(|(v, [lo, hi])| (v - lo) / (hi - lo))
            .collect()
    }

    /// Parameter values of normalised coordinates `u`, clamped into the bounds (the transform
    /// already keeps candidates inside; the clamp only absorbs rounding at the edges).
    pub fn denormalise(&self, u: &[f64]) -> Result<Vec<f64>, OptimizeError> {
        if u.len() != self.dim() {
            return Err(crate::ModelError::Shape(format!(
                "{} coordinates for the {} parameters {:?}",
                u.len(),
                self.dim(),
                self.names
            ))
            .into());
        }
        Ok(u.iter()
            .zip(self.bounds())
            .map(|(x, [lo, hi])| (lo + x * (hi - lo)).clamp(lo, hi))
            .collect())
    }

    /// `base` with the optimised parameters set to the values of coordinates `u`.
    ///
    /// # Errors
    /// A shape error for the wrong number of coordinates, an out-of-range error for a
    /// non-finite coordinate.
    pub fn apply(&self, base: &Model, u: &[f64]) -> Result<Model, OptimizeError> {
        let values = self.denormalise(u)?;
        let mut model = base.clone();
        for (name, v) in self.names.iter().zip(values) {
            model.reflex.set(name, v)?;
        }
        Ok(model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_space_is_the_twelve_hip_parameters_and_round_trips() {
        let s = ParamSpace::default();
        assert_eq!(s.dim(), 12);
        let base = Model::default();
        let u = s.normalise(&base.reflex);
        assert!(u.iter().all(|x| (0.0..=1.0).contains(x)));
        let back = s.apply(&base, &u).unwrap();
        for (a, b) in s.values(&back.reflex).iter().zip(s.values(&base.reflex)) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn bad_sets_and_coordinates_are_errors() {
        assert!(ParamSpace::new(Vec::<String>::new()).is_err());
        let e = ParamSpace::new(["k_p", "k_p"]).unwrap_err();
        assert!(e.to_string().contains("twice"), "{e}");
        let e = ParamSpace::new(["k_pp"]).unwrap_err();
        assert!(e.to_string().contains("k_pp"), "{e}");
        let s = ParamSpace::new(["g_glu"]).unwrap();
        assert!(s.apply(&Model::default(), &[0.1, 0.2]).is_err());
        assert!(s.apply(&Model::default(), &[f64::NAN]).is_err());
        let m = s.apply(&Model::default(), &[1.5]).unwrap();
        assert_eq!(m.reflex.g_glu, 5.0);
    }
}
