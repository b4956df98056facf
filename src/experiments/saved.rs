//! A saved run of any task, as the `evaluate` binary loads it: the networks a
//! sweep writes to `<out>/data/networks/<binary>/<unit>-seed<k>.json`, the
//! task they were trained on, and (beside them, `<unit>-seed<k>.final_eval.json`)
//! where their final evaluation drew its episodes from.
//!
//! The file says which task it is: the tag every saved run starts with
//! ([`TaskKind`], `"task": "matrix"`), read first and dispatched on by one
//! exhaustive `match` ([`SavedRun::load_as`]), so a new task with a saved
//! form does not compile until it is loaded here. A file from before the tag
//! (format 1) is read by whichever task's loader accepts it (each format
//! denies fields it does not know, so at most one does). Anything else
//! (another file, a corrupt one, another format) is a clear error naming the
//! file.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::communication::channel::Channel;
use crate::error::{DiscoError, Result};
use crate::learning::dial::{MatrixTrainer, SlTrainer, SwitchTrainer};
pub use crate::learning::saved::{SavedTag, TaskKind};
use crate::learning::task::{FinalEvaluation, Task, Trainer};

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
    /// Loads the run saved at `path`, whichever task its tag names.
    pub fn load(path: &Path) -> Result<(Self, SavedTag)> {
        let malformed = |why: String| DiscoError::Malformed {
            path: path.to_path_buf(),
            why,
        };
        let text = std::fs::read_to_string(path).map_err(|e| DiscoError::io("read", path, e))?;
        let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| malformed(format!("not JSON: {e}")))?;
        let tag: SavedTag = serde_json::from_value(value)
            .map_err(|e| malformed(format!("not a saved run (no format, unit, seed and iterations): {e}")))?;
        let run = match tag.task {
            Some(task) => Self::load_as(task, path)?,
            None => Self::load_untagged(path)?,
        };
        Ok((run, tag))
    }

    /// Loads `path` as a run of `task`: the one place a task's saved form is
    /// turned into a run.
    pub fn load_as(task: TaskKind, path: &Path) -> Result<Self> {
        Ok(match task {
            TaskKind::Matrix => SavedRun::Matrix(Box::new(MatrixTrainer::load(path)?)),
            TaskKind::SpeakerListener => SavedRun::SpeakerListener(Box::new(SlTrainer::load(path)?)),
            TaskKind::SwitchRiddle => SavedRun::SwitchRiddle(Box::new(SwitchTrainer::load(path)?)),
        })
    }

    /// A format-1 file (no tag): the run of the one task whose loader reads
    /// it; if none does, each loader's reason.
    fn load_untagged(path: &Path) -> Result<Self> {
        let mut why = Vec::new();
        for &task in TaskKind::ALL {
            match Self::load_as(task, path) {
                Ok(run) => return Ok(run),
                Err(e) => why.push(format!("as {task}: {e}")),
            }
        }
        Err(DiscoError::Malformed {
            path: path.to_path_buf(),
            why: format!("no task tag, and not a saved run of any task ({})", why.join("; ")),
        })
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::communication::units::UnitKind;
    use crate::experiments::registry::Experiment;
    use crate::learning::config::TrainConfig;

    /// A fresh run of each experiment's task, saved: its tag names the task,
    /// and the loader gives back a run of that task with the same networks.
    #[test]
    fn every_task_loads_back_by_its_tag() {
        let dir = tempfile::tempdir().unwrap();
        let train = TrainConfig::default().checked().unwrap();
        for e in Experiment::ALL {
            let task = e.task();
            let trainer = task.build(&train, UnitKind::Dru, 7).unwrap();
            let path = dir.path().join(format!("{}.json", e.entry().name));
            trainer.save(&path).unwrap();
            let (run, tag) = SavedRun::load(&path).unwrap();
            let kind = tag.task.unwrap();
            assert_eq!((tag.format, tag.unit, tag.seed), (2, UnitKind::Dru, 7));
            let loaded = match run {
                SavedRun::Matrix(_) => TaskKind::Matrix,
                SavedRun::SpeakerListener(_) => TaskKind::SpeakerListener,
                SavedRun::SwitchRiddle(_) => TaskKind::SwitchRiddle,
            };
            assert_eq!(loaded, kind, "{e:?}");
            assert_eq!(run.task().describe(), task.describe(), "{e:?}");
            let again = dir.path().join("again.json");
            run.trainer().save(&again).unwrap();
            assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&again).unwrap(), "{e:?}");
        }
    }

    /// A file whose tag names another task is refused by that task's loader
    /// (never read as the task its keys resemble); a file from before the tag
    /// (format 1) still loads as the one task whose format it is.
    #[test]
    fn a_wrong_tag_is_an_error_and_an_untagged_format_1_file_still_loads() {
        let dir = tempfile::tempdir().unwrap();
        let train = TrainConfig::default().checked().unwrap();
        let path = dir.path().join("run.json");
        Experiment::ComplexMatrix
            .task()
            .build(&train, UnitKind::Ste, 3)
            .unwrap()
            .save(&path)
            .unwrap();
        let saved: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!((&saved["format"], &saved["task"]), (&2.into(), &"matrix".into()));
        let write = |name: &str, edit: &dyn Fn(&mut serde_json::Map<String, serde_json::Value>)| {
            let mut v = saved.clone();
            edit(v.as_object_mut().unwrap());
            let p = dir.path().join(name);
            std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
            p
        };

        let wrong = write("wrong.json", &|m| {
            m.insert("task".into(), "switch_riddle".into());
        });
        let e = SavedRun::load(&wrong).unwrap_err().to_string();
        assert!(e.contains("wrong.json") && e.contains("Switch Riddle"), "{e}");

        let unknown = write("unknown.json", &|m| {
            m.insert("task".into(), "coin_game".into());
        });
        let e = SavedRun::load(&unknown).unwrap_err().to_string();
        assert!(e.contains("unknown.json") && e.contains("coin_game"), "{e}");

        let old = write("format1.json", &|m| {
            m.insert("format".into(), 1.into());
            m.remove("task");
        });
        let (run, tag) = SavedRun::load(&old).unwrap();
        assert!(matches!(run, SavedRun::Matrix(_)) && tag.format == 1 && tag.task.is_none());
    }
}
