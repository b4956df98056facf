//! `dialbits._core`: disco-core's environments, units and channels for Python.
//!
//! This is the Rust half of the `disco` Python package (its Python half,
//! `python/disco`, wraps these classes as PettingZoo `ParallelEnv`s and
//! Gymnasium spaces). Everything here works on batches: B copies of an
//! environment stepped in one call, numpy arrays in and out, so that a
//! Python trainer has no per-copy loop of its own. A single environment is a
//! batch of one.
//!
//! Seeds: `reset(seed)` starts copy `b` from the seed `seed + b` (so copy `b`
//! of a batch is the single environment reset with `seed + b`), and each
//! later episode of a copy (`next_episode`) from a seed derived from that one
//! and the episode's index. A copy's first episode is exactly disco-core's
//! environment reset with that seed, so a Python episode and a Rust one from
//! the same seed are the same episode.
//!
//! Errors: every bad input (a wrong shape, an action out of range, a step
//! after the end, a parameter out of range) is a `dialbits.DiscoError`, a
//! subclass of `ValueError`, with disco-core's message; nothing here panics
//! on input.

use disco_core::communication::channel::Channel;
use disco_core::communication::units::{Estimator, UnitKind, UnitMode, UnitParams, UNITS};
use disco_core::environments::{
    Integration, MatrixGame, SpeakerListener, SwitchAction, SwitchRiddle, LISTENER_ACTIONS, LISTENER_OBS, SPEAKER_OBS,
};
use disco_core::rng::{derive_seed, rng_from_seed, Rng};
use disco_core::DiscoError;
use ndarray::{Array1, Array2, Array3, Array4, ArrayView2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
};
use pyo3::prelude::*;

pyo3::create_exception!(
    _core,
    DiscoErrorPy,
    pyo3::exceptions::PyValueError,
    "A bad input to disco: a parameter out of range, an array of the wrong shape, an action out of range, a step after the end."
);

fn err(e: DiscoError) -> PyErr {
    DiscoErrorPy::new_err(e.to_string())
}

fn invalid(name: &'static str, value: impl ToString, why: impl Into<String>) -> PyErr {
    err(DiscoError::invalid(name, value, why))
}

/// The seed of episode `episode` of copy `copy` of a batch reset with `seed`.
fn episode_seed(seed: u64, copy: usize, episode: u64) -> u64 {
    let base = seed.wrapping_add(copy as u64);
    if episode == 0 {
        base
    } else {
        derive_seed(base, &["episode", &episode.to_string()])
    }
}

fn check_copies(copies: usize) -> PyResult<()> {
    if copies == 0 {
        return Err(invalid("copies", copies, "a batch holds at least one copy"));
    }
    Ok(())
}

fn check_shape(name: &'static str, got: &[usize], want: &[usize]) -> PyResult<()> {
    if got != want {
        return Err(invalid(
            name,
            format!("an array of shape {got:?}"),
            format!("expected shape {want:?}"),
        ));
    }
    Ok(())
}

fn channel_of(flip_prob: f64, flip_bits: usize) -> Channel {
    if flip_prob == 0.0 {
        Channel::Identity
    } else {
        Channel::BitFlip {
            p: flip_prob,
            k: flip_bits,
        }
    }
}

/// Where each copy of a batch is in its seed stream.
#[derive(Debug, Clone, Default)]
struct Seeds {
    seed: u64,
    episodes: Vec<u64>,
    started: bool,
}

impl Seeds {
    fn new(copies: usize) -> Self {
        Self {
            seed: 0,
            episodes: vec![0; copies],
            started: false,
        }
    }
    fn reset(&mut self, seed: u64) {
        self.seed = seed;
        self.episodes.iter_mut().for_each(|e| *e = 0);
        self.started = true;
    }
    /// The next episode's seed of copy `b`.
    fn next(&mut self, b: usize) -> PyResult<u64> {
        if !self.started {
            return Err(invalid("next_episode", "before reset", "call reset(seed) first"));
        }
        self.episodes[b] += 1;
        Ok(episode_seed(self.seed, b, self.episodes[b]))
    }
    fn current(&self, b: usize) -> u64 {
        episode_seed(self.seed, b, self.episodes[b])
    }
}

