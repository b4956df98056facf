//! The paper's eight claims and the authors' later finding, each judged by a
//! written rule from the runs, calibrated on controls and reported with its
//! uncertainty.
//!
//! # How a claim is judged
//!
//! Each claim is a list of **parts**, each a test of one clause of the paper's
//! sentence ([`rules`], where every threshold and its reason is written). A part
//! is computed from per-seed statistics: a seed's *score* is the mean
//! evaluation return over the final 10% of its run (Table 4's per-seed score);
//! curves are means over seeds at each evaluation point; where seeds are
//! bimodal or heavy-tailed (the communication amplitude, STE's error-correction
//! scores) a part uses the median over seeds or the share of seeds, never the
//! mean.
//!
//! **Uncertainty.** The seeds are resampled with replacement, each (experiment,
//! unit) cell on its own (a stratified bootstrap, [`RESAMPLES`] resamples from a
//! fixed seed), and every part and every claim is recomputed on each resample.
//! The *share* of a part is the fraction of resamples in which it holds; a part
//! **holds** when its share is at least [`DECIDED`] (0.95), **does not hold**
//! when it is at most 1 - [`DECIDED`] and is **inconclusive** otherwise. A
//! claim whose parts are all decided **holds** when all hold, **does not hold**
//! when none does and holds **partly** when they differ; a claim with an
//! undecided part is decided by its own share (the fraction of resamples in
//! which every part holds): **holds** at >= 0.95, **does not hold** at <= 0.05,
//! otherwise **inconclusive (x%)**. A claim whose experiment has no runs of
//! every unit it names is **not judged**. The response histograms (claim 8) are
//! resampled as draws (a multinomial of the 10,000 draws of each histogram).
//!
//! **Controls** (`cargo test`, [`controls`]): every rule is applied to a table
//! in which every unit is the no-communication baseline's runs, and to one in
//! which every unit is a random policy; no claim and no part may hold on
//! either. Every rule is applied to the paper's own numbers (its Table 4 as
//! five seeds at its standard deviation, the curve shapes its figure
//! descriptions give, Fig. 11's protocols); each claim must hold there on the
//! point estimate, and `claims.md` reports how sure the paper's own numbers
//! make each claim: on its Table 4 parts alone (each part says what it reads,
//! [`Source`]; only seed scores are the paper's data) under both readings of
//! its standard deviation, and with the figure descriptions.

pub mod controls;
pub mod rules;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use ndarray::Array2;
use polars::prelude::*;
use rand::Rng as _;
use rand_distr::{Binomial, Distribution};

use crate::communication::units::{UnitKind, UnitParams};
use crate::error::{DiscoError, Result};
use crate::experiments::registry::Experiment;
use crate::experiments::results::{count_matrix, RunRecord};
use crate::recording::tables::{floats, read_runs, run_spans, run_tables_by_cell};
use crate::reports::response::{histograms, Histogram};
use crate::rng::{derive_seed, rng_from_seed, Rng};

/// Bootstrap resamples per judgement.
pub const RESAMPLES: usize = 2_000;

/// The share of resamples at which a part or claim is decided (holds at
/// `DECIDED`, does not hold at `1 - DECIDED`).
pub const DECIDED: f64 = 0.95;

/// The base seed of the claims' bootstrap.
pub const BOOTSTRAP_SEED: u64 = 2022;

/// Draws per response histogram (Figs. 2-5).
pub const RESPONSE_DRAWS: usize = 10_000;

/// One seed's run, as the rules read it.
#[derive(Debug, Clone)]
pub struct SeedRun {
    /// Seed index.
    pub seed: usize,
    /// Mean evaluation return over the final 10% of the run (iteration > 0.9 x the last).
    pub score: f64,
    /// (iteration, evaluation return) at every evaluation point.
    pub curve: Vec<(usize, f64)>,
    /// The EWMA communication amplitude at every evaluation point.
    pub amplitude: Vec<f64>,
    /// The final protocol's counts\[observation\]\[message\] as sent (error correction only).
    pub sent: Option<Array2<u64>>,
    /// The same as received, after the channel.
    pub received: Option<Array2<u64>>,
}

impl SeedRun {
    /// A run from its curves; the score is the mean of its final 10%.
    pub fn new(seed: usize, curve: Vec<(usize, f64)>, amplitude: Vec<f64>) -> Self {
        Self {
            seed,
            score: final_tenth_mean(&curve),
            curve,
            amplitude,
            sent: None,
            received: None,
        }
    }

    /// The largest EWMA amplitude over the run.
    pub fn amplitude_peak(&self) -> f64 {
        self.amplitude.iter().copied().fold(f64::NAN, f64::max)
    }

