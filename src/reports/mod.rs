//! What is concluded and drawn: Table 4 and its statistics, the claims, the
//! figures.
//!
//! - [`analysis`]: every summary of the result tables (Table 4, curves over
//!   seeds, IQM and bootstrap intervals).
//! - [`stats`]: the IQM, the stratified bootstrap, a run's phases.
//! - [`table4_page`]: the whole `table4.md`.
//! - [`mechanism`]: why the units differ: the train/eval gap and the gradient
//!   diagnostics.
//! - [`seeds`]: per-seed outcomes beside Table 4.
//! - [`claims`]: the paper's claims judged by written rules.
//! - [`published`]: the run data behind every verdict as committed files
//!   (`analysis/runs/`): export, read back, import.
//! - [`findings`]: the result sentences the book's Results page quotes.
//! - [`budget`]: each claim over the optimisation budget (`analysis/budget.md`).
//! - [`divergences`]: the divergence study's page (`analysis/divergences.md`).
//! - [`figures`] and [`plot`]: the figures' pictures (PNG).
//! - [`response`]: the units' response histograms (Figs. 2-5).
//! - [`evaluate`](mod@evaluate): what the `evaluate` binary reports of a saved run.

pub mod analysis;
pub mod budget;
pub mod claims;
pub mod divergences;
pub mod evaluate;
pub mod figures;
pub mod findings;
pub mod mechanism;
pub mod plot;
pub mod published;
pub mod response;
pub mod seeds;
pub mod stats;
pub mod table4_page;
