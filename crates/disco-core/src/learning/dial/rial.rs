//! RIAL (Foerster et al. 2016, "reinforced inter-agent learning"), the method
//! DIAL is compared with: no gradient crosses the channel. The sender's
//! network (the C-Net here, the message head of the Switch Riddle's recurrent
//! net) outputs one Q-value per message, 2^bits of them; in training a
//! message is chosen epsilon-greedily (at the same epsilon as the actions),
//! and its Q-value is regressed on a TD target: the action's it went with on
//! the Matrix games (the team reward) and the Switch Riddle (the target
//! network's value of the next day); on the speaker-listener, where speaker
//! and listener are different agents, the speaker's own bootstrap r + gamma
//! max_m' Q_target(s', m') through the target C-Net. Parameters are shared
//! as DIAL shares them. RIAL explores by epsilon, not by noise: its play in
//! "training mode" (the train/eval gap's other return) is greedy, as its
//! evaluation, so its gap is 0 by construction.
//!
//! Messages are joint actions over the 2^bits messages, as in the DIAL
//! paper, not one Q-learner per bit: a message's bits are chosen together.
//! The output grows as 2^bits, so RIAL accepts up to [`RIAL_MAX_BITS`] bits
//! (256 messages; every experiment of the suite sends at most 3).
//!
//! Outside training the greedy message is read through the same per-bit path
//! as every unit's: [`bit_gaps`] turns the Q-values into one number per bit,
//! the best message with that bit set less the best with it clear, whose
//! sign is the bit of the greedy message (the [`crate::communication::units::Rial`]
//! unit thresholds it). So every evaluation, protocol and metric reads a RIAL
//! sender as it reads the others, and the communication amplitude of a RIAL
//! run is the mean of those gaps' sizes: how decided its choice is.

use ndarray::{Array2, ArrayView2};
use rand::Rng as _;

use super::agent::MessageCache;
use crate::communication::channel::Channel;
use crate::communication::units::{DiscretizationUnit, Estimator, UnitKind};
use crate::error::{DiscoError, Result};
use crate::rng::Rng;

/// The largest message RIAL accepts: 2^8 = 256 message Q-values.
pub const RIAL_MAX_BITS: usize = 8;

/// Whether `kind` learns its messages by Q-learning (RIAL).
pub fn is_rial(kind: UnitKind) -> bool {
    kind.build(Default::default())
        .map(|u| u.discretizer().estimator() == Estimator::QLearning)
        .unwrap_or(false)
}

/// The width of the sender's output for `bits`-bit messages: one logit per
/// bit, or for RIAL one Q-value per message (an error above [`RIAL_MAX_BITS`]).
pub fn sender_width(unit: &DiscretizationUnit, bits: usize) -> Result<usize> {
    if unit.discretizer().estimator() != Estimator::QLearning {
        return Ok(bits);
    }
    if bits > RIAL_MAX_BITS {
        return Err(DiscoError::invalid(
            "bits",
            bits,
            format!(
                "RIAL learns one Q-value per message, 2^bits of them; it accepts up to {RIAL_MAX_BITS} bits ({} messages)",
                1usize << RIAL_MAX_BITS
            ),
        ));
    }
    Ok(1 << bits)
}

/// The bits of message `index`, bit 0 most significant (as
/// [`crate::communication::message::message_index`] reads them).
pub fn index_bits(index: usize, bits: usize, out: &mut [f32]) {
    for (b, o) in out.iter_mut().enumerate().take(bits) {
        *o = f32::from(u8::from(index >> (bits - 1 - b) & 1 == 1));
    }
}

/// Per row of message Q-values (rows x 2^bits), one value per bit: the best
/// Q-value of the messages with that bit set less the best with it clear.
/// H of it is the bit of the row's greedy message (the first of equal
/// maxima): where the two bests tie, the gap is 0 for a greedy bit of 0 and
/// the smallest positive float for a greedy bit of 1.
pub fn bit_gaps(q: ArrayView2<f32>, bits: usize) -> Array2<f32> {
    let mut out = Array2::zeros((q.nrows(), bits));
    // Rows in blocks of GAP_LANES, side by side: each lane's maxima are the
    // same `f32::max` calls in the same order (messages ascending) as one row
    // alone, but the lanes' chains are independent, so they do not wait on
    // each other's latency (one row at a time, a RIAL Complex Matrix run
    // took 1.65x as long). Tested against the row-by-row loop,
    // signed zeros and NaNs included: `bit_gaps_are_the_row_loops_bits`.
    let mut block = vec![[0.0f32; GAP_LANES]; q.ncols()];
    let mut best = vec![[f32::NEG_INFINITY; GAP_LANES]; 2 * bits];
    for r0 in (0..q.nrows()).step_by(GAP_LANES) {
        let lanes = (q.nrows() - r0).min(GAP_LANES);
        for (m, col) in block.iter_mut().enumerate() {
            for (l, v) in col.iter_mut().enumerate() {
                *v = if l < lanes { q[[r0 + l, m]] } else { 0.0 };
            }
        }
        best.iter_mut().for_each(|b| *b = [f32::NEG_INFINITY; GAP_LANES]);
        crate::networks::dispatch_simd(GapMaxima {
            block: &block,
            best: &mut best,
            bits,
        });
        for l in 0..lanes {
            // The row's greedy message decides a tie's bit; only a tie reads it.
            let mut greedy = None;
            for b in 0..bits {
                let shift = bits - 1 - b;
                // best[2b] holds the messages with bit b clear, best[2b + 1] those with it set.
                let mut o = best[2 * b + 1][l] - best[2 * b][l];
                if o == 0.0 && *greedy.get_or_insert_with(|| super::agent::greedy(q, r0 + l)) >> shift & 1 == 1 {
                    o = f32::MIN_POSITIVE;
                }
                out[[r0 + l, b]] = o;
            }
        }
    }
    out
}