    /// The peak over the amplitude at the first evaluation point where it is
    /// above zero (how much it rose). A regime that waits for its replay
    /// buffer before learning (rllib's `learning_starts`) evaluates with an
    /// amplitude of exactly zero first; that is no start to rise from.
    /// `NaN` when the amplitude is never above zero.
    pub fn amplitude_rise(&self) -> f64 {
        match self.amplitude.iter().find(|&&a| a > 0.0) {
            Some(&a) => self.amplitude_peak() / a,
            None => f64::NAN,
        }
    }
}

/// Table 4's per-seed score: the mean over points with iteration > 0.9 x the last.
pub fn final_tenth_mean(curve: &[(usize, f64)]) -> f64 {
    let last = curve.iter().map(|p| p.0).max().unwrap_or(0) as f64;
    let tail: Vec<f64> = curve.iter().filter(|p| p.0 as f64 > 0.9 * last).map(|p| p.1).collect();
    tail.iter().sum::<f64>() / tail.len().max(1) as f64
}

/// The (experiment, unit) cells' seeds.
pub type Cells = BTreeMap<(String, String), Vec<Arc<SeedRun>>>;

/// What the claims are judged on: every (experiment, unit) cell's seeds, and
/// the units' response histograms.
#[derive(Debug, Clone, Default)]
pub struct Evidence {
    /// Per (experiment name, unit name), its seeds in seed order.
    pub cells: Cells,
    /// The response histograms of the units the paper plots.
    pub responses: Vec<(UnitKind, Vec<Histogram>)>,
    /// Draws behind each response histogram (for its resampling).
    pub response_draws: usize,
    /// The factor on the claims' iteration windows ("after about 5k"): the
    /// share of the paper's budgets the runs were cut at
    /// ([`crate::reports::budget`]); None: 1, the paper's own budgets.
    pub time_scale: Option<f64>,
}

/// The (experiment, unit, seed) of a run.
pub type RunId = (String, String, usize);

/// Runs' final protocols (as sent, as received) by run.
pub type Protocols = BTreeMap<RunId, (Array2<u64>, Array2<u64>)>;

/// A run's curves: (iteration, return) points and the EWMA amplitude at each.
type Curves = (Vec<(usize, f64)>, Vec<f64>);

impl Evidence {
    /// Reads every run under the folders (`<dir>/runs/<binary>/*.{csv,json}`),
    /// the error-correction runs' protocols from their records, and draws the
    /// response histograms ([`RESPONSE_DRAWS`] draws, `params`, seed 0).
    pub fn read(data_dirs: &[PathBuf], params: UnitParams) -> Result<Self> {
        // One cell's runs in memory at a time, its seeds in seed order, as
        // from one frame of every run.
        let mut cells = Cells::new();
        for paths in run_tables_by_cell(data_dirs)? {
            let part = Self::of_runs(&read_runs(&paths)?, &Self::protocols(&paths)?)?;
            for (cell, runs) in part.cells {
                let seeds = cells.entry(cell).or_default();
                seeds.extend(runs);
                seeds.sort_by_key(|r| r.seed);
            }
        }
        Ok(Self {
            cells,
            responses: unit_responses(params)?,
            response_draws: RESPONSE_DRAWS,
            time_scale: None,
        })
    }

    /// The final protocols of the error-correction runs among the tables at
    /// `paths`, from their records.
    fn protocols(paths: &[PathBuf]) -> Result<Protocols> {
        let mut protocols = BTreeMap::new();
        let ec_binary = Experiment::ErrorCorrection.entry().binary;
        for p in paths
            .iter()
            .filter(|p| p.parent().and_then(|d| d.file_name()) == Some(ec_binary.as_ref()))
        {
            let json = p.with_extension("json");
            let rec = RunRecord::read(&json)?;
            let field = |k: &str| DiscoError::Malformed {
                path: json.clone(),
                why: format!("the run key has no `{k}`"),
            };
            let id = (
                rec.key["experiment"]
                    .as_str()
                    .ok_or_else(|| field("experiment"))?
                    .to_string(),
                rec.key["unit"].as_str().ok_or_else(|| field("unit"))?.to_string(),
                rec.key["seed_index"].as_u64().ok_or_else(|| field("seed_index"))? as usize,
            );
            let codes = (
                count_matrix(&rec.sent_codes, &json)?,
                count_matrix(&rec.received_codes, &json)?,
            );
            protocols.insert(id, codes);
        }
        Ok(protocols)
    }

    /// From a frame of runs (the schema's columns) and the runs' protocols;
    /// draws the response histograms.
    pub fn of_frame(all: &DataFrame, protocols: &Protocols, params: UnitParams) -> Result<Self> {
        let mut ev = Self::of_runs(all, protocols)?;
        ev.responses = unit_responses(params)?;
        ev.response_draws = RESPONSE_DRAWS;
        Ok(ev)
    }

