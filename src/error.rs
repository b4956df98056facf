//! The typed errors: the core's [`DiscoError`], and the one conversion the
//! suite adds, a polars failure as a [`DiscoError::Table`] ([`Tabled`]).
//! Binaries add context with `anyhow`.

pub use disco_core::error::{DiscoError, Result};

/// A polars result as the library's: `frame.column("x").tabled()?`.
pub trait Tabled<T> {
    /// The value, or the polars error as a [`DiscoError::Table`].
    fn tabled(self) -> Result<T>;
}

impl<T> Tabled<T> for polars::error::PolarsResult<T> {
    fn tabled(self) -> Result<T> {
        self.map_err(|e| DiscoError::Table(e.to_string()))
    }
}
