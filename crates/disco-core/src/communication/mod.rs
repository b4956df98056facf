//! What a message is and what happens to it between agents.
//!
//! - [`units`]: the five discretization units (DRU, STE, GS, ST-DRU, ST-GS)
//!   and two baselines (no-comm, continuous): train forward, surrogate
//!   backward, eval forward, and the one table of their facts.
//! - [`channel`]: identity, bit flips, cut.
//! - [`message`]: a message's bits and its index.
//! - [`diagnostics`]: each unit's gradient estimate against the exact gradient
//!   of its discrete objective (cosine, bias, variance).
//! - [`metrics`]: message entropy, speaker consistency, causal influence.

pub mod channel;
pub mod diagnostics;
pub mod message;
pub mod metrics;
pub mod units;
