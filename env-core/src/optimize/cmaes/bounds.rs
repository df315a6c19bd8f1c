//! Box bounds through pycma's periodic linear–quadratic transform (docs/metrics.md §7.3).
//!
//! CMA-ES itself runs unconstrained in *genotype* space. Each candidate x is mapped
//! coordinate-wise onto the box, and the objective is evaluated at the *phenotype* φ(x), which
//! always lies in [lb, ub]. As pycma's `BoxConstraintsLinQuadTransformation` (the transform of
//! its default `BoundTransform` handler), with margins
//! a_l = min((ub − lb)/2, 0.05·max(|lb|, 1)) and a_u = min((ub − lb)/2, 0.05·max(|ub|, 1)),
//! φ is
//! * the identity on [lb + a_l, ub − a_u];
//! * lb + (x − (lb − a_l))²/(4a_l) on [lb − a_l, lb + a_l], and the mirror image at the upper
//!   bound, so φ is C¹ and maps lb − a_l onto lb (and lb − 3a_l, by mirroring, too);
//! * mirrored at lb − a_l and ub + a_u, and periodic with period 2(ub − lb + a_l + a_u).
//!
//! A one-sided bound (the other one infinite) only mirrors and bends on its own side; a
//! coordinate with both bounds infinite is left alone. Because the transform is the identity
//! in the interior, σ keeps its meaning there. The mean is a genotype and may leave the box:
//! [`CmaesState::mean_phenotype`](super::CmaesState::mean_phenotype) maps it back.

use super::CmaesError;

/// Lower and upper bounds per coordinate, with the transform's margins precomputed.
///
/// ```
/// use env_core::optimize::cmaes::BoxBounds;
/// let b = BoxBounds::new(vec![0.0], vec![1.0]).unwrap();
/// assert_eq!(b.transform(&[0.5]).unwrap(), vec![0.5]); // identity inside
/// let y = b.transform(&[-3.0]).unwrap()[0];
/// assert!((0.0..=1.0).contains(&y)); // anything lands in the box
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct BoxBounds {
    lower: Vec<f64>,
    upper: Vec<f64>,
    margin_lower: Vec<f64>,
    margin_upper: Vec<f64>,
}

impl BoxBounds {
    /// Bounds `lower[i] < upper[i]`; either may be infinite (a one-sided or free coordinate).
    ///
    /// # Errors
    /// [`CmaesError::BoundsDimension`] if the lengths differ or are zero,
    /// [`CmaesError::InvalidBounds`] if some `lower[i] < upper[i]` fails (NaN included).
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self, CmaesError> {
        if lower.len() != upper.len() || lower.is_empty() {
            return Err(CmaesError::BoundsDimension {
                lower: lower.len(),
                upper: upper.len(),
                dim: lower.len().max(upper.len()),
            });
        }
        let margin = |b: f64, width: f64| {
            if b.is_finite() {
                (width / 2.0).min(0.05 * b.abs().max(1.0))
            } else {
                1.0
            }
        };
        let mut margin_lower = Vec::with_capacity(lower.len());
        let mut margin_upper = Vec::with_capacity(lower.len());
        for (index, (&lo, &up)) in lower.iter().zip(&upper).enumerate() {
            if lo.is_nan() || up.is_nan() || lo >= up {
                return Err(CmaesError::InvalidBounds {
                    index,
                    lower: lo,
                    upper: up,
                });
            }
            margin_lower.push(margin(lo, up - lo));
            margin_upper.push(margin(up, up - lo));
        }
        Ok(Self {
            lower,
            upper,
            margin_lower,
            margin_upper,
        })
    }

    /// Number of coordinates.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }
    /// Lower bounds.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }
    /// Upper bounds.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// φ(x): maps a genotype onto the box (see the module doc).
    ///
    /// # Errors
    /// [`CmaesError::BoundsDimension`] if `x` has the wrong length.
    pub fn transform(&self, x: &[f64]) -> Result<Vec<f64>, CmaesError> {
        self.check_len(x.len())?;
        Ok(x.iter()
            .enumerate()
            .map(|(i, &xi)| self.transform_coord(i, xi))
            .collect())
    }

    /// φ⁻¹(y) for y in the box: the preimage in [lb − a_l, ub + a_u] (identity in the interior).
    ///
    /// # Errors
    /// [`CmaesError::BoundsDimension`] for a wrong length, [`CmaesError::OutOfBounds`] if some
    /// `y[i]` is outside `[lower[i], upper[i]]` or NaN.
    pub fn inverse(&self, y: &[f64]) -> Result<Vec<f64>, CmaesError> {
        self.check_len(y.len())?;
        y.iter()
            .enumerate()
            .map(|(i, &yi)| {
                let (lb, ub) = (self.lower[i], self.upper[i]);
                let (al, au) = (self.margin_lower[i], self.margin_upper[i]);
                if yi.is_nan() || yi < lb || yi > ub {
                    return Err(CmaesError::OutOfBounds {
                        index: i,
                        value: yi,
                        lower: lb,
                        upper: ub,
                    });
                }
                Ok(if yi < lb + al {
                    lb - al + 2.0 * (al * (yi - lb)).sqrt()
                } else if yi > ub - au {
                    ub + au - 2.0 * (au * (ub - yi)).sqrt()
                } else {
                    yi
                })
            })
            .collect()
    }

