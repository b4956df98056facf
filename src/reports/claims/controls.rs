//! The controls every rule is calibrated on.
//!
//! - [`paper_evidence`]: the positive control, the paper's own numbers as
//!   evidence. Each Table 4 cell becomes `seeds` seeds whose scores have the
//!   paper's mean and (sample) standard deviation exactly, evenly spaced; the
//!   curves have the shapes the figure descriptions give (Fig. 7: STE at the
//!   maximum by 5k, the others at 2.5 until 15k and most of the way up by
//!   60-80k; Fig. 8: STE's amplitude rising slowly to 0.4, DRU's and GS's from
//!   15k to 1.8, ST-DRU's and ST-GS's to 2.1); the error-correction protocols
//!   are Fig. 11's (STE one message for both inputs, GS overlapping in 0.5% of
//!   the cases after the channel, ST-GS in 0.3%, DRU and ST-DRU never); the
//!   response histograms are our units' (which follow Figs. 2-5). The paper has
//!   no baselines: the no-comm cells are the levels that need no message (half
//!   the agents right on the Matrix games; the plateau of -40 its Fig. 9 names
//!   on the speaker-listener). Only the score parts of the rules read the
//!   paper's data ([`super::Source::Table4`]); the curves, amplitudes,
//!   protocols and the plateau are written from its words, so the pages
//!   report a claim "on Table 4 alone" apart from "with the figure
//!   descriptions". Table 4's std is read two ways ([`SdReading`]): across
//!   the seeds, or pooled over the final 10% of evaluation points.
//! - [`random_policy_evidence`]: a negative control, every unit a random
//!   policy: uniformly random actions and messages, the message logits
//!   standard normal (amplitude E|x| = 0.80, flat), response histograms
//!   uniform on [0, 1]; the no-comm cells at the levels without messages.
//! - [`no_comm_control`]: the other negative control, any evidence with every
//!   unit's runs replaced by the no-comm baseline's and every unit's responses
//!   by the no-comm unit's (which sends H(x) in both modes).

use std::sync::Arc;

use ndarray::Array2;
use rand::Rng as _;
use rand_distr::{Binomial, Distribution, StandardNormal};

use crate::communication::units::{UnitKind, UnitParams};
use crate::environments::{Integration, SpeakerListener};
use crate::error::Result;
use crate::experiments::registry::Experiment;
use crate::reports::response::{histograms, Histogram};
use crate::rng::{derive_seed, rng_from_seed};

use super::{Evidence, SeedRun, RESPONSE_DRAWS};

/// Seeds per cell of the paper's own numbers (the paper's five runs).
pub const PAPER_SEEDS: usize = 5;

/// The no-comm levels of the paper's experiments (the paper has no baseline):
/// half the agents right on the Matrix games, Fig. 9's plateau of -40 on the
/// speaker-listener. (mean, standard deviation over seeds.)
fn no_comm_level(e: Experiment) -> (f64, f64) {
    match e {
        Experiment::SimpleMatrix => (1.5, 0.05),
        Experiment::ComplexMatrix => (2.5, 0.05),
        Experiment::SpeakerListener => (-40.0, 2.0),
        _ => (5.0, 0.1),
    }
}

/// `n` evenly spaced values with mean 0 and sample standard deviation 1.
fn spaced(n: usize) -> Vec<f64> {
    if n < 2 {
        return vec![0.0; n];
    }
    let raw: Vec<f64> = (0..n).map(|i| i as f64 - (n - 1) as f64 / 2.0).collect();
    let sd = (raw.iter().map(|x| x * x).sum::<f64>() / (n - 1) as f64).sqrt();
    raw.iter().map(|x| x / sd).collect()
}

/// A saturating rise from `from` to `to` that starts at `start` with time constant `tau`.
fn rise(t: f64, start: f64, tau: f64, from: f64, to: f64) -> f64 {
    if t <= start {
        from
    } else {
        from + (to - from) * (1.0 - (-(t - start) / tau).exp())
    }
}

