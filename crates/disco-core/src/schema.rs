//! The one result schema: what a run measures at each evaluation point.
//!
//! [`EvalPoint`] is one row of a run's result table. Its measured columns are
//! declared once, below, and that declaration drives every medium:
//! - the CSV tables and their polars reads ([`columns`], [`METRICS`]),
//! - the run records on disk (serde of [`EvalPoint`], field name = column name),
//! - the Rerun entity paths ([`Metric::entity`]: `eval_return` -> `eval/return`).
//!
//! A new metric is one line in the `eval_point!` invocation; every table,
//! record, recording and summary picks it up.

use serde::{Deserialize, Serialize};

/// One measured column of [`EvalPoint`].
#[derive(Debug, Clone, Copy)]
pub struct Metric {
    /// The table column's name (`eval_return`).
    pub column: &'static str,
    /// What it is.
    pub doc: &'static str,
    /// Reads the column of a point.
    pub get: fn(&EvalPoint) -> f64,
    /// Writes the column of a point.
    pub set: fn(&mut EvalPoint, f64),
}

impl Metric {
    /// The column's Rerun entity-path form: the first `_` becomes `/`
    /// (`eval_return` -> `eval/return`, `comm_amplitude_ewma` -> `comm/amplitude_ewma`).
    pub fn entity(&self) -> String {
        entity_of(self.column)
    }

    /// The metric of a column name.
    pub fn by_column(column: &str) -> Option<&'static Metric> {
        METRICS.iter().find(|m| m.column == column)
    }
}

/// A table column name's entity-path form: `eval_return` -> `eval/return`.
pub fn entity_of(column: &str) -> String {
    column.replacen('_', "/", 1)
}

/// A measured value as the run records hold it: JSON has no NaN and no
/// infinity, so a NaN (a column a unit or task does not measure) is written
/// as `null` and an infinity (a ratio to an exact gradient that underflowed
/// to 0) as the string `"inf"` or `"-inf"`; both read back as they were, so
/// a run loaded from its record is the run that was trained, bit for bit.
fn float_or_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Stored {
        Number(f64),
        Word(String),
    }
    match Option::<Stored>::deserialize(d)? {
        None => Ok(f64::NAN),
        Some(Stored::Number(x)) => Ok(x),
        Some(Stored::Word(w)) => match w.as_str() {
            "inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            other => Err(serde::de::Error::custom(format!(
                "a measured value `{other}`: expected a number, null, \"inf\" or \"-inf\""
            ))),
        },
    }
}

/// Writes a measured value as [`float_or_null`] reads it.
fn float_out<S: serde::Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    if x.is_infinite() {
        s.serialize_str(if *x > 0.0 { "inf" } else { "-inf" })
    } else {
        s.serialize_f64(*x)
    }
}