    /// The cells of a frame of runs, without response histograms.
    pub fn of_runs(all: &DataFrame, protocols: &Protocols) -> Result<Self> {
        let (it, ret, amp) = (
            floats(all, "iteration")?,
            floats(all, "eval_return")?,
            floats(all, "comm_amplitude_ewma")?,
        );
        let mut runs: BTreeMap<RunId, Curves> = BTreeMap::new();
        for ((e, u, seed), rows) in run_spans(all)? {
            let r = runs.entry((e, u, seed as usize)).or_default();
            r.0.extend(rows.clone().map(|i| (it[i] as usize, ret[i])));
            r.1.extend(rows.map(|i| amp[i]));
        }
        let mut cells = Cells::new();
        for ((exp, unit, seed), (curve, amplitude)) in runs {
            let mut run = SeedRun::new(seed, curve, amplitude);
            if let Some((sent, received)) = protocols.get(&(exp.clone(), unit.clone(), seed)) {
                run.sent = Some(sent.clone());
                run.received = Some(received.clone());
            }
            cells.entry((exp, unit)).or_default().push(Arc::new(run));
        }
        Ok(Self {
            cells,
            responses: Vec::new(),
            response_draws: RESPONSE_DRAWS,
            time_scale: None,
        })
    }

    /// A cell's seeds (empty if it has none).
    pub fn seeds(&self, e: Experiment, u: UnitKind) -> &[Arc<SeedRun>] {
        self.cells
            .get(&(e.entry().name.to_string(), u.name().to_string()))
            .map_or(&[], Vec::as_slice)
    }

    /// The mean over seeds of a cell's scores (Table 4's statistic of the
    /// per-seed scores), [`denoised`](crate::reports::stats::denoised) as
    /// Table 4's mean is, so both pages print one number.
    pub fn score(&self, e: Experiment, u: UnitKind) -> Option<f64> {
        let s = self.seeds(e, u);
        (!s.is_empty())
            .then(|| crate::reports::stats::denoised(s.iter().map(|r| r.score).sum::<f64>() / s.len() as f64))
    }

    /// The median over seeds of a cell's scores.
    pub fn median_score(&self, e: Experiment, u: UnitKind) -> Option<f64> {
        let v: Vec<f64> = self.seeds(e, u).iter().map(|r| r.score).collect();
        (!v.is_empty()).then(|| median(&v))
    }

    /// Every listed unit's score, or `None` if one has no runs.
    pub fn scores(&self, e: Experiment, units: &[UnitKind]) -> Option<Vec<(UnitKind, f64)>> {
        units.iter().map(|&u| self.score(e, u).map(|s| (u, s))).collect()
    }

    /// A cell's mean curve over seeds: the evaluation return at each
    /// iteration every seed evaluated.
    pub fn mean_curve(&self, e: Experiment, u: UnitKind) -> Vec<(usize, f64)> {
        let seeds = self.seeds(e, u);
        let Some(first) = seeds.first() else {
            return Vec::new();
        };
        if seeds.iter().all(|r| r.curve.len() == first.curve.len()) {
            // One grid (every sweep's case): average point by point.
            let mut out: Vec<(usize, f64)> = first.curve.iter().map(|p| (p.0, 0.0)).collect();
            for r in seeds {
                for (o, p) in out.iter_mut().zip(&r.curve) {
                    o.1 += p.1;
                }
            }
            let n = seeds.len() as f64;
            out.iter_mut().for_each(|o| o.1 /= n);
            return out;
        }
        let mut sums: BTreeMap<usize, (f64, usize)> = BTreeMap::new();
        for r in seeds {
            for p in &r.curve {
                let s = sums.entry(p.0).or_default();
                s.0 += p.1;
                s.1 += 1;
            }
        }
        sums.into_iter()
            .filter(|(_, (_, n))| *n == seeds.len())
            .map(|(i, (s, n))| (i, s / n as f64))
            .collect()
    }

    /// The same evidence with every cell's seeds drawn with replacement (as
    /// many as it has) and every response histogram redrawn from its own
    /// fractions, each from its own stream of `streams` (so a cell's draws do
    /// not depend on which other cells there are).
    pub fn resample(&self, streams: &mut Streams) -> Self {
        let cells = self
            .cells
            .iter()
            .map(|(k, v)| {
                let rng = streams.get(&[&k.0, &k.1]);
                let picked = if v.is_empty() {
                    Vec::new()
                } else {
                    (0..v.len()).map(|_| v[rng.random_range(0..v.len())].clone()).collect()
                };
                (k.clone(), picked)
            })
            .collect();
        let responses = self
            .responses
            .iter()
            .map(|(u, hs)| {
                let redrawn = hs
                    .iter()
                    .map(|h| Histogram {
                        mode: h.mode,
                        x: h.x,
                        fractions: redraw(
                            &h.fractions,
                            self.response_draws,
                            streams.get(&["response", u.name(), h.mode, &h.x.to_string()]),
                        ),
                    })
                    .collect();
                (*u, redrawn)
            })
            .collect();
        Self {
            cells,
            responses,
            response_draws: self.response_draws,
            time_scale: self.time_scale,
        }
    }