/// Which copies a mask selects (all of them without one).
fn selected(mask: Option<PyReadonlyArray1<bool>>, copies: usize) -> PyResult<Vec<bool>> {
    match mask {
        None => Ok(vec![true; copies]),
        Some(m) => {
            let m = m.as_array();
            check_shape("mask", m.shape(), &[copies])?;
            Ok(m.to_vec())
        }
    }
}

/// B copies of the Matrix game (N agents, numbers in 0..M), with its message
/// round: each agent's message of `bits` bits reaches every other agent
/// through the channel (each copy corrupted with probability `flip_prob` by
/// `flip_bits` flipped bits), then every agent answers same (0) or different (1).
#[pyclass(module = "dialbits._core")]
struct MatrixBatch {
    games: Vec<MatrixGame>,
    channel_rngs: Vec<Rng>,
    seeds: Seeds,
    agents: usize,
    numbers: usize,
    bits: usize,
    channel: Channel,
    sent: Vec<bool>,
}

impl MatrixBatch {
    fn start(&mut self, b: usize, seed: u64) {
        self.games[b].reset(seed);
        self.channel_rngs[b] = rng_from_seed(derive_seed(seed, &["channel"]));
        self.sent[b] = false;
    }

    fn numbers_array(&self) -> Array2<i64> {
        let mut out = Array2::zeros((self.games.len(), self.agents));
        for (b, g) in self.games.iter().enumerate() {
            for (i, &n) in g.numbers().iter().enumerate() {
                out[[b, i]] = n as i64;
            }
        }
        out
    }
}

#[pymethods]
impl MatrixBatch {
    #[new]
    #[pyo3(signature = (copies=1, agents=5, numbers=256, bits=8, flip_prob=0.0, flip_bits=1))]
    fn new(
        copies: usize,
        agents: usize,
        numbers: usize,
        bits: usize,
        flip_prob: f64,
        flip_bits: usize,
    ) -> PyResult<Self> {
        check_copies(copies)?;
        MatrixGame::check(agents, numbers).map_err(err)?;
        if !(0.0..=1.0).contains(&flip_prob) {
            return Err(invalid("flip_prob", flip_prob, "a probability in [0, 1]"));
        }
        let channel = channel_of(flip_prob, flip_bits);
        if bits == 0 && flip_prob > 0.0 {
            return Err(invalid(
                "flip_prob",
                flip_prob,
                "a noisy channel needs messages (bits >= 1)",
            ));
        }
        if bits > 0 {
            channel.check(bits).map_err(err)?;
        }
        let game = MatrixGame::new(agents, numbers).map_err(err)?;
        Ok(Self {
            games: vec![game; copies],
            channel_rngs: vec![rng_from_seed(0); copies],
            seeds: Seeds::new(copies),
            agents,
            numbers,
            bits,
            channel,
            sent: vec![false; copies],
        })
    }

    /// The number of copies B.
    #[getter]
    fn copies(&self) -> usize {
        self.games.len()
    }
    /// N.
    #[getter]
    fn agents(&self) -> usize {
        self.agents
    }
    /// M.
    #[getter]
    fn numbers(&self) -> usize {
        self.numbers
    }
    /// Message size.
    #[getter]
    fn bits(&self) -> usize {
        self.bits
    }

