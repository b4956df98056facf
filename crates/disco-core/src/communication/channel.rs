//! What happens to a message between its sender and each receiver.
//!
//! A channel works on the messages as the receivers get them: a `rows x (slots *
//! bits)` array, one row per receiving agent, one block of `bits` columns per
//! message it hears. Each block is one message copy, corrupted (or not)
//! independently of every other copy. Every channel is differentiable, so the
//! receivers' gradient reaches the senders:
//!
//! - [`Channel::Identity`]: m' = m.
//! - [`Channel::BitFlip`]: with probability p a copy is corrupted; a corruption
//!   flips k distinct bits at uniformly random positions; a flip maps m to 1 - m,
//!   so its derivative is -1 (the gradient still flows, with its sign turned).
//! - [`Channel::Cut`]: receivers get zeros and senders no gradient (the
//!   no-communication baseline).

use ndarray::{Array2, ArrayView2};
use rand::Rng as _;
use serde::{Deserialize, Serialize};

use crate::error::{DiscoError, Result};
use crate::networks::fit;
use crate::rng::Rng;

/// A communication channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Channel {
    /// Perfect communication.
    Identity,
    /// Each message copy is corrupted with probability `p`, a corruption flipping
    /// `k` distinct bits at uniformly random positions.
    BitFlip {
        /// Probability that a copy is corrupted.
        p: f64,
        /// Bits flipped per corruption.
        k: usize,
    },
    /// No communication: zeros arrive, no gradient returns.
    Cut,
}

/// What the channel's backward needs: the derivative of each received bit with
/// respect to the sent bit (1, -1 for a flip, 0 when cut).
#[derive(Debug, Clone, Default)]
pub struct ChannelCache {
    /// Same shape as the messages.
    pub dm_out_dm_in: Array2<f32>,
}

impl Channel {
    /// Checks the channel against the message size.
    pub fn check(&self, bits: usize) -> Result<()> {
        if let Channel::BitFlip { p, k } = *self {
            if bits > crate::communication::message::MAX_BITS {
                return Err(DiscoError::invalid(
                    "bits",
                    bits,
                    format!(
                        "a bit-flip channel carries at most {} bits",
                        crate::communication::message::MAX_BITS
                    ),
                ));
            }
            if !(0.0..=1.0).contains(&p) || !p.is_finite() {
                return Err(DiscoError::invalid(
                    "flip-prob",
                    p,
                    "the corruption probability must lie in [0, 1]",
                ));
            }
            if k == 0 || k > bits {
                return Err(DiscoError::invalid(
                    "flip-bits",
                    k,
                    format!("bits flipped per corruption must be in 1..={bits} (the message size)"),
                ));
            }
        }
        Ok(())
    }

    /// Sends `m` (rows x slots*bits) through the channel.
    pub fn forward(&self, m: ArrayView2<f32>, bits: usize, rng: &mut Rng) -> (Array2<f32>, ChannelCache) {
        let mut out = Array2::zeros((0, 0));
        let mut cache = ChannelCache::default();
        self.forward_into(m, bits, rng, &mut out, &mut cache);
        (out, cache)
    }

    /// [`Channel::forward`] into reused arrays (resized when their shape differs).
    pub fn forward_into(
        &self,
        m: ArrayView2<f32>,
        bits: usize,
        rng: &mut Rng,
        out: &mut Array2<f32>,
        cache: &mut ChannelCache,
    ) {
        debug_assert_eq!(m.ncols() % bits, 0);
        let (rows, cols) = m.dim();
        let out = fit(out, rows, cols);
        let sign = fit(&mut cache.dm_out_dm_in, rows, cols);
        match *self {
            Channel::Identity => {
                out.assign(&m);
                sign.fill(1.0);
            }
            Channel::Cut => {
                out.fill(0.0);
                sign.fill(0.0);
            }
            Channel::BitFlip { p, k } => {
                out.assign(&m);
                sign.fill(1.0);
                let out = out.as_slice_mut().expect("a fitted array is contiguous");
                let sign = sign.as_slice_mut().expect("a fitted array is contiguous");
                let mut positions = [0usize; crate::communication::message::MAX_BITS];
                // Copies in row-major order: one Bernoulli(p) draw each, then (if
                // corrupted) k distinct positions by a partial Fisher-Yates shuffle.
                for (copy_out, copy_sign) in out.chunks_exact_mut(bits).zip(sign.chunks_exact_mut(bits)) {
                    if rng.random_bool(p) {
                        for (i, v) in positions[..bits].iter_mut().enumerate() {
                            *v = i;
                        }
                        for i in 0..k {
                            let j = rng.random_range(i..bits);
                            positions.swap(i, j);
                            let c = positions[i];
                            copy_out[c] = 1.0 - copy_out[c];
                            copy_sign[c] = -1.0;
                        }
                    }
                }
            }
        }
    }