/// A run whose score is `score` exactly, its curve `shape(t)` on the
/// experiment's evaluation grid with its final 10% at the score.
fn shaped_run(seed: usize, e: Experiment, score: f64, shape: &dyn Fn(f64) -> f64, amp: &dyn Fn(f64) -> f64) -> SeedRun {
    let entry = e.entry();
    let (budget, every) = (entry.iterations, entry.eval_every.unwrap_or(100));
    let grid: Vec<usize> = (1..=budget / every).map(|i| i * every).collect();
    let curve = grid
        .iter()
        .map(|&t| {
            let v = if t as f64 > 0.9 * budget as f64 {
                score
            } else {
                shape(t as f64)
            };
            (t, v)
        })
        .collect();
    let amplitude = grid.iter().map(|&t| amp(t as f64)).collect();
    let mut run = SeedRun::new(seed, curve, amplitude);
    run.score = score;
    run
}

/// A protocol of two inputs over 8 messages: `rows[i]` = (message, copies) pairs.
fn protocol(rows: [&[(usize, u64)]; 2]) -> Array2<u64> {
    let mut m = Array2::zeros((2, 8));
    for (i, r) in rows.iter().enumerate() {
        for &(c, n) in r.iter() {
            m[[i, c]] += n;
        }
    }
    m
}

/// Fig. 11's protocols (sent, received), 1,000 copies per input, half of the
/// received copies with one bit flipped: `strays` copies of input 0 reach a
/// message that input 1's copies reach too.
fn fig11_protocol(u: UnitKind) -> (Array2<u64>, Array2<u64>) {
    // Input 0 sends 000 (message 0), input 1 sends 111 (message 7); one flip
    // of 000 gives 001, 010, 100 (1, 2, 4), of 111 gives 110, 101, 011 (6, 5, 3).
    let strays = match u {
        UnitKind::Gs => 10,
        UnitKind::StGs => 6,
        _ => 0,
    };
    if matches!(u, UnitKind::Ste | UnitKind::NoComm) {
        // (The paper has no baseline: an untrained sender sends one message for both.)
        let sent = protocol([&[(0, 1000)], &[(0, 1000)]]);
        let received = protocol([
            &[(0, 500), (1, 167), (2, 167), (4, 166)],
            &[(0, 500), (1, 167), (2, 167), (4, 166)],
        ]);
        return (sent, received);
    }
    let sent = protocol([&[(0, 1000 - strays), (3, strays)], &[(7, 1000)]]);
    let received = protocol([
        &[(0, 500 - strays), (1, 167), (2, 167), (4, 166), (3, strays)],
        &[(7, 500), (6, 167), (5, 167), (3, 166)],
    ]);
    (sent, received)
}

/// How Table 4's "mean ± std" is read when the paper's numbers become seeds.
///
/// The paper does not say over what its standard deviation is taken. Our
/// Table 4 pools every evaluation point of the final 10% over the seeds
/// (`table4.md`); a seed's score is the mean of its own final-10% points.
/// The two readings are the two ends of what the number allows:
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdReading {
    /// The std is across the seeds' scores: the seeds spread by it (the widest
    /// the seeds can spread, since a pooled std also holds their spread).
    Seeds,
    /// The std is pooled over the final 10% of evaluation points (our Table
    /// 4's statistic), all of it noise between points of seeds with one level:
    /// a seed's score, the mean of its `k` final-10% points, spreads by std /
    /// sqrt(k) (the narrowest, with the points independent).
    Pooled,
}

impl SdReading {
    /// Both, in the order the pages print them.
    pub const ALL: [SdReading; 2] = [SdReading::Seeds, SdReading::Pooled];

    /// As the pages name it.
    pub fn label(self) -> &'static str {
        match self {
            SdReading::Seeds => "std across seeds",
            SdReading::Pooled => "std pooled over the final 10%",
        }
    }

    /// The seeds' spread for Table 4's `sd` on experiment `e`.
    pub fn seed_sd(self, e: Experiment, sd: f64) -> f64 {
        match self {
            SdReading::Seeds => sd,
            SdReading::Pooled => sd / (final_tenth_points(e) as f64).sqrt(),
        }
    }
}

/// Evaluation points in the final 10% of a run of `e` at the paper's budget
/// (iterations above 0.9 x the budget).
pub fn final_tenth_points(e: Experiment) -> usize {
    let entry = e.entry();
    let every = entry.eval_every.unwrap_or(100);
    (1..=entry.iterations / every)
        .filter(|&i| (i * every) as f64 > 0.9 * entry.iterations as f64)
        .count()
}