    /// Starts every copy (copy b from seed + b); returns the numbers, (B, N).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> Bound<'py, PyArray2<i64>> {
        self.seeds.reset(seed);
        for b in 0..self.games.len() {
            let s = self.seeds.current(b);
            self.start(b, s);
        }
        self.numbers_array().into_pyarray(py)
    }

    /// Starts the next episode of the copies in `mask` (all without one);
    /// returns every copy's numbers.
    #[pyo3(signature = (mask=None))]
    fn next_episode<'py>(
        &mut self,
        py: Python<'py>,
        mask: Option<PyReadonlyArray1<bool>>,
    ) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let which = selected(mask, self.games.len())?;
        for (b, &w) in which.iter().enumerate() {
            if w {
                let s = self.seeds.next(b)?;
                self.start(b, s);
            }
        }
        Ok(self.numbers_array().into_pyarray(py))
    }

    /// The message round: `messages` (B, N, bits), each agent's message
    /// (0/1, or any real values: the channel flips m to 1 - m). Returns what
    /// each agent hears, (B, N, N - 1, bits), the others' messages in agent
    /// order after the channel, and the derivative of each received value by
    /// the sent one (1, or -1 where a bit was flipped), of the same shape.
    #[allow(clippy::type_complexity)]
    fn transmit<'py>(
        &mut self,
        py: Python<'py>,
        messages: PyReadonlyArray3<f32>,
    ) -> PyResult<(Bound<'py, PyArray4<f32>>, Bound<'py, PyArray4<f32>>)> {
        let m = messages.as_array();
        let (copies, n, bits) = (self.games.len(), self.agents, self.bits);
        if bits == 0 {
            return Err(invalid("transmit", "called", "this game has no messages (bits = 0)"));
        }
        check_shape("messages", m.shape(), &[copies, n, bits])?;
        let mut heard = Array4::zeros((copies, n, n - 1, bits));
        let mut sign = Array4::zeros((copies, n, n - 1, bits));
        let mut rows = Array2::zeros((n, (n - 1) * bits));
        let (mut out, mut cache) = (Array2::zeros((0, 0)), Default::default());
        for b in 0..copies {
            if self.games[b].is_done() {
                return Err(invalid("transmit", "after the end", "call reset or next_episode first"));
            }
            if self.sent[b] {
                return Err(invalid(
                    "transmit",
                    "twice",
                    "one message round per episode, then answer",
                ));
            }
            for i in 0..n {
                for (slot, j) in (0..n).filter(|&j| j != i).enumerate() {
                    for k in 0..bits {
                        rows[[i, slot * bits + k]] = m[[b, j, k]];
                    }
                }
            }
            self.channel
                .forward_into(rows.view(), bits, &mut self.channel_rngs[b], &mut out, &mut cache);
            for i in 0..n {
                for slot in 0..n - 1 {
                    for k in 0..bits {
                        heard[[b, i, slot, k]] = out[[i, slot * bits + k]];
                        sign[[b, i, slot, k]] = cache.dm_out_dm_in[[i, slot * bits + k]];
                    }
                }
            }
            self.sent[b] = true;
        }
        Ok((heard.into_pyarray(py), sign.into_pyarray(py)))
    }

    /// Every agent answers, `actions` (B, N) of 0 (same) and 1 (different);
    /// returns the rewards (B, N); every copy's episode ends.
    fn answer<'py>(&mut self, py: Python<'py>, actions: PyReadonlyArray2<i64>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let a = actions.as_array();
        let (copies, n) = (self.games.len(), self.agents);
        check_shape("actions", a.shape(), &[copies, n])?;
        if let Some(&bad) = a.iter().find(|&&x| !(0..=1).contains(&x)) {
            return Err(invalid("action", bad, "answers are 0 (same) or 1 (different)"));
        }
        if self.bits > 0 {
            if let Some(b) = (0..copies).find(|&b| !self.sent[b] && !self.games[b].is_done()) {
                return Err(invalid(
                    "answer",
                    format!("copy {b} before its message round"),
                    "call transmit first (or make the game with bits = 0)",
                ));
            }
        }
        let mut rewards = Array2::zeros((copies, n));
        let mut acts = vec![0usize; n];
        for b in 0..copies {
            for i in 0..n {
                acts[i] = a[[b, i]] as usize;
            }
            let step = self.games[b].step(&acts).map_err(err)?;
            for i in 0..n {
                rewards[[b, i]] = step.rewards[i];
            }
        }
        Ok(rewards.into_pyarray(py))
    }
}

/// B copies of MPE's speaker-listener scenario (`integration` "v3" or "v4").
#[pyclass(module = "dialbits._core")]
struct SpeakerListenerBatch {
    envs: Vec<SpeakerListener>,
    seeds: Seeds,
    started: bool,
}

