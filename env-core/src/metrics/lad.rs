//! Exact minimiser of the sum of absolute distances from a point to lines in the plane
//! (estimator A of docs/metrics.md §2.3): lines (unit normal n_k, offset c_k) and a start point →
//! the point P minimising S₁(P) = Σ_k |n_k·P − c_k|.
//!
//! S₁ is convex and piecewise linear, so its minimum lies on a vertex of the line arrangement
//! (a least-absolute-deviations problem). The search walks from vertex to vertex:
//! 1. from the start point, an exact line search across the first line lands on some line j;
//! 2. an exact line search along line j lands on a vertex;
//! 3. at a vertex, the one-sided slopes of S₁ along both directions of every line through it are
//!    compared; the steepest descending one is followed by an exact line search to the next
//!    vertex. When no direction descends the vertex is optimal: S₁'s directional derivative is
//!    linear inside each cone between consecutive lines through the vertex, so checking the
//!    lines' directions checks every direction.
//!
//! Each exact line search minimises Σ_k w_k |t − t_k| (a weighted median of the crossings t_k),
//! so every step lowers S₁ and the walk ends after finitely many vertices. It is deterministic.

use super::MetricsError;

/// A line n·P = c with unit normal n.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Line {
    pub normal: [f64; 2],
    pub offset: f64,
}

impl Line {
    /// Signed distance of `p` from the line.
    pub(crate) fn residual(&self, p: [f64; 2]) -> f64 {
        dot(self.normal, p) - self.offset
    }

    /// Unit direction of the line.
    fn direction(&self) -> [f64; 2] {
        [-self.normal[1], self.normal[0]]
    }
}

/// The minimiser found and its objective S₁.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Minimum {
    pub point: [f64; 2],
    pub objective: f64,
}

/// Relative tolerance below which a line counts as passing through a vertex.
const ON_LINE: f64 = 1e-12;
/// Slope (per line) above which a direction does not count as descending.
const FLAT: f64 = 1e-12;

/// Minimises Σ |n_k·P − c_k| from `start`. `lines` must contain two non-parallel lines.
pub(crate) fn minimize_sum_abs(lines: &[Line], start: [f64; 2]) -> Result<Minimum, MetricsError> {
    let max_iterations = 100 + 10 * lines.len();
    let first = lines.first().ok_or(MetricsError::TooFewSamples {
        name: "force lines",
        len: 0,
        min: 2,
    })?;
    let stuck = |p: [f64; 2], iterations| MetricsError::NoConvergence {
        iterations,
        x: p[0],
        z: p[1],
    };
    // Steps 1 and 2: onto a line, then along it onto a vertex.
    let (p, j) = line_search(lines, start, first.normal).ok_or(stuck(start, 0))?;
    let (mut p, _) = line_search(lines, p, lines[j].direction()).ok_or(stuck(p, 0))?;
    let mut f = objective(lines, p);
    // Step 3: vertex to vertex.
    for _ in 0..max_iterations {
        let Some(d) = steepest_edge(lines, p) else {
            return Ok(Minimum {
                point: p,
                objective: f,
            });
        };
        let next = line_search(lines, p, d).map(|(q, _)| (q, objective(lines, q)));
        match next {
            Some((q, fq)) if fq < f => (p, f) = (q, fq),
            // The descent is below rounding: p is optimal to working precision.
            _ => {
                return Ok(Minimum {
                    point: p,
                    objective: f,
                })
            }
        }
    }
    Err(stuck(p, max_iterations))
}

/// S₁(p) = Σ_k |residual_k(p)|.
pub(crate) fn objective(lines: &[Line], p: [f64; 2]) -> f64 {
    lines.iter().map(|l| l.residual(p).abs()).sum()
}

