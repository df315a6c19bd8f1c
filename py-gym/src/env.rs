//! `BatchEnv` for Python: the Rust-batched env behind `VppWalkerEnv` (n = 1),
//! `VppWalkerVectorEnv` and the SB3 `VppWalkerVecEnv`. Steps with the GIL released
//! (`py.detach`); every call returns fresh numpy arrays (no aliasing of Rust buffers).

use env_core::env::{
    obs_names, AutoresetMode, BatchEnv, EndReason, EnvSpec, RewardTerm, GAIT_STAT_NAMES,
    OBS_VERSION,
};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::{catch, guard, py_err, spec_err};

/// N walker environments stepped together in Rust.
#[pyclass(name = "BatchEnv", module = "vppwalker._core")]
pub struct PyBatchEnv {
    inner: BatchEnv,
    /// Wall time of the last `BatchEnv::step` inside Rust (s), for overhead measurements.
    last_step_seconds: f64,
}

fn flat2<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    data: &[T],
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    PyArray1::from_slice(py, data).reshape([data.len() / cols.max(1), cols])
}

type StepArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
);

/// (points, contact forces, step-down edge x, drop).
type Pose<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    f64,
    f64,
);

#[pymethods]
impl PyBatchEnv {
    /// `spec_json`: the EnvSpec options as JSON; `autoreset`: "next_step", "same_step" or
    /// "disabled"; `num_threads`: None = rayon's global pool, 1 = sequential.
    #[new]
    #[pyo3(signature = (spec_json, num_envs, autoreset = "next_step", num_threads = None))]
    fn new(
        spec_json: &str,
        num_envs: usize,
        autoreset: &str,
        num_threads: Option<usize>,
    ) -> PyResult<Self> {
        guard(|| {
            let mode = match autoreset {
                "next_step" => AutoresetMode::NextStep,
                "same_step" => AutoresetMode::SameStep,
                "disabled" => AutoresetMode::Disabled,
                other => {
                    return Err(py_err(
                        "ConfigError",
                        format!(
                            "autoreset = {other:?} must be \"next_step\", \"same_step\" or \"disabled\""
                        ),
                    ))
                }
            };
            let spec = EnvSpec::from_json(spec_json)
                .and_then(EnvSpec::validate)
                .map_err(spec_err)?;
            let inner = BatchEnv::new(spec, num_envs, mode, num_threads).map_err(spec_err)?;
            Ok(Self {
                inner,
                last_step_seconds: 0.0,
            })
        })
    }