type SlArrays<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>);

impl SpeakerListenerBatch {
    fn observations<'py>(&self, py: Python<'py>) -> SlArrays<'py> {
        let b = self.envs.len();
        let mut s = Array2::zeros((b, SPEAKER_OBS));
        let mut l = Array2::zeros((b, LISTENER_OBS));
        for (c, env) in self.envs.iter().enumerate() {
            let (so, lo) = env.observe();
            for (k, v) in so.iter().enumerate() {
                s[[c, k]] = *v as f32;
            }
            for (k, v) in lo.iter().enumerate() {
                l[[c, k]] = *v as f32;
            }
        }
        (s.into_pyarray(py), l.into_pyarray(py))
    }
}

#[pymethods]
impl SpeakerListenerBatch {
    #[new]
    #[pyo3(signature = (copies=1, integration="v3"))]
    fn new(copies: usize, integration: &str) -> PyResult<Self> {
        check_copies(copies)?;
        let integration = match integration {
            "v3" => Integration::V3,
            "v4" => Integration::V4,
            other => return Err(invalid("integration", other, "expected v3 or v4")),
        };
        Ok(Self {
            envs: vec![SpeakerListener::new(integration); copies],
            seeds: Seeds::new(copies),
            started: false,
        })
    }

    /// The number of copies B.
    #[getter]
    fn copies(&self) -> usize {
        self.envs.len()
    }

    /// Starts every copy (copy b from seed + b); returns the speaker's (B, 3)
    /// and the listener's (B, 8) observations.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> SlArrays<'py> {
        self.seeds.reset(seed);
        for b in 0..self.envs.len() {
            let s = self.seeds.current(b);
            self.envs[b].reset(s);
        }
        self.started = true;
        self.observations(py)
    }

    /// Starts the next episode of the copies in `mask` (all without one);
    /// returns every copy's observations.
    #[pyo3(signature = (mask=None))]
    fn next_episode<'py>(&mut self, py: Python<'py>, mask: Option<PyReadonlyArray1<bool>>) -> PyResult<SlArrays<'py>> {
        let which = selected(mask, self.envs.len())?;
        for (b, &w) in which.iter().enumerate() {
            if w {
                let s = self.seeds.next(b)?;
                self.envs[b].reset(s);
            }
        }
        Ok(self.observations(py))
    }

    /// One step of every copy, `actions` (B,) the listener's moves in 0..5
    /// (no-op, -x, +x, -y, +y). Returns the observations, the reward (B,)
    /// (both agents get it) and whether each copy's episode was truncated
    /// (after 25 steps).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<i64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f32>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let a = actions.as_array();
        check_shape("actions", a.shape(), &[self.envs.len()])?;
        if !self.started {
            return Err(invalid("step", "before reset", "call reset(seed) first"));
        }
        if let Some(&bad) = a.iter().find(|&&x| !(0..LISTENER_ACTIONS as i64).contains(&x)) {
            return Err(invalid(
                "action",
                bad,
                "listener actions are 0..5 (no-op, -x, +x, -y, +y)",
            ));
        }
        let mut rewards = Array1::zeros(self.envs.len());
        let mut truncated = Array1::from_elem(self.envs.len(), false);
        for (b, env) in self.envs.iter_mut().enumerate() {
            let out = env.step(a[b] as usize).map_err(err)?;
            rewards[b] = out.rewards[0] as f32;
            truncated[b] = out.truncations[0];
        }
        let (s, l) = self.observations(py);
        Ok((s, l, rewards.into_pyarray(py), truncated.into_pyarray(py)))
    }

    /// Positions for drawing, (B, 5, 2): the speaker, the listener and the
    /// three landmarks; and each copy's goal landmark, (B,).
    fn positions<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray1<i64>>) {
        let b = self.envs.len();
        let mut p = Array3::zeros((b, 5, 2));
        let mut goal = Array1::zeros(b);
        for (c, env) in self.envs.iter().enumerate() {
            let s = env.state();
            let all = [
                s.speaker_pos,
                s.listener_pos,
                s.landmarks[0],
                s.landmarks[1],
                s.landmarks[2],
            ];
            for (k, xy) in all.iter().enumerate() {
                p[[c, k, 0]] = xy[0] as f32;
                p[[c, k, 1]] = xy[1] as f32;
            }
            goal[c] = s.goal as i64;
        }
        (p.into_pyarray(py), goal.into_pyarray(py))
    }
}

