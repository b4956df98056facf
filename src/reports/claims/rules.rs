//! The rules: one function per claim, each a list of parts, each part a test
//! of one clause of the paper's sentence.
//!
//! The thresholds, and why (written from the paper's words, its Table 4 and
//! its figure descriptions; the first rules before our numbers were seen,
//! their rewrite on the controls with our 5-seed results known: claims 2, 4,
//! 5, 6, 7 and the 2023 finding, old and new thresholds in CHANGELOG.md, and
//! where one of our numbers showed a part to be uninformative it is named
//! below):
//!
//! - **"near the maximum"** lies between what the paper calls near and what it
//!   does not: on the Simple Matrix (claim 1) 2.85 (95% of 3), between its GS
//!   2.685 and its lowest other unit 2.906; on the Complex Matrix (claim 2)
//!   4.9 (98% of 5), between its STE 4.972 and its best other unit 4.764
//!   (Fig. 7: the others "reach a reward of 4.6").
//! - **Orderings** ("GS lowest", "ST-DRU above DRU", "STE worst", "GS and
//!   DRU the best two"): a gap of at least 2% of the span from the no-comm
//!   baseline to the best return ([`ORDER_MARGIN`]: 0.03 on the Simple
//!   Matrix, 0.05 on the Complex Matrix, about 0.4 on the speaker-listener).
//!   Added with our numbers known, on a control: with each of the paper's
//!   units given its own 4 of the no-comm baseline's 20 seeds, a strict
//!   "above" held for ST-GS over GS (+0.038, 1.5% of the span) on seed noise
//!   alone; the paper's smallest gap that it orders is claim 3's ST-DRU over
//!   DRU, +0.072 (2.9%).
//! - **"after about 5k" / "until about 15k"**: within a factor of two, 2.5k to
//!   10k and 7.5k to 30k. A noisy unit "stays near 2.5 until" it *departs*:
//!   the first evaluation at which its mean curve exceeds 3.0 (2.5 plus a fifth
//!   of the way to 5). Staying near 2.5 alone is what a sender that never
//!   learns does, so the part asks for the departure, in that window.
//! - **Amplitude** (claim 4, Fig. 8: STE "rises slowly ... to around 0.4", DRU
//!   and GS "reach around 1.8", ST-DRU and ST-GS "around 2.1"): per seed, the
//!   peak of the EWMA amplitude and its rise (the peak over the value at the
//!   first evaluation where it is above zero); the median over seeds, because a few seeds run away
//!   (STE's mean of 212.7 against a median of 1.3 in one table). Each unit's
//!   part needs the rise to be at least 2 (its curve rises, as every curve of
//!   Fig. 8 does; a sender that is never trained is flat) and the peak in its
//!   window: STE below 0.5; DRU and GS within 0.4 of 1.8; ST-DRU and ST-GS
//!   above 2.0 and within 0.4 of 2.1 (at most 2.5).
//! - **"all pass a first plateau near -40"** (claim 5, Fig. 9): the plateau
//!   every unit reaches after 1k iterations is where the listener goes without
//!   a message; in ours that level is the no-communication baseline's. We read
//!   "all pass it" as every unit ending above the no-comm baseline's score (a
//!   reinterpretation: the part tests the end, not the curve's passage; a
//!   fixed -40 is met by the baseline itself, -33.7 at 5 seeds).
//! - **"STE fails (about 5 of 10)"** (claim 6): STE's median seed scores below
//!   7.5 (midway between the no-comm 5 and the maximum 10, so nearer the
//!   level without messages than the maximum: "fails"; the paper's "about 5"
//!   is its number, not the test; the median because STE's seeds split
//!   between failing and learning) *and* at least 2.5 (half that span) below
//!   every other unit: failing where the others do not. "About 9.9" is at
//!   least 9.8.
//! - **Protocols** (claim 7, Fig. 11), after the channel, read by a majority
//!   decoder (each received message read as the input that sends it most): DRU
//!   and ST-DRU misread 0% on every seed; GS and ST-GS under 1% on every seed;
//!   STE "sends the same message for both inputs": one message carries at least
//!   90% of both inputs' copies on more than half of its seeds, while each other
//!   unit's sender does so on at most half of its seeds (a sender that is never
//!   trained sends one message for both inputs too).
//! - **Responses** (claim 8, Figs. 2-5): one part per unit, training and
//!   evaluation mode together. DRU, GS in training: soft outputs, the +-0.1
//!   histograms overlap by at least 80% and the +-2 ones by less; ST-DRU,
//!   ST-GS in training: binary with P(1 | x = 2) within 0.05 of Phi(2 / sigma)
//!   = 0.841 at sigma 2 and sigmoid(2) = 0.881; DRU, ST-DRU in evaluation:
//!   exactly H(x); GS, ST-GS in evaluation: binary samples with P(1 | x = 0.1)
//!   in [0.4, 0.6].
//! - **The 2023 finding**: a score normalised to 0 at the no-comm baseline and
//!   1 at the experiment's best return; a unit *fails* below 0.5. ST-DRU is
//!   near-best in an experiment when it does not fail there and is within 0.05
//!   of the best unit (so a table where nothing learns is not "near-best").
//! - **Orderings** ("GS is lowest", "STE is worst", "ST-DRU beats DRU") compare
//!   the means of the per-seed scores; the bootstrap share is the test's
//!   strength.

