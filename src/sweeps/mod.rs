//! What runs a sweep end to end, above everything it uses: the driver
//! (plan, look up on disk, train what is missing, commit each run, record,
//! summarise, draw), the noise-robustness sweep and the hyperparameter search.
//!
//! - [`driver`]: `run_sweep` and `run_sweeps` (one training queue for several).
//! - [`noise`]: the error-correction game over flip probabilities and counts.
//! - [`search`]: a search space on one experiment, its rankings and claims.

pub mod driver;
pub mod noise;
pub mod search;
