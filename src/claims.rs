//! The paper's eight claims (spec `experiments.md`, "claims") and the authors'
//! later finding, each judged by code from the result tables.
//!
//! Every claim has a rule, written here (and in the README) from the paper's
//! own words before any number was looked at, with thresholds read off those
//! words: "near the maximum" is within 5% of it; "about 9.9" is at least 9.8;
//! a unit "fails" below the midpoint between the no-communication level and
//! the maximum (7.5 of 10 in error correction); "near 2.5 until about 15k" is a
//! mean over seeds below 3.75 (the midpoint of 2.5 and 5) until 7.5k
//! iterations (half of 15k); "after about 5k" is within a factor of two (2.5k
//! to 10k); "approach 1.8" is within 0.4 of it. A claim made of several parts
//! **holds** when every part holds, holds **partly** when some do, and **does
//! not hold** when none does; a claim whose experiment has no runs is **not
//! judged**. Every verdict comes with the numbers it was decided on.
//!
//! All numbers are of the final 10% of training (Table 4's statistic: the
//! mean over seeds of the per-seed means) unless a rule says otherwise; curves
//! are means over seeds at each evaluation point.

use std::collections::BTreeMap;
use std::path::PathBuf;

use ndarray::Array2;
use polars::prelude::*;

use crate::analysis::{confusable_share, table4_rows, Curves, Table4Row};
use crate::discretize::{UnitKind, UnitParams};
use crate::error::{DiscoError, Result};
use crate::registry::Experiment;
use crate::response::{histograms, Histogram};
use crate::results::{count_matrix, RunRecord};
use crate::tables::{read_runs, run_tables};

/// A claim's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Every part holds.
    Holds,
    /// Some parts hold.
    Partly,
    /// No part holds.
    DoesNotHold,
    /// The experiment has no runs.
    NotJudged,
}

impl Verdict {
    /// From the parts that hold, of all parts.
    fn of(parts: &[bool]) -> Self {
        match parts.iter().filter(|&&p| p).count() {
            0 => Verdict::DoesNotHold,
            n if n == parts.len() => Verdict::Holds,
            _ => Verdict::Partly,
        }
    }

    /// As the tables print it.
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Partly => "partly",
            Verdict::DoesNotHold => "does not hold",
            Verdict::NotJudged => "not judged",
        }
    }
}

/// One claim, its rule, verdict and numbers.
#[derive(Debug, Clone)]
pub struct Judgement {
    /// "1" to "8", or "2023" for the later finding.
    pub id: &'static str,
    /// The experiment it is about (`None`: several).
    pub experiment: Option<Experiment>,
    /// The claim, in the spec's words.
    pub claim: &'static str,
    /// The rule that decides it.
    pub rule: &'static str,
    /// The verdict.
    pub verdict: Verdict,
    /// The numbers behind it.
    pub numbers: String,
}

/// What the claims are judged on: Table 4's rows, every experiment's curves,
/// the error-correction runs' final protocols and the units' responses.
#[derive(Debug, Clone)]
pub struct Evidence {
    /// Table 4's rows of every experiment with runs.
    pub rows: Vec<Table4Row>,
    /// Per experiment name, the curves over seeds.
    pub curves: BTreeMap<String, Curves>,
    /// Per unit name, the error-correction runs' final protocols as received.
    pub ec_received: BTreeMap<String, Vec<Array2<u64>>>,
    /// Per unit name, the error-correction runs' final protocols as sent.
    pub ec_sent: BTreeMap<String, Vec<Array2<u64>>>,
    /// The response histograms of the four units the paper plots.
    pub responses: Vec<(UnitKind, Vec<Histogram>)>,
}

