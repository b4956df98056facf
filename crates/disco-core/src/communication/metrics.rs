//! Measures of emergent communication (Lowe et al. 2019, "On the Pitfalls of
//! Measuring Emergent Communication"), in bits, from protocol counts and
//! receiver policies. Both trainers compute a [`CommMetrics`] at every
//! evaluation point (`MatrixTrainer::comm_metrics`, `SlTrainer::comm_metrics`);
//! every function here is exact on its inputs.

use ndarray::{Array2, Axis};
use serde::{Deserialize, Serialize};

/// The communication measures of one evaluation point, in bits.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CommMetrics {
    /// Message entropy H(m) of the messages sent (column `message_entropy`).
    pub message_entropy: f64,
    /// Speaker consistency I(observation; m) (column `speaker_consistency`).
    pub speaker_consistency: f64,
    /// One-step causal influence of a message on the receiver's greedy action,
    /// averaged over receiver contexts (column `causal_influence`).
    pub causal_influence: f64,
}

impl CommMetrics {
    /// From protocol counts and one receiver action per intervention sample and context.
    pub fn from_counts_and_actions(joint: &Array2<u64>, actions: &[Vec<usize>], n_actions: usize) -> Self {
        let influence = if actions.is_empty() {
            0.0
        } else {
            actions
                .iter()
                .map(|a| influence_of_greedy_actions(a, n_actions))
                .sum::<f64>()
                / actions.len() as f64
        };
        let h_m = message_entropy(joint);
        Self {
            message_entropy: h_m,
            speaker_consistency: consistency_given_entropy(joint, h_m),
            causal_influence: influence,
        }
    }
}

/// Causal influence for one receiver context, when the message is set by
/// intervention to each of K equally likely samples of the speaker's messages
/// (one per sender observation) and the receiver acts greedily: `actions[k]` is
/// its action under sample k. p(a | m_k) is one-hot, p(a) their sum over samples.
pub fn influence_of_greedy_actions(actions: &[usize], n_actions: usize) -> f64 {
    let k = actions.len();
    if k == 0 {
        return 0.0;
    }
    let p_m = vec![1.0 / k as f64; k];
    let p_a = Array2::from_shape_fn((k, n_actions), |(i, a)| if actions[i] == a { 1.0 } else { 0.0 });
    causal_influence(&p_m, &p_a)
}

/// Shannon entropy (bits) of a distribution given by counts or weights.
pub fn entropy_bits(weights: impl IntoIterator<Item = f64>) -> f64 {
    let w: Vec<f64> = weights.into_iter().filter(|&v| v > 0.0).collect();
    let total: f64 = w.iter().sum();
    if total <= 0.0 {
        return 0.0;
    }
    // `+ 0.0` turns the -0.0 of a certain outcome into 0.0.
    -w.iter().map(|&v| (v / total) * (v / total).log2()).sum::<f64>() + 0.0
}

/// Message entropy H(m) of a protocol's counts (rows: observation, columns: message).
pub fn message_entropy(joint: &Array2<u64>) -> f64 {
    // Column totals by adding whole rows (integer sums: exact in any order);
    // summing one strided column at a time walked the whole table per column.
    entropy_bits(joint.sum_axis(Axis(0)).iter().map(|&t| t as f64))
}

/// Speaker consistency: the mutual information I(observation; message) in bits,
/// H(m) - H(m | observation), from joint counts.
pub fn speaker_consistency(joint: &Array2<u64>) -> f64 {
    consistency_given_entropy(joint, message_entropy(joint))
}

/// [`speaker_consistency`] from the table and its message entropy `h_m`.
fn consistency_given_entropy(joint: &Array2<u64>, h_m: f64) -> f64 {
    let total: f64 = joint.iter().sum::<u64>() as f64;
    if total == 0.0 {
        return 0.0;
    }
    let conditional: f64 = joint
        .rows()
        .into_iter()
        .map(|r| {
            let n = r.sum() as f64;
            (n / total) * entropy_bits(r.iter().map(|&v| v as f64))
        })
        .sum();
    (h_m - conditional).max(0.0)
}

