//! The divergence study's page (`analysis/divergences.md`): for each of the
//! five divergences between our numbers and the paper's, every arm's measured
//! value (median over seeds and a 95% bootstrap interval) beside the paper's
//! range and the arm's prediction, and a closing sentence decided by the
//! numbers: explained by a hypothesis, robust to every arm tried, or not yet
//! tested. The measures and ranges are those `analysis/divergences/hypotheses.md`
//! fixed before the arms ran; [`Divergence::ALL`] holds them.

use crate::communication::units::UnitKind;
use crate::experiments::arms::{Arm, ARMS, SECOND_STAGE_SEEDS};
use crate::experiments::registry::Experiment;
use crate::reports::claims::{median, rules::same_message_share, Evidence, Streams, BOOTSTRAP_SEED, RESAMPLES};
use crate::reports::stats::stratified_bootstrap_ci;

/// A median (or share) over seeds with its 95% bootstrap interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The statistic on all seeds.
    pub value: f64,
    /// The interval's ends.
    pub lo: f64,
    /// The interval's upper end.
    pub hi: f64,
    /// Seeds.
    pub n: usize,
}

impl Estimate {
    /// `stat` of `values` with its percentile interval over [`RESAMPLES`]
    /// resamples of the seeds, from the stream named by `labels`.
    pub fn of(values: &[f64], stat: fn(&[f64]) -> f64, labels: &[&str]) -> Self {
        let mut streams = Streams::new(BOOTSTRAP_SEED);
        let (lo, hi) = stratified_bootstrap_ci(&[values], stat, RESAMPLES, 0.95, streams.get(labels));
        Self {
            value: stat(values),
            lo,
            hi,
            n: values.len(),
        }
    }

    fn text(&self, digits: usize) -> String {
        format!("{:.d$} [{:.d$}, {:.d$}]", self.value, self.lo, self.hi, d = digits)
    }

    fn percent(&self) -> String {
        format!(
            "{:.0}% [{:.0}, {:.0}]",
            100.0 * self.value,
            100.0 * self.lo,
            100.0 * self.hi
        )
    }
}

/// The mean of 0/1 indicators: a share.
fn share(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// The five divergences.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Divergence {
    /// Claim 4: the Complex Matrix amplitudes.
    D1,
    /// Claim 2: STE alone near 5 on the Complex Matrix.
    D2,
    /// Claim 6: STE fails error correction.
    D3,
    /// Claim 7: STE's one message for both inputs.
    D4,
    /// Claim 5: the speaker-listener's order and no-comm plateau.
    D5,
}

/// The paper's reading of each unit's amplitude peak (Fig. 8's description).
pub const PAPER_AMPLITUDE: [(UnitKind, f64); 5] = [
    (UnitKind::Dru, 1.8),
    (UnitKind::Ste, 0.4),
    (UnitKind::Gs, 1.8),
    (UnitKind::StDru, 2.1),
    (UnitKind::StGs, 2.1),
];

/// The factor within which an amplitude counts as the paper's.
pub const AMPLITUDE_FACTOR: f64 = 1.5;

/// One column's measure of one divergence: what the page prints, and whether
/// it lies in the paper's range.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    /// One cell per printed column.
    pub cells: Vec<String>,
    /// In the paper's range.
    pub in_range: bool,
}

impl Divergence {
    /// All five, in order.
    pub const ALL: [Divergence; 5] = [
        Divergence::D1,
        Divergence::D2,
        Divergence::D3,
        Divergence::D4,
        Divergence::D5,
    ];