impl Evidence {
    /// Reads every run under the folders (`<dir>/runs/<binary>/*.{csv,json}`)
    /// and draws the response histograms (10,000 draws, `params`, seed 0).
    pub fn read(data_dirs: &[PathBuf], params: UnitParams) -> Result<Self> {
        let paths = run_tables(data_dirs)?;
        let all = read_runs(&paths)?;
        let rows = table4_rows(all.clone())?;
        let mut curves = BTreeMap::new();
        for e in Experiment::PAPER {
            let name = e.entry().name;
            let df = all.clone().lazy().filter(col("experiment").eq(lit(name))).collect()?;
            if df.height() > 0 {
                curves.insert(name.to_string(), Curves::of(&df)?);
            }
        }
        let (mut ec_sent, mut ec_received) = (BTreeMap::new(), BTreeMap::new());
        let ec_binary = Experiment::ErrorCorrection.entry().binary;
        for p in paths
            .iter()
            .filter(|p| p.parent().and_then(|d| d.file_name()) == Some(ec_binary.as_ref()))
        {
            let json = p.with_extension("json");
            let text = std::fs::read_to_string(&json).map_err(|e| DiscoError::io("read", &json, e))?;
            let rec: RunRecord = serde_json::from_str(&text).map_err(|e| DiscoError::Malformed {
                path: json.clone(),
                why: format!("not a run record: {e}"),
            })?;
            let unit = rec.key["unit"].as_str().unwrap_or_default().to_string();
            ec_sent
                .entry(unit.clone())
                .or_insert_with(Vec::new)
                .push(count_matrix(&rec.sent_codes, &json)?);
            ec_received
                .entry(unit)
                .or_insert_with(Vec::new)
                .push(count_matrix(&rec.received_codes, &json)?);
        }
        let mut responses = Vec::new();
        for u in [UnitKind::Dru, UnitKind::Gs, UnitKind::StDru, UnitKind::StGs] {
            responses.push((u, histograms(u, params, 10_000, 0)?));
        }
        Ok(Self {
            rows,
            curves,
            ec_received,
            ec_sent,
            responses,
        })
    }

    fn row(&self, e: Experiment, u: UnitKind) -> Option<&Table4Row> {
        self.rows
            .iter()
            .find(|r| r.experiment == e.entry().name && r.unit == u.name())
    }

    /// The final-10% score (mean of the per-seed scores) of a cell.
    fn score(&self, e: Experiment, u: UnitKind) -> Option<f64> {
        self.row(e, u)
            .map(|r| r.scores.iter().sum::<f64>() / r.scores.len().max(1) as f64)
    }

    /// Every paper unit's score, or `None` if one is missing.
    fn scores(&self, e: Experiment) -> Option<Vec<(UnitKind, f64)>> {
        UnitKind::PAPER
            .iter()
            .map(|&u| self.score(e, u).map(|s| (u, s)))
            .collect()
    }

    fn curve(&self, e: Experiment, u: UnitKind, column: &str) -> Vec<(usize, f64, f64)> {
        self.curves
            .get(e.entry().name)
            .map(|c| c.get(u.name(), column))
            .unwrap_or_default()
    }
}

const NOT_JUDGED: &str = "no runs of this experiment";

