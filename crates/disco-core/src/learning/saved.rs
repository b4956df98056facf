//! What every saved run says about itself before its networks: its format
//! and the task it was trained on, a tag ([`TaskKind`]) that a loader reads
//! first and dispatches on, so it never has to guess a task from the keys a
//! file happens to have.
//!
//! Format 2 writes the tag (`"format": 2, "task": "matrix"`); format 1, from
//! before the tag, is still read by each task's own loader (its fields tell
//! the three formats apart: each denies fields it does not know).

use serde::{Deserialize, Serialize};

use crate::communication::units::UnitKind;

/// The format that saved runs are written in: 2, the first with the task tag.
pub const SAVED_FORMAT: u32 = 2;

/// The built-in tasks a saved run can be of: the tag it writes. A new task
/// with a saved form is one more variant here, and every exhaustive `match`
/// on it (the suite's loader, `evaluate`'s episodes) fails to compile until
/// that task is handled there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// The Matrix game (Simple, Complex, error correction).
    Matrix,
    /// The MPE speaker-listener scenario.
    SpeakerListener,
    /// DIAL's Switch Riddle.
    SwitchRiddle,
}

crate::named::named!(TaskKind, "task", [
    Matrix => "matrix",
    SpeakerListener => "speaker_listener",
    SwitchRiddle => "switch_riddle",
]);

/// The fields every saved run shares, whichever task it is of: what a loader
/// reads first.
#[derive(Debug, Clone, Deserialize)]
pub struct SavedTag {
    /// Format version (1 or 2).
    pub format: u32,
    /// The task (format 2 on; `None` in format 1).
    #[serde(default)]
    pub task: Option<TaskKind>,
    /// The unit.
    pub unit: UnitKind,
    /// The run's seed.
    pub seed: u64,
    /// Iterations trained.
    pub iterations: usize,
}

/// Checks a saved run's format and tag against the task whose loader reads
/// it: format 2 with this task's tag, or format 1 without a tag. Anything
/// else is the reason it cannot be read.
pub fn check_tag(format: u32, task: Option<TaskKind>, wanted: TaskKind) -> std::result::Result<(), String> {
    match (format, task) {
        (SAVED_FORMAT, Some(t)) if t == wanted => Ok(()),
        (SAVED_FORMAT, Some(t)) => Err(format!("a saved {t} run, not a saved {wanted} run")),
        (SAVED_FORMAT, None) => Err(format!("format {SAVED_FORMAT} without its task tag")),
        (1, None) => Ok(()),
        (1, Some(_)) => Err("format 1 has no task tag, but this file has one".into()),
        (f, _) => Err(format!("format {f}; this version reads formats 1 and {SAVED_FORMAT}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tag_is_checked_against_its_loader() {
        assert!(check_tag(2, Some(TaskKind::Matrix), TaskKind::Matrix).is_ok());
        assert!(check_tag(1, None, TaskKind::SwitchRiddle).is_ok());
        let other = check_tag(2, Some(TaskKind::SwitchRiddle), TaskKind::Matrix).unwrap_err();
        assert!(other.contains("switch_riddle") && other.contains("matrix"), "{other}");
        assert!(check_tag(2, None, TaskKind::Matrix).unwrap_err().contains("tag"));
        assert!(check_tag(1, Some(TaskKind::Matrix), TaskKind::Matrix).is_err());
        assert!(check_tag(3, Some(TaskKind::Matrix), TaskKind::Matrix)
            .unwrap_err()
            .contains("format 3"));
    }
}