    /// Its index in an arm's predictions.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Its short name, `D1` ... `D5` ([`Arm::second_stage`]'s).
    pub fn short(self) -> &'static str {
        ["D1", "D2", "D3", "D4", "D5"][self.index()]
    }

    /// Its name and what it is.
    pub fn title(self) -> &'static str {
        match self {
            Divergence::D1 => "D1, claim 4: the Complex Matrix amplitudes",
            Divergence::D2 => "D2, claim 2: STE alone near 5 on the Complex Matrix",
            Divergence::D3 => "D3, claim 6: STE fails error correction",
            Divergence::D4 => "D4, claim 7: STE sends one message for both inputs",
            Divergence::D5 => "D5, claim 5: the speaker-listener's order and plateau",
        }
    }

    /// The measure and the paper's range, in words.
    pub fn rule(self) -> &'static str {
        match self {
            Divergence::D1 => "per seed the peak of the EWMA amplitude; the median per unit. The paper's range: every unit within a factor of 1.5 of its reading (STE 0.4, DRU and GS 1.8, ST-DRU and ST-GS 2.1).",
            Divergence::D2 => "per seed Table 4's score (the final 10%); the median per unit. The paper's range: STE >= 4.9 and every other unit <= 4.8 (the paper: STE 4.972, the others 4.588-4.764).",
            Divergence::D3 => "STE's median score on the error-correction game. The paper's range: 4.6-5.6 (the paper: 5.140, std 0.413).",
            Divergence::D4 => "the share of STE's error-correction seeds whose sender puts >= 90% of both inputs on one message. The paper's range: more than half.",
            Divergence::D5 => "the median score per unit on the speaker-listener. The paper's range: GS and DRU the best two and STE the worst (the paper: GS -21.5, DRU -22.3, ST-GS -24.2, ST-DRU -30.0, STE -32.2), and no-comm at the -40 plateau (-44 to -36).",
        }
    }

    /// The experiment it is measured on.
    pub fn experiment(self) -> Experiment {
        match self {
            Divergence::D1 | Divergence::D2 => Experiment::ComplexMatrix,
            Divergence::D3 | Divergence::D4 => Experiment::ErrorCorrection,
            Divergence::D5 => Experiment::SpeakerListener,
        }
    }

    /// The printed columns.
    pub fn headers(self) -> Vec<&'static str> {
        let units = || UnitKind::PAPER.iter().map(|u| u.label()).collect::<Vec<_>>();
        match self {
            Divergence::D1 | Divergence::D2 => units(),
            Divergence::D3 => vec!["STE's median score"],
            Divergence::D4 => vec!["STE's seeds on one message"],
            Divergence::D5 => {
                let mut h = units();
                h.push(UnitKind::NoComm.label());
                h
            }
        }
    }

    /// The divergence measured on `ev` (labelled `label` for its bootstrap
    /// streams), or None when `ev` lacks a unit it needs.
    pub fn measure(self, ev: &Evidence, label: &str) -> Option<Measured> {
        let e = self.experiment();
        let name = format!("{self:?}");
        let per_unit = |u: UnitKind, f: fn(&crate::reports::claims::SeedRun) -> f64| -> Option<Estimate> {
            let seeds = ev.seeds(e, u);
            if seeds.is_empty() {
                return None;
            }
            let v: Vec<f64> = seeds.iter().map(|r| f(r)).collect();
            Some(Estimate::of(&v, median, &[label, &name, u.name()]))
        };
        match self {
            Divergence::D1 => {
                let est: Vec<(UnitKind, f64, Estimate)> = PAPER_AMPLITUDE
                    .iter()
                    .map(|&(u, paper)| per_unit(u, |r| r.amplitude_peak()).map(|x| (u, paper, x)))
                    .collect::<Option<_>>()?;
                let in_range = est
                    .iter()
                    .all(|(_, p, x)| x.value >= p / AMPLITUDE_FACTOR && x.value <= p * AMPLITUDE_FACTOR);
                Some(Measured {
                    cells: est.iter().map(|(_, _, x)| x.text(2)).collect(),
                    in_range,
                })
            }
            Divergence::D2 => {
                let est: Vec<Estimate> = UnitKind::PAPER
                    .iter()
                    .map(|&u| per_unit(u, |r| r.score))
                    .collect::<Option<_>>()?;
                Some(Measured {
                    cells: est.iter().map(|x| x.text(3)).collect(),
                    in_range: ste_alone_near_five(&est),
                })
            }
            Divergence::D3 => {
                let x = per_unit(UnitKind::Ste, |r| r.score)?;
                Some(Measured {
                    cells: vec![x.text(2)],
                    in_range: (4.6..=5.6).contains(&x.value),
                })
            }
            Divergence::D4 => {
                let v = one_message_seeds(ev, e)?;
                let x = Estimate::of(&v, share, &[label, &name, "ste"]);
                Some(Measured {
                    cells: vec![x.percent()],
                    in_range: x.value > 0.5,
                })
            }
            Divergence::D5 => {
                let mut units: Vec<UnitKind> = UnitKind::PAPER.to_vec();
                units.push(UnitKind::NoComm);
                let est: Vec<Estimate> = units.iter().map(|&u| per_unit(u, |r| r.score)).collect::<Option<_>>()?;
                Some(Measured {
                    cells: est.iter().map(|x| x.text(1)).collect(),
                    in_range: papers_speaker_listener(&est),
                })
            }
        }
    }
}