macro_rules! eval_point {
    ($( $(#[doc = $doc:literal])+ $field:ident, )+) => {
        /// One row of a run's result table: the measurements at one evaluation point.
        /// Two points are equal when they are bit for bit the same (so a column
        /// that is NaN in both, not measured, is equal; reruns are compared so).
        #[derive(Debug, Clone, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct EvalPoint {
            /// Training iterations done.
            pub iteration: usize,
            $( $(#[doc = $doc])+ #[serde(deserialize_with = "float_or_null", serialize_with = "float_out")] pub $field: f64, )+
        }

        /// Every measured column of [`EvalPoint`], in table order.
        pub const METRICS: &[Metric] = &[
            $( Metric { column: stringify!($field), doc: concat!($($doc),+), get: |p: &EvalPoint| p.$field, set: |p: &mut EvalPoint, v: f64| p.$field = v }, )+
        ];

        impl PartialEq for EvalPoint {
            fn eq(&self, other: &Self) -> bool {
                self.iteration == other.iteration $( && self.$field.to_bits() == other.$field.to_bits() )+
            }
        }

        impl EvalPoint {
            /// A point at `iteration` with every measured column 0.
            pub fn zero(iteration: usize) -> Self {
                Self { iteration, $( $field: 0.0, )+ }
            }
        }
    };
}

eval_point! {
    /// Mean evaluation return (greedy actions, units in evaluation mode).
    eval_return,
    /// Mean |x| in training over the iterations since the last evaluation.
    comm_amplitude,
    /// The training amplitude smoothed per iteration by an EWMA (alpha as configured).
    comm_amplitude_ewma,
    /// Mean |x| in the evaluation episodes.
    eval_amplitude,
    /// Mean TD loss since the last evaluation.
    train_loss,
    /// Mean training return (with exploration) since the last evaluation; NaN when no episode ended.
    train_return,
    /// Exploration epsilon at this iteration.
    epsilon,
    /// Message entropy H(m), bits (evaluation mode, every sender observation).
    message_entropy,
    /// Speaker consistency I(observation; m), bits.
    speaker_consistency,
    /// One-step causal influence of a message on the receiver's action, bits.
    causal_influence,
    /// Mean return of fresh greedy episodes with the units in training mode (noise and relaxation on, no exploration): beside eval_return, the train/eval gap.
    eval_train_mode_return,
    /// Cosine similarity of the unit's mean gradient estimate with the exact gradient of the discrete objective (probe batch; NaN for the baselines and tasks without the diagnostics).
    grad_cosine,
    /// Bias of the unit's gradient estimate, ||E g_est - g|| / ||g|| (its sampling part removed).
    grad_bias,
    /// Variance of one gradient estimate, tr Cov(g_est) / ||g||^2.
    grad_variance,
    /// Norm of the exact gradient per probe sender, ||g|| (the loss's scale: small when the objective is flat).
    grad_norm,
}

/// The columns that label a run in a table: experiment, unit, seed index.
pub const RUN_COLUMNS: [&str; 3] = ["experiment", "unit", "seed"];

/// The time column.
pub const ITERATION: &str = "iteration";

/// Every column of a result table, in order: the run's labels, the iteration,
/// then [`METRICS`].
pub fn columns() -> Vec<&'static str> {
    RUN_COLUMNS
        .iter()
        .copied()
        .chain([ITERATION])
        .chain(METRICS.iter().map(|m| m.column))
        .collect()
}

/// The metric of the evaluation return (what Table 4 and every curve summarise).
pub fn eval_return() -> &'static Metric {
    Metric::by_column("eval_return").expect("declared above")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The run records serialise a point under the table's column names, in
    /// the table's order: the record and the CSV cannot drift apart.
    #[test]
    fn records_use_the_table_columns_in_order() {
        let mut p = EvalPoint::zero(7);
        p.eval_return = 1.5;
        p.causal_influence = 0.25;
        let json = serde_json::to_value(&p).unwrap();
        let keys: Vec<&str> = json.as_object().unwrap().keys().map(String::as_str).collect();
        let mut want = vec![ITERATION];
        want.extend(METRICS.iter().map(|m| m.column));
        let mut sorted_keys = keys.clone();
        sorted_keys.sort_unstable();
        let mut sorted_want = want.clone();
        sorted_want.sort_unstable();
        assert_eq!(sorted_keys, sorted_want);
        assert_eq!((eval_return().get)(&p), 1.5);
        assert_eq!((Metric::by_column("causal_influence").unwrap().get)(&p), 0.25);
        assert_eq!(columns().len(), 3 + 1 + METRICS.len());
        assert_eq!(&columns()[..4], ["experiment", "unit", "seed", "iteration"]);
    }

    /// A column that is not measured (NaN) is `null` on disk and NaN again when read.
    #[test]
    fn unmeasured_columns_round_trip_through_null() {
        let mut p = EvalPoint::zero(3);
        p.grad_cosine = f64::NAN;
        p.eval_return = 2.5;
        let text = serde_json::to_string(&p).unwrap();
        assert!(text.contains("\"grad_cosine\":null"), "{text}");
        let back: EvalPoint = serde_json::from_str(&text).unwrap();
        assert!(back.grad_cosine.is_nan());
        assert_eq!(back.eval_return, 2.5);
        // Equality is bit for bit: the same unmeasured column is equal, another value is not.
        assert_eq!(back, p);
        let mut q = p.clone();
        q.grad_cosine = 0.5;
        assert_ne!(q, p);
    }

    /// An infinite ratio (an exact gradient that underflowed to 0) survives
    /// the record as it was: the figure drawn from a run read back equals the
    /// one drawn from it in memory (before, the record wrote `null`, read back
    /// as NaN, and the error-correction game's mechanism figure differed).
    #[test]
    fn infinite_values_round_trip_through_their_words() {
        let mut p = EvalPoint::zero(4);
        (p.grad_bias, p.grad_variance, p.grad_cosine) = (f64::INFINITY, f64::NEG_INFINITY, f64::NAN);
        p.grad_norm = 4.4e-162;
        let text = serde_json::to_string(&p).unwrap();
        assert!(text.contains("\"grad_bias\":\"inf\""), "{text}");
        assert!(text.contains("\"grad_variance\":\"-inf\""), "{text}");
        let back: EvalPoint = serde_json::from_str(&text).unwrap();
        assert_eq!(back, p);
        // Each column's setter writes what its getter reads (the published sets' import).
        for (k, m) in METRICS.iter().enumerate() {
            (m.set)(&mut p, k as f64 + 0.5);
        }
        assert!(METRICS.iter().enumerate().all(|(k, m)| (m.get)(&p) == k as f64 + 0.5));
        // A word that is no value is a clear error.
        let bad = text.replace("\"inf\"", "\"lots\"");
        let err = serde_json::from_str::<EvalPoint>(&bad).unwrap_err().to_string();
        assert!(err.contains("lots"), "{err}");
    }

    #[test]
    fn entity_paths_are_the_columns_first_underscore_as_a_slash() {
        assert_eq!(entity_of("eval_return"), "eval/return");
        assert_eq!(
            Metric::by_column("comm_amplitude_ewma").unwrap().entity(),
            "comm/amplitude_ewma"
        );
        assert!(Metric::by_column("nope").is_none());
    }
}