fn list(scores: &[(UnitKind, f64)], digits: usize) -> String {
    scores
        .iter()
        .map(|(u, s)| format!("{} {s:.digits$}", u.label()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The first evaluation point whose mean over seeds reaches `level`.
fn first_reaching(curve: &[(usize, f64, f64)], level: f64) -> Option<usize> {
    curve.iter().find(|p| p.1 >= level).map(|p| p.0)
}

fn at_or_before(curve: &[(usize, f64, f64)], iteration: usize) -> Option<f64> {
    curve.iter().filter(|p| p.0 <= iteration).map(|p| p.1).reduce(f64::max)
}

fn k(it: Option<usize>) -> String {
    it.map_or("never".into(), |i| format!("{:.1}k", i as f64 / 1000.0))
}

fn claim1(ev: &Evidence) -> (Verdict, String) {
    let e = Experiment::SimpleMatrix;
    let Some(s) = ev.scores(e) else {
        return (Verdict::NotJudged, NOT_JUDGED.into());
    };
    let near = s
        .iter()
        .filter(|(u, _)| *u != UnitKind::Gs)
        .all(|(_, v)| *v >= 0.95 * 3.0);
    let lowest = s.iter().min_by(|a, b| a.1.total_cmp(&b.1)).expect("five units").0;
    (
        Verdict::of(&[near, lowest == UnitKind::Gs]),
        format!(
            "{}; all but GS >= 2.85: {}; lowest: {}",
            list(&s, 3),
            yes(near),
            lowest.label()
        ),
    )
}

fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

const NOISY: [UnitKind; 4] = [UnitKind::Dru, UnitKind::Gs, UnitKind::StDru, UnitKind::StGs];

fn claim2(ev: &Evidence) -> (Verdict, String) {
    let e = Experiment::ComplexMatrix;
    let Some(s) = ev.scores(e) else {
        return (Verdict::NotJudged, NOT_JUDGED.into());
    };
    let ste_at = first_reaching(&ev.curve(e, UnitKind::Ste, "eval_return"), 0.95 * 5.0);
    let early = ste_at.is_some_and(|i| (2_500..=10_000).contains(&i));
    let mut late = true;
    let mut noisy = Vec::new();
    for u in NOISY {
        let c = ev.curve(e, u, "eval_return");
        let before = at_or_before(&c, 7_500).unwrap_or(f64::NAN);
        late &= before < 3.75;
        noisy.push(format!(
            "{} {before:.2} (3.75 at {})",
            u.label(),
            k(first_reaching(&c, 3.75))
        ));
    }
    let ste_final = s.iter().find(|x| x.0 == UnitKind::Ste).expect("STE").1;
    let only = ste_final >= 4.75 && s.iter().filter(|x| x.0 != UnitKind::Ste).all(|x| x.1 < 4.75);
    (
        Verdict::of(&[early, late, only]),
        format!(
            "STE first at 4.75: {} ({}); best mean up to 7.5k of the noisy units: {} ({}); final {}: STE alone >= 4.75: {}",
            k(ste_at),
            yes(early),
            noisy.join(", "),
            yes(late),
            list(&s, 3),
            yes(only)
        ),
    )
}

fn claim3(ev: &Evidence) -> (Verdict, String) {
    let e = Experiment::ComplexMatrix;
    if ev.scores(e).is_none() {
        return (Verdict::NotJudged, NOT_JUDGED.into());
    }
    let mut parts = Vec::new();
    let mut text = Vec::new();
    for (st, plain) in [(UnitKind::StDru, UnitKind::Dru), (UnitKind::StGs, UnitKind::Gs)] {
        let (a, b) = (ev.row(e, st).expect("scored"), ev.row(e, plain).expect("scored"));
        let (sa, sb) = (ev.score(e, st).expect("scored"), ev.score(e, plain).expect("scored"));
        // "Beats": a higher score, with 95% bootstrap intervals that do not overlap.
        let clearly = a.ci.0 > b.ci.1;
        parts.push(clearly);
        text.push(format!(
            "{} {sa:.3} [{:.3}, {:.3}] vs {} {sb:.3} [{:.3}, {:.3}]: {}",
            st.label(),
            a.ci.0,
            a.ci.1,
            plain.label(),
            b.ci.0,
            b.ci.1,
            if clearly {
                "beats"
            } else if sa > sb {
                "higher, intervals overlap"
            } else {
                "does not beat"
            }
        ));
    }
    (Verdict::of(&parts), text.join("; "))
}

fn claim4(ev: &Evidence) -> (Verdict, String) {
    let e = Experiment::ComplexMatrix;
    if ev.scores(e).is_none() {
        return (Verdict::NotJudged, NOT_JUDGED.into());
    }
    let amp = |u: UnitKind| ev.curve(e, u, "comm_amplitude_ewma").last().map_or(f64::NAN, |p| p.1);
    let checks = [
        (UnitKind::Ste, amp(UnitKind::Ste) < 0.5, "< 0.5"),
        (UnitKind::Dru, (amp(UnitKind::Dru) - 1.8).abs() <= 0.4, "1.4-2.2"),
        (UnitKind::Gs, (amp(UnitKind::Gs) - 1.8).abs() <= 0.4, "1.4-2.2"),
        (UnitKind::StDru, amp(UnitKind::StDru) > 2.0, "> 2.0"),
        (UnitKind::StGs, amp(UnitKind::StGs) > 2.0, "> 2.0"),
    ];
    let parts: Vec<bool> = checks.iter().map(|c| c.1).collect();
    let text = checks
        .iter()
        .map(|(u, ok, want)| format!("{} {:.2} (want {want}: {})", u.label(), amp(*u), yes(*ok)))
        .collect::<Vec<_>>()
        .join(", ");
    (Verdict::of(&parts), format!("final EWMA amplitude: {text}"))
}

fn claim5(ev: &Evidence) -> (Verdict, String) {
    let e = Experiment::SpeakerListener;
    let Some(mut s) = ev.scores(e) else {
        return (Verdict::NotJudged, NOT_JUDGED.into());
    };
    s.sort_by(|a, b| b.1.total_cmp(&a.1));
    let worst = s.last().expect("five").0 == UnitKind::Ste;
    let top: Vec<UnitKind> = s.iter().take(2).map(|x| x.0).collect();
    let best = top.contains(&UnitKind::Gs) && top.contains(&UnitKind::Dru);
    let plateau = s.iter().all(|x| x.1 > -40.0);
    (
        Verdict::of(&[worst, best, plateau]),
        format!(
            "best to worst: {}; STE worst: {}; GS and DRU the best two: {}; all above -40: {}",
            list(&s, 1),
            yes(worst),
            yes(best),
            yes(plateau)
        ),
    )
}

fn claim6(ev: &Evidence) -> (Verdict, String) {
    let e = Experiment::ErrorCorrection;
    let Some(s) = ev.scores(e) else {
        return (Verdict::NotJudged, NOT_JUDGED.into());
    };
    let ste = s.iter().find(|x| x.0 == UnitKind::Ste).expect("STE").1;
    let fails = ste < 7.5;
    let others = s.iter().filter(|x| x.0 != UnitKind::Ste).all(|x| x.1 >= 9.8);
    (
        Verdict::of(&[fails, others]),
        format!(
            "{}; STE below 7.5: {}; the others >= 9.8: {}",
            list(&s, 3),
            yes(fails),
            yes(others)
        ),
    )
}

fn claim7(ev: &Evidence) -> (Verdict, String) {
    if ev.ec_received.is_empty() {
        return (Verdict::NotJudged, NOT_JUDGED.into());
    }
    let per_seed = |u: UnitKind, f: fn(&Array2<u64>) -> f64, sent: bool| -> Vec<f64> {
        let m = if sent { &ev.ec_sent } else { &ev.ec_received };
        m.get(u.name()).map(|v| v.iter().map(f).collect()).unwrap_or_default()
    };
    let pct = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{:.2}%", 100.0 * x))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut parts = Vec::new();
    let mut text = Vec::new();
    for u in [UnitKind::Dru, UnitKind::StDru] {
        let v = per_seed(u, confusable_share, false);
        parts.push(!v.is_empty() && v.iter().all(|&x| x == 0.0));
        text.push(format!("{} misread {}", u.label(), pct(&v)));
    }
    // STE "sends the same message for both inputs": on some seed, one message
    // carries at least 90% of both inputs' sent copies.
    let same = |m: &Array2<u64>| -> f64 {
        let rows: Vec<u64> = m.rows().into_iter().map(|r| r.sum()).collect();
        (0..m.ncols())
            .map(|c| {
                (0..m.nrows())
                    .map(|r| m[[r, c]] as f64 / rows[r].max(1) as f64)
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max)
    };
    let v = per_seed(UnitKind::Ste, same, true);
    parts.push(v.iter().any(|&x| x >= 0.9));
    text.push(format!("STE share of both inputs on one message {}", pct(&v)));
    for u in [UnitKind::Gs, UnitKind::StGs] {
        let v = per_seed(u, confusable_share, false);
        parts.push(!v.is_empty() && v.iter().all(|&x| x < 0.01));
        text.push(format!("{} misread {}", u.label(), pct(&v)));
    }
    (
        Verdict::of(&parts),
        format!("per seed, after the channel: {}", text.join("; ")),
    )
}

fn claim8(ev: &Evidence) -> (Verdict, String) {
    let find = |u: UnitKind, mode: &str, x: f32| -> Option<&Histogram> {
        ev.responses
            .iter()
            .find(|r| r.0 == u)
            .and_then(|r| r.1.iter().find(|h| h.mode == mode && h.x == x))
    };
    let ones = |h: &Histogram| h.fractions[h.fractions.len() - 1];
    let binary = |h: &Histogram| h.fractions[1..h.fractions.len() - 1].iter().all(|&f| f == 0.0);
    let overlap =
        |a: &Histogram, b: &Histogram| -> f64 { a.fractions.iter().zip(&b.fractions).map(|(x, y)| x.min(*y)).sum() };
    let mut parts = Vec::new();
    let mut text = Vec::new();
    for u in [UnitKind::Dru, UnitKind::Gs] {
        let (Some(p), Some(n), Some(p2), Some(n2)) = (
            find(u, "train", 0.1),
            find(u, "train", -0.1),
            find(u, "train", 2.0),
            find(u, "train", -2.0),
        ) else {
            return (Verdict::NotJudged, "no response histograms".into());
        };
        let (o1, o2) = (overlap(p, n), overlap(p2, n2));
        parts.push(!binary(p) && o1 >= 0.8 && o2 < o1);
        text.push(format!(
            "{} train: soft, +-0.1 overlap {:.0}%, +-2 overlap {:.0}%",
            u.label(),
            100.0 * o1,
            100.0 * o2
        ));
    }
    for (u, want) in [(UnitKind::StDru, 0.841), (UnitKind::StGs, 0.881)] {
        let Some(p2) = find(u, "train", 2.0) else {
            return (Verdict::NotJudged, "no response histograms".into());
        };
        let ok = binary(p2) && (ones(p2) - want).abs() < 0.05;
        parts.push(ok);
        text.push(format!(
            "{} train: binary, P(1 | x = 2) = {:.3} (Phi(1) or sigmoid(2) = {want})",
            u.label(),
            ones(p2)
        ));
    }
    for u in [UnitKind::Dru, UnitKind::StDru] {
        let exact = [(0.1f32, 1.0), (-0.1, 0.0), (2.0, 1.0), (-2.0, 0.0)]
            .iter()
            .all(|&(x, o)| find(u, "eval", x).is_some_and(|h| binary(h) && ones(h) == o));
        parts.push(exact);
        text.push(format!("{} eval = H(x): {}", u.label(), yes(exact)));
    }
    for u in [UnitKind::Gs, UnitKind::StGs] {
        let s = find(u, "eval", 0.1).map_or(f64::NAN, ones);
        let ok = find(u, "eval", 0.1).is_some_and(binary) && (0.4..=0.6).contains(&s);
        parts.push(ok);
        text.push(format!("{} eval samples: P(1 | x = 0.1) = {s:.3}", u.label()));
    }
    (Verdict::of(&parts), text.join("; "))
}

/// The normalised score of a cell: 0 at the no-comm baseline, 1 at the best return.
fn normalised(ev: &Evidence, e: Experiment, u: UnitKind) -> Option<f64> {
    let floor = ev.score(e, UnitKind::NoComm)?;
    let best = e.entry().best_return;
    Some((ev.score(e, u)? - floor) / (best - floor))
}

fn later_finding(ev: &Evidence) -> (Verdict, String) {
    let mut near_best = true;
    let mut never_fails_alone = true;
    let mut judged = 0;
    let mut text = Vec::new();
    let mut failed_somewhere: Vec<UnitKind> = Vec::new();
    for e in Experiment::PAPER {
        let Some(norm) = UnitKind::PAPER
            .iter()
            .map(|&u| normalised(ev, e, u).map(|s| (u, s)))
            .collect::<Option<Vec<_>>>()
        else {
            continue;
        };
        judged += 1;
        let best = norm.iter().map(|x| x.1).fold(f64::NEG_INFINITY, f64::max);
        let st = norm.iter().find(|x| x.0 == UnitKind::StDru).expect("ST-DRU").1;
        near_best &= st >= best - 0.05;
        for &(u, s) in &norm {
            if s < 0.5 && !failed_somewhere.contains(&u) {
                failed_somewhere.push(u);
            }
        }
        text.push(format!("{}: ST-DRU {st:.2} vs best {best:.2}", e.entry().name));
    }
    if judged == 0 {
        return (
            Verdict::NotJudged,
            "no experiment with every unit and the no-comm baseline".into(),
        );
    }
    let st_fails = failed_somewhere.contains(&UnitKind::StDru);
    never_fails_alone &= !st_fails && failed_somewhere.len() == UnitKind::PAPER.len() - 1;
    let failed: Vec<&str> = failed_somewhere.iter().map(|u| u.label()).collect();
    (
        Verdict::of(&[near_best, never_fails_alone]),
        format!(
            "normalised scores (0 = no-comm, 1 = best return): {}; near-best (within 0.05) everywhere: {}; units that fail (below 0.5) somewhere: {}; ST-DRU the only one that never fails: {}",
            text.join(", "),
            yes(near_best),
            if failed.is_empty() { "none".to_string() } else { failed.join(", ") },
            yes(never_fails_alone)
        ),
    )
}

type Rule = fn(&Evidence) -> (Verdict, String);

/// The claims: id, experiment, the spec's words, the rule, the judge.
const CLAIMS: [(&str, Option<Experiment>, &str, &str, Rule); 9] = [
    ("1", Some(Experiment::SimpleMatrix), "Simple Matrix: every unit but GS ends near the maximum 3; GS is lowest",
     "every unit but GS >= 2.85 (95% of 3); GS has the lowest score", claim1),
    ("2", Some(Experiment::ComplexMatrix), "Complex Matrix: STE is the only unit near the maximum 5, after about 5k iterations; the noisy units stay near 2.5 until about 15k",
     "STE's mean curve first reaches 4.75 between 2.5k and 10k; each noisy unit's mean curve stays below 3.75 up to 7.5k; at the end STE alone >= 4.75", claim2),
    ("3", Some(Experiment::ComplexMatrix), "Complex Matrix: ST-DRU beats DRU and ST-GS beats GS",
     "each straight-through unit's 95% bootstrap interval lies above its plain unit's", claim3),
    ("4", Some(Experiment::ComplexMatrix), "Communication amplitude (Complex Matrix): STE stays below 0.5; DRU and GS approach 1.8; ST-DRU and ST-GS exceed 2.0",
     "final EWMA amplitude (mean over seeds): STE < 0.5; DRU, GS within 0.4 of 1.8; ST-DRU, ST-GS > 2.0 (one part per unit)", claim4),
    ("5", Some(Experiment::SpeakerListener), "Speaker Listener: STE is worst; GS and DRU are best; all pass a first plateau near -40",
     "STE has the lowest score; GS and DRU the two highest; every score above -40", claim5),
    ("6", Some(Experiment::ErrorCorrection), "Error correction: STE fails (about 5 of 10); the other four reach about 9.9",
     "STE below 7.5 (midpoint of the no-comm 5 and the maximum 10); the others >= 9.8", claim6),
    ("7", Some(Experiment::ErrorCorrection), "Error correction protocols (Fig. 11): DRU and ST-DRU map each input to messages that never overlap after a bit flip; STE sends the same message for both inputs; GS and ST-GS overlap in under 1% of cases",
     "final protocols after the channel, every seed: DRU, ST-DRU misread 0% (a majority decoder); STE on some seed puts >= 90% of both inputs on one message; GS, ST-GS misread < 1%", claim7),
    ("8", None, "Response histograms (Figs. 2-5, 10k draws at x = +-0.1 and +-2.0, train and eval mode) look as the figure descriptions say",
     "DRU, GS train: soft outputs, +-0.1 histograms overlap >= 80% and +-2 less; ST-DRU, ST-GS train: binary, P(1 | x = 2) within 0.05 of Phi(2/sigma) = 0.841 at sigma 2 / sigmoid(2) = 0.881; DRU, ST-DRU eval exactly H(x); GS, ST-GS eval binary samples, P(1 | x = 0.1) in [0.4, 0.6]", claim8),
    ("2023", None, "Vanneste et al. 2023 (arXiv 2308.04938): ST-DRU is best or near-best in every experiment and the only unit that never fails",
     "normalised score (0 = no-comm, 1 = the best return): ST-DRU within 0.05 of the best unit in every experiment; ST-DRU never below 0.5 and every other unit below 0.5 somewhere", later_finding),
];

/// Judges every claim on the evidence.
pub fn judge(ev: &Evidence) -> Vec<Judgement> {
    CLAIMS
        .iter()
        .map(|&(id, experiment, claim, rule, f)| {
            let (verdict, numbers) = f(ev);
            Judgement {
                id,
                experiment,
                claim,
                rule,
                verdict,
                numbers,
            }
        })
        .collect()
}

/// The claims about one experiment (for a search of it).
pub fn about(judgements: &[Judgement], e: Experiment) -> Vec<&Judgement> {
    judgements.iter().filter(|j| j.experiment == Some(e)).collect()
}

/// The claims table (Markdown): id, claim, rule, verdict, numbers.
pub fn markdown(judgements: &[Judgement]) -> String {
    let mut s = String::from("| # | claim | rule | verdict | our numbers |\n|---|---|---|---|---|\n");
    for j in judgements {
        s.push_str(&format!(
            "| {} | {} | {} | **{}** | {} |\n",
            j.id,
            j.claim,
            j.rule,
            j.verdict.label(),
            j.numbers
        ));
    }
    s
}

/// The whole `analysis/claims.md`.
pub fn document(judgements: &[Judgement], source: &str) -> String {
    format!(
        "# The paper's claims, judged by code\n\nFrom the runs in `{source}` by `disco::claims` (the rules in its module doc \
         and in the README). Written by `table4` and `reproduce`; the README's claims table is this table.\n\n{}",
        markdown(judgements)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(e: Experiment, u: UnitKind, scores: &[f64]) -> Table4Row {
        let m = scores.iter().sum::<f64>() / scores.len() as f64;
        Table4Row {
            experiment: e.entry().name.into(),
            unit: u.name().into(),
            mean: m,
            std: 0.0,
            iqm: m,
            ci: (m - 0.01, m + 0.01),
            seeds: scores.len(),
            scores: scores.to_vec(),
            iterations: 1000,
            points: 1,
            message_entropy: 0.0,
            speaker_consistency: 0.0,
            causal_influence: 0.0,
            mechanism: Default::default(),
        }
    }

    fn evidence(rows: Vec<Table4Row>) -> Evidence {
        Evidence {
            rows,
            curves: BTreeMap::new(),
            ec_received: BTreeMap::new(),
            ec_sent: BTreeMap::new(),
            responses: Vec::new(),
        }
    }

    /// The paper's own Table 4 numbers pass claims 1, 5 and 6 (whose parts
    /// Table 4 decides), and a table with GS on top fails claim 1's second part.
    #[test]
    fn the_papers_table_passes_its_own_claims() {
        let mut rows = Vec::new();
        for e in Experiment::PAPER {
            for u in UnitKind::PAPER {
                rows.push(row(e, u, &[e.paper_cell(u).unwrap().0]));
            }
        }
        let ev = evidence(rows.clone());
        assert_eq!(claim1(&ev).0, Verdict::Holds, "{}", claim1(&ev).1);
        assert_eq!(claim5(&ev).0, Verdict::Holds, "{}", claim5(&ev).1);
        assert_eq!(claim6(&ev).0, Verdict::Holds, "{}", claim6(&ev).1);
        // ST-GS 4.764 +- 0.01 lies above GS 4.588 +- 0.01, and ST-DRU above DRU.
        assert_eq!(claim3(&ev).0, Verdict::Holds);
        for r in rows
            .iter_mut()
            .filter(|r| r.experiment == "simple_matrix" && r.unit == "gs")
        {
            r.scores = vec![3.0];
        }
        let (v, text) = claim1(&evidence(rows));
        assert_eq!(v, Verdict::Partly, "{text}");
        assert!(text.contains("lowest: ST-GS"), "{text}");
        // Nothing to judge without runs.
        assert_eq!(claim2(&evidence(Vec::new())).0, Verdict::NotJudged);
        assert_eq!(later_finding(&evidence(Vec::new())).0, Verdict::NotJudged);
    }

    #[test]
    fn verdicts_count_the_parts() {
        assert_eq!(Verdict::of(&[true, true]), Verdict::Holds);
        assert_eq!(Verdict::of(&[true, false]), Verdict::Partly);
        assert_eq!(Verdict::of(&[false, false]), Verdict::DoesNotHold);
    }

    /// The later finding on made-up normalised scores: ST-DRU best everywhere,
    /// every other unit below 0.5 somewhere -> holds; ST-DRU failing -> partly.
    #[test]
    fn the_later_finding_needs_st_dru_near_best_and_alone_unfailing() {
        let mut rows = Vec::new();
        for (i, e) in Experiment::PAPER.into_iter().enumerate() {
            let best = e.entry().best_return;
            rows.push(row(e, UnitKind::NoComm, &[0.0]));
            for (j, u) in UnitKind::PAPER.into_iter().enumerate() {
                let share = if u == UnitKind::StDru {
                    1.0
                } else if j == i || (i == 3 && j == 4) {
                    0.2
                } else {
                    0.9
                };
                rows.push(row(e, u, &[share * best]));
            }
        }
        let (v, text) = later_finding(&evidence(rows.clone()));
        assert_eq!(v, Verdict::Holds, "{text}");
        for r in rows
            .iter_mut()
            .filter(|r| r.unit == "st-dru" && r.experiment == "simple_matrix")
        {
            r.scores = vec![0.1 * 3.0];
        }
        assert_eq!(later_finding(&evidence(rows)).0, Verdict::DoesNotHold);
    }

    /// Claim 8 on the units' own histograms: our units follow the spec's
    /// table, so every part holds.
    #[test]
    fn the_units_responses_pass_claim_8() {
        let mut ev = evidence(Vec::new());
        for u in [UnitKind::Dru, UnitKind::Gs, UnitKind::StDru, UnitKind::StGs] {
            ev.responses.push((
                u,
                histograms(u, UnitParams { sigma: 2.0, tau: 1.0 }, 10_000, 0).unwrap(),
            ));
        }
        let (v, text) = claim8(&ev);
        assert_eq!(v, Verdict::Holds, "{text}");
    }
}