    /// The same evidence with the listed units' cells replaced by disjoint
    /// blocks of another unit's seeds (the first unit the first block, and so
    /// on; seeds that do not fill a block are left out): a control in which
    /// the units differ by seed noise alone, so an ordering part cannot fail
    /// on exact ties. `None` when the source has fewer seeds than units.
    pub fn with_units_as_blocks(&self, units: &[UnitKind], source: UnitKind) -> Option<Self> {
        let mut out = self.clone();
        let experiments: Vec<String> = self.cells.keys().map(|k| k.0.clone()).collect();
        for e in experiments {
            if let Some(src) = self.cells.get(&(e.clone(), source.name().to_string())) {
                let per = src.len() / units.len();
                if per == 0 {
                    return None;
                }
                for (k, u) in units.iter().enumerate() {
                    out.cells
                        .insert((e.clone(), u.name().to_string()), src[k * per..(k + 1) * per].to_vec());
                }
            }
        }
        Some(out)
    }

    /// The same evidence with the listed units' cells replaced by another
    /// unit's (the controls: every unit as the no-comm baseline's runs).
    pub fn with_units_as(&self, units: &[UnitKind], source: UnitKind) -> Self {
        let mut out = self.clone();
        let experiments: Vec<String> = self.cells.keys().map(|k| k.0.clone()).collect();
        for e in experiments {
            if let Some(src) = self.cells.get(&(e.clone(), source.name().to_string())).cloned() {
                for u in units {
                    out.cells.insert((e.clone(), u.name().to_string()), src.clone());
                }
            }
        }
        out
    }
}

/// The bootstrap's random streams: one per cell and per histogram, each
/// derived from the base seed and its labels, kept across resamples.
#[derive(Debug)]
pub struct Streams {
    seed: u64,
    streams: BTreeMap<Vec<String>, Rng>,
}

impl Streams {
    /// Streams from a base seed.
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            streams: BTreeMap::new(),
        }
    }

    /// The stream of `labels`, created on first use.
    pub fn get(&mut self, labels: &[&str]) -> &mut Rng {
        let seed = self.seed;
        self.streams
            .entry(labels.iter().map(|l| l.to_string()).collect())
            .or_insert_with(|| {
                let mut path = vec!["claims", "bootstrap"];
                path.extend_from_slice(labels);
                rng_from_seed(derive_seed(seed, &path))
            })
    }
}

/// The histograms of the four units the paper plots (Figs. 2-5).
pub fn unit_responses(params: UnitParams) -> Result<Vec<(UnitKind, Vec<Histogram>)>> {
    [UnitKind::Dru, UnitKind::Gs, UnitKind::StDru, UnitKind::StGs]
        .into_iter()
        .map(|u| Ok((u, histograms(u, params, RESPONSE_DRAWS, 0)?)))
        .collect()
}

/// A histogram's fractions redrawn as `draws` draws from them (a multinomial,
/// bin by bin as binomials of what is left).
fn redraw(fractions: &[f64], draws: usize, rng: &mut Rng) -> Vec<f64> {
    let mut left = draws as u64;
    let mut mass = 1.0;
    let mut out = Vec::with_capacity(fractions.len());
    for (i, &f) in fractions.iter().enumerate() {
        let n = if i + 1 == fractions.len() || mass <= 0.0 {
            left
        } else {
            let p = (f / mass).clamp(0.0, 1.0);
            Binomial::new(left, p).map_or(0, |b| b.sample(rng))
        };
        left -= n.min(left);
        mass -= f;
        out.push(n as f64 / draws.max(1) as f64);
    }
    out
}

/// The median of values (the mean of the middle two for an even count).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// A part's or claim's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Holds in at least [`DECIDED`] of the resamples (a claim: every part holds).
    Holds,
    /// Every part decided, some holding and some not.
    Partly,
    /// Holds in at most 1 - [`DECIDED`] of the resamples (a claim: no part holds, or the claim's share is that low).
    DoesNotHold,
    /// Neither.
    Inconclusive,
    /// The experiment lacks runs of a unit the claim names.
    NotJudged,
}

impl Verdict {
    /// A part's verdict from its share of resamples.
    pub fn of_share(share: f64) -> Self {
        if share >= DECIDED {
            Verdict::Holds
        } else if share <= 1.0 - DECIDED {
            Verdict::DoesNotHold
        } else {
            Verdict::Inconclusive
        }
    }

    /// A claim's verdict from its parts' verdicts and its own share.
    pub fn of_claim(parts: &[Verdict], share: f64) -> Self {
        let decided = parts.iter().all(|p| matches!(p, Verdict::Holds | Verdict::DoesNotHold));
        if decided && !parts.is_empty() {
            match parts.iter().filter(|&&p| p == Verdict::Holds).count() {
                0 => Verdict::DoesNotHold,
                // Every part holds: the claim holds when they hold together
                // in >= 95% of the resamples, and is inconclusive otherwise.
                n if n == parts.len() => Verdict::of_share(share).max_inconclusive(),
                _ => Verdict::Partly,
            }
        } else {
            Verdict::of_share(share)
        }
    }