/// D2's range on the five units' medians (in [`UnitKind::PAPER`] order:
/// DRU, STE, GS, ST-DRU, ST-GS): STE >= 4.9 and every other <= 4.8.
fn ste_alone_near_five(est: &[Estimate]) -> bool {
    let others = est
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 1)
        .all(|(_, x)| x.value <= 4.8);
    est[1].value >= 4.9 && others
}

/// D5's range on the five units' medians (in [`UnitKind::PAPER`] order) and
/// no-comm's last: GS and DRU above the other three, STE below every other,
/// no-comm at the -40 plateau (-44 to -36).
fn papers_speaker_listener(est: &[Estimate]) -> bool {
    let v: Vec<f64> = est[..5].iter().map(|x| x.value).collect();
    let best_two = [0usize, 2].iter().all(|&i| [1usize, 3, 4].iter().all(|&j| v[i] > v[j]));
    let ste_worst = (0..5).filter(|&i| i != 1).all(|i| v[1] < v[i]);
    best_two && ste_worst && (-44.0..=-36.0).contains(&est[5].value)
}

/// Per STE seed on `e`, 1 when its sender puts >= 90% of both inputs on one
/// message, else 0; None without STE runs or a run without its protocol.
fn one_message_seeds(ev: &Evidence, e: Experiment) -> Option<Vec<f64>> {
    let v: Vec<f64> = ev
        .seeds(e, UnitKind::Ste)
        .iter()
        .map(|r| {
            r.sent
                .as_ref()
                .filter(|m| m.sum() > 0)
                .map(|m| f64::from(u8::from(same_message_share(m) >= 0.9)))
        })
        .collect::<Option<_>>()?;
    (!v.is_empty()).then_some(v)
}

/// One row of the page: a map setting (a reference) or an arm, with its runs.
pub struct Column<'a> {
    /// The row's label.
    pub label: String,
    /// The arm, for an arm's row.
    pub arm: Option<Arm>,
    /// Its runs as the rules read them.
    pub evidence: &'a Evidence,
    /// The wall time of its runs, in core-minutes.
    pub core_minutes: f64,
}

/// The label of the reference every arm is compared with.
pub const DEFAULTS: &str = "defaults";

/// What the arms say of one divergence.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// No arm has runs of its experiment.
    NotTested,
    /// No arm brings it into the paper's range (the arms tried).
    Robust(Vec<String>),
    /// Arms bring it into the paper's range and the defaults do not.
    Explained(Vec<String>),
    /// The defaults are in the paper's range already (the arms in it too).
    NotADivergence(Vec<String>),
}