    /// dL/dm from dL/dm'.
    pub fn backward(&self, cache: &ChannelCache, d_out: ArrayView2<f32>) -> Array2<f32> {
        &d_out * &cache.dm_out_dm_in
    }

    /// [`Channel::backward`] into a reused array.
    pub fn backward_into(&self, cache: &ChannelCache, d_out: ArrayView2<f32>, d_in: &mut Array2<f32>) {
        let (rows, cols) = d_out.dim();
        if *self == Channel::Identity {
            // Its derivative is all ones: the gradient passes as it is.
            fit(d_in, rows, cols).assign(&d_out);
            return;
        }
        ndarray::Zip::from(fit(d_in, rows, cols))
            .and(d_out)
            .and(&cache.dm_out_dm_in)
            .for_each(|o, &g, &d| *o = g * d);
    }

    /// E[L(m') | m sent] for every message m, from `loss[m']` at every
    /// received message m' (indices of `bits`-bit messages): what the
    /// channel's corruption makes of a loss, exactly. `None` when cut (no
    /// message arrives, so the loss does not depend on it).
    pub fn expected_over_outcomes(&self, bits: usize, loss: &[f64]) -> Option<Vec<f64>> {
        let n = 1usize << bits;
        assert_eq!(loss.len(), n, "one loss per message");
        match *self {
            Channel::Identity => Some(loss.to_vec()),
            Channel::Cut => None,
            Channel::BitFlip { p, k } => {
                // A corruption flips k distinct positions, each set of k equally likely.
                let flips: Vec<usize> = (0..n).filter(|f| f.count_ones() as usize == k).collect();
                let each = p / flips.len() as f64;
                Some(
                    (0..n)
                        .map(|m| (1.0 - p) * loss[m] + each * flips.iter().map(|f| loss[m ^ f]).sum::<f64>())
                        .collect(),
                )
            }
        }
    }