    /// `DoesNotHold` as `Inconclusive` (where every part holds, the claim
    /// cannot be said not to).
    fn max_inconclusive(self) -> Self {
        if self == Verdict::DoesNotHold {
            Verdict::Inconclusive
        } else {
            self
        }
    }

    /// As the tables print it, without the share.
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Partly => "partly",
            Verdict::DoesNotHold => "does not hold",
            Verdict::Inconclusive => "inconclusive",
            Verdict::NotJudged => "not judged",
        }
    }
}

/// One part of a claim as a rule computes it on one sample.
#[derive(Debug, Clone)]
pub struct Part {
    /// The clause it tests, short ("STE near 5 by 2.5k-10k").
    pub what: &'static str,
    /// Whether it holds on this sample.
    pub holds: bool,
    /// The numbers it was decided on.
    pub numbers: String,
    /// What of a run it reads, and so where the paper's own numbers for it come from.
    pub source: Source,
}

/// What a part reads, and so where the positive control's numbers for it come
/// from ([`controls::paper_evidence`]): only [`Source::Table4`] parts are the
/// paper's data; the others are written from its figure descriptions or are
/// our units' draws, so holding there shows the rule says what the words say,
/// not that the paper's data support the claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Seed scores (Table 4's mean and standard deviation).
    Table4,
    /// Curves, amplitudes, protocols or the no-comm plateau (the paper's figure descriptions).
    Figure,
    /// The units' response histograms (our units' draws, Figs. 2-5).
    Units,
}

impl Source {
    /// How the tables mark a part of this source ("" for Table 4's).
    pub fn mark(self) -> &'static str {
        match self {
            Source::Table4 => "",
            Source::Figure => " [from the figure description]",
            Source::Units => " [our units' draws]",
        }
    }
}

impl Part {
    /// A part that reads seed scores (Table 4's numbers).
    pub fn new(what: &'static str, holds: bool, numbers: impl Into<String>) -> Self {
        Self {
            what,
            holds,
            numbers: numbers.into(),
            source: Source::Table4,
        }
    }

    /// The same part, reading `source` instead.
    pub fn reading(mut self, source: Source) -> Self {
        self.source = source;
        self
    }
}

/// One part's judgement: on the runs as they are, and over the resamples.
#[derive(Debug, Clone)]
pub struct PartJudgement {
    /// The clause.
    pub what: &'static str,
    /// Whether it holds on the runs as they are (the point estimate).
    pub holds: bool,
    /// The share of resamples in which it holds.
    pub share: f64,
    /// Its verdict from the share.
    pub verdict: Verdict,
    /// The numbers on the runs as they are.
    pub numbers: String,
    /// What it reads.
    pub source: Source,
}

/// A claim judged on a subset of its parts: its verdict and share.
#[derive(Debug, Clone, Copy)]
pub struct Subclaim {
    /// The verdict on those parts alone.
    pub verdict: Verdict,
    /// The share of resamples in which every one of them holds.
    pub share: f64,
}

impl Subclaim {
    /// As the tables print it: `holds (98%)`.
    pub fn text(&self) -> String {
        verdict_text(self.verdict, self.share)
    }
}

/// One claim's judgement.
#[derive(Debug, Clone)]
pub struct Judgement {
    /// "1" to "8", or "2023" for the later finding.
    pub id: &'static str,
    /// The experiment it is about (`None`: several, or the units alone).
    pub experiment: Option<Experiment>,
    /// The claim, in our words of the paper's sentence.
    pub claim: &'static str,
    /// The rule that decides it.
    pub rule: &'static str,
    /// The verdict.
    pub verdict: Verdict,
    /// The share of resamples in which every part holds.
    pub share: f64,
    /// Its parts.
    pub parts: Vec<PartJudgement>,
    /// The claim on its [`Source::Table4`] parts alone (`None`: it has none,
    /// or it is not judged).
    pub table4: Option<Subclaim>,
}

impl Judgement {
    /// The verdict with its share, as the tables print it: `holds (98%)`.
    pub fn verdict_text(&self) -> String {
        verdict_text(self.verdict, self.share)
    }