/// The paper's own numbers as evidence, `seeds` seeds per cell (see the
/// module doc), Table 4's std read as across the seeds.
pub fn paper_evidence(seeds: usize) -> Evidence {
    paper_evidence_read(seeds, SdReading::Seeds)
}

/// [`paper_evidence`] with Table 4's standard deviation read as `reading` says.
pub fn paper_evidence_read(seeds: usize, reading: SdReading) -> Evidence {
    let z = spaced(seeds);
    let mut ev = Evidence::default();
    for e in Experiment::PAPER {
        let mut units: Vec<(UnitKind, (f64, f64))> = UnitKind::PAPER
            .iter()
            .map(|&u| {
                (
                    u,
                    e.paper_cell(u).expect("the paper's four experiments have Table 4 rows"),
                )
            })
            .collect();
        units.push((UnitKind::NoComm, no_comm_level(e)));
        for (u, (mean, sd)) in units {
            let sd = reading.seed_sd(e, sd);
            let cell = (0..seeds)
                .map(|s| {
                    let score = mean + sd * z[s];
                    let jitter = 1.0 + 0.02 * z[s];
                    let run = match (e, u) {
                        (Experiment::ComplexMatrix, UnitKind::Ste) => {
                            shaped_run(s, e, score, &|t| 2.5 + (score - 2.5) * (t / 4_000.0).min(1.0), &|t| {
                                jitter * (0.05 + 0.35 * t / 100_000.0)
                            })
                        }
                        (Experiment::ComplexMatrix, UnitKind::NoComm) => shaped_run(s, e, score, &|_| score, &|_| 0.05),
                        (Experiment::ComplexMatrix, _) => {
                            let peak = if matches!(u, UnitKind::StDru | UnitKind::StGs) {
                                2.1
                            } else {
                                1.8
                            };
                            shaped_run(s, e, score, &|t| rise(t, 15_000.0, 15_000.0, 2.5, score), &|t| {
                                jitter * rise(t, 15_000.0, 15_000.0, 0.1, peak)
                            })
                        }
                        _ => shaped_run(s, e, score, &|_| score, &|_| 0.05),
                    };
                    let mut run = run;
                    if e == Experiment::ErrorCorrection {
                        let (sent, received) = fig11_protocol(u);
                        run.sent = Some(sent);
                        run.received = Some(received);
                    }
                    Arc::new(run)
                })
                .collect();
            ev.cells.insert((e.entry().name.into(), u.name().into()), cell);
        }
    }
    ev.responses = super::unit_responses(UnitParams {
        sigma: 2.0,
        tau: 1.0,
        ..UnitParams::default()
    })
    .expect("the four units build");
    ev.response_draws = RESPONSE_DRAWS;
    ev
}

/// The mean return of a random listener on the speaker-listener (episodes
/// from `seed`), on the suite's scale (2 x the summed per-step reward).
fn random_speaker_listener_return(episodes: usize, seed: u64) -> f64 {
    let mut env = SpeakerListener::new(Integration::V4);
    let mut rng = rng_from_seed(seed);
    let mut total = 0.0;
    for _ in 0..episodes {
        env.reset_with(&mut rng);
        loop {
            let step = env.step(rng.random_range(0..5)).expect("a fresh episode steps");
            total += step.rewards[0];
            if step.truncations[0] || step.terminations[0] {
                break;
            }
        }
    }
    2.0 * total / episodes as f64
}