    /// A short label for tables and recordings.
    pub fn label(&self) -> String {
        match self {
            Channel::Identity => "identity".into(),
            Channel::BitFlip { p, k } => format!("bit-flip(p={p}, k={k})"),
            Channel::Cut => "cut".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::rng_from_seed;

    #[test]
    fn bit_flip_statistics_and_backward() {
        let bits = 3;
        let (rows, slots) = (4000, 5);
        let p = 0.5;
        let ch = Channel::BitFlip { p, k: 1 };
        let m = Array2::from_shape_fn((rows, slots * bits), |(r, c)| ((r + c) % 2) as f32);
        let (out, cache) = ch.forward(m.view(), bits, &mut rng_from_seed(3));
        let mut corrupted = 0usize;
        let mut pos_counts = [0usize; 3];
        for r in 0..rows {
            for s in 0..slots {
                let diff: Vec<usize> = (0..bits)
                    .filter(|&b| out[[r, s * bits + b]] != m[[r, s * bits + b]])
                    .collect();
                assert!(diff.len() <= 1, "exactly k bits differ");
                if let [b] = diff[..] {
                    corrupted += 1;
                    pos_counts[b] += 1;
                    assert_eq!(out[[r, s * bits + b]], 1.0 - m[[r, s * bits + b]]);
                }
                for b in 0..bits {
                    let expect = if diff.contains(&b) { -1.0 } else { 1.0 };
                    assert_eq!(cache.dm_out_dm_in[[r, s * bits + b]], expect);
                }
            }
        }
        let n = (rows * slots) as f64;
        let share = corrupted as f64 / n;
        assert!(
            (share - p).abs() < 5.0 * (p * (1.0 - p) / n).sqrt(),
            "corrupted share {share}"
        );
        let per = corrupted as f64 / 3.0;
        let sd = (corrupted as f64 * (1.0 / 3.0) * (2.0 / 3.0)).sqrt();
        for c in pos_counts {
            assert!((c as f64 - per).abs() < 5.0 * sd, "positions {pos_counts:?}");
        }
        let d = Array2::from_elem(m.raw_dim(), 2.0f32);
        let back = ch.backward(&cache, d.view());
        assert!(back.iter().zip(cache.dm_out_dm_in.iter()).all(|(&b, &s)| b == 2.0 * s));
    }

    #[test]
    fn k_distinct_bits_flip() {
        let ch = Channel::BitFlip { p: 1.0, k: 2 };
        let m = Array2::zeros((500, 4));
        let (out, _) = ch.forward(m.view(), 4, &mut rng_from_seed(1));
        for r in out.rows() {
            assert_eq!(r.sum(), 2.0, "two distinct flips per corrupted copy");
        }
    }

    #[test]
    fn identity_and_cut() {
        let m = Array2::from_shape_fn((3, 6), |(r, c)| (r * c) as f32 * 0.1);
        let (o, c) = Channel::Identity.forward(m.view(), 3, &mut rng_from_seed(0));
        assert_eq!(o, m);
        assert!(c.dm_out_dm_in.iter().all(|&v| v == 1.0));
        let (o, c) = Channel::Cut.forward(m.view(), 3, &mut rng_from_seed(0));
        assert!(o.iter().all(|&v| v == 0.0));
        let g = Channel::Cut.backward(&c, Array2::ones((3, 6)).view());
        assert!(g.iter().all(|&v| v == 0.0));
    }

    /// The exact expectation agrees with the sampled channel: the mean of a
    /// loss over many corrupted copies of each message, within 5 standard errors.
    #[test]
    fn expected_loss_over_outcomes_matches_sampled_copies() {
        let bits = 3;
        let loss: Vec<f64> = (0..8).map(|m| f64::from(m * m) * 0.1 - 1.0).collect();
        assert_eq!(Channel::Identity.expected_over_outcomes(bits, &loss).unwrap(), loss);
        assert!(Channel::Cut.expected_over_outcomes(bits, &loss).is_none());
        for ch in [Channel::BitFlip { p: 0.3, k: 1 }, Channel::BitFlip { p: 0.8, k: 2 }] {
            let exact = ch.expected_over_outcomes(bits, &loss).unwrap();
            let copies = 20_000;
            for (m, &e) in exact.iter().enumerate() {
                let sent = Array2::from_shape_fn((copies, bits), |(_, b)| ((m >> (bits - 1 - b)) & 1) as f32);
                let (out, _) = ch.forward(sent.view(), bits, &mut rng_from_seed(m as u64));
                let vals: Vec<f64> = out
                    .rows()
                    .into_iter()
                    .map(|r| loss[r.iter().fold(0, |acc, &b| (acc << 1) | usize::from(b > 0.5))])
                    .collect();
                let mean = vals.iter().sum::<f64>() / copies as f64;
                let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / copies as f64;
                let se = (var / copies as f64).sqrt();
                assert!((mean - e).abs() < 5.0 * se + 1e-12, "{ch:?} m {m}: {mean} vs {e}");
            }
        }
    }

    #[test]
    fn bad_channels_are_errors() {
        assert!(Channel::BitFlip { p: 1.5, k: 1 }.check(3).is_err());
        assert!(Channel::BitFlip { p: -0.1, k: 1 }.check(3).is_err());
        assert!(Channel::BitFlip { p: 0.5, k: 0 }.check(3).is_err());
        assert!(Channel::BitFlip { p: 0.5, k: 4 }.check(3).is_err());
        assert!(Channel::BitFlip { p: 0.5, k: 3 }.check(3).is_ok());
    }
}