/// B copies of DIAL's Switch Riddle with n >= 3 prisoners: every day one
/// prisoner is in the room; it may tell that everyone has been there (+1 if
/// right, -1 if not, the end either way), and it leaves a `bits`-bit message
/// (DIAL's switch) for whoever is in the room the next day.
#[pyclass(module = "dialbits._core")]
struct SwitchBatch {
    envs: Vec<SwitchRiddle>,
    seeds: Seeds,
    bits: usize,
    /// The message waiting in the room, per copy.
    switch: Array2<f32>,
    started: bool,
}

type SwitchObsArrays<'py> = (Bound<'py, PyArray3<i64>>, Bound<'py, PyArray3<f32>>);

impl SwitchBatch {
    fn start(&mut self, b: usize, seed: u64) {
        self.envs[b].reset(seed);
        self.switch.row_mut(b).fill(0.0);
    }

    /// (B, n, 3): in the room (0/1), own previous action (0: none yet, the
    /// first day; 1: None; 2: Tell), day index; and (B, n, bits): the message
    /// each prisoner reads (the switch for the one in the room, zeros for the others).
    fn observations<'py>(&self, py: Python<'py>) -> SwitchObsArrays<'py> {
        let (b, n) = (self.envs.len(), self.envs[0].agents());
        let mut obs = Array3::zeros((b, n, 3));
        let mut msg = Array3::zeros((b, n, self.bits));
        for (c, env) in self.envs.iter().enumerate() {
            let room = env.room();
            for i in 0..n {
                obs[[c, i, 0]] = i64::from(i == room);
                obs[[c, i, 1]] = match env.previous(i) {
                    None => 0,
                    Some(SwitchAction::None) => 1,
                    Some(SwitchAction::Tell) => 2,
                };
                obs[[c, i, 2]] = env.today() as i64;
            }
            for k in 0..self.bits {
                msg[[c, room, k]] = self.switch[[c, k]];
            }
        }
        (obs.into_pyarray(py), msg.into_pyarray(py))
    }
}

#[pymethods]
impl SwitchBatch {
    #[new]
    #[pyo3(signature = (copies=1, agents=3, bits=1))]
    fn new(copies: usize, agents: usize, bits: usize) -> PyResult<Self> {
        check_copies(copies)?;
        if bits == 0 || bits > 16 {
            return Err(invalid("bits", bits, "the switch carries 1 to 16 bits"));
        }
        let env = SwitchRiddle::new(agents).map_err(err)?;
        Ok(Self {
            envs: vec![env; copies],
            seeds: Seeds::new(copies),
            bits,
            switch: Array2::zeros((copies, bits)),
            started: false,
        })
    }

    /// The number of copies B.
    #[getter]
    fn copies(&self) -> usize {
        self.envs.len()
    }
    /// n.
    #[getter]
    fn agents(&self) -> usize {
        self.envs[0].agents()
    }
    /// The horizon, 4n - 6 days.
    #[getter]
    fn days(&self) -> usize {
        self.envs[0].days()
    }
    /// The switch's size.
    #[getter]
    fn bits(&self) -> usize {
        self.bits
    }