/// Every unit and the baseline as a random policy, `seeds` seeds per cell (see the module doc).
pub fn random_policy_evidence(seeds: usize, seed: u64) -> Evidence {
    let mut ev = Evidence::default();
    let amplitude = (2.0 / std::f64::consts::PI).sqrt();
    for e in Experiment::PAPER {
        let mut rng = rng_from_seed(derive_seed(seed, &["random policy", e.entry().name]));
        let entry = e.entry();
        let (budget, every) = (entry.iterations, entry.eval_every.unwrap_or(100));
        let step = budget / 100;
        let cell: Vec<Arc<SeedRun>> = (0..seeds)
            .map(|s| {
                let curve: Vec<(usize, f64)> = (1..=100)
                    .map(|i| {
                        let t = (i * step).div_ceil(every) * every;
                        let v = match e {
                            Experiment::SpeakerListener => random_speaker_listener_return(
                                10,
                                derive_seed(seed, &["sl", &s.to_string(), &i.to_string()]),
                            ),
                            _ => {
                                let agents = entry.best_return as u64;
                                let right = Binomial::new(100 * agents, 0.5).expect("p = 0.5").sample(&mut rng);
                                right as f64 / 100.0
                            }
                        };
                        (t, v)
                    })
                    .collect();
                let amp: Vec<f64> = curve
                    .iter()
                    .map(|_| {
                        let x: f64 = rng.sample(StandardNormal);
                        amplitude + 0.01 * x
                    })
                    .collect();
                let mut run = SeedRun::new(s, curve, amp);
                if e == Experiment::ErrorCorrection {
                    let uniform = Array2::from_elem((2, 8), 125u64);
                    run.sent = Some(uniform.clone());
                    run.received = Some(uniform);
                }
                Arc::new(run)
            })
            .collect();
        for u in UnitKind::ALL.into_iter().filter(|&u| u != UnitKind::NoComm) {
            ev.cells.insert((e.entry().name.into(), u.name().into()), cell.clone());
        }
        // The floor stays the level without messages (the paper's levels), so
        // "above no-comm" and the normalised scores are tested, not tied.
        let (floor, _) = no_comm_level(e);
        let flat: Vec<Arc<SeedRun>> = (0..seeds)
            .map(|s| Arc::new(shaped_run(s, e, floor, &|_| floor, &|_| 0.05)))
            .collect();
        ev.cells
            .insert((e.entry().name.into(), UnitKind::NoComm.name().into()), flat);
    }
    let uniform = |mode: &'static str, x: f32| Histogram {
        mode,
        x,
        fractions: vec![0.1; 10],
    };
    ev.responses = [UnitKind::Dru, UnitKind::Gs, UnitKind::StDru, UnitKind::StGs]
        .into_iter()
        .map(|u| {
            let hs = ["train", "eval"]
                .into_iter()
                .flat_map(|m| [0.1f32, -0.1, 2.0, -2.0].map(|x| uniform(m, x)))
                .collect();
            (u, hs)
        })
        .collect();
    ev.response_draws = RESPONSE_DRAWS;
    ev
}

/// `ev` with every paper unit's runs replaced by the no-comm baseline's and
/// every unit's responses by the no-comm unit's.
pub fn no_comm_control(ev: &Evidence) -> Result<Evidence> {
    no_comm_responses(ev.with_units_as(&UnitKind::PAPER, UnitKind::NoComm))
}

/// The no-comm control with each of the paper's units given its own block
/// of the no-comm seeds (4 each of 20), so the units differ as runs of one
/// method differ; `None` with fewer no-comm seeds than units.
pub fn no_comm_blocks_control(ev: &Evidence) -> Result<Option<Evidence>> {
    ev.with_units_as_blocks(&UnitKind::PAPER, UnitKind::NoComm)
        .map(no_comm_responses)
        .transpose()
}