/// Rows per block of [`bit_gaps`].
const GAP_LANES: usize = 8;

/// [`bit_gaps`]'s maxima over one block of rows (a [`crate::networks::SimdKernel`]):
/// `best[2b + s][l]` is the largest Q-value of lane `l` among the messages
/// whose bit `b` is `s`, taken message by message in ascending order.
struct GapMaxima<'a> {
    block: &'a [[f32; GAP_LANES]],
    best: &'a mut [[f32; GAP_LANES]],
    bits: usize,
}

impl crate::networks::SimdKernel for GapMaxima<'_> {
    #[inline(always)]
    fn run(self) {
        for (m, col) in self.block.iter().enumerate() {
            for b in 0..self.bits {
                let acc = &mut self.best[2 * b + (m >> (self.bits - 1 - b) & 1)];
                for (a, &v) in acc.iter_mut().zip(col) {
                    *a = a.max(v);
                }
            }
        }
    }
}

/// What a sender's output means to the unit: the logits themselves, or for
/// RIAL its messages' [`bit_gaps`] (`bits` per row).
pub fn message_logits(unit: &DiscretizationUnit, out: Array2<f32>, bits: usize) -> Array2<f32> {
    if unit.discretizer().estimator() == Estimator::QLearning {
        bit_gaps(out.view(), bits)
    } else {
        out
    }
}

/// Epsilon-greedy messages of a batch of message Q-values (rows x 2^bits):
/// with probability `eps` a uniform message, else the greedy one (the first
/// of equal maxima). Returns each row's message index and writes its bits
/// into `sent` (rows x bits).
pub fn choose(q: ArrayView2<f32>, bits: usize, eps: f32, rng: &mut Rng, sent: &mut Array2<f32>) -> Vec<usize> {
    let sent = crate::networks::fit(sent, q.nrows(), bits);
    let mut chosen = Vec::with_capacity(q.nrows());
    for (r, mut out) in sent.rows_mut().into_iter().enumerate() {
        let m = if rng.random::<f32>() < eps {
            rng.random_range(0..q.ncols())
        } else {
            super::agent::greedy(q, r)
        };
        index_bits(m, bits, out.as_slice_mut().expect("row-major"));
        chosen.push(m);
    }
    chosen
}

/// How RIAL's messages of a pass are picked.
#[derive(Debug, Clone, Copy)]
pub enum Pick<'a> {
    /// Epsilon-greedy on the batch's message Q-values ([`choose`]).
    Explore(f32),
    /// As sent when the transition was stored (replay).
    Given(&'a [usize]),
}