/// One-step causal influence of communication (bits): with the message set by
/// intervention, sum over messages m of p(m) KL(p(a | m) || p(a)), where
/// p(a) = sum_m p(m) p(a | m) is the receiver's action distribution marginalised
/// over the speaker's messages (a sum, not an average over message values, which
/// would add up to log |messages| for an unused message space).
/// `p_m`: the speaker's message distribution; `p_a_given_m`: one row per message.
pub fn causal_influence(p_m: &[f64], p_a_given_m: &Array2<f64>) -> f64 {
    assert_eq!(p_m.len(), p_a_given_m.nrows(), "one policy row per message");
    let mut p_a = vec![0.0; p_a_given_m.ncols()];
    for (pm, row) in p_m.iter().zip(p_a_given_m.rows()) {
        for (pa, &v) in p_a.iter_mut().zip(row.iter()) {
            *pa += pm * v;
        }
    }
    p_m.iter()
        .zip(p_a_given_m.rows())
        .filter(|(&pm, _)| pm > 0.0)
        .map(|(&pm, row)| {
            pm * row
                .iter()
                .zip(&p_a)
                .filter(|(&q, _)| q > 0.0)
                .map(|(&q, &pa)| q * (q / pa).log2())
                .sum::<f64>()
        })
        .sum::<f64>()
        .max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_one_to_one_protocol_has_log_m_consistency_and_entropy() {
        let m = 8;
        let joint = Array2::from_shape_fn((m, m), |(i, j)| if i == j { 50 } else { 0 });
        assert!((speaker_consistency(&joint) - 3.0).abs() < 1e-12);
        assert!((message_entropy(&joint) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn a_constant_message_has_zero_of_both() {
        let joint = Array2::from_shape_fn((4, 4), |(_, j)| if j == 2 { 10 } else { 0 });
        assert_eq!(speaker_consistency(&joint), 0.0);
        assert_eq!(message_entropy(&joint), 0.0);
    }

    #[test]
    fn consistency_is_between_zero_and_the_entropy_for_a_noisy_protocol() {
        let joint = Array2::from_shape_vec((2, 2), vec![90u64, 10, 10, 90]).unwrap();
        let sc = speaker_consistency(&joint);
        // 1 - H(0.1) = 0.531 bits.
        assert!((sc - (1.0 - entropy_bits([0.1, 0.9]))).abs() < 1e-12, "{sc}");
        assert!(sc < message_entropy(&joint));
    }

    #[test]
    fn a_receiver_that_ignores_messages_has_zero_influence_and_one_that_copies_has_h_m() {
        let p_m = [0.25; 4];
        let ignore = Array2::from_shape_fn((4, 3), |(_, a)| [0.2, 0.3, 0.5][a]);
        assert!(causal_influence(&p_m, &ignore).abs() < 1e-12);
        let copy = Array2::from_shape_fn((4, 4), |(m, a)| if m == a { 1.0 } else { 0.0 });
        assert!((causal_influence(&p_m, &copy) - 2.0).abs() < 1e-12);
        // Unused messages do not count: all mass on one message gives zero influence.
        assert!(causal_influence(&[1.0, 0.0, 0.0, 0.0], &copy).abs() < 1e-12);
    }

    #[test]
    fn greedy_influence_is_the_entropy_of_the_intervened_actions() {
        // A receiver that acts the same whatever the message: zero.
        assert_eq!(influence_of_greedy_actions(&[1, 1, 1, 1], 2), 0.0);
        // Half the samples flip the action: one bit.
        assert!((influence_of_greedy_actions(&[0, 1, 0, 1], 2) - 1.0).abs() < 1e-12);
        // Five actions, four samples, all different: log2(4) = 2 bits.
        assert!((influence_of_greedy_actions(&[0, 1, 2, 4], 5) - 2.0).abs() < 1e-12);
        let joint = Array2::from_shape_fn((4, 4), |(i, j)| u64::from(i == j));
        let m = CommMetrics::from_counts_and_actions(&joint, &[vec![0, 0, 0, 0], vec![0, 1, 0, 1]], 2);
        assert!((m.message_entropy - 2.0).abs() < 1e-12);
        assert!((m.speaker_consistency - 2.0).abs() < 1e-12);
        assert!((m.causal_influence - 0.5).abs() < 1e-12, "{m:?}");
    }
}
