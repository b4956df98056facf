//! A thin layer over Rerun's `RecordingStream` for the figure binaries.
//!
//! - One `.rrd` per binary, by default `recordings/<binary>.rrd`. It is written to
//!   `<path>.partial` and renamed when the recording finishes, so an interrupted
//!   or failed run never replaces an earlier, finished recording.
//! - The recording id is derived from the run name (same run, same id), and the
//!   wall-clock `log_time` timeline is off: the data depend only on the seed.
//! - Time is the `iteration` sequence timeline (training iterations done).
//! - Entity paths name a metric the same way the tables do (`eval/return` here,
//!   `eval_return` as a column): see [`metric_path`].

use std::path::{Path, PathBuf};

use rerun::blueprint::Blueprint;
use rerun::datatypes::{TensorBuffer, TensorData};
use rerun::RecordingStream;

use crate::error::{DiscoError, Result};

/// The training timeline's name.
pub const TIMELINE: &str = "iteration";

/// The application id every disco recording shares.
pub const APP_ID: &str = "disco";

/// A table column name's entity-path form: `eval_return` -> `eval/return`.
pub fn metric_path(column: &str) -> String {
    column.replacen('_', "/", 1)
}

/// The default recording path of a binary.
pub fn default_path(binary: &str) -> PathBuf {
    PathBuf::from("recordings").join(format!("{binary}.rrd"))
}

/// A deterministic recording id for a run name (a UUID-shaped hex string).
pub fn recording_id(run_name: &str) -> String {
    let a = crate::rng::derive_seed(0x5EED, &["recording", run_name]);
    let b = crate::rng::derive_seed(a, &["recording-2"]);
    let h = format!("{a:016x}{b:016x}");
    format!(
        "{}-{}-{}-{}-{}",
        &h[0..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..32]
    )
}

/// An open recording.
pub struct Recorder {
    rec: RecordingStream,
    partial: Option<PathBuf>,
    path: Option<PathBuf>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder").field("path", &self.path).finish()
    }
}

/// How long the SDK gathers logged rows into one chunk before writing it:
/// Rerun's default (200 ms) suits a live viewer, but a sweep whose runs
/// evaluate about every 200 ms (the Switch Riddle) then writes a chunk per
/// entity per evaluation, each with its own metadata: 13 KB per evaluation
/// point against 1.3 KB in batches. A file is read after the fact, so 5 s.
const FILE_BATCHING: rerun::log::ChunkBatcherConfig = rerun::log::ChunkBatcherConfig {
    flush_tick: std::time::Duration::from_secs(5),
    ..rerun::log::ChunkBatcherConfig::DEFAULT
};

fn rec_err(e: impl std::fmt::Display) -> DiscoError {
    DiscoError::Recording(e.to_string())
}