    /// Number of envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }
    /// Observation length.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }
    /// Action length.
    #[getter]
    fn act_dim(&self) -> usize {
        self.inner.act_dim()
    }
    /// Action bounds (low, high).
    #[getter]
    fn action_bounds(&self) -> (f32, f32) {
        self.inner.spec().action_bounds()
    }
    /// Control interval (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.spec().spec.dt_ctrl
    }
    /// Control steps per episode.
    #[getter]
    fn max_steps(&self) -> u64 {
        self.inner.spec().max_steps
    }
    /// The validated spec as JSON (including the model).
    fn spec_json(&self) -> String {
        self.inner.spec().spec.to_json()
    }
    /// Wall time (s) of the last step's Rust work (GIL released), excluding argument conversion
    /// and output copies: the per-step binding overhead is the Python-side time minus this.
    #[getter]
    fn last_step_seconds(&self) -> f64 {
        self.last_step_seconds
    }
    /// Observation layout version.
    #[getter]
    fn obs_version(&self) -> u32 {
        OBS_VERSION
    }
    /// Names of the observation components.
    fn obs_names(&self) -> Vec<String> {
        obs_names(self.inner.spec().spec.delayed_observation)
    }

    /// Reset all envs: env i with seed + i, or `seeds` (one optional seed per env).
    #[pyo3(signature = (seed = None, seeds = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        seeds: Option<Vec<Option<u64>>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        guard(|| {
            let inner = &mut self.inner;
            let r = py.detach(|| {
                catch(|| match &seeds {
                    Some(s) => inner.reset_with(s),
                    None => inner.reset(seed),
                })
            });
            match r {
                Ok(res) => res.map_err(spec_err)?,
                Err(p) => return Err(py_err("InternalError", format!("Rust panic: {p}"))),
            }
            flat2(py, &self.inner.buffers.obs, self.inner.obs_dim())
        })
    }

    /// Step with `actions` (float32, shape (num_envs, act_dim), C-contiguous); returns
    /// (obs, reward, terminated, truncated) as new arrays.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<StepArrays<'py>> {
        guard(|| {
            let (n, a) = (self.inner.len(), self.inner.act_dim());
            let shape = actions.shape();
            if shape != [n, a] {
                return Err(py_err(
                    "ActionError",
                    format!("actions have shape {shape:?}, expected [{n}, {a}]"),
                ));
            }
            let acts = actions
                .as_slice()
                .map_err(|_| py_err("ActionError", "actions must be a C-contiguous array"))?;
            let inner = &mut self.inner;
            let t0 = std::time::Instant::now();
            let r = py.detach(|| catch(|| inner.step(acts)));
            self.last_step_seconds = t0.elapsed().as_secs_f64();
            match r {
                Ok(res) => res.map_err(spec_err)?,
                Err(p) => return Err(py_err("InternalError", format!("Rust panic: {p}"))),
            }
            let b = &self.inner.buffers;
            Ok((
                flat2(py, &b.obs, self.inner.obs_dim())?,
                PyArray1::from_slice(py, &b.reward),
                PyArray1::from_slice(py, &b.terminated),
                PyArray1::from_slice(py, &b.truncated),
            ))
        })
    }

    /// End reasons of the last step (u8 codes, see `end_reason_names`).
    fn reason<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u8>> {
        PyArray1::from_slice(py, &self.inner.buffers.reason)
    }
    /// Unweighted reward terms of the last step, shape (num_envs, n_terms).
    fn terms<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        flat2(py, &self.inner.buffers.terms, RewardTerm::COUNT)
    }
    /// Same-step mode: final observations of the episodes that ended in the last step.
    fn final_obs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        flat2(py, &self.inner.buffers.final_obs, self.inner.obs_dim())
    }
    /// Which rows of `final_obs` are valid.
    fn has_final<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_slice(py, &self.inner.buffers.has_final)
    }
    /// Next-step mode: which envs were reset by the last step.
    fn was_reset<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_slice(py, &self.inner.buffers.was_reset)
    }
    /// Which envs completed a stride in the last step.
    fn stride_done<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_slice(py, &self.inner.buffers.stride_done)
    }
    /// Episode returns (of the ended episode where one ended).
    fn episode_return<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.buffers.episode_return)
    }
    /// Episode lengths in control steps, same convention.
    fn episode_length<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_slice(py, &self.inner.buffers.episode_length)
    }
    /// Gait statistics, shape (num_envs, len(gait_stat_names)).
    fn gait<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        flat2(py, &self.inner.buffers.gait, GAIT_STAT_NAMES.len())
    }

    /// Skeleton points of env `i` for drawing: (points (18, 2) in `point_names` order,
    /// contact forces (4, 2) in N, the step-down edge x or NaN, its drop in m).
    fn pose<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Pose<'py>> {
        guard(|| {
            let w = self
                .inner
                .envs()
                .get(i)
                .and_then(|e| e.walker())
                .ok_or_else(|| py_err("ProtocolError", format!("env {i} has not been reset")))?;
            let s = w.state();
            let ev = w.plant().evaluate(&s.x, &s.ground, &s.contacts);
            let pts: Vec<f64> = ev.kin.pos.iter().flat_map(|p| [p.x, p.y]).collect();
            let f: Vec<f64> = ev.contact_force.iter().flat_map(|p| [p.x, p.y]).collect();
            Ok((
                flat2(py, &pts, 2)?,
                flat2(py, &f, 2)?,
                s.ground.edge_x.unwrap_or(f64::NAN),
                s.ground.drop,
            ))
        })
    }
}

/// Names of the end-reason codes.
#[pyfunction]
pub fn end_reason_names() -> Vec<&'static str> {
    EndReason::NAMES.to_vec()
}
/// Names of the reward terms, in `terms()` column order.
#[pyfunction]
pub fn reward_term_names() -> Vec<&'static str> {
    RewardTerm::NAMES.to_vec()
}
/// Names of the gait statistics, in `gait()` column order.
#[pyfunction]
pub fn gait_stat_names() -> Vec<&'static str> {
    GAIT_STAT_NAMES.to_vec()
}
/// The default env options as JSON.
#[pyfunction]
pub fn default_spec_json() -> String {
    EnvSpec::default().to_json()
}