/// RIAL's message path, in `cache`'s buffers: each row's message picked from
/// its Q-values `q` (rows x 2^bits), its bits routed to the receivers'
/// layout by `route` and passed through the channel. Returns the messages'
/// indices and the received bits; nothing is kept for a backward.
pub fn send_in<'c>(
    channel: &Channel,
    (q, bits): (ArrayView2<f32>, usize),
    pick: Pick,
    route: impl FnOnce(ArrayView2<f32>, &mut Array2<f32>),
    rng: &mut Rng,
    cache: &'c mut MessageCache,
) -> (Vec<usize>, &'c Array2<f32>) {
    let chosen = match pick {
        Pick::Explore(eps) => choose(q, bits, eps, rng, &mut cache.sent),
        Pick::Given(messages) => {
            let sent = crate::networks::fit(&mut cache.sent, q.nrows(), bits);
            for (mut row, &m) in sent.rows_mut().into_iter().zip(messages) {
                index_bits(m, bits, row.as_slice_mut().expect("row-major"));
            }
            messages.to_vec()
        }
    };
    route(cache.sent.view(), &mut cache.routed);
    channel.forward_into(cache.routed.view(), bits, rng, &mut cache.received, &mut cache.channel);
    (chosen, &cache.received)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::communication::message::message_index;
    use crate::communication::units::heaviside;
    use crate::rng::rng_from_seed;

    #[test]
    fn the_gaps_threshold_to_the_greedy_message() {
        let mut rng = rng_from_seed(3);
        for bits in 1..=4 {
            let q = Array2::from_shape_fn((200, 1 << bits), |_| rng.random::<f32>() * 4.0 - 2.0);
            let gaps = bit_gaps(q.view(), bits);
            for r in 0..q.nrows() {
                let bits_of: Vec<f32> = gaps.row(r).iter().map(|&g| heaviside(g)).collect();
                assert_eq!(
                    message_index(&bits_of),
                    super::super::agent::greedy(q.view(), r),
                    "row {r}"
                );
            }
        }
        // Ties between messages that differ in more than one bit: the first
        // of equal maxima, as the greedy choice takes it.
        for (q, want) in [
            (vec![0.0, 5.0, 5.0, 0.0], 1),
            (vec![5.0, 0.0, 0.0, 5.0], 0),
            (vec![0.0, 0.0, 0.0, 0.0], 0),
            (vec![1.0, 2.0, 3.0, 3.0], 2),
        ] {
            let q = Array2::from_shape_vec((1, 4), q).unwrap();
            let bits_of: Vec<f32> = bit_gaps(q.view(), 2).iter().map(|&g| heaviside(g)).collect();
            assert_eq!(message_index(&bits_of), want, "{q}");
        }
    }

    /// The row-by-row loop `bit_gaps` replaced: one row at a time, each bit's
    /// two maxima over the messages in ascending order.
    fn bit_gaps_row_loop(q: ArrayView2<f32>, bits: usize) -> Array2<f32> {
        let mut out = Array2::zeros((q.nrows(), bits));
        for (r, (row, mut o)) in q.rows().into_iter().zip(out.rows_mut()).enumerate() {
            let best = super::super::agent::greedy(q, r);
            for (b, o) in o.iter_mut().enumerate() {
                let shift = bits - 1 - b;
                let (mut set, mut clear) = (f32::NEG_INFINITY, f32::NEG_INFINITY);
                for (m, &v) in row.iter().enumerate() {
                    if m >> shift & 1 == 1 {
                        set = set.max(v);
                    } else {
                        clear = clear.max(v);
                    }
                }
                *o = set - clear;
                if *o == 0.0 && best >> shift & 1 == 1 {
                    *o = f32::MIN_POSITIVE;
                }
            }
        }
        out
    }

    #[test]
    fn bit_gaps_are_the_row_loops_bits() {
        // Random rows (block sizes that leave a remainder), then rows made of
        // signed zeros, NaNs, infinities and ties, where which of two equal
        // maxima a max keeps is visible in the sign of a zero gap.
        let mut rng = rng_from_seed(11);
        let special = [0.0f32, -0.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1.0, -1.0];
        for bits in 1..=8 {
            for rows in [1, 7, 8, 9, 161] {
                let random = Array2::from_shape_fn((rows, 1 << bits), |_| rng.random::<f32>() * 4.0 - 2.0);
                let odd = Array2::from_shape_fn((rows, 1 << bits), |_| special[rng.random_range(0..special.len())]);
                for q in [random, odd] {
                    let (got, want) = (bit_gaps(q.view(), bits), bit_gaps_row_loop(q.view(), bits));
                    for (g, w) in got.iter().zip(want.iter()) {
                        assert_eq!(g.to_bits(), w.to_bits(), "bits {bits}, rows {rows}: {g} against {w}");
                    }
                }
            }
        }
    }

    #[test]
    fn index_bits_inverts_message_index() {
        let mut out = [0.0; 5];
        for m in 0..32 {
            index_bits(m, 5, &mut out);
            assert_eq!(message_index(&out), m);
        }
    }

    #[test]
    fn choose_explores_at_epsilon_and_is_greedy_otherwise() {
        // 4 messages, message 2 the greedy one: with eps, P(2) = 1 - eps + eps/4.
        let q = Array2::from_shape_fn((20_000, 4), |(_, m)| if m == 2 { 1.0 } else { 0.0 });
        let mut sent = Array2::zeros((0, 0));
        let chosen = choose(q.view(), 2, 0.4, &mut rng_from_seed(5), &mut sent);
        let p = chosen.iter().filter(|&&m| m == 2).count() as f64 / 20_000.0;
        let want = 1.0 - 0.4 + 0.1;
        assert!(
            (p - want).abs() < 5.0 * (want * (1.0 - want) / 20_000.0_f64).sqrt(),
            "{p}"
        );
        for (r, &m) in chosen.iter().enumerate() {
            assert_eq!(message_index(sent.row(r).as_slice().unwrap()), m, "row {r}'s bits");
        }
        let greedy = choose(q.view(), 2, 0.0, &mut rng_from_seed(5), &mut sent);
        assert!(greedy.iter().all(|&m| m == 2));
        assert!(sent.rows().into_iter().all(|r| r.to_vec() == vec![1.0, 0.0]));
    }

    #[test]
    fn too_many_bits_is_a_clear_error() {
        let unit = UnitKind::Rial.build(Default::default()).unwrap();
        assert_eq!(sender_width(&unit, 3).unwrap(), 8);
        let err = sender_width(&unit, 9).unwrap_err().to_string();
        assert!(err.contains("up to 8 bits"), "{err}");
        let dru = UnitKind::Dru.build(Default::default()).unwrap();
        assert_eq!(sender_width(&dru, 12).unwrap(), 12);
        assert!(is_rial(UnitKind::Rial) && !is_rial(UnitKind::Reinforce));
    }
}