/// Every unit's responses replaced by the no-comm unit's (H(x) in both modes).
fn no_comm_responses(mut out: Evidence) -> Result<Evidence> {
    let no_comm = histograms(
        UnitKind::NoComm,
        UnitParams {
            sigma: 2.0,
            tau: 1.0,
            ..UnitParams::default()
        },
        RESPONSE_DRAWS,
        0,
    )?;
    out.responses = [UnitKind::Dru, UnitKind::Gs, UnitKind::StDru, UnitKind::StGs]
        .into_iter()
        .map(|u| (u, no_comm.clone()))
        .collect();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::{judge_with, rules, Verdict};
    use super::*;

    const RESAMPLES: usize = 400;

    /// Positive control: on the paper's own numbers every claim of the paper
    /// holds on the point estimate (the 2023 finding is another paper's and
    /// is checked on its own synthetic table, `the_later_finding_holds_on_its_own_picture`).
    #[test]
    fn every_claim_holds_on_the_papers_own_numbers() {
        let ev = paper_evidence(PAPER_SEEDS);
        for c in &rules::CLAIMS[..8] {
            let parts = (c.rule)(&ev).unwrap_or_else(|| panic!("claim {} is judged", c.id));
            for p in &parts {
                assert!(
                    p.holds,
                    "claim {}: `{}` fails on the paper's numbers: {}",
                    c.id, p.what, p.numbers
                );
            }
        }
        // And the resamples lean the same way: every part holds in most of
        // them (a claim of several parts may still be inconclusive at the
        // paper's own five seeds and spread: that is what claims.md reports).
        for j in judge_with(&ev, RESAMPLES, 1).iter().take(8) {
            assert_ne!(j.verdict, Verdict::DoesNotHold, "claim {}", j.id);
            for p in &j.parts {
                assert!(
                    p.share > 0.5,
                    "claim {}: {} ({})",
                    j.id,
                    j.verdict_text(),
                    super::super::parts_text(j)
                );
            }
        }
    }

    /// With the paper's means and a spread too small to matter, every claim
    /// of the paper holds at >= 95%: the rules can say "holds".
    #[test]
    fn with_little_spread_every_claim_is_decided_as_holding() {
        let mut ev = paper_evidence(PAPER_SEEDS);
        for seeds in ev.cells.values_mut() {
            let mean = seeds.iter().map(|r| r.score).sum::<f64>() / seeds.len() as f64;
            for r in seeds.iter_mut() {
                let mut run = (**r).clone();
                run.score = mean + 0.01 * (run.score - mean);
                *r = Arc::new(run);
            }
        }
        for j in judge_with(&ev, RESAMPLES, 1).iter().take(8) {
            assert_eq!(
                j.verdict,
                Verdict::Holds,
                "claim {}: {}",
                j.id,
                super::super::parts_text(j)
            );
        }
    }

    fn assert_nothing_holds(ev: &Evidence, what: &str) {
        for j in judge_with(ev, RESAMPLES, 7) {
            assert!(
                !matches!(j.verdict, Verdict::Holds | Verdict::Partly),
                "{what}: claim {} is `{}`",
                j.id,
                j.verdict_text()
            );
            for p in &j.parts {
                assert!(
                    !p.holds,
                    "{what}: claim {} part `{}` holds: {}",
                    j.id, p.what, p.numbers
                );
                assert_ne!(p.verdict, Verdict::Holds, "{what}: claim {} part `{}`", j.id, p.what);
            }
        }
    }

    /// Negative control: when every unit is a random policy no claim and no
    /// part holds.
    #[test]
    fn nothing_holds_for_a_random_policy() {
        assert_nothing_holds(&random_policy_evidence(5, 11), "random policy");
    }

    /// Negative control on the paper's shapes: every unit replaced by the
    /// no-comm cells of the paper's evidence (flat at the no-message level).
    #[test]
    fn nothing_holds_when_every_unit_is_the_no_comm_level() {
        let ev = no_comm_control(&paper_evidence(PAPER_SEEDS)).unwrap();
        assert_nothing_holds(&ev, "no-comm");
    }

    /// The 2023 finding's positive control: ST-DRU best everywhere and every
    /// other unit failing (normalised < 0.5) somewhere holds; ST-DRU failing
    /// once, or a table where no other unit fails, does not.
    #[test]
    fn the_later_finding_holds_on_its_own_picture() {
        let picture = |st_dru_fails: bool, others_fail: bool| -> Evidence {
            let mut ev = paper_evidence(PAPER_SEEDS);
            for (i, e) in Experiment::PAPER.into_iter().enumerate() {
                let floor = no_comm_level(e).0;
                let best = e.entry().best_return;
                for (j, u) in UnitKind::PAPER.into_iter().enumerate() {
                    let share = if u == UnitKind::StDru {
                        if st_dru_fails && i == 0 {
                            0.2
                        } else {
                            1.0
                        }
                    } else if others_fail && (j == i || (i == 3 && j == 4)) {
                        0.2
                    } else {
                        0.9
                    };
                    let score = floor + share * (best - floor);
                    let cell = (0..PAPER_SEEDS)
                        .map(|s| Arc::new(shaped_run(s, e, score, &|_| score, &|_| 0.05)))
                        .collect();
                    ev.cells.insert((e.entry().name.into(), u.name().into()), cell);
                }
            }
            ev
        };
        let holds = |ev: &Evidence| rules::later_finding(ev).unwrap().iter().all(|p| p.holds);
        assert!(holds(&picture(false, true)));
        assert!(!holds(&picture(true, true)));
        assert!(!holds(&picture(false, false)));
        let j = &judge_with(&picture(false, true), RESAMPLES, 1)[8];
        assert_eq!(j.verdict, Verdict::Holds, "{}", j.verdict_text());
    }

    /// Only Table 4's parts are the paper's data: claims 4 and 7 rest on the
    /// figure descriptions alone and claim 8 on our units, so none has a
    /// Table 4 verdict; claims 2 and 5 keep their score parts only.
    #[test]
    fn the_papers_table_4_alone_leaves_out_the_figure_descriptions() {
        use super::super::Source;
        let j = judge_with(&paper_evidence(PAPER_SEEDS), RESAMPLES, 1);
        let by_id = |id: &str| j.iter().find(|x| x.id == id).unwrap();
        for id in ["4", "7", "8"] {
            assert!(by_id(id).table4.is_none(), "claim {id}");
        }
        for id in ["1", "2", "3", "5", "6"] {
            assert!(by_id(id).table4.is_some(), "claim {id}");
        }
        let sources = |id: &str| by_id(id).parts.iter().map(|p| p.source).collect::<Vec<_>>();
        assert_eq!(sources("2"), [Source::Figure, Source::Table4, Source::Figure]);
        assert_eq!(sources("5"), [Source::Table4, Source::Table4, Source::Figure]);
        assert!(sources("8").iter().all(|&s| s == Source::Units));
        // Claim 2's Table 4 part ("at the end STE alone >= 4.9") holds on the
        // paper's numbers by itself; the claim's share there can only be at
        // least the whole claim's.
        let two = by_id("2");
        assert!(two.table4.unwrap().share >= two.share);
        // A Table 4 verdict is decided on fewer parts, so it holds wherever
        // the whole claim does.
        for x in &j {
            if let (Verdict::Holds, Some(t)) = (x.verdict, x.table4) {
                assert_eq!(t.verdict, Verdict::Holds, "claim {}", x.id);
            }
        }
    }

    /// The pooled reading spreads a seed's score by std / sqrt(k), k the
    /// final-10% evaluation points: 100 on the Complex Matrix (1,000 points
    /// at every 100 of 100k), so the seeds' sample sd is a tenth of the
    /// paper's; the means stay the paper's.
    #[test]
    fn the_pooled_reading_narrows_the_seeds_by_the_final_tenths_points() {
        let e = Experiment::ComplexMatrix;
        assert_eq!(final_tenth_points(e), 100);
        let (mean, sd) = e.paper_cell(UnitKind::Dru).unwrap();
        for (reading, want) in [(SdReading::Seeds, sd), (SdReading::Pooled, sd / 10.0)] {
            let ev = paper_evidence_read(PAPER_SEEDS, reading);
            let scores: Vec<f64> = ev.seeds(e, UnitKind::Dru).iter().map(|r| r.score).collect();
            let m = scores.iter().sum::<f64>() / scores.len() as f64;
            let v = scores.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (scores.len() - 1) as f64;
            assert!((m - mean).abs() < 1e-9, "{reading:?}: mean {m}");
            assert!(
                (v.sqrt() - want).abs() < 1e-9,
                "{reading:?}: sd {} want {want}",
                v.sqrt()
            );
        }
        // Narrower seeds make a claim that holds on the point estimate more
        // sure: no Table 4 share falls.
        let seeds = judge_with(&paper_evidence_read(PAPER_SEEDS, SdReading::Seeds), RESAMPLES, 1);
        let pooled = judge_with(&paper_evidence_read(PAPER_SEEDS, SdReading::Pooled), RESAMPLES, 1);
        for (a, b) in seeds.iter().zip(&pooled).take(8) {
            if let (Some(a4), Some(b4)) = (a.table4, b.table4) {
                assert!(b4.share >= a4.share, "claim {}: {} -> {}", a.id, a4.share, b4.share);
            }
        }
    }

    #[test]
    fn spaced_values_have_unit_sample_sd() {
        let z = spaced(5);
        let m = z.iter().sum::<f64>() / 5.0;
        let v = z.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 4.0;
        assert!(m.abs() < 1e-12 && (v - 1.0).abs() < 1e-12);
        // A random listener ends far below the no-comm plateau's -33.7.
        let r = random_speaker_listener_return(50, 3);
        assert!(r < -40.0, "{r}");
    }
}