/// The outcome of one divergence, decided from the rows, and the arms tried.
pub fn outcome_and_tried(d: Divergence, columns: &[Column<'_>]) -> (Outcome, Vec<Arm>) {
    let measured: Vec<(&Column<'_>, Measured)> = columns
        .iter()
        .filter_map(|c| d.measure(c.evidence, &c.label).map(|m| (c, m)))
        .collect();
    let defaults_in = measured
        .iter()
        .find(|(c, _)| c.arm.is_none() && c.label.starts_with(DEFAULTS))
        .is_some_and(|(_, m)| m.in_range);
    let arms: Vec<(Arm, bool)> = measured
        .iter()
        .filter_map(|(c, m)| c.arm.map(|a| (a, m.in_range)))
        .collect();
    let tried: Vec<Arm> = arms.iter().map(|(a, _)| *a).collect();
    let inside: Vec<String> = arms
        .iter()
        .filter(|(_, i)| *i)
        .map(|(a, _)| a.name.to_string())
        .collect();
    let o = if arms.is_empty() {
        Outcome::NotTested
    } else if inside.is_empty() {
        Outcome::Robust(tried.iter().map(|a| a.name.to_string()).collect())
    } else if defaults_in {
        Outcome::NotADivergence(inside)
    } else {
        Outcome::Explained(inside)
    };
    (o, tried)
}

/// The outcome of one divergence, decided from the rows.
pub fn outcome(d: Divergence, columns: &[Column<'_>]) -> Outcome {
    outcome_and_tried(d, columns).0
}

/// An arm's runs in `ev` and its planned runs ([`Arm::plan`]: its first
/// stage and checks, or its second stage).
pub fn runs_of(a: &Arm, ev: &Evidence) -> (usize, usize) {
    a.plan().iter().fold((0, 0), |(have, planned), p| {
        let got: usize = p
            .units
            .iter()
            .map(|&u| ev.seeds(p.experiment, u).len().min(p.seeds))
            .sum();
        (have + got, planned + p.seeds * p.units.len())
    })
}

/// The divergences each arm brings into the paper's range where the
/// defaults do not (the rule that earns a second stage), arms in page order.
pub fn earned(columns: &[Column<'_>]) -> Vec<(&'static str, Vec<&'static str>)> {
    let mut out: Vec<(&'static str, Vec<&'static str>)> = Vec::new();
    for d in Divergence::ALL {
        let Outcome::Explained(arms) = outcome(d, columns) else {
            continue;
        };
        for a in ARMS.iter().filter(|a| arms.iter().any(|n| n == a.name)) {
            match out.iter_mut().find(|(n, _)| *n == a.name) {
                Some((_, ds)) => ds.push(d.short()),
                None => out.push((a.name, vec![d.short()])),
            }
        }
    }
    out.sort_by_key(|(n, _)| ARMS.iter().position(|a| a.name == *n));
    out
}

/// One arm's second-stage cell: what earned it (recomputed from the sets)
/// against what [`Arm::second_stage`] plans, and a disagreement named. A
/// divergence that the second stage's own runs bring into range (beyond the
/// ones that earned it) is said, not counted as a disagreement.
fn second_stage_cell(a: &Arm, earned: &[(&'static str, Vec<&'static str>)]) -> String {
    let by_data: &[&str] = earned.iter().find(|(n, _)| *n == a.name).map_or(&[], |(_, d)| d);
    let planned = a.second_stage;
    if by_data.is_empty() && planned.is_empty() {
        return "–".to_string();
    }
    if planned.is_empty() {
        return format!(
            "DISAGREES: the sets earn it by {}, `arms.rs` plans none",
            by_data.join(", ")
        );
    }
    let unearned: Vec<&str> = planned.iter().copied().filter(|d| !by_data.contains(d)).collect();
    if !unearned.is_empty() {
        return format!(
            "DISAGREES: planned for {} but the sets do not earn it by that",
            unearned.join(", ")
        );
    }
    let extra: Vec<&str> = by_data.iter().copied().filter(|d| !planned.contains(d)).collect();
    let also = if extra.is_empty() {
        String::new()
    } else {
        format!("; in the paper's range after it too: {}", extra.join(", "))
    };
    format!(
        "earned by {}: every experiment x {SECOND_STAGE_SEEDS} seeds, a column of the map{also}",
        planned.join(", ")
    )
}

/// The page's answer in two sentences: how many divergences each arm
/// explains, and which are robust to every arm tried (the README quotes it).
pub fn summary(columns: &[Column<'_>]) -> String {
    let outcomes: Vec<(Divergence, Outcome)> = Divergence::ALL.iter().map(|&d| (d, outcome(d, columns))).collect();
    let names = |pick: &dyn Fn(&Outcome) -> bool| -> Vec<String> {
        outcomes
            .iter()
            .filter(|(_, o)| pick(o))
            .map(|(d, _)| format!("{d:?}"))
            .collect()
    };
    let list = |v: Vec<String>| if v.is_empty() { "none".to_string() } else { v.join(", ") };
    // Each arm that has runs, and those that have not all their planned runs.
    let mut ran: Vec<String> = Vec::new();
    let mut part: Vec<String> = Vec::new();
    for a in ARMS {
        let Some(c) = columns.iter().find(|c| c.arm.map(|x| x.name) == Some(a.name)) else {
            continue;
        };
        ran.push(format!("`{}`", a.name));
        let (have, planned) = runs_of(&a, c.evidence);
        if have < planned {
            part.push(format!("`{}` {have} of {planned}", a.name));
        }
    }
    let part = if part.is_empty() {
        String::new()
    } else {
        format!(
            "; {} of them in part (runs done of planned: {})",
            part.len(),
            part.join(", ")
        )
    };
    let explained: Vec<String> = outcomes
        .iter()
        .filter_map(|(d, o)| match o {
            Outcome::Explained(by) => Some(format!("{d:?} by {}", by.join(" and "))),
            _ => None,
        })
        .collect();
    format!(
        "{} of the study's {} arms have run ({}){part}. Of the five divergences between our numbers and the paper's, explained by an arm: {}; robust to every arm tried: {}; not tested yet: {}.",
        ran.len(),
        ARMS.len(),
        if ran.is_empty() { "none".to_string() } else { ran.join(", ") },
        list(explained),
        list(names(&|o| matches!(o, Outcome::Robust(_)))),
        list(names(&|o| matches!(o, Outcome::NotTested))),
    )
}

/// The closing sentence of one divergence, written from its [`Outcome`].
pub fn verdict(d: Divergence, columns: &[Column<'_>]) -> String {
    let (o, tried) = outcome_and_tried(d, columns);
    let names = |v: &[String]| v.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ");
    let with_hypothesis = |v: &[String]| -> Vec<String> {
        v.iter()
            .filter_map(|n| tried.iter().find(|a| a.name == n))
            .map(|a| format!("{} (`{}`)", a.hypothesis, a.name))
            .collect()
    };
    let all: Vec<String> = tried.iter().map(|a| a.name.to_string()).collect();
    match o {
        Outcome::NotTested => "Not tested yet: no arm has runs of this experiment.".to_string(),
        Outcome::Robust(v) => format!(
            "**Robust to every arm tried** ({}): none brings it into the paper's range.",
            names(&v)
        ),
        Outcome::NotADivergence(v) => format!(
            "In the paper's range under the defaults already, and under {}: not a divergence at these seeds.",
            with_hypothesis(&v).join(", ")
        ),
        Outcome::Explained(v) => format!(
            "**Explained by {}**: the arm brings it into the paper's range and the defaults do not (arms tried: {}).",
            with_hypothesis(&v).join(" and "),
            names(&all)
        ),
    }
}

/// The exact predictions ([`Arm::identical_to`]): for each such arm with
/// runs, how many of its Complex Matrix runs have the evaluation return of the
/// named setting's run of the same seed at every point the arm's set keeps.
pub fn exact_predictions(columns: &[Column<'_>]) -> Vec<String> {
    let e = Experiment::ComplexMatrix;
    let mut out = Vec::new();
    for c in columns {
        let Some(arm) = c.arm else { continue };
        let Some(target) = arm.identical_to else { continue };
        let Some(reference) = columns.iter().find(|r| r.arm.is_none() && r.label == target) else {
            continue;
        };
        let (mut same, mut total) = (0, 0);
        for u in UnitKind::PAPER.iter().chain([UnitKind::NoComm].iter()) {
            for run in c.evidence.seeds(e, *u) {
                total += 1;
                let theirs = reference.evidence.seeds(e, *u).iter().find(|r| r.seed == run.seed);
                let equal = theirs.is_some_and(|t| {
                    run.curve
                        .iter()
                        .all(|p| t.curve.iter().any(|q| q.0 == p.0 && q.1.to_bits() == p.1.to_bits()))
                });
                same += usize::from(equal);
            }
        }
        if total > 0 {
            out.push(format!(
                "`{}` (H5) on the Complex Matrix against `{target}`: {same} of {total} runs have the same evaluation return at every point ({}).",
                arm.name,
                if same == total { "the exact prediction holds" } else { "the exact prediction fails" }
            ));
        }
    }
    out
}

/// The arms table: each arm's flags, first stage, check and core-minutes.
fn arms_table(columns: &[Column<'_>]) -> String {
    let mut md = String::from(
        "\n## The arms\n\nThe error-correction check (D3, D4) is beyond the pre-registered plan, which ran that \
         game only in a second stage for an arm that brought a divergence into the paper's range; after the first \
         stages none had. So every arm that wrote predictions for D3 and D4 runs the error-correction game at 10 \
         seeds after its first stage, its predictions unchanged, except `h2-rllib-model`, whose RLlib-sized \
         networks make it several core-hours (`dialbits::experiments::arms::D3_D4_CHECK`). The second stage is \
         the plan's own rule: an arm that brings a divergence into the paper's range where the defaults do not \
         runs all four experiments at 10 seeds on the map's seven methods and is a column of \
         `analysis/claims_by_setting.md` (`dialbits::experiments::arms::Arm::plan`); the column below is \
         recomputed from the sets and set against the arms' code.\n\n\
         | arm | hypothesis | what | flags | first stage | check | second stage | core-minutes |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    let earned = earned(columns);
    let list = |stages: &[(Experiment, usize)]| -> String {
        let v: Vec<String> = stages
            .iter()
            .map(|(e, s)| format!("{} x {s} seeds", e.entry().name))
            .collect();
        if v.is_empty() {
            "–".to_string()
        } else {
            v.join(", ")
        }
    };
    for a in ARMS {
        let minutes = columns
            .iter()
            .find(|c| c.arm.map(|x| x.name) == Some(a.name))
            .map_or("not run yet".to_string(), |c| format!("{:.0}", c.core_minutes));
        let bits = a.bits.map_or(String::new(), |b| format!(" (bits {b})"));
        md.push_str(&format!(
            "| `{}` | {} | {} | `{}`{bits} | {} | {} | {} | {minutes} |\n",
            a.name,
            a.hypothesis,
            a.what,
            a.flags.join(" "),
            list(a.stages),
            list(a.checks),
            second_stage_cell(&a, &earned)
        ));
    }
    md
}

/// The whole page from its rows (the map's settings first, as references,
/// then the arms that have runs) and the arms that have none yet.
pub fn page(columns: &[Column<'_>], missing: &[&str]) -> String {
    let mut md = String::from(
        "# Why our numbers differ from the paper's: the divergence study\n\n\
         Generated by `cargo run --bin claims_by_setting` from the published run sets alone \
         (`analysis/runs/`). The hypotheses, their arms and their predictions were committed before any of \
         the arms' runs: `analysis/divergences/hypotheses.md`. Each cell is the median over seeds and, in \
         brackets, its 95% bootstrap interval (2,000 resamples of the seeds). An arm **explains** a \
         divergence when it brings the measure into the paper's range and the defaults do not.\n\n",
    );
    md.push_str(&format!("## The answer\n\n{}\n\n", summary(columns)));
    for d in Divergence::ALL {
        md.push_str(&format!("- {}: {}\n", d.title(), verdict(d, columns)));
    }
    for d in Divergence::ALL {
        md.push_str(&format!("\n## {}\n\n{}\n\n", d.title(), d.rule()));
        let headers = d.headers();
        md.push_str("| row | seeds |");
        for h in &headers {
            md.push_str(&format!(" {h} |"));
        }
        md.push_str(" in the paper's range | predicted |\n|---|---|");
        md.push_str(&"---|".repeat(headers.len() + 2));
        md.push('\n');
        let mut any = false;
        for c in columns {
            let Some(m) = d.measure(c.evidence, &c.label) else {
                continue;
            };
            any = true;
            let seeds = c.evidence.seeds(d.experiment(), UnitKind::Ste).len();
            md.push_str(&format!("| {} | {seeds} |", c.label));
            for cell in &m.cells {
                md.push_str(&format!(" {cell} |"));
            }
            let predicted = c.arm.map_or("(reference)", |a| a.predicted[d.index()]);
            md.push_str(&format!(" {} | {predicted} |\n", if m.in_range { "yes" } else { "no" }));
        }
        if !any {
            md.push_str("| (no runs of this experiment yet) | | |\n");
        }
        md.push_str(&format!("\n{}\n", verdict(d, columns)));
    }
    let exact = exact_predictions(columns);
    if !exact.is_empty() {
        md.push_str("\n## Exact predictions\n\n");
        for line in exact {
            md.push_str(&format!("- {line}\n"));
        }
    }
    md.push_str(&arms_table(columns));
    if !missing.is_empty() {
        md.push_str(&format!(
            "\nNot run yet: {}. Train one with `cargo run --bin claims_by_setting -- --train --arms <arm>` (resumable).\n",
            missing.iter().map(|m| format!("`{m}`")).collect::<Vec<_>>().join(", ")
        ));
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reports::claims::SeedRun;
    use std::sync::Arc;

    fn cell(ev: &mut Evidence, e: Experiment, u: UnitKind, scores: &[f64], peaks: &[f64]) {
        let runs = scores
            .iter()
            .zip(peaks)
            .enumerate()
            .map(|(s, (&score, &peak))| {
                Arc::new(SeedRun::new(
                    s,
                    vec![(100, score), (1000, score)],
                    vec![peak / 2.0, peak],
                ))
            })
            .collect();
        ev.cells
            .insert((e.entry().name.to_string(), u.name().to_string()), runs);
    }

    /// A Complex Matrix at the paper's amplitudes (inside D1's range) and one
    /// at ten times them (outside), three seeds of each paper unit.
    fn inside_and_outside() -> (Evidence, Evidence) {
        let mut inside = Evidence::default();
        let mut outside = Evidence::default();
        for (u, p) in PAPER_AMPLITUDE {
            cell(&mut inside, Experiment::ComplexMatrix, u, &[4.9; 3], &[p; 3]);
            cell(&mut outside, Experiment::ComplexMatrix, u, &[4.9; 3], &[10.0 * p; 3]);
        }
        (inside, outside)
    }

    fn col<'a>(label: &str, arm: Option<Arm>, evidence: &'a Evidence) -> Column<'a> {
        Column {
            label: label.to_string(),
            arm,
            evidence,
            core_minutes: 1.0,
        }
    }

    /// A Complex Matrix whose peaks are the paper's is in D1's range; one
    /// unit at twice its reading is not; D2 wants STE alone at the top.
    #[test]
    fn d1_and_d2_read_the_paper_ranges() {
        let mut ev = Evidence::default();
        for (u, p) in PAPER_AMPLITUDE {
            let score = if u == UnitKind::Ste { 4.97 } else { 4.6 };
            cell(&mut ev, Experiment::ComplexMatrix, u, &[score; 5], &[p; 5]);
        }
        assert!(Divergence::D1.measure(&ev, "t").unwrap().in_range);
        assert!(Divergence::D2.measure(&ev, "t").unwrap().in_range);
        cell(&mut ev, Experiment::ComplexMatrix, UnitKind::Gs, &[4.95; 5], &[3.7; 5]);
        assert!(
            !Divergence::D1.measure(&ev, "t").unwrap().in_range,
            "GS at 3.7 > 1.8 x 1.5"
        );
        assert!(!Divergence::D2.measure(&ev, "t").unwrap().in_range, "GS near 5 too");
        assert!(Divergence::D3.measure(&ev, "t").is_none(), "no error-correction runs");
    }

    /// The closing sentence: explained when an arm is inside and the
    /// defaults are not; robust when no arm is; untested without arms.
    #[test]
    fn the_verdict_follows_the_numbers() {
        let (inside, outside) = inside_and_outside();
        let defaults = col("defaults (20 seeds)", None, &outside);
        assert!(verdict(Divergence::D1, std::slice::from_ref(&defaults)).starts_with("Not tested yet"));
        let a = ARMS[0];
        let explained = verdict(
            Divergence::D1,
            &[
                col("defaults (20 seeds)", None, &outside),
                col(a.name, Some(a), &inside),
            ],
        );
        assert!(explained.contains("Explained by H1 (`h1-lr1e-4`)**"), "{explained}");
        let rows = [
            col("defaults (20 seeds)", None, &outside),
            col(a.name, Some(a), &inside),
        ];
        assert_eq!(
            outcome(Divergence::D1, &rows),
            Outcome::Explained(vec!["h1-lr1e-4".into()])
        );
        assert_eq!(outcome(Divergence::D5, &rows), Outcome::NotTested);
        let s = summary(&rows);
        // Five units at 3 seeds of the arm's 10 x 6 Complex Matrix runs and
        // 10 x 6 error-correction check: a part, and said so.
        assert!(
            s.starts_with("1 of the study's 13 arms have run (`h1-lr1e-4`); 1 of them in part (runs done of planned: `h1-lr1e-4` 15 of 120)."),
            "{s}"
        );
        assert_eq!(runs_of(&a, &inside), (15, 120));
        assert!(
            s.contains("explained by an arm: D1 by h1-lr1e-4; robust to every arm tried: D2"),
            "{s}"
        );
        let robust = verdict(
            Divergence::D1,
            &[
                col("defaults (20 seeds)", None, &outside),
                col(a.name, Some(a), &outside),
            ],
        );
        assert!(robust.contains("Robust to every arm tried** (`h1-lr1e-4`)"), "{robust}");
    }

    /// The second-stage cell recomputes the rule from the rows and names a
    /// disagreement with the arms' code either way: an arm the rows earn a
    /// stage that `arms.rs` does not plan, and one planned the rows do not earn.
    #[test]
    fn the_second_stage_is_recomputed_and_a_disagreement_named() {
        let (inside, outside) = inside_and_outside();
        let (h1, h7) = (by_name_or_panic("h1-lr1e-4"), by_name_or_panic("h7-adam-eps1e-4"));
        let rows = [
            col("defaults", None, &outside),
            col(h1.name, Some(h1), &inside),
            col(h7.name, Some(h7), &outside),
        ];
        assert_eq!(earned(&rows), vec![("h1-lr1e-4", vec!["D1"])]);
        let e = earned(&rows);
        assert!(second_stage_cell(&h1, &e).starts_with("DISAGREES: the sets earn it by D1, `arms.rs` plans none"));
        assert!(second_stage_cell(&h7, &e).starts_with("DISAGREES: planned for D4"));
        // A divergence the second stage's runs bring in is said, not a disagreement.
        let both = [("h1-lr1e-4", vec!["D1", "D5"])];
        let cell = second_stage_cell(
            &Arm {
                second_stage: &["D1"],
                ..h1
            },
            &both,
        );
        assert!(
            cell.ends_with("a column of the map; in the paper's range after it too: D5"),
            "{cell}"
        );
        let agreed = Arm {
            second_stage: &["D1"],
            ..h1
        };
        assert!(second_stage_cell(&agreed, &e).starts_with("earned by D1: every experiment x 10 seeds"));
        assert_eq!(second_stage_cell(&by_name_or_panic("h4-sgd-momentum"), &e), "–");
        // A planned second stage counts its whole plan: 4 experiments x 7 methods x 10 seeds.
        assert_eq!(runs_of(&h7, &inside), (15, 280));
    }

    /// H5's exact prediction is checked return for return at the points the
    /// arm keeps: the same curves hold it, one changed return fails it.
    #[test]
    fn an_exact_prediction_compares_every_return() {
        let h5 = by_name_or_panic("h5-rllib-soft");
        let mut reference = Evidence::default();
        for u in [UnitKind::Dru, UnitKind::Ste] {
            cell(&mut reference, Experiment::ComplexMatrix, u, &[4.5, 4.7], &[1.0, 2.0]);
        }
        let same = reference.clone();
        let mut other = reference.clone();
        cell(
            &mut other,
            Experiment::ComplexMatrix,
            UnitKind::Ste,
            &[4.5, 4.71],
            &[1.0, 2.0],
        );
        let holds = exact_predictions(&[col("rllib", None, &reference), col("`h5`", Some(h5), &same)]);
        assert!(
            holds[0].contains("4 of 4 runs") && holds[0].contains("holds"),
            "{holds:?}"
        );
        let fails = exact_predictions(&[col("rllib", None, &reference), col("`h5`", Some(h5), &other)]);
        assert!(
            fails[0].contains("3 of 4 runs") && fails[0].contains("fails"),
            "{fails:?}"
        );
    }

    fn by_name_or_panic(name: &str) -> Arm {
        crate::experiments::arms::by_name(name).unwrap()
    }

    /// The bootstrap interval holds the median and is reproducible.
    #[test]
    fn estimates_are_deterministic_and_bracket_the_median() {
        let v = [1.0, 2.0, 3.0, 4.0, 10.0];
        let a = Estimate::of(&v, median, &["x"]);
        assert_eq!(a, Estimate::of(&v, median, &["x"]));
        assert_eq!(a.value, 3.0);
        assert!(a.lo <= 3.0 && a.hi >= 3.0 && a.lo >= 1.0 && a.hi <= 10.0, "{a:?}");
    }
}
