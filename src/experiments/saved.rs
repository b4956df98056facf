//! A saved run of any task, as the `evaluate` binary loads it: the networks a
//! sweep writes to `<out>/data/networks/<binary>/<unit>-seed<k>.json`, the
//! task they were trained on, and (beside them, `<unit>-seed<k>.final_eval.json`)
//! where their final evaluation drew its episodes from.
//!
//! The file says which task it is: a Switch Riddle run has a `switch_riddle`
//! field, a Matrix run's `setup` has `agents` and `numbers`, a
//! speaker-listener run's has `integration`. Anything else (another file, a
//! corrupt one, another format) is a clear error naming the file.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use crate::communication::channel::Channel;
use crate::communication::units::UnitKind;
use crate::error::{DiscoError, Result};
use crate::learning::dial::{MatrixTrainer, SlTrainer, SwitchTrainer};
use crate::learning::task::{FinalEvaluation, Task, Trainer};

/// The fields every saved run shares.
#[derive(Debug, Clone, Deserialize)]
pub struct SavedHeader {
    /// The unit.
    pub unit: UnitKind,
    /// The run's seed.
    pub seed: u64,
    /// Iterations trained.
    pub iterations: usize,
}

/// A loaded run, by task.
#[derive(Debug)]
pub enum SavedRun {
    /// A Matrix game run (Figs. 6, 7, 10).
    Matrix(Box<MatrixTrainer>),
    /// A speaker-listener run (Fig. 9).
    SpeakerListener(Box<SlTrainer>),
    /// A Switch Riddle run.
    SwitchRiddle(Box<SwitchTrainer>),
}

impl SavedRun {
    /// Loads the run saved at `path`, whichever task it is of.
    pub fn load(path: &Path) -> Result<(Self, SavedHeader)> {
        let malformed = |why: String| DiscoError::Malformed {
            path: path.to_path_buf(),
            why,
        };
        let text = std::fs::read_to_string(path).map_err(|e| DiscoError::io("read", path, e))?;
        let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| malformed(format!("not JSON: {e}")))?;
        let header: SavedHeader = serde_json::from_value(value.clone())
            .map_err(|e| malformed(format!("not a saved run (no unit, seed and iterations): {e}")))?;
        let setup = value.get("setup");
        let has = |key: &str| setup.and_then(|s| s.get(key)).is_some();
        let run = if value.get("switch_riddle").is_some() {
            SavedRun::SwitchRiddle(Box::new(SwitchTrainer::load(path)?))
        } else if has("agents") && has("numbers") {
            SavedRun::Matrix(Box::new(MatrixTrainer::load(path)?))
        } else if has("integration") {
            SavedRun::SpeakerListener(Box::new(SlTrainer::load(path)?))
        } else {
            return Err(malformed(
                "not a saved run of any task (Matrix, speaker-listener, Switch Riddle)".into(),
            ));
        };
        Ok((run, header))
    }

    /// The run as a trainer (evaluate, protocol).
    pub fn trainer(&self) -> &dyn Trainer {
        match self {
            SavedRun::Matrix(t) => &**t,
            SavedRun::SpeakerListener(t) => &**t,
            SavedRun::SwitchRiddle(t) => &**t,
        }
    }

    /// The task it was trained on (with the channel it now has).
    pub fn task(&self) -> Arc<dyn Task> {
        match self {
            SavedRun::Matrix(t) => Arc::new(t.setup().clone()),
            SavedRun::SpeakerListener(t) => Arc::new(t.setup().clone()),
            SavedRun::SwitchRiddle(t) => Arc::new(t.setup().clone()),
        }
    }

    /// Replaces the channel (the no-communication baseline's stays cut).
    pub fn set_channel(&mut self, channel: Channel) -> Result<()> {
        match self {
            SavedRun::Matrix(t) => t.set_channel(channel),
            SavedRun::SpeakerListener(t) => t.set_channel(channel),
            SavedRun::SwitchRiddle(t) => t.set_channel(channel),
        }
    }

    /// The channel it has now.
    pub fn channel(&self) -> Channel {
        match self {
            SavedRun::Matrix(t) => t.setup().channel,
            SavedRun::SpeakerListener(t) => t.setup().channel,
            SavedRun::SwitchRiddle(t) => t.setup().channel,
        }
    }
}

/// Where a saved run's final-evaluation file is: `<stem>.final_eval.json`.
pub fn final_eval_path(networks: &Path) -> PathBuf {
    networks.with_extension("final_eval.json")
}

/// Reads a saved run's final evaluation (written beside its networks).
pub fn read_final_eval(networks: &Path) -> Result<FinalEvaluation> {
    let path = final_eval_path(networks);
    crate::learning::task::read_saved(&path, "final-evaluation")
}
