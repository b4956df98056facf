//! A thin layer over Rerun's `RecordingStream` for the figure binaries.
//!
//! - One `.rrd` per binary, by default `recordings/<binary>.rrd`. It is written to
//!   `<path>.partial` and renamed when the recording finishes, so an interrupted
//!   or failed run never replaces an earlier, finished recording.
//! - The recording id is derived from the run name (same run, same id), and the
//!   wall-clock `log_time` timeline is off: the data depend only on the seed.
//! - Time is the `iteration` sequence timeline (training iterations done).
//! - Every recording carries a name (the binary) and a `disco` property group
//!   (binary, experiment, units, seeds, config hash), so a viewer lists it by name.
//! - Rerun's own command-line options ([`ViewerArgs`], the `rerun` crate's clap
//!   integration) send it live instead: `--connect`, `--spawn`, `--serve`;
//!   `--save PATH` is our `--recording PATH` (and `--stdout` is refused: our
//!   tables go to stdout).
//! - Entity paths name a metric the same way the tables do (`eval/return` here,
//!   `eval_return` as a column): see [`metric_path`].

use std::path::{Path, PathBuf};

use rerun::blueprint::{Blueprint, ContainerLike};
use rerun::datatypes::{TensorBuffer, TensorData};
use rerun::AsComponents as _;
use rerun::RecordingStream;

use crate::error::{DiscoError, Result};
use crate::flags::ViewerArgs;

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

/// What a recording is, for the viewer's list: its name and properties.
#[derive(Debug, Clone, Default)]
pub struct RecordingInfo {
    /// The name the viewer lists (the binary, or `<binary> shard i/n`).
    pub name: String,
    /// `disco` property fields, in order (binary, experiment, units, seeds, config hash, ...).
    pub properties: Vec<(&'static str, String)>,
}

/// The recordings this process serves with `--serve` (the first one's server
/// carries the rest), kept until [`keep_serving`].
static SERVING: std::sync::Mutex<Vec<(RecordingStream, rerun::clap::ServeGuard)>> = std::sync::Mutex::new(Vec::new());

/// With `--serve`, blocks (serving the web viewer until Ctrl-C) once the
/// binary's work is done; otherwise returns at once. Every binary that records
/// calls it last.
pub fn keep_serving() {
    let serving = std::mem::take(&mut *SERVING.lock().unwrap_or_else(|e| e.into_inner()));
    // The streams (whose sinks hold the gRPC server) outlive the guards,
    // whose drop sleeps until Ctrl-C; Rerun's log above gave the address.
    let (streams, guards): (Vec<_>, Vec<_>) = serving.into_iter().unzip();
    drop(guards);
    drop(streams);
}

/// A recording's layout: Rerun's [`Blueprint`] plus view properties that its
/// Rust builder does not set (a time-series view's x range and legend),
/// logged into the same blueprint under each view's path.
#[derive(Debug)]
pub struct Layout {
    blueprint: Blueprint,
    properties: Vec<(String, Vec<rerun::SerializedComponentBatch>)>,
}

impl From<Blueprint> for Layout {
    fn from(blueprint: Blueprint) -> Self {
        Self {
            blueprint,
            properties: Vec::new(),
        }
    }
}

/// Collects the properties of the views of a [`Layout`] while it is built.
#[derive(Debug, Default)]
pub struct ViewProperties(Vec<(String, Vec<rerun::SerializedComponentBatch>)>);

impl ViewProperties {
    /// A time-series view that shows whole runs (its x axis spans the whole
    /// timeline, not the viewer's trailing window), its legend shown in the
    /// upper-left corner or, for views of many series, hidden (hovering a
    /// curve names it).
    pub fn series(&mut self, view: rerun::blueprint::TimeSeriesView, legend: bool) -> ContainerLike {
        use rerun::external::re_sdk_types::blueprint::archetypes::{PlotLegend, TimeAxis};
        use rerun::external::re_sdk_types::blueprint::components::{Corner2D, TimeRange};
        let container: ContainerLike = view.into();
        if let ContainerLike::View(v) = &container {
            let path = v.blueprint_path().to_string();
            let axis = TimeAxis::new().with_view_range(TimeRange(rerun::datatypes::TimeRange::EVERYTHING));
            let legend = PlotLegend::new().with_visible(legend).with_corner(Corner2D::LeftTop);
            self.0.push((format!("{path}/TimeAxis"), axis.as_serialized_batches()));
            self.0
                .push((format!("{path}/PlotLegend"), legend.as_serialized_batches()));
        }
        container
    }