    /// Starts every copy (copy b from seed + b); returns the observations
    /// (B, n, 3) and the messages read (B, n, bits).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> SwitchObsArrays<'py> {
        self.seeds.reset(seed);
        for b in 0..self.envs.len() {
            let s = self.seeds.current(b);
            self.start(b, s);
        }
        self.started = true;
        self.observations(py)
    }

    /// Starts the next episode of the copies in `mask` (all without one).
    #[pyo3(signature = (mask=None))]
    fn next_episode<'py>(
        &mut self,
        py: Python<'py>,
        mask: Option<PyReadonlyArray1<bool>>,
    ) -> PyResult<SwitchObsArrays<'py>> {
        let which = selected(mask, self.envs.len())?;
        for (b, &w) in which.iter().enumerate() {
            if w {
                let s = self.seeds.next(b)?;
                self.start(b, s);
            }
        }
        Ok(self.observations(py))
    }

    /// One day of every copy: `actions` (B, n), 0 (None) or 1 (Tell), only the
    /// room's counting; `messages` (B, n, bits), only the room's kept (for
    /// the next day's prisoner). Returns the observations, the messages read,
    /// the shared reward (B,) and whether each copy's episode is over (B,).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<i64>,
        messages: PyReadonlyArray3<f32>,
    ) -> PyResult<(
        Bound<'py, PyArray3<i64>>,
        Bound<'py, PyArray3<f32>>,
        Bound<'py, PyArray1<f32>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let (copies, n) = (self.envs.len(), self.envs[0].agents());
        let a = actions.as_array();
        let m = messages.as_array();
        check_shape("actions", a.shape(), &[copies, n])?;
        check_shape("messages", m.shape(), &[copies, n, self.bits])?;
        if !self.started {
            return Err(invalid("step", "before reset", "call reset(seed) first"));
        }
        if let Some(&bad) = a.iter().find(|&&x| !(0..=1).contains(&x)) {
            return Err(invalid("action", bad, "actions are 0 (None) or 1 (Tell)"));
        }
        if let Some(b) = (0..copies).find(|&b| self.envs[b].is_done()) {
            return Err(invalid(
                "step",
                format!("copy {b} after its end"),
                "call reset or next_episode first",
            ));
        }
        let mut rewards = Array1::zeros(copies);
        let mut done = Array1::from_elem(copies, false);
        let mut acts = vec![SwitchAction::None; n];
        for b in 0..copies {
            let room = self.envs[b].room();
            for i in 0..n {
                acts[i] = SwitchAction::from_index(a[[b, i]] as usize);
            }
            let out = self.envs[b].step(&acts).map_err(err)?;
            for k in 0..self.bits {
                self.switch[[b, k]] = m[[b, room, k]];
            }
            rewards[b] = out.rewards[0];
            done[b] = out.terminations[0];
        }
        let (obs, msg) = self.observations(py);
        Ok((obs, msg, rewards.into_pyarray(py), done.into_pyarray(py)))
    }
}

/// An explicit, seeded random stream (disco-core's ChaCha8), for the units'
/// and channels' noise: the same seed gives the same draws as in Rust.
#[pyclass(module = "dialbits._core")]
struct Generator {
    rng: Rng,
}

#[pymethods]
impl Generator {
    #[new]
    fn new(seed: u64) -> Self {
        Self {
            rng: rng_from_seed(seed),
        }
    }
}

fn unit_of(unit: &str, sigma: f32, tau: f32) -> PyResult<disco_core::communication::units::DiscretizationUnit> {
    let kind = UnitKind::from_name(unit).map_err(err)?;
    kind.build(UnitParams {
        sigma,
        tau,
        ..UnitParams::default()
    })
    .map_err(err)
}

/// Two arrays of one shape: a forward's output and its derivative.
type Pair<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>);

/// The units' command-line names, in disco's table order.
#[pyfunction]
fn unit_names() -> Vec<&'static str> {
    UNITS.iter().map(|f| f.name).collect()
}

/// Whether a unit's gradient flows through its message (`dm/dx` is a
/// derivative of the message: DRU, STE, GS, ST-DRU, ST-GS, the baselines) or
/// is a score function (`d log p(m | x) / dx`: the REINFORCE unit, RIAL's).
#[pyfunction]
fn unit_is_pathwise(unit: &str) -> PyResult<bool> {
    Ok(unit_of(unit, 2.0, 1.0)?.discretizer().estimator() == Estimator::Pathwise)
}

