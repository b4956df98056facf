//! What is run, as data: the experiments, the sweeps over units and seeds,
//! the finished runs on disk, saved runs and the map's settings. Nothing here
//! trains, records or summarises: [`crate::sweeps`] does, above it.
//!
//! - [`registry`]: the paper's experiments and DIAL's Switch Riddle, as data
//!   (task, budget, Table 4 row, the paper's words); every fact taken from
//!   the paper is there.
//! - [`settings`]: the shared settings of the claims-by-setting map.
//! - [`arms`]: the divergence study's arms (hypotheses as flags).
//! - [`sweep`]: a sweep's flags, jobs and seeds, the `Figure` it runs.
//! - [`results`]: finished runs on disk: records, resume, shards.
//! - [`saved`]: a saved run of any task.

pub mod arms;
pub mod registry;
pub mod results;
pub mod saved;
pub mod settings;
pub mod sweep;