    /// The layout of `blueprint` with these properties.
    pub fn layout(self, blueprint: Blueprint) -> Layout {
        Layout {
            blueprint,
            properties: self.0,
        }
    }
}

/// Sends `layout` to `rec` as one blueprint: Rerun's messages for the
/// blueprint (captured from an in-memory stream), then the view properties in
/// the same blueprint store, then the activation.
fn send_layout(rec: &RecordingStream, layout: Layout) -> Result<()> {
    use rerun::external::re_log_types::LogMsg;
    let activation = rerun::blueprint::BlueprintActivation {
        make_active: true,
        make_default: true,
    };
    let (mem, storage) = rerun::RecordingStreamBuilder::new(APP_ID).memory().map_err(rec_err)?;
    layout.blueprint.send(&mem, activation).map_err(rec_err)?;
    let captured = storage.take();
    let mut msgs = Vec::new();
    let mut command = None;
    for msg in captured {
        match msg {
            LogMsg::BlueprintActivationCommand(cmd) => command = Some(cmd),
            m if m.store_id().kind() == rerun::StoreKind::Blueprint => msgs.push(m),
            _ => {}
        }
    }
    let command = command.ok_or_else(|| DiscoError::Recording("the blueprint was not captured".into()))?;
    if !layout.properties.is_empty() {
        let (props, storage) = rerun::RecordingStreamBuilder::new(APP_ID)
            .recording_id(command.blueprint_id.recording_id().clone())
            .blueprint()
            .memory()
            .map_err(rec_err)?;
        props.set_time_sequence("blueprint", 0);
        for (path, batches) in &layout.properties {
            props
                .log_serialized_batches(path.as_str(), false, batches.iter().cloned())
                .map_err(rec_err)?;
        }
        props.flush_blocking().map_err(rec_err)?;
        msgs.extend(storage.take().into_iter().filter(|m| matches!(m, LogMsg::ArrowMsg(..))));
    }
    rec.send_blueprint(msgs, command);
    Ok(())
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
    pub fn create(run_name: &str, path: &Path, layout: impl Into<Layout>) -> Result<Self> {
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
            .save(&partial)
            .map_err(|e| DiscoError::io("write recording", &partial, std::io::Error::other(e.to_string())))?;
        rec.set_log_time_enabled(false);
        send_layout(&rec, layout.into())?;
        Ok(Self {
            rec,
            partial: Some(partial),
            path: Some(path.to_path_buf()),
        })
    }

    /// Opens a recording named by `info`: live when `viewer` has a live option,
    /// else the file `file` (see [`Recorder::create`]).
    pub fn open(viewer: &ViewerArgs, file: &Path, info: &RecordingInfo, layout: impl Into<Layout>) -> Result<Self> {
        let this = match viewer.live_args() {
            None => Self::create(&info.name, file, layout)?,
            Some((args, name)) => Self::live(args, name, layout.into())?,
        };
        this.describe(info)?;
        Ok(this)
    }

    fn live(args: &rerun::clap::RerunArgs, option: &str, layout: Layout) -> Result<Self> {
        // Rerun's own messages (the web viewer's address, a connection lost) to stderr.
        static LOGGING: std::sync::Once = std::sync::Once::new();
        LOGGING.call_once(rerun::external::re_log::setup_logging);
        let mut serving = SERVING.lock().unwrap_or_else(|e| e.into_inner());
        let rec = if option == "serve" && !serving.is_empty() {
            // One server per process: later recordings join the first one's.
            let url = rerun::DEFAULT_CONNECT_URL;
            let rec = rerun::RecordingStreamBuilder::new(APP_ID)
                .connect_grpc_opts(url)
                .map_err(rec_err)?;
            serving.push((rec.clone(), Default::default()));
            rec
        } else {
            let (rec, guard) = args
                .init(APP_ID)
                .map_err(|e| DiscoError::Recording(format!("--{option}: {e:#}")))?;
            if option == "serve" {
                serving.push((rec.clone(), guard));
            }
            rec
        };
        rec.set_log_time_enabled(false);
        send_layout(&rec, layout)?;
        Ok(Self {
            rec,
            partial: None,
            path: None,
        })
    }

    /// Sends the recording's name and its `disco` property group.
    fn describe(&self, info: &RecordingInfo) -> Result<()> {
        self.rec.send_recording_name(info.name.clone()).map_err(rec_err)?;
        let mut values = rerun::AnyValues::default();
        for (field, value) in &info.properties {
            values = values.with_component::<rerun::components::Text>(*field, [value.as_str()]);
        }
        self.rec.send_property("disco", &values).map_err(rec_err)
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
                crate::io::fault_point("recording");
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
