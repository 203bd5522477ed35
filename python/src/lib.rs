//! `mrs._mrs`: the simulator's [`VecEnv`] for Python — views of its step buffers (buffer protocol), the
//! scripted actions, pictures of a state; the Python package (`python/mrs`) builds its PettingZoo
//! `ParallelEnv` and its batched `VecEnv` on it.
//!
//! Every quantity comes from the `mrs` library: shapes and names from [`EnvSpec`], observations, rewards,
//! masks and flags from [`SimEnv`]'s buffers, scripted actions from [`SimEnv::scripted_actions`],
//! pictures from [`mrs::render`]. Errors in what a user wrote (a scenario file) raise `ScenarioError`
//! with the library's `file:line:column` diagnostic text; nothing here panics on user input.

use mrs::diagnostic::UserError;
use mrs::env::{EnvSpec, VecEnv};
use mrs::sim::SimEnv;
use pyo3::buffer::PyBuffer;
use pyo3::exceptions::{PyBufferError, PyIndexError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use std::ffi::{CStr, c_int, c_void};
use std::path::PathBuf;

pyo3::create_exception!(
    _mrs,
    ScenarioError,
    PyValueError,
    "An error in a scenario file (or another input the user wrote), with its file:line:column diagnostic."
);

/// The Python exception for a library error: `ScenarioError` with the rendered diagnostic when the
/// chain holds a [`UserError`], else `RuntimeError`.
fn py_err(err: anyhow::Error) -> PyErr {
    match err.chain().find_map(|e| e.downcast_ref::<UserError>()) {
        Some(user) => ScenarioError::new_err(mrs::diagnostic::render(user)),
        None => PyRuntimeError::new_err(format!("{err:#}")),
    }
}

/// The step buffers of a [`mrs::env::Step`], and the current mask.
#[derive(Clone, Copy)]
enum Slot {
    Obs,
    FinalObs,
    Rewards,
    TermRewards,
    StepMask,
    Mask,
    Terminated,
    Truncated,
    Outcome,
}

/// Where each simulator buffer lives, recorded the first time it is seen.
///
/// The buffers handed to Python are views of these buffers (no copy per step). [`VecEnv`]'s contract is
/// that an implementation keeps its buffers for its whole life; [`Addresses::pin`] checks it before every
/// view is made, so a change breaking it fails loudly instead of leaving views of freed memory.
#[derive(Default)]
struct Addresses([Option<usize>; 9]);

impl Addresses {
    /// Checks that `data` is where buffer `slot` was first seen (recording it the first time).
    fn pin<T>(&mut self, slot: Slot, data: &[T]) -> PyResult<()> {
        let at = data.as_ptr() as usize;
        if *self.0[slot as usize].get_or_insert(at) == at {
            Ok(())
        } else {
            Err(PyRuntimeError::new_err(
                "mrs: the simulator moved a step buffer (VecEnv's contract: buffers live as long as the env); \
                 views of it are no longer valid",
            ))
        }
    }
}

/// Environments of one scenario stepped together: `Sim(path, num_envs, threads=None)`.
///
/// `reset`, `mask` and `step` return read-only [`View`]s of the simulator's buffers, which the next
/// `step` or `reset` overwrites in place (copy what you keep). Each view holds a reference to this
/// object, so the buffers outlive every view. The GIL is held while stepping, so no Python thread reads
/// a view while the simulator writes it.
#[pyclass(module = "mrs._mrs")]
struct Sim {
    env: SimEnv,
    addresses: Addresses,
    /// The actions of the step being taken, copied from the caller's array.
    actions: Vec<f32>,
    /// Scripted actions before they are copied into the caller's array.
    scripted: Vec<f32>,
}

/// Element types of the buffers, with their buffer-protocol format characters.
trait Item {
    const FORMAT: &'static CStr;
}
impl Item for f32 {
    const FORMAT: &'static CStr = c"f";
}
impl Item for bool {
    const FORMAT: &'static CStr = c"?";
}
impl Item for i32 {
    const FORMAT: &'static CStr = c"i";
}

/// A read-only, one-dimensional buffer-protocol view of one of a [`Sim`]'s buffers (`numpy.frombuffer`
/// makes an array of it without copying); it keeps the `Sim`, and so the memory, alive.
#[pyclass(module = "mrs._mrs", frozen)]
struct View {
    #[allow(dead_code, reason = "held, never read: it keeps the Sim, and so the memory, alive")]
    owner: Py<Sim>,
    /// Address of the first element (an address, not a pointer, so that the class is `Send + Sync`).
    at: usize,
    /// Number of elements.
    len: usize,
    itemsize: usize,
    format: &'static CStr,
}

/// A [`View`] of `data`, one of `owner`'s buffers, after checking it did not move.
fn view<T: Item>(
    owner: &Bound<'_, Sim>,
    addresses: &mut Addresses,
    slot: Slot,
    data: &[T],
) -> PyResult<View> {
    addresses.pin(slot, data)?;
    Ok(View {
        owner: owner.clone().unbind(),
        at: data.as_ptr() as usize,
        len: data.len(),
        itemsize: size_of::<T>(),
        format: T::FORMAT,
    })
}

#[pymethods]
impl View {
    /// The buffer protocol: a read-only, C-contiguous, one-dimensional buffer of `len` items.
    ///
    /// # Safety
    ///
    /// Called by Python with a valid `Py_buffer` to fill. The memory stays valid while the buffer is
    /// held: the buffer holds this view, the view its `Sim`, and the `Sim` keeps the buffer at the same
    /// address for its life (checked by [`Addresses::pin`] when the view was made).
    unsafe fn __getbuffer__(
        slf: Bound<'_, Self>,
        buffer: *mut pyo3::ffi::Py_buffer,
        flags: c_int,
    ) -> PyResult<()> {
        use pyo3::ffi::{PyBUF_FORMAT, PyBUF_ND, PyBUF_STRIDES, PyBUF_WRITABLE};
        if buffer.is_null() {
            return Err(PyBufferError::new_err("no Py_buffer to fill"));
        }
        if flags & PyBUF_WRITABLE == PyBUF_WRITABLE {
            return Err(PyBufferError::new_err("mrs buffers are read-only"));
        }
        let this = slf.get();
        let (at, len, itemsize, format) = (this.at, this.len, this.itemsize, this.format);
        // SAFETY: `buffer` is non-null and Python's to fill; shape and strides point into the
        // `Py_buffer` itself, which outlives every use of them.
        unsafe {
            (*buffer).buf = at as *mut c_void;
            (*buffer).len = (len * itemsize) as isize;
            (*buffer).readonly = 1;
            (*buffer).itemsize = itemsize as isize;
            (*buffer).format = if flags & PyBUF_FORMAT == PyBUF_FORMAT {
                format.as_ptr().cast_mut()
            } else {
                std::ptr::null_mut()
            };
            (*buffer).ndim = 1;
            (*buffer).shape =
                if flags & PyBUF_ND == PyBUF_ND { &raw mut (*buffer).len } else { std::ptr::null_mut() };
            (*buffer).strides = if flags & PyBUF_STRIDES == PyBUF_STRIDES {
                &raw mut (*buffer).itemsize
            } else {
                std::ptr::null_mut()
            };
            (*buffer).suboffsets = std::ptr::null_mut();
            (*buffer).internal = std::ptr::null_mut();
            (*buffer).obj = slf.into_any().into_ptr();
        }
        Ok(())
    }

    unsafe fn __releasebuffer__(&self, _buffer: *mut pyo3::ffi::Py_buffer) {
        // Nothing to free: the format string is static.
    }

    fn __len__(&self) -> usize {
        self.len
    }
}

impl Sim {
    fn spec(&self) -> &EnvSpec {
        self.env.spec()
    }

    /// Checks that `env` indexes one of the environments.
    fn check_env(&self, env: usize) -> PyResult<()> {
        let n = self.spec().num_envs;
        if env < n {
            Ok(())
        } else {
            Err(PyIndexError::new_err(format!("environment {env} of {n} (0..{n})")))
        }
    }

    /// Checks that `buf` is a C-contiguous buffer of shape `[B, N, act_dim]`.
    fn check_actions(&self, buf: &PyBuffer<f32>, what: &str) -> PyResult<()> {
        let spec = self.spec();
        let shape = [spec.num_envs, spec.agents.len(), spec.act_dim];
        if buf.shape() != shape {
            return Err(PyValueError::new_err(format!(
                "{what} have shape {:?}; this env takes [num_envs, num_agents, act_dim] = {shape:?}",
                buf.shape()
            )));
        }
        if !buf.is_c_contiguous() {
            return Err(PyValueError::new_err(format!("{what} must be C-contiguous")));
        }
        Ok(())
    }
}

#[pymethods]
impl Sim {
    /// Loads and checks the scenario at `path` and builds `num_envs` environments of it, stepped by
    /// `threads` worker threads (default: `MRS_SIM_THREADS`, else every core).
    #[new]
    #[pyo3(signature = (path, num_envs, threads=None))]
    fn new(path: PathBuf, num_envs: usize, threads: Option<usize>) -> PyResult<Self> {
        let scenario = mrs::scenario::load(&path).map_err(|e| py_err(e.into()))?;
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let threads = threads.unwrap_or_else(mrs::sim::default_threads);
        let env = SimEnv::with_threads(&scenario, None, num_envs, threads).map_err(py_err)?;
        Ok(Sim { env, addresses: Addresses::default(), actions: Vec::new(), scripted: Vec::new() })
    }

    /// The env's shapes and names ([`EnvSpec`]) as a dict, plus the scenario's name, threads and shards.
    fn spec_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let spec = self.spec();
        let agents = spec
            .agents
            .iter()
            .map(|a| {
                let d = PyDict::new(py);
                d.set_item("id", &a.id)?;
                d.set_item("role", &a.role)?;
                d.set_item("team", &a.team)?;
                d.set_item("reward_terms", &a.reward_terms)?;
                Ok(d)
            })
            .collect::<PyResult<Vec<_>>>()?;
        let d = PyDict::new(py);
        d.set_item("scenario", &self.env.model().scenario.name)?;
        d.set_item("num_envs", spec.num_envs)?;
        d.set_item("agents", agents)?;
        d.set_item("obs_dim", spec.obs_dim)?;
        d.set_item("act_dim", spec.act_dim)?;
        d.set_item("max_terms", spec.max_terms)?;
        d.set_item("outcomes", &spec.outcomes)?;
        d.set_item("outcome_winners", &spec.outcome_winners)?;
        d.set_item("horizon", spec.horizon)?;
        d.set_item("threads", self.env.threads())?;
        d.set_item("shards", self.env.shards())?;
        Ok(d)
    }

    /// Resets every environment (environment `b` seeded from `(seed, b)` only); returns a view of the
    /// observations `[B, N, obs_dim]` (float32).
    fn reset(slf: &Bound<'_, Self>, seed: u64) -> PyResult<View> {
        let mut this = slf.try_borrow_mut()?;
        let Sim { env, addresses, .. } = &mut *this;
        let obs = env.reset(seed);
        view(slf, addresses, Slot::Obs, obs)
    }

    /// A view of the live-agent mask `[B, N]` (float32) of the current observations (1.0: present and
    /// not destroyed).
    fn mask(slf: &Bound<'_, Self>) -> PyResult<View> {
        let mut this = slf.try_borrow_mut()?;
        let Sim { env, addresses, .. } = &mut *this;
        let mask = env.mask();
        view(slf, addresses, Slot::Mask, mask)
    }

    /// Steps every environment with `actions` `[B, N, act_dim]` (a C-contiguous float32 buffer, finite;
    /// the simulator clamps it to −1..1); finished environments reset themselves. Returns views of
    /// `(obs, final_obs, rewards, term_rewards, step_mask, mask, terminated, truncated, outcome)`, as
    /// [`mrs::env::Step`] defines them (`step_mask` is its `mask`); `mask` is that of the returned `obs`.
    fn step<'py>(slf: &Bound<'py, Self>, actions: PyBuffer<f32>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let mut this = slf.try_borrow_mut()?;
        this.check_actions(&actions, "actions")?;
        let Sim { env, addresses, actions: acts, .. } = &mut *this;
        acts.resize(actions.item_count(), 0.0);
        actions.copy_to_slice(py, acts)?;
        if let Some(k) = acts.iter().position(|x| !x.is_finite()) {
            let (n, a) = (env.spec().agents.len(), env.spec().act_dim);
            return Err(PyValueError::new_err(format!(
                "actions[{}, {}, {}] is {}; actions must be finite",
                k / (n * a),
                k / a % n,
                k % a,
                acts[k]
            )));
        }
        let step = env.step(acts);
        let views = (
            view(slf, addresses, Slot::Obs, step.obs)?,
            view(slf, addresses, Slot::FinalObs, step.final_obs)?,
            view(slf, addresses, Slot::Rewards, step.rewards)?,
            view(slf, addresses, Slot::TermRewards, step.term_rewards)?,
            view(slf, addresses, Slot::StepMask, step.mask)?,
        );
        let flags = (
            view(slf, addresses, Slot::Terminated, step.terminated)?,
            view(slf, addresses, Slot::Truncated, step.truncated)?,
            view(slf, addresses, Slot::Outcome, step.outcome)?,
        );
        let mask = view(slf, addresses, Slot::Mask, env.mask())?;
        let (obs, final_obs, rewards, term_rewards, step_mask) = views;
        let (terminated, truncated, outcome) = flags;
        (obs, final_obs, rewards, term_rewards, step_mask, mask, terminated, truncated, outcome)
            .into_pyobject(py)
    }

    /// Writes the simulator's scripted actions `[B, N, act_dim]` for every agent, for the current states,
    /// into `out` (a writeable, C-contiguous float32 buffer).
    fn scripted_actions(&mut self, py: Python<'_>, out: PyBuffer<f32>) -> PyResult<()> {
        self.check_actions(&out, "out")?;
        if out.readonly() {
            return Err(PyValueError::new_err("out is read-only"));
        }
        self.scripted.resize(out.item_count(), 0.0);
        self.env.scripted_actions(&mut self.scripted);
        out.copy_from_slice(py, &self.scripted)
    }

    /// Per agent slot of environment `env`: whether its robot is live (present, not destroyed) in the
    /// state after the last step's move — before the automatic reset when that step ended the episode.
    fn live_after_move(&self, env: usize) -> PyResult<Vec<bool>> {
        self.check_env(env)?;
        let audit = self.env.audit(env);
        Ok(self
            .spec()
            .agents
            .iter()
            .map(|a| audit.robots.iter().any(|r| r.id == a.id && !r.destroyed))
            .collect())
    }

    /// Environment `env`'s state after the last step's move as an SVG document (`mrs render`'s picture).
    #[pyo3(signature = (env, plot_px=600))]
    fn render_svg(&self, env: usize, plot_px: u32) -> PyResult<String> {
        self.check_env(env)?;
        let opts = mrs::render::Options { plot_px, ..Default::default() };
        mrs::render::state_svg(&self.env.model().scenario, &self.env.audit(env), &opts).map_err(py_err)
    }

    /// The same picture as `(height, width, rgb)`: RGB pixels, row-major, three bytes each.
    #[pyo3(signature = (env, plot_px=600))]
    fn render_rgb<'py>(
        &self,
        py: Python<'py>,
        env: usize,
        plot_px: u32,
    ) -> PyResult<(u32, u32, Bound<'py, PyBytes>)> {
        self.check_env(env)?;
        let opts = mrs::render::Options { plot_px, ..Default::default() };
        let (w, h, rgb) = mrs::render::state_rgb(&self.env.model().scenario, &self.env.audit(env), &opts)
            .map_err(py_err)?;
        Ok((h, w, PyBytes::new(py, &rgb)))
    }
}

/// The simulator of `mrs` for Python (see the package `mrs` for the documented API).
#[pymodule]
mod _mrs {
    #[pymodule_export]
    use super::ScenarioError;
    #[pymodule_export]
    use super::Sim;
    #[pymodule_export]
    use super::View;
}