    /// The numbers of every part, joined.
    pub fn numbers(&self) -> String {
        if self.parts.is_empty() {
            return rules::NOT_JUDGED.to_string();
        }
        self.parts
            .iter()
            .map(|p| p.numbers.as_str())
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// A verdict with a share as a percentage (none for a claim not judged).
pub fn verdict_text(v: Verdict, share: f64) -> String {
    match v {
        Verdict::NotJudged => v.label().to_string(),
        _ => format!("{} ({})", v.label(), share_text(v, share)),
    }
}

/// A share as a percentage: whole percents, but one decimal where a whole
/// percent could read as decided (an inconclusive 94.96% as "95%").
pub fn share_text(v: Verdict, share: f64) -> String {
    if v == Verdict::Inconclusive {
        format!("{:.1}%", 100.0 * share)
    } else {
        format!("{:.0}%", 100.0 * share)
    }
}

/// Judges every claim on the evidence: each rule on the runs as they are and
/// on [`RESAMPLES`] stratified resamples of their seeds.
pub fn judge(ev: &Evidence) -> Vec<Judgement> {
    judge_with(ev, RESAMPLES, BOOTSTRAP_SEED)
}

/// [`judge`] with its number of resamples and seed.
pub fn judge_with(ev: &Evidence, resamples: usize, seed: u64) -> Vec<Judgement> {
    let point: Vec<Option<Vec<Part>>> = rules::CLAIMS.iter().map(|c| (c.rule)(ev)).collect();
    let mut part_hits: Vec<Vec<usize>> = point.iter().map(|p| vec![0; p.as_ref().map_or(0, Vec::len)]).collect();
    let mut claim_hits = vec![0usize; point.len()];
    let mut table4_hits = vec![0usize; point.len()];
    let mut streams = Streams::new(seed);
    for _ in 0..resamples {
        let r = ev.resample(&mut streams);
        for (i, c) in rules::CLAIMS.iter().enumerate() {
            if point[i].is_none() {
                continue;
            }
            // A resample has every cell the runs have, so every rule judges it
            // with the same parts.
            let parts = (c.rule)(&r).expect("a resample keeps every cell");
            assert_eq!(parts.len(), part_hits[i].len(), "claim {}: a fixed list of parts", c.id);
            let (mut all, mut all_table4) = (true, true);
            for (j, p) in parts.iter().enumerate() {
                part_hits[i][j] += usize::from(p.holds);
                all &= p.holds;
                all_table4 &= p.holds || p.source != Source::Table4;
            }
            claim_hits[i] += usize::from(all);
            table4_hits[i] += usize::from(all_table4);
        }
    }
    let n = resamples.max(1) as f64;
    rules::CLAIMS
        .iter()
        .zip(point)
        .enumerate()
        .map(|(i, (c, parts))| judgement(c, parts, &part_hits[i], claim_hits[i], table4_hits[i], n))
        .collect()
}

/// One claim's judgement from its point-estimate parts and the resamples in
/// which each part, the whole claim and its Table 4 parts held (of `n`).
fn judgement(
    c: &rules::Claim,
    parts: Option<Vec<Part>>,
    part_hits: &[usize],
    claim_hits: usize,
    table4_hits: usize,
    n: f64,
) -> Judgement {
    let Some(parts) = parts else {
        return Judgement {
            id: c.id,
            experiment: c.experiment,
            claim: c.claim,
            rule: c.rule_text,
            verdict: Verdict::NotJudged,
            share: f64::NAN,
            parts: Vec::new(),
            table4: None,
        };
    };
    let parts: Vec<PartJudgement> = parts
        .into_iter()
        .zip(part_hits)
        .map(|(p, &hits)| {
            let share = hits as f64 / n;
            PartJudgement {
                what: p.what,
                holds: p.holds,
                share,
                verdict: Verdict::of_share(share),
                numbers: p.numbers,
                source: p.source,
            }
        })
        .collect();
    let share = claim_hits as f64 / n;
    let verdicts: Vec<Verdict> = parts.iter().map(|p| p.verdict).collect();
    let table4_verdicts: Vec<Verdict> = parts
        .iter()
        .filter(|p| p.source == Source::Table4)
        .map(|p| p.verdict)
        .collect();
    let table4 = (!table4_verdicts.is_empty()).then(|| {
        let share = table4_hits as f64 / n;
        Subclaim {
            verdict: Verdict::of_claim(&table4_verdicts, share),
            share,
        }
    });
    Judgement {
        id: c.id,
        experiment: c.experiment,
        claim: c.claim,
        rule: c.rule_text,
        verdict: Verdict::of_claim(&verdicts, share),
        share,
        parts,
        table4,
    }
}

/// The claims about one experiment (for a search of it).
pub fn about(judgements: &[Judgement], e: Experiment) -> Vec<&Judgement> {
    judgements.iter().filter(|j| j.experiment == Some(e)).collect()
}

/// A judgement's parts: `clause: holds (97%; point estimate yes)` each, the
/// part's verdict first, as the findings and the claims' verdicts read.
pub fn parts_text(j: &Judgement) -> String {
    parts_text_with(j, |_| "")
}

/// [`parts_text`] with each part's [`Source::mark`]: the paper's own numbers
/// say which parts are its figure descriptions rather than its Table 4.
pub fn parts_text_marked(j: &Judgement) -> String {
    parts_text_with(j, Source::mark)
}

fn parts_text_with(j: &Judgement, mark: fn(Source) -> &'static str) -> String {
    j.parts
        .iter()
        .map(|p| {
            format!(
                "{}{}: {} ({}; point estimate {})",
                p.what,
                mark(p.source),
                p.verdict.label(),
                share_text(p.verdict, p.share),
                rules::yes(p.holds)
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The claims table (Markdown): id, claim, rule, verdict with its share, the
/// parts (on the runs, and their shares), the numbers.
pub fn markdown(judgements: &[Judgement]) -> String {
    let mut s = String::from(
        "| # | claim | rule | verdict (share of resamples) | parts: verdict (share; on the point estimate) | our numbers |\n|---|---|---|---|---|---|\n",
    );
    for j in judgements {
        s.push_str(&format!(
            "| {} | {} | {} | **{}** | {} | {} |\n",
            j.id,
            j.claim,
            j.rule,
            j.verdict_text(),
            parts_text(j),
            j.numbers()
        ));
    }
    s
}

/// The claims on the paper's own numbers under each reading of Table 4's
/// standard deviation ([`controls::SdReading::ALL`], in that order).
pub fn paper_judgements() -> Vec<(controls::SdReading, Vec<Judgement>)> {
    controls::SdReading::ALL
        .into_iter()
        .map(|r| (r, judge(&controls::paper_evidence_read(controls::PAPER_SEEDS, r))))
        .collect()
}

/// A claim on the paper's Table 4 alone, as the tables print it: the verdict
/// of its Table 4 parts, or what its parts rest on when none is Table 4's.
pub fn table4_text(j: &Judgement) -> String {
    match j.table4 {
        Some(t) => t.text(),
        None if j.parts.is_empty() => Verdict::NotJudged.label().to_string(),
        None if j.parts.iter().all(|p| p.source == Source::Units) => "our units' draws only".to_string(),
        None => "figure description only".to_string(),
    }
}

/// Whether our evidence for a claim is at least as strong as the paper's
/// own: our share of the resamples in which its Table 4 parts hold against
/// the paper's (`None` when the paper's Table 4 has no part of it, or ours
/// is not judged).
pub fn at_least_the_papers(ours: &Judgement, paper: &Judgement) -> Option<bool> {
    Some(ours.table4?.share >= paper.table4?.share)
}

/// The table of the claims on the paper's own numbers: on its Table 4 alone
/// under each reading of its std, then with the figure descriptions, and the
/// parts (std across seeds) each marked with where its numbers come from.
pub fn paper_markdown(readings: &[(controls::SdReading, Vec<Judgement>)]) -> String {
    let mut s = String::from("| # |");
    for (r, _) in readings {
        s.push_str(&format!(" Table 4 alone, {} |", r.label()));
    }
    s.push_str(" with the figure descriptions | parts (share; std across seeds) |\n|---|");
    s.push_str(&"---|".repeat(readings.len() + 2));
    s.push('\n');
    let Some((_, first)) = readings.first() else {
        return s;
    };
    for (i, j) in first.iter().enumerate() {
        s.push_str(&format!("| {} |", j.id));
        for (_, js) in readings {
            s.push_str(&format!(" {} |", table4_text(&js[i])));
        }
        s.push_str(&format!(" {} | {} |\n", j.verdict_text(), parts_text_marked(j)));
    }
    s
}

/// The whole `analysis/claims.md`: ours from `source`, then the paper's own numbers judged alike.
pub fn document(judgements: &[Judgement], source: &str) -> String {
    let paper = paper_judgements();
    format!(
        "# The paper's claims, judged by code\n\n\
         From {source}, by `dialbits::reports::claims` (the rules and the reason for each threshold in its \
         module doc, `src/reports/claims/rules.rs`). Written by `table4` and `reproduce`; the book's claims page quotes this \
         table. A part's share is the fraction of {RESAMPLES} stratified bootstrap resamples of the seeds (each \
         experiment x unit on its own) in which it holds; a part holds at >= 95%, does not hold at <= 5%, and is \
         inconclusive between. A claim holds when every part holds, partly when its parts are decided and differ, \
         and otherwise by its own share (the resamples in which every part holds). The 2023 row is the authors' \
         later finding, judged beside the paper's eight claims and not counted among them.\n\n{}\n\
         ## The same rules on the paper's own numbers\n\n\
         The paper's Table 4 as {} seeds per cell at its mean and standard deviation, the curves its Figs. 7-8 \
         describe and the protocols of its Fig. 11 (`dialbits::reports::claims::controls::paper_evidence`). Only \
         the Table 4 parts are the paper's data: a part marked \"from the figure description\" is judged on \
         numbers written from the paper's words to match them, and one marked \"our units' draws\" on our own \
         units, so they show that the rule reads the words as written, not that the paper's data support the \
         claim; \"Table 4 alone\" leaves them out. The paper does not say whether its std is across the five \
         seeds or pooled over the final 10% of evaluation points as ours is (`table4.md`); \"std across \
         seeds\" spreads the seeds by it, \"std pooled\" by it over the square root of a run's final-10% \
         points (the two ends of what the number allows: `controls::SdReading`). Where the paper's own spread \
         leaves a part open, the share says so.\n\n{}",
        markdown(judgements),
        controls::PAPER_SEEDS,
        paper_markdown(&paper)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn claim_verdicts_follow_their_parts_and_share() {
        use Verdict::*;
        assert_eq!(Verdict::of_claim(&[Holds, Holds], 0.97), Holds);
        // Parts that each hold at >= 95% may hold together less often.
        assert_eq!(Verdict::of_claim(&[Holds, Holds, Holds], 0.8), Inconclusive);
        assert_eq!(Verdict::of_claim(&[Holds, DoesNotHold], 0.0), Partly);
        assert_eq!(Verdict::of_claim(&[DoesNotHold, DoesNotHold], 0.0), DoesNotHold);
        assert_eq!(Verdict::of_claim(&[Holds, Inconclusive], 0.6), Inconclusive);
        assert_eq!(Verdict::of_claim(&[DoesNotHold, Inconclusive], 0.01), DoesNotHold);
        assert_eq!(Verdict::of_share(0.95), Holds);
        assert_eq!(Verdict::of_share(0.05), DoesNotHold);
        assert_eq!(Verdict::of_share(0.5), Inconclusive);
    }

    /// Redrawn histograms keep their draws and their empty bins, and their
    /// bins' means over many redraws are the fractions.
    #[test]
    fn histograms_are_redrawn_from_their_fractions() {
        let f = [0.25, 0.0, 0.5, 0.0, 0.25];
        let mut rng = rng_from_seed(1);
        let mut mean = [0.0; 5];
        let reps = 400;
        for _ in 0..reps {
            let r = redraw(&f, 10_000, &mut rng);
            assert!((r.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert_eq!((r[1], r[3]), (0.0, 0.0));
            for (m, x) in mean.iter_mut().zip(&r) {
                *m += x / reps as f64;
            }
        }
        // Each bin's redrawn share has sd sqrt(p(1-p)/10000) <= 0.005; its
        // mean over 400 redraws has sd <= 0.00025: 4 sd is 0.001.
        for (m, x) in mean.iter().zip(&f) {
            assert!((m - x).abs() < 1e-3, "{mean:?}");
        }
    }

    /// The rise starts at the first amplitude above zero, so the points an
    /// rllib run evaluates before it learns do not make it undefined.
    #[test]
    fn the_amplitude_rises_from_its_first_value_above_zero() {
        let run = |a: &[f64]| SeedRun::new(0, Vec::new(), a.to_vec());
        assert_eq!(run(&[0.5, 1.0, 2.0, 1.5]).amplitude_rise(), 4.0);
        assert_eq!(run(&[0.0, 0.0, 0.25, 1.0, 0.5]).amplitude_rise(), 4.0);
        assert!(run(&[0.0, 0.0]).amplitude_rise().is_nan());
        assert!(run(&[]).amplitude_rise().is_nan());
    }

    #[test]
    fn the_final_tenth_is_table_4s_window() {
        let curve: Vec<(usize, f64)> = (1..=20).map(|i| (i * 10, i as f64)).collect();
        // Iterations > 180: 190 and 200.
        assert_eq!(final_tenth_mean(&curve), 19.5);
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    }

    /// A resample keeps every cell's seed count and draws only its own seeds.
    #[test]
    fn resamples_are_stratified_by_cell() {
        let mut ev = Evidence::default();
        for (u, base) in [("dru", 0.0), ("ste", 100.0)] {
            let seeds = (0..5)
                .map(|s| Arc::new(SeedRun::new(s, vec![(100, base + s as f64)], vec![1.0])))
                .collect();
            ev.cells.insert(("simple_matrix".into(), u.into()), seeds);
        }
        let mut streams = Streams::new(3);
        let first = ev.resample(&mut Streams::new(3));
        for _ in 0..50 {
            let r = ev.resample(&mut streams);
            for ((_, u), seeds) in &r.cells {
                assert_eq!(seeds.len(), 5);
                let lo = if u == "dru" { 0.0 } else { 100.0 };
                assert!(seeds.iter().all(|s| (lo..lo + 5.0).contains(&s.score)));
            }
        }
        // A cell's draws do not depend on the other cells: without `ste`,
        // `dru` is drawn the same.
        let mut alone = ev.clone();
        alone.cells.retain(|k, _| k.1 == "dru");
        let r = alone.resample(&mut Streams::new(3));
        let scores = |e: &Evidence| -> Vec<f64> {
            e.cells[&("simple_matrix".to_string(), "dru".to_string())]
                .iter()
                .map(|s| s.score)
                .collect()
        };
        assert_eq!(scores(&r), scores(&first));
    }
}