impl Recorder {
    /// Opens `path` for a run named `run_name`, with a blueprint that lays out the views.
    pub fn create(run_name: &str, path: &Path, blueprint: Blueprint) -> Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| DiscoError::io("create folder", dir, e))?;
        }
        if path.is_dir() {
            return Err(DiscoError::io(
                "write recording",
                path,
                std::io::Error::new(std::io::ErrorKind::IsADirectory, "is a folder"),
            ));
        }
        let mut partial = path.as_os_str().to_owned();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        // Probe writability ourselves, for an error that names the path.
        std::fs::File::create(&partial).map_err(|e| DiscoError::io("write recording", &partial, e))?;
        let rec = rerun::RecordingStreamBuilder::new(APP_ID)
            .recording_id(recording_id(run_name))
            .batcher_config(FILE_BATCHING)
            .with_blueprint(blueprint)
            .save(&partial)
            .map_err(|e| DiscoError::io("write recording", &partial, std::io::Error::other(e.to_string())))?;
        rec.set_log_time_enabled(false);
        Ok(Self {
            rec,
            partial: Some(partial),
            path: Some(path.to_path_buf()),
        })
    }

    /// A recorder that drops everything (for tests and `--no-recording`).
    pub fn disabled() -> Self {
        Self {
            rec: RecordingStream::disabled(),
            partial: None,
            path: None,
        }
    }

    /// The underlying stream, for anything the helpers do not cover.
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// Sets this thread's `iteration` time.
    pub fn set_iteration(&self, iteration: usize) {
        self.rec.set_time_sequence(TIMELINE, iteration as i64);
    }

    /// Logs one scalar at the current time.
    pub fn scalar(&self, path: &str, value: f64) -> Result<()> {
        self.rec.log(path, &rerun::Scalars::single(value)).map_err(rec_err)
    }

    /// Names and colours a series (static).
    pub fn series_style(&self, path: &str, name: &str, color: [u8; 3], width: f32) -> Result<()> {
        self.rec
            .log_static(
                path,
                &rerun::SeriesLines::new()
                    .with_names([name])
                    .with_colors([rerun::Color::from_rgb(color[0], color[1], color[2])])
                    .with_widths([width]),
            )
            .map_err(rec_err)
    }

    /// A bar chart (a histogram) with its bin centres, at the current time or static.
    pub fn bar_chart(
        &self,
        path: &str,
        values: &[f64],
        abscissa: &[f64],
        width: f32,
        color: [u8; 3],
        static_: bool,
    ) -> Result<()> {
        let chart = rerun::BarChart::new(TensorData::new(
            vec![values.len() as u64],
            TensorBuffer::F64(values.to_vec().into()),
        ))
        .with_abscissa(TensorData::new(
            vec![abscissa.len() as u64],
            TensorBuffer::F64(abscissa.to_vec().into()),
        ))
        .with_widths(vec![width; values.len()])
        .with_color(rerun::Color::from_rgb(color[0], color[1], color[2]));
        if static_ {
            self.rec.log_static(path, &chart).map_err(rec_err)
        } else {
            self.rec.log(path, &chart).map_err(rec_err)
        }
    }

    /// A matrix (confusion matrix, message bits) as a tensor with named axes.
    pub fn matrix(
        &self,
        path: &str,
        rows: usize,
        cols: usize,
        data: Vec<f32>,
        dim_names: [&str; 2],
        static_: bool,
    ) -> Result<()> {
        debug_assert_eq!(data.len(), rows * cols);
        let t = rerun::Tensor::new(TensorData::new(
            vec![rows as u64, cols as u64],
            TensorBuffer::F32(data.into()),
        ))
        .with_dim_names(dim_names);
        if static_ {
            self.rec.log_static(path, &t).map_err(rec_err)
        } else {
            self.rec.log(path, &t).map_err(rec_err)
        }
    }

    /// A static Markdown page.
    pub fn markdown(&self, path: &str, markdown: &str) -> Result<()> {
        self.rec
            .log_static(path, &rerun::TextDocument::from_markdown(markdown))
            .map_err(rec_err)
    }

    /// Flushes and moves the finished file into place; returns its path.
    pub fn finish(mut self) -> Result<Option<PathBuf>> {
        self.rec.flush_blocking().map_err(rec_err)?;
        // Dropping the last handle closes the file sink.
        let rec = std::mem::replace(&mut self.rec, RecordingStream::disabled());
        drop(rec);
        match (self.partial.take(), self.path.take()) {
            (Some(partial), Some(path)) => {
                std::fs::rename(&partial, &path).map_err(|e| DiscoError::io("move recording to", &path, e))?;
                Ok(Some(path))
            }
            _ => Ok(None),
        }
    }
}

/// A Markdown block for a config: pretty JSON in a code fence.
pub fn config_markdown<T: serde::Serialize>(title: &str, value: &T) -> String {
    let json = serde_json::to_string_pretty(value).unwrap_or_else(|e| format!("(unserialisable: {e})"));
    format!("### {title}\n\n```json\n{json}\n```\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_ids() {
        assert_eq!(metric_path("eval_return"), "eval/return");
        assert_eq!(metric_path("comm_amplitude_ewma"), "comm/amplitude_ewma");
        assert_eq!(recording_id("fig2"), recording_id("fig2"));
        assert_ne!(recording_id("fig2"), recording_id("fig3"));
        assert_eq!(recording_id("x").len(), 36);
    }

    #[test]
    fn unwritable_path_is_a_clear_error() {
        let e = Recorder::create("t", Path::new("/proc/no/such/dir/x.rrd"), Blueprint::auto()).unwrap_err();
        assert!(e.to_string().contains("/proc/no/such/dir"), "{e}");
    }
}