use crate::communication::units::UnitKind;
use crate::experiments::registry::Experiment;
use crate::reports::analysis::confusable_share;
use crate::reports::response::Histogram;
use ndarray::Array2;

use super::{median, Evidence, Part, Source};

/// A rule: the claim's parts on the evidence, or `None` when it cannot be judged.
pub type Rule = fn(&Evidence) -> Option<Vec<Part>>;

/// A claim: its id, experiment, words, rule text and rule.
#[derive(Debug, Clone, Copy)]
pub struct Claim {
    /// "1" to "8", or "2023".
    pub id: &'static str,
    /// The experiment it is about.
    pub experiment: Option<Experiment>,
    /// The claim.
    pub claim: &'static str,
    /// The rule, in words.
    pub rule_text: &'static str,
    /// The rule.
    pub rule: Rule,
}

/// What a claim says when its experiment has no runs of a unit it names.
pub const NOT_JUDGED: &str = "no runs of every unit it names";

/// "yes" or "no".
pub fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

fn list(scores: &[(UnitKind, f64)], digits: usize) -> String {
    scores
        .iter()
        .map(|(u, s)| format!("{} {s:.digits$}", u.label()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The first evaluation point whose value reaches `level`.
fn first_reaching(curve: &[(usize, f64)], level: f64) -> Option<usize> {
    curve.iter().find(|p| p.1 >= level).map(|p| p.0)
}

/// The first evaluation point whose value exceeds `level`.
fn first_above(curve: &[(usize, f64)], level: f64) -> Option<usize> {
    curve.iter().find(|p| p.1 > level).map(|p| p.0)
}

fn k(it: Option<usize>) -> String {
    it.map_or("never".into(), |i| format!("{:.1}k", i as f64 / 1000.0))
}

/// An ordering of two units holds only when the gap is at least this share
/// of the span from the no-comm baseline to the experiment's best return.
pub const ORDER_MARGIN: f64 = 0.02;

/// The experiment's ordering margin: [`ORDER_MARGIN`] of the span from the
/// evidence's no-comm score to the best return (`None` without no-comm runs).
fn margin(ev: &Evidence, e: Experiment) -> Option<f64> {
    Some(ORDER_MARGIN * (e.entry().best_return - ev.score(e, UnitKind::NoComm)?))
}

/// `u`'s score is at least `m` below every other listed unit's.
fn lowest(scores: &[(UnitKind, f64)], u: UnitKind, m: f64) -> bool {
    let Some(&(_, s)) = scores.iter().find(|x| x.0 == u) else {
        return false;
    };
    scores.iter().filter(|x| x.0 != u).all(|x| s <= x.1 - m)
}

fn get(scores: &[(UnitKind, f64)], u: UnitKind) -> f64 {
    scores.iter().find(|x| x.0 == u).map_or(f64::NAN, |x| x.1)
}

const PAPER: [UnitKind; 5] = UnitKind::PAPER;
const NOISY: [UnitKind; 4] = [UnitKind::Dru, UnitKind::Gs, UnitKind::StDru, UnitKind::StGs];

/// Claim 1: Simple Matrix.
pub fn claim1(ev: &Evidence) -> Option<Vec<Part>> {
    let s = ev.scores(Experiment::SimpleMatrix, &PAPER)?;
    let m = margin(ev, Experiment::SimpleMatrix)?;
    let near = s.iter().filter(|(u, _)| *u != UnitKind::Gs).all(|(_, v)| *v >= 2.85);
    let gs_lowest = lowest(&s, UnitKind::Gs, m);
    Some(vec![
        Part::new(
            "every unit but GS >= 2.85",
            near,
            format!("{}; all but GS >= 2.85: {}", list(&s, 3), yes(near)),
        ),
        Part::new(
            "GS lowest",
            gs_lowest,
            format!("GS lowest by at least {m:.3}: {}", yes(gs_lowest)),
        ),
    ])
}

/// Claim 2: Complex Matrix, the timing and the end.
pub fn claim2(ev: &Evidence) -> Option<Vec<Part>> {
    let e = Experiment::ComplexMatrix;
    let s = ev.scores(e, &PAPER)?;
    // The windows in iterations, scaled when the runs were cut short (the
    // budget heatmaps: the paper's iteration as another amount of work).
    let scale = ev.time_scale.unwrap_or(1.0);
    let window = |lo: f64, hi: f64| move |i: usize| (lo * scale..=hi * scale).contains(&(i as f64));
    let ste_at = first_reaching(&ev.mean_curve(e, UnitKind::Ste), 4.9);
    let early = ste_at.is_some_and(window(2_500.0, 10_000.0));
    let only = get(&s, UnitKind::Ste) >= 4.9 && s.iter().filter(|x| x.0 != UnitKind::Ste).all(|x| x.1 < 4.9);
    let mut late = true;
    let mut departures = Vec::new();
    for u in NOISY {
        let at = first_above(&ev.mean_curve(e, u), 3.0);
        late &= at.is_some_and(window(7_500.0, 30_000.0));
        departures.push(format!("{} {}", u.label(), k(at)));
    }
    Some(vec![
        Part::new(
            "STE's mean first >= 4.9 at 2.5k-10k",
            early,
            format!("STE's mean first at 4.9: {} ({})", k(ste_at), yes(early)),
        )
        .reading(Source::Figure),
        Part::new(
            "at the end STE alone >= 4.9",
            only,
            format!("final {}: STE alone >= 4.9: {}", list(&s, 3), yes(only)),
        ),
        Part::new(
            "each noisy unit's mean leaves 2.5 (first > 3.0) at 7.5k-30k",
            late,
            format!(
                "noisy units' mean first above 3.0: {} ({})",
                departures.join(", "),
                yes(late)
            ),
        )
        .reading(Source::Figure),
    ])
}

/// Claim 3: the straight-through units beat their plain units.
pub fn claim3(ev: &Evidence) -> Option<Vec<Part>> {
    let s = ev.scores(Experiment::ComplexMatrix, &PAPER)?;
    let m = margin(ev, Experiment::ComplexMatrix)?;
    let mut parts = Vec::new();
    for (st, plain, what) in [
        (UnitKind::StDru, UnitKind::Dru, "ST-DRU above DRU"),
        (UnitKind::StGs, UnitKind::Gs, "ST-GS above GS"),
    ] {
        let (a, b) = (get(&s, st), get(&s, plain));
        parts.push(Part::new(
            what,
            a >= b + m,
            format!(
                "{} {a:.4} vs {} {b:.4} ({:+.4}, want >= {m:.3})",
                st.label(),
                plain.label(),
                a - b
            ),
        ));
    }
    Some(parts)
}

/// A unit, its part's clause, its peak's window and the window in words.
type AmplitudeCheck = (UnitKind, &'static str, fn(f64) -> bool, &'static str);

/// Claim 4: the communication amplitude, per seed, medians over seeds.
pub fn claim4(ev: &Evidence) -> Option<Vec<Part>> {
    let e = Experiment::ComplexMatrix;
    ev.scores(e, &PAPER)?;
    let checks: [AmplitudeCheck; 5] = [
        (UnitKind::Ste, "STE rises, peak < 0.5", |p| p < 0.5, "< 0.5"),
        (
            UnitKind::Dru,
            "DRU rises, peak 1.4-2.2",
            |p| (p - 1.8).abs() <= 0.4,
            "1.4-2.2",
        ),
        (
            UnitKind::Gs,
            "GS rises, peak 1.4-2.2",
            |p| (p - 1.8).abs() <= 0.4,
            "1.4-2.2",
        ),
        (
            UnitKind::StDru,
            "ST-DRU rises, peak 2.0-2.5",
            |p| p > 2.0 && p <= 2.5,
            "2.0-2.5",
        ),
        (
            UnitKind::StGs,
            "ST-GS rises, peak 2.0-2.5",
            |p| p > 2.0 && p <= 2.5,
            "2.0-2.5",
        ),
    ];
    Some(
        checks
            .iter()
            .map(|&(u, what, window, want)| {
                let seeds = ev.seeds(e, u);
                let peak = median(&seeds.iter().map(|r| r.amplitude_peak()).collect::<Vec<_>>());
                let rise = median(&seeds.iter().map(|r| r.amplitude_rise()).collect::<Vec<_>>());
                let ok = rise >= 2.0 && window(peak);
                Part::new(
                    what,
                    ok,
                    format!(
                        "{} median peak {peak:.2} (want {want}), rise x{rise:.1} (want >= 2): {}",
                        u.label(),
                        yes(ok)
                    ),
                )
                .reading(Source::Figure)
            })
            .collect(),
    )
}

/// Claim 5: the speaker-listener ordering and the plateau.
pub fn claim5(ev: &Evidence) -> Option<Vec<Part>> {
    let e = Experiment::SpeakerListener;
    let mut s = ev.scores(e, &PAPER)?;
    let floor = ev.score(e, UnitKind::NoComm)?;
    let m = margin(ev, e)?;
    s.sort_by(|a, b| b.1.total_cmp(&a.1));
    let worst = lowest(&s, UnitKind::Ste, m);
    let others = [UnitKind::Ste, UnitKind::StDru, UnitKind::StGs];
    let best = [UnitKind::Gs, UnitKind::Dru]
        .iter()
        .all(|&b| others.iter().all(|&o| get(&s, b) >= get(&s, o) + m));
    let above = s.iter().all(|x| x.1 > floor);
    Some(vec![
        Part::new(
            "STE worst",
            worst,
            format!(
                "best to worst: {}; STE worst by at least {m:.2}: {}",
                list(&s, 1),
                yes(worst)
            ),
        ),
        Part::new(
            "GS and DRU the best two",
            best,
            format!("GS and DRU the best two by at least {m:.2}: {}", yes(best)),
        ),
        Part::new(
            "every unit above the no-comm plateau",
            above,
            format!("no-comm {floor:.1}; every unit above it: {}", yes(above)),
        )
        .reading(Source::Figure),
    ])
}

/// Claim 6: error correction, STE fails and the others do not.
pub fn claim6(ev: &Evidence) -> Option<Vec<Part>> {
    let e = Experiment::ErrorCorrection;
    let s = ev.scores(e, &PAPER)?;
    let ste = ev.median_score(e, UnitKind::Ste)?;
    let best_other = s
        .iter()
        .filter(|x| x.0 != UnitKind::Ste)
        .map(|x| x.1)
        .fold(f64::INFINITY, f64::min);
    let fails = ste < 7.5 && ste <= best_other - 2.5;
    let others = s.iter().filter(|x| x.0 != UnitKind::Ste).all(|x| x.1 >= 9.8);
    Some(vec![
        Part::new(
            "STE's median < 7.5 and 2.5 below every other unit",
            fails,
            format!(
                "{}; STE's median {ste:.3}, the lowest other {best_other:.3}: STE fails where the others do not: {}",
                list(&s, 3),
                yes(fails)
            ),
        ),
        Part::new(
            "the other four >= 9.8",
            others,
            format!("the others >= 9.8: {}", yes(others)),
        ),
    ])
}

/// The largest share of both inputs' copies that one message carries.
pub fn same_message_share(m: &Array2<u64>) -> f64 {
    let rows: Vec<u64> = m.rows().into_iter().map(|r| r.sum()).collect();
    (0..m.ncols())
        .map(|c| {
            (0..m.nrows())
                .map(|r| m[[r, c]] as f64 / rows[r].max(1) as f64)
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

/// Claim 7: the error-correction protocols, per seed.
pub fn claim7(ev: &Evidence) -> Option<Vec<Part>> {
    let e = Experiment::ErrorCorrection;
    // A protocol with no counts (none recorded) is NaN, which fails every part.
    let per_seed = |u: UnitKind, f: fn(&Array2<u64>) -> f64, sent: bool| -> Option<Vec<f64>> {
        let seeds = ev.seeds(e, u);
        if seeds.is_empty() {
            return None;
        }
        seeds
            .iter()
            .map(|r| {
                if sent { r.sent.as_ref() } else { r.received.as_ref() }
                    .map(|m| if m.sum() == 0 { f64::NAN } else { f(m) })
            })
            .collect()
    };
    let pct = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{:.2}%", 100.0 * x))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut parts = Vec::new();
    for (u, what) in [
        (UnitKind::Dru, "DRU misreads 0%"),
        (UnitKind::StDru, "ST-DRU misreads 0%"),
    ] {
        let v = per_seed(u, confusable_share, false)?;
        parts.push(
            Part::new(
                what,
                v.iter().all(|&x| x == 0.0),
                format!("{} misread {}", u.label(), pct(&v)),
            )
            .reading(Source::Figure),
        );
    }
    let collapsed = |v: &[f64]| v.iter().filter(|&&x| x >= 0.9).count() as f64 / v.len().max(1) as f64;
    let ste = per_seed(UnitKind::Ste, same_message_share, true)?;
    let mut others_collapse = Vec::new();
    for u in NOISY {
        others_collapse.push((u, collapsed(&per_seed(u, same_message_share, true)?)));
    }
    let ste_same = collapsed(&ste) > 0.5 && others_collapse.iter().all(|x| x.1 <= 0.5);
    parts.push(
        Part::new(
            "STE one message for both inputs on most seeds, the others not",
            ste_same,
            format!(
                "STE share of both inputs on one message {} (seeds >= 90%: {:.0}%; the others' seeds: {})",
                pct(&ste),
                100.0 * collapsed(&ste),
                others_collapse
                    .iter()
                    .map(|(u, c)| format!("{} {:.0}%", u.label(), 100.0 * c))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )
        .reading(Source::Figure),
    );
    for (u, what) in [
        (UnitKind::Gs, "GS misreads < 1%"),
        (UnitKind::StGs, "ST-GS misreads < 1%"),
    ] {
        let v = per_seed(u, confusable_share, false)?;
        parts.push(
            Part::new(
                what,
                v.iter().all(|&x| x < 0.01),
                format!("{} misread {}", u.label(), pct(&v)),
            )
            .reading(Source::Figure),
        );
    }
    Some(parts)
}

/// A unit's response histogram in `mode` at input `x`, if drawn.
fn response<'a>(ev: &'a Evidence, u: UnitKind, mode: &str, x: f32) -> Option<&'a Histogram> {
    ev.responses
        .iter()
        .find(|r| r.0 == u)
        .and_then(|r| r.1.iter().find(|h| h.mode == mode && h.x == x))
}

/// The share of a histogram's draws in its top bin (a message bit of 1).
fn ones(h: &Histogram) -> f64 {
    h.fractions[h.fractions.len() - 1]
}

/// Whether every draw fell in the end bins (the unit sent 0 or 1, nothing between).
fn binary(h: &Histogram) -> bool {
    h.fractions[1..h.fractions.len() - 1].iter().all(|&f| f == 0.0)
}

/// The share two histograms have in common.
fn overlap(a: &Histogram, b: &Histogram) -> f64 {
    a.fractions.iter().zip(&b.fractions).map(|(x, y)| x.min(*y)).sum()
}

/// A unit in evaluation mode, as the figures describe it: the DRU units
/// evaluate H(x) exactly; the Gumbel units draw a binary sample, P(1) near
/// one half at x = 0.1. Whether it does, and the numbers.
fn evaluation(ev: &Evidence, u: UnitKind) -> Option<(bool, String)> {
    if matches!(u, UnitKind::Dru | UnitKind::StDru) {
        let mut e = true;
        for (x, o) in [(0.1f32, 1.0), (-0.1, 0.0), (2.0, 1.0), (-2.0, 0.0)] {
            let h = response(ev, u, "eval", x)?;
            e &= binary(h) && ones(h) == o;
        }
        Some((e, format!("eval = H(x): {}", yes(e))))
    } else {
        let h = response(ev, u, "eval", 0.1)?;
        let e = binary(h) && (0.4..=0.6).contains(&ones(h));
        Some((e, format!("eval samples: P(1 | x = 0.1) = {:.3}", ones(h))))
    }
}

/// Claim 8: the response histograms.
pub fn claim8(ev: &Evidence) -> Option<Vec<Part>> {
    let mut parts = Vec::new();
    for (u, what) in [
        (UnitKind::Dru, "DRU soft in training, H(x) in evaluation"),
        (UnitKind::Gs, "GS soft in training, samples in evaluation"),
    ] {
        let (p, n) = (response(ev, u, "train", 0.1)?, response(ev, u, "train", -0.1)?);
        let (p2, n2) = (response(ev, u, "train", 2.0)?, response(ev, u, "train", -2.0)?);
        let (o1, o2) = (overlap(p, n), overlap(p2, n2));
        let soft = !binary(p) && o1 >= 0.8 && o2 < o1;
        let (e, eval_text) = evaluation(ev, u)?;
        parts.push(
            Part::new(
                what,
                soft && e,
                format!(
                    "{} train: {}, +-0.1 overlap {:.0}%, +-2 overlap {:.0}%; {eval_text}",
                    u.label(),
                    if binary(p) { "binary" } else { "soft" },
                    100.0 * o1,
                    100.0 * o2
                ),
            )
            .reading(Source::Units),
        );
    }
    for (u, want, what) in [
        (
            UnitKind::StDru,
            0.841,
            "ST-DRU binary in training (Phi(1)), H(x) in evaluation",
        ),
        (
            UnitKind::StGs,
            0.881,
            "ST-GS binary in training (sigmoid(2)), samples in evaluation",
        ),
    ] {
        let p2 = response(ev, u, "train", 2.0)?;
        let train = binary(p2) && (ones(p2) - want).abs() < 0.05;
        let (e, eval_text) = evaluation(ev, u)?;
        parts.push(
            Part::new(
                what,
                train && e,
                format!(
                    "{} train: {}, P(1 | x = 2) = {:.3} (want {want} +- 0.05); {eval_text}",
                    u.label(),
                    if binary(p2) { "binary" } else { "soft" },
                    ones(p2)
                ),
            )
            .reading(Source::Units),
        );
    }
    Some(parts)
}

/// The normalised score of a cell: 0 at the no-comm baseline, 1 at the best return.
fn normalised(ev: &Evidence, e: Experiment, u: UnitKind) -> Option<f64> {
    let floor = ev.score(e, UnitKind::NoComm)?;
    let best = e.entry().best_return;
    Some((ev.score(e, u)? - floor) / (best - floor))
}

/// The 2023 finding: ST-DRU best or near-best everywhere, the only unit that never fails.
pub fn later_finding(ev: &Evidence) -> Option<Vec<Part>> {
    let mut near_best = true;
    let mut text = Vec::new();
    let mut failed: Vec<UnitKind> = Vec::new();
    for e in Experiment::PAPER {
        let norm = PAPER
            .iter()
            .map(|&u| normalised(ev, e, u).map(|s| (u, s)))
            .collect::<Option<Vec<_>>>()?;
        let best = norm.iter().map(|x| x.1).fold(f64::NEG_INFINITY, f64::max);
        let st = get(&norm, UnitKind::StDru);
        near_best &= st >= 0.5 && st >= best - 0.05;
        for &(u, s) in &norm {
            if s < 0.5 && !failed.contains(&u) {
                failed.push(u);
            }
        }
        text.push(format!("{}: ST-DRU {st:.2} vs best {best:.2}", e.entry().name));
    }
    let alone = !failed.contains(&UnitKind::StDru) && failed.len() == PAPER.len() - 1;
    let names: Vec<&str> = failed.iter().map(|u| u.label()).collect();
    Some(vec![
        Part::new(
            "ST-DRU >= 0.5 and within 0.05 of the best everywhere",
            near_best,
            format!(
                "normalised (0 = no-comm, 1 = best return): {}; near-best everywhere: {}",
                text.join(", "),
                yes(near_best)
            ),
        ),
        Part::new(
            "ST-DRU the only unit never below 0.5",
            alone,
            format!(
                "units below 0.5 somewhere: {}; ST-DRU the only one that never fails: {}",
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                },
                yes(alone)
            ),
        ),
    ])
}

/// The claims judged on the units alone, not on training runs (claim 8: the
/// response histograms of the units' own draws), so every setting's column
/// has the same verdict: the map counts them apart.
pub const UNITS_ALONE: &[&str] = &["8"];

/// The authors' later finding (Vanneste et al. 2023): judged beside the
/// paper's eight claims and reported with them, never counted among them.
pub const LATER: &str = "2023";

/// Whether claim `id` is one of the paper's claims judged on training runs
/// (not the units alone, not the later finding): the ones the map counts.
pub fn counted(id: &str) -> bool {
    !UNITS_ALONE.contains(&id) && id != LATER
}

/// The claims, in order.
pub const CLAIMS: [Claim; 9] = [
    Claim {
        id: "1",
        experiment: Some(Experiment::SimpleMatrix),
        claim: "Simple Matrix: every unit but GS ends near the maximum 3; GS is lowest",
        rule_text: "every unit but GS >= 2.85; GS's score below every other unit's by at least 2% of the span from no-comm to the best return",
        rule: claim1,
    },
    Claim {
        id: "2",
        experiment: Some(Experiment::ComplexMatrix),
        claim: "Complex Matrix: STE is the only unit near the maximum 5, after about 5k iterations; the noisy units stay near 2.5 until about 15k",
        rule_text: "STE's mean curve first reaches 4.9 at 2.5k-10k; at the end STE >= 4.9 and every other unit below; each noisy unit's mean curve first exceeds 3.0 at 7.5k-30k",
        rule: claim2,
    },
    Claim {
        id: "3",
        experiment: Some(Experiment::ComplexMatrix),
        claim: "Complex Matrix: ST-DRU beats DRU and ST-GS beats GS",
        rule_text: "each straight-through unit's score above its plain unit's by at least 2% of the span from no-comm to the best return (0.05)",
        rule: claim3,
    },
    Claim {
        id: "4",
        experiment: Some(Experiment::ComplexMatrix),
        claim: "Communication amplitude (Complex Matrix): STE stays below 0.5; DRU and GS approach 1.8; ST-DRU and ST-GS exceed 2.0",
        rule_text: "per seed the EWMA amplitude's peak and rise (peak / first value above zero), medians over seeds: every unit rises x2 or more; peak STE < 0.5, DRU and GS 1.4-2.2, ST-DRU and ST-GS 2.0-2.5 (one part per unit)",
        rule: claim4,
    },
    Claim {
        id: "5",
        experiment: Some(Experiment::SpeakerListener),
        claim: "Speaker Listener: STE is worst; GS and DRU are best; all pass a first plateau near -40",
        rule_text: "STE's score the lowest and GS's and DRU's above the other three, each by at least 2% of the span from no-comm to the best return; every unit above the no-comm baseline (the plateau)",
        rule: claim5,
    },
    Claim {
        id: "6",
        experiment: Some(Experiment::ErrorCorrection),
        claim: "Error correction: STE fails (about 5 of 10); the other four reach about 9.9",
        rule_text: "STE's median seed below 7.5 and 2.5 below every other unit; the others >= 9.8",
        rule: claim6,
    },
    Claim {
        id: "7",
        experiment: Some(Experiment::ErrorCorrection),
        claim: "Error correction protocols (Fig. 11): DRU and ST-DRU map each input to messages that never overlap after a bit flip; STE sends the same message for both inputs; GS and ST-GS overlap in under 1% of cases",
        rule_text: "final protocols, read after the channel by a majority decoder: DRU, ST-DRU misread 0% on every seed; STE's sender (as sent) puts >= 90% of both inputs on one message on most seeds and each other unit on at most half; GS, ST-GS misread < 1% on every seed",
        rule: claim7,
    },
    Claim {
        id: "8",
        experiment: None,
        claim: "Response histograms (Figs. 2-5, 10k draws at x = +-0.1 and +-2.0, train and eval mode) look as the figure descriptions say",
        rule_text: "per unit, both modes: DRU, GS soft in training (+-0.1 overlap >= 80%, +-2 less); ST-DRU, ST-GS binary with P(1 | x = 2) within 0.05 of 0.841 / 0.881; DRU, ST-DRU exactly H(x) in evaluation; GS, ST-GS binary samples, P(1 | x = 0.1) in [0.4, 0.6]",
        rule: claim8,
    },
    Claim {
        id: "2023",
        experiment: None,
        claim: "Vanneste et al. 2023 (arXiv 2308.04938): ST-DRU is best or near-best in every experiment and the only unit that never fails",
        rule_text: "normalised score (0 = no-comm, 1 = the best return), a unit fails below 0.5: ST-DRU >= 0.5 and within 0.05 of the best unit in every experiment; ST-DRU never fails and every other unit fails somewhere",
        rule: later_finding,
    },
];
