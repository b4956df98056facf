//! What is written: the Rerun recordings and their layout, and the result
//! tables.
//!
//! - [`record`]: a recording (a file or live), its properties, blueprint,
//!   timelines.
//! - [`runlog`]: every entity path, a sweep's blueprint and notebook.
//! - [`tables`]: the tidy result frame, atomic CSV writes, checked reads.

pub mod record;
pub mod runlog;
pub mod tables;
