//! A run's decision table read off its protocol counts, and how far it agrees
//! with a scripted protocol (the paper's for n = 3).

use ndarray::Array2;

use super::table_key;
use crate::environments::{ScriptedPolicy, SwitchAction};

/// What the room agent did in one situation, over the protocol's episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// Day index (0 = day 1).
    pub day: usize,
    /// Whether it had been in the room before.
    pub again: bool,
    /// The incoming message: 0 none (day 1), 1 bit 0, 2 bit 1.
    pub incoming: usize,
    /// Times the situation occurred.
    pub count: u64,
    /// Share of those in which it told.
    pub tell: f64,
    /// Share in which it sent 1.
    pub on: f64,
}

impl Decision {
    /// The incoming bit as a scripted policy takes it.
    pub fn incoming_bit(&self) -> Option<bool> {
        (self.incoming > 0).then_some(self.incoming == 2)
    }

    /// The majority action.
    pub fn action(&self) -> SwitchAction {
        SwitchAction::from_index(usize::from(self.tell > 0.5))
    }

    /// The majority message.
    pub fn message(&self) -> bool {
        self.on > 0.5
    }
}

/// The situations that occurred, in table order, from a decision table's
/// counts (rows of [`super::table_row`], columns the message).
pub fn decisions(sent: &Array2<u64>) -> Vec<Decision> {
    let mut out: Vec<Decision> = Vec::new();
    for (row, counts) in sent.rows().into_iter().enumerate() {
        let (day, again, incoming, action) = table_key(row);
        let total: u64 = counts.sum();
        if total == 0 {
            continue;
        }
        let same = out
            .last()
            .is_some_and(|d| (d.day, d.again, d.incoming) == (day, again, incoming));
        if !same {
            out.push(Decision {
                day,
                again,
                incoming,
                count: 0,
                tell: 0.0,
                on: 0.0,
            });
        }
        let d = out.last_mut().expect("just pushed");
        // Shares are kept as counts until the end.
        d.count += total;
        d.tell += if action == 1 { total as f64 } else { 0.0 };
        d.on += counts[1] as f64;
    }
    for d in &mut out {
        d.tell /= d.count as f64;
        d.on /= d.count as f64;
    }
    out
}

/// How far a run's majority decisions agree with a scripted protocol,
/// weighted by how often each situation occurred.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Agreement {
    /// Share of situations with the protocol's action.
    pub action: f64,
    /// Share with the protocol's message, over the situations in which the
    /// protocol does not tell (after a Tell nobody hears the message).
    pub message: f64,
    /// Whether the run's bit means the opposite of the protocol's (the best
    /// match reads both the incoming and the sent bit inverted).
    pub inverted: bool,
}

/// The agreement of `decisions` with `policy`, under the better of the two
/// readings of the bit.
pub fn agreement(decisions: &[Decision], policy: ScriptedPolicy) -> Agreement {
    let total: u64 = decisions.iter().map(|d| d.count).sum::<u64>().max(1);
    let score = |inverted: bool| {
        let (mut a, mut m, mut heard_total) = (0u64, 0u64, 0u64);
        for d in decisions {
            let heard = d.incoming_bit().map(|b| b ^ inverted);
            let (pa, pm) = policy(d.day, d.again, heard);
            a += if d.action() == pa { d.count } else { 0 };
            if pa == SwitchAction::None {
                heard_total += d.count;
                m += if d.message() ^ inverted == pm { d.count } else { 0 };
            }
        }
        Agreement {
            action: a as f64 / total as f64,
            message: m as f64 / heard_total.max(1) as f64,
            inverted,
        }
    };
    let (plain, inv) = (score(false), score(true));
    if inv.action + inv.message > plain.action + plain.message {
        inv
    } else {
        plain
    }
}

#[cfg(test)]
mod tests {
    use super::super::table_row;
    use super::*;
    use crate::environments::paper_protocol_n3;

    /// A table written by the paper's protocol itself agrees fully; with every
    /// bit inverted it still agrees fully (read inverted); a run that never
    /// tells disagrees exactly where the protocol tells.
    #[test]
    fn the_papers_protocol_agrees_with_itself_under_either_bit() {
        let mut plain = Array2::<u64>::zeros((72, 2));
        let mut inverted = plain.clone();
        let mut silent = plain.clone();
        for day in 0..6 {
            for again in [false, true] {
                for incoming in 0..3 {
                    if (day == 0) != (incoming == 0) || (day == 0 && again) {
                        continue;
                    }
                    let heard = (incoming > 0).then_some(incoming == 2);
                    let (a, m) = paper_protocol_n3(day, again, heard);
                    plain[[table_row(day, again, incoming, a.index()), usize::from(m)]] += 10;
                    let inc_inv = if incoming == 0 { 0 } else { 3 - incoming };
                    let (ai, mi) = paper_protocol_n3(day, again, heard);
                    inverted[[table_row(day, again, inc_inv, ai.index()), usize::from(!mi)]] += 10;
                    silent[[table_row(day, again, incoming, 0), usize::from(m)]] += 10;
                }
            }
        }
        let d = decisions(&plain);
        assert_eq!(d.len(), 1 + 5 * 4);
        let a = agreement(&d, paper_protocol_n3);
        assert_eq!((a.action, a.message, a.inverted), (1.0, 1.0, false));
        let a = agreement(&decisions(&inverted), paper_protocol_n3);
        assert_eq!((a.action, a.message, a.inverted), (1.0, 1.0, true));
        let a = agreement(&decisions(&silent), paper_protocol_n3);
        // The protocol tells in one of the four day >= 3 situations, days 3-6.
        assert!((a.action - (1.0 - 4.0 / 21.0)).abs() < 1e-12, "{a:?}");
    }
}