/// A unit's training forward on logits `x` (rows, bits): the messages and
/// the surrogate derivative dm/dx that its backward multiplies the
/// message's gradient by (both at the noise drawn from `rng`, one draw per
/// element in row-major order).
#[pyfunction]
#[pyo3(signature = (unit, x, rng, sigma=2.0, tau=1.0))]
fn unit_train<'py>(
    py: Python<'py>,
    unit: &str,
    x: PyReadonlyArray2<f32>,
    rng: &mut Generator,
    sigma: f32,
    tau: f32,
) -> PyResult<Pair<'py>> {
    let u = unit_of(unit, sigma, tau)?;
    let x = finite(x.as_array())?;
    let (m, cache) = u.forward_train(x, &mut rng.rng);
    Ok((m.into_pyarray(py), cache.dm_dx.into_pyarray(py)))
}

/// A unit's evaluation forward on logits `x` (rows, bits): hard bits for
/// the paper's units (GS and ST-GS still sample, from `rng`).
#[pyfunction]
#[pyo3(signature = (unit, x, rng, sigma=2.0, tau=1.0, mode="eval"))]
fn unit_eval<'py>(
    py: Python<'py>,
    unit: &str,
    x: PyReadonlyArray2<f32>,
    rng: &mut Generator,
    sigma: f32,
    tau: f32,
    mode: &str,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let u = unit_of(unit, sigma, tau)?;
    let x = finite(x.as_array())?;
    let mode = match mode {
        "eval" => UnitMode::Eval,
        "train" => UnitMode::Train,
        other => return Err(invalid("mode", other, "expected eval or train")),
    };
    Ok(u.forward_mode(mode, x, &mut rng.rng).into_pyarray(py))
}

fn finite(x: ArrayView2<'_, f32>) -> PyResult<ArrayView2<'_, f32>> {
    if let Some(bad) = x.iter().find(|v| !v.is_finite()) {
        return Err(invalid("x", bad, "logits must be finite numbers"));
    }
    Ok(x)
}

/// The bit-flip channel on messages `m` (rows, slots * bits), one block of
/// `bits` columns per message copy: each copy corrupted with probability
/// `p` by `k` distinct flipped bits (m -> 1 - m). Returns the received
/// messages and their derivative by the sent ones (1, or -1 where flipped).
#[pyfunction]
#[pyo3(signature = (m, bits, p, k, rng))]
fn bit_flip<'py>(
    py: Python<'py>,
    m: PyReadonlyArray2<f32>,
    bits: usize,
    p: f64,
    k: usize,
    rng: &mut Generator,
) -> PyResult<Pair<'py>> {
    let m = m.as_array();
    if bits == 0 || !m.ncols().is_multiple_of(bits) {
        return Err(invalid(
            "bits",
            bits,
            format!("the messages' {} columns are blocks of bits >= 1 each", m.ncols()),
        ));
    }
    if !(0.0..=1.0).contains(&p) {
        return Err(invalid("p", p, "a probability in [0, 1]"));
    }
    let channel = Channel::BitFlip { p, k };
    channel.check(bits).map_err(err)?;
    let (out, cache) = channel.forward(m, bits, &mut rng.rng);
    Ok((out.into_pyarray(py), cache.dm_out_dm_in.into_pyarray(py)))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("DiscoError", m.py().get_type::<DiscoErrorPy>())?;
    m.add_class::<MatrixBatch>()?;
    m.add_class::<SpeakerListenerBatch>()?;
    m.add_class::<SwitchBatch>()?;
    m.add_class::<Generator>()?;
    m.add_function(wrap_pyfunction!(unit_names, m)?)?;
    m.add_function(wrap_pyfunction!(unit_is_pathwise, m)?)?;
    m.add_function(wrap_pyfunction!(unit_train, m)?)?;
    m.add_function(wrap_pyfunction!(unit_eval, m)?)?;
    m.add_function(wrap_pyfunction!(bit_flip, m)?)?;
    m.add("LISTENER_ACTIONS", LISTENER_ACTIONS)?;
    Ok(())
}