    /// φ for coordinate `i`.
    pub(crate) fn transform_coord(&self, i: usize, x: f64) -> f64 {
        let (lb, ub) = (self.lower[i], self.upper[i]);
        let (al, au) = (self.margin_lower[i], self.margin_upper[i]);
        let half_width = (ub - lb) / 2.0; // infinite for a one-sided bound
        let mut y = x;
        // Far outside: shift by whole periods into [s, s + period).
        if y < lb - 2.0 * al - half_width || y > ub + 2.0 * au + half_width {
            let period = 2.0 * (ub - lb + al + au);
            let start = lb - 2.0 * al - half_width;
            y -= period * ((y - start) / period).floor();
        }
        // Mirror into [lb − a_l, ub + a_u].
        if y > ub + au {
            y -= 2.0 * (y - ub - au);
        }
        if y < lb - al {
            y += 2.0 * (lb - al - y);
        }
        // Quadratic near the bounds, identity in between.
        if y < lb + al {
            y = lb + (y - (lb - al)).powi(2) / (4.0 * al);
        } else if y > ub - au {
            y = ub - (y - (ub + au)).powi(2) / (4.0 * au);
        }
        // Guard against rounding at the period shift.
        y.clamp(lb, ub)
    }

    fn check_len(&self, len: usize) -> Result<(), CmaesError> {
        if len == self.dim() {
            Ok(())
        } else {
            Err(CmaesError::BoundsDimension {
                lower: self.dim(),
                upper: self.dim(),
                dim: len,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> BoxBounds {
        BoxBounds::new(vec![1.0, 1.0, -1e99], vec![2.0, 11.0, f64::INFINITY]).unwrap()
    }

    #[test]
    fn margins_follow_pycma_margin_width2() {
        // pycma doctest (margin_width2): bounds [1,2],[1,11] give a_u = 0.1 and 0.55.
        let b = unit();
        assert_eq!(b.margin_upper[..2], [0.1, 0.55]);
        assert_eq!(b.margin_lower[..2], [0.05, 0.05]);
    }

    #[test]
    fn transform_matches_pycma_doctest_values() {
        // pycma: tf([1.52, -2.2, -0.2, 2, 4, 10.4]) with bounds [1,2],[1,11],[1,11]
        // -> [1.52, 4.1, 2.1, 2.0, 4.0, 10.4] (margin_width2).
        let b = BoxBounds::new(vec![1.0; 6], vec![2.0, 11.0, 11.0, 11.0, 11.0, 11.0]).unwrap();
        let y = b.transform(&[1.52, -2.2, -0.2, 2.0, 4.0, 10.4]).unwrap();
        let expected = [1.52, 4.1, 2.1, 2.0, 4.0, 10.4];
        for (got, want) in y.iter().zip(expected) {
            assert!((got - want).abs() < 1e-9, "{y:?}");
        }
    }

    #[test]
    fn transform_lands_in_box_and_is_periodic() {
        let b = unit();
        let period = 2.0 * (2.0 - 1.0 + 0.05 + 0.1);
        for k in -2000..2000 {
            let x = k as f64 * 0.0137;
            let y = b.transform_coord(0, x);
            assert!((1.0..=2.0).contains(&y), "{x} -> {y}");
            let y2 = b.transform_coord(0, x + 3.0 * period);
            assert!((y - y2).abs() < 1e-9, "{x}: {y} vs {y2}");
        }
        // Boundary images: lb − a_l -> lb, ub + a_u -> ub.
        assert_eq!(b.transform_coord(0, 1.0 - 0.05), 1.0);
        assert_eq!(b.transform_coord(0, 2.0 + 0.1), 2.0);
    }

    #[test]
    fn transform_is_c1_at_the_quadratic_junction() {
        let b = unit();
        let h = 1e-7;
        for x in [1.05, 1.95, 0.95, 2.1] {
            let left = (b.transform_coord(0, x) - b.transform_coord(0, x - h)) / h;
            let right = (b.transform_coord(0, x + h) - b.transform_coord(0, x)) / h;
            assert!(
                (left - right).abs() < 1e-5,
                "slope jump at {x}: {left} vs {right}"
            );
        }
    }

    #[test]
    fn one_sided_bound_only_acts_on_its_side() {
        let b = unit();
        assert_eq!(b.transform_coord(2, 1e300), 1e300);
        assert!(b.transform_coord(2, -1e100) >= -1e99);
        let free = BoxBounds::new(vec![f64::NEG_INFINITY], vec![f64::INFINITY]).unwrap();
        assert_eq!(free.transform(&[-7.5]).unwrap(), vec![-7.5]);
    }

    #[test]
    fn inverse_undoes_transform_inside_the_box() {
        let b = unit();
        for y in [1.0, 1.01, 1.05, 1.5, 1.93, 1.99, 2.0] {
            let x = b.inverse(&[y, 5.0, 0.0]).unwrap();
            let back = b.transform(&x).unwrap();
            assert!((back[0] - y).abs() < 1e-12, "{y} -> {x:?} -> {back:?}");
            assert!(x[0] >= 1.0 - 0.05 && x[0] <= 2.0 + 0.1);
        }
    }

    #[test]
    fn bad_bounds_and_points_are_errors_quoting_values() {
        let e = BoxBounds::new(vec![0.0, 3.0], vec![1.0, 3.0]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bounds[1]: need lower < upper, got lower = 3, upper = 3"
        );
        assert!(matches!(
            BoxBounds::new(vec![f64::NAN], vec![1.0]),
            Err(CmaesError::InvalidBounds { index: 0, .. })
        ));
        assert!(matches!(
            BoxBounds::new(vec![0.0], vec![1.0, 2.0]),
            Err(CmaesError::BoundsDimension {
                lower: 1,
                upper: 2,
                ..
            })
        ));
        let b = unit();
        let e = b.inverse(&[2.5, 5.0, 0.0]).unwrap_err();
        assert!(e.to_string().contains("2.5"), "{e}");
        assert!(b.transform(&[1.0]).is_err());
    }
}