/// Exact minimisation of S₁ along `p + t·d`: the weighted median of the crossings
/// t_k = −r_k/g_k with weights |g_k|, g_k = n_k·d. Returns the new point and the line crossed
/// there, or `None` if `d` is parallel to every line.
fn line_search(lines: &[Line], p: [f64; 2], d: [f64; 2]) -> Option<([f64; 2], usize)> {
    let mut knots: Vec<(f64, f64, usize)> = lines
        .iter()
        .enumerate()
        .filter_map(|(k, l)| {
            let g = dot(l.normal, d);
            (g != 0.0).then(|| (-l.residual(p) / g, g.abs(), k))
        })
        .collect();
    knots.sort_by(|a, b| a.0.total_cmp(&b.0));
    let half = knots.iter().map(|k| k.1).sum::<f64>() / 2.0;
    let mut cumulative = 0.0;
    let &(t, _, k) = knots.iter().find(|knot| {
        cumulative += knot.1;
        cumulative >= half
    })?;
    Some(([p[0] + t * d[0], p[1] + t * d[1]], k))
}

/// The direction along a line through the vertex `p` in which S₁ falls fastest, or `None` if it
/// rises (or stays flat) in every such direction, i.e. `p` is a minimum.
fn steepest_edge(lines: &[Line], p: [f64; 2]) -> Option<[f64; 2]> {
    let scale =
        1.0 + p[0].abs().max(p[1].abs()) + lines.iter().map(|l| l.offset.abs()).fold(0.0, f64::max);
    let mut through = Vec::new();
    let mut slope_off = [0.0; 2];
    for l in lines {
        let r = l.residual(p);
        if r.abs() <= ON_LINE * scale {
            through.push(l.normal);
        } else {
            slope_off[0] += r.signum() * l.normal[0];
            slope_off[1] += r.signum() * l.normal[1];
        }
    }
    let slope =
        |d: [f64; 2]| dot(slope_off, d) + through.iter().map(|&n| dot(n, d).abs()).sum::<f64>();
    let mut best = None;
    let mut steepest = -FLAT * lines.len() as f64;
    for &n in &through {
        for d in [[-n[1], n[0]], [n[1], -n[0]]] {
            let s = slope(d);
            if s < steepest {
                (best, steepest) = (Some(d), s);
            }
        }
    }
    best
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn line(angle: f64, offset: f64) -> Line {
        Line {
            normal: [angle.cos(), angle.sin()],
            offset,
        }
    }

    /// The smallest S₁ over all pairwise intersections: the global minimum, since a convex
    /// piecewise-linear function of two variables attains its minimum on a vertex.
    fn brute_force_minimum(lines: &[Line]) -> f64 {
        let mut best = f64::INFINITY;
        for (i, a) in lines.iter().enumerate() {
            for b in &lines[i + 1..] {
                let det = a.normal[0] * b.normal[1] - a.normal[1] * b.normal[0];
                if det.abs() > 1e-9 {
                    let p = [
                        (a.offset * b.normal[1] - b.offset * a.normal[1]) / det,
                        (a.normal[0] * b.offset - b.normal[0] * a.offset) / det,
                    ];
                    best = best.min(objective(lines, p));
                }
            }
        }
        best
    }

    #[test]
    fn three_lines_through_one_point_are_minimised_at_that_point() {
        let p = [0.3, -1.2];
        let lines: Vec<Line> = [0.1, 1.0, 2.5]
            .iter()
            .map(|&a| line(a, a.cos() * p[0] + a.sin() * p[1]))
            .collect();
        let m = minimize_sum_abs(&lines, [5.0, 5.0]).unwrap();
        assert!((m.point[0] - p[0]).abs() < 1e-12 && (m.point[1] - p[1]).abs() < 1e-12);
        assert!(m.objective < 1e-12);
    }

    #[test]
    fn no_lines_is_an_error_not_a_panic() {
        assert!(minimize_sum_abs(&[], [0.0, 0.0]).is_err());
    }

    proptest! {
        #[test]
        fn vertex_walk_finds_the_global_minimum(
            spec in prop::collection::vec((0.0..std::f64::consts::PI, -1.0..1.0f64), 2..12),
            start in (-3.0..3.0f64, -3.0..3.0f64),
        ) {
            let lines: Vec<Line> = spec.iter().map(|&(a, c)| line(a, c)).collect();
            let best = brute_force_minimum(&lines);
            prop_assume!(best.is_finite());
            let m = minimize_sum_abs(&lines, [start.0, start.1]).unwrap();
            prop_assert!((m.objective - objective(&lines, m.point)).abs() < 1e-12);
            prop_assert!(m.objective <= best + 1e-9 * (1.0 + best), "{} > {}", m.objective, best);
        }
    }
}
