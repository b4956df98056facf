//! The book's result sentences, generated: what each experiment's table
//! says and how each claim was decided, from Table 4's rows and the claims'
//! judgements. `table4` writes them to `findings.md` beside Table 4; the
//! book's Results page quotes the file between markers and `tests/readme.rs` checks that
//! the two are equal, so the prose cannot drift from the tables.

use crate::communication::units::UnitKind;
use crate::experiments::registry::{table_rank, Experiment};
use crate::reports::analysis::Table4Row;
use crate::reports::claims::{Evidence, Judgement};

fn label(unit: &str) -> String {
    UnitKind::from_name(unit).map_or_else(|_| unit.to_string(), |u| u.label().to_string())
}

fn title(experiment: &str) -> String {
    Experiment::from_name(experiment).map_or_else(|| experiment.to_string(), |e| e.entry().title.to_string())
}

fn digits(experiment: &str) -> usize {
    if experiment == "speaker_listener" {
        1
    } else {
        3
    }
}

/// A row's score: the mean of its seeds' scores.
fn mean_score(r: &Table4Row) -> f64 {
    r.scores.iter().sum::<f64>() / r.scores.len().max(1) as f64
}

/// One sentence per experiment: the paper's units best to worst with their
/// scores (mean of the per-seed scores), the baselines, and how many seeds of
/// the continuous baseline stay at the no-comm level.
fn experiment_line(experiment: &str, rows: &[&Table4Row], evidence: &Evidence) -> String {
    let d = digits(experiment);
    let score = mean_score;
    // The rows of the units `keep` accepts, best first, and their list.
    let best_first = |keep: &dyn Fn(UnitKind) -> bool| {
        let mut kept: Vec<&&Table4Row> = rows
            .iter()
            .filter(|r| UnitKind::from_name(&r.unit).is_ok_and(keep))
            .collect();
        kept.sort_by(|a, b| score(b).total_cmp(&score(a)));
        let list = kept
            .iter()
            .map(|r| format!("{} {:.d$}", label(&r.unit), score(r)))
            .collect::<Vec<_>>()
            .join(", ");
        (kept, list)
    };
    let (paper, paper_list) = best_first(&|u| UnitKind::PAPER.contains(&u));
    // Methods beyond the paper's units and the baselines (the score-function
    // estimator, a researcher's own unit).
    let (beyond, beyond_list) = best_first(&|u| !UnitKind::PAPER.contains(&u) && !u.is_baseline());
    let mut s = format!("- **{}** ({}):", title(experiment), seeds_text(rows));
    if !paper.is_empty() {
        s.push_str(&format!(" the paper's units best to worst {paper_list}"));
    }
    if !beyond.is_empty() {
        s.push_str(&format!("; beyond the paper {beyond_list}"));
    }
    let floor = rows.iter().find(|r| r.unit == UnitKind::NoComm.name());
    let ceiling = rows.iter().find(|r| r.unit == UnitKind::Continuous.name());
    if let Some(f) = floor {
        s.push_str(&format!("; no-comm {:.d$}", score(f)));
    }
    if let Some(c) = ceiling {
        s.push_str(&format!("; continuous {:.d$}", score(c)));
        if let Some(f) = floor {
            // A continuous seed "stays at the no-comm level" within a tenth of
            // the span from the floor to the experiment's best return.
            let best = crate::experiments::registry::best_return(experiment).unwrap_or(f64::NAN);
            let near = score(f) + 0.1 * (best - score(f));
            let stuck = c.scores.iter().filter(|&&x| x < near).count();
            s.push_str(&format!(
                " ({stuck} of its {} stuck near no-comm: below {:.d$}, a tenth of the way from no-comm to the best return {best})",
                seeds_count(c.scores.len()),
                near
            ));
        }
    }
    if let Some(top) = paper.first() {
        let of = if paper.len() < UnitKind::PAPER.len() {
            format!("the {} of the paper's units with runs", paper.len())
        } else {
            "the paper's units".to_string()
        };
        s.push_str(&format!(
            ". The best of {of} is {} ({:.d$})",
            label(&top.unit),
            score(top)
        ));
    }
    if let Some(f) = floor {
        s.push_str(&speed_sentence(experiment, rows, score(f), evidence));
        s.push_str(&oracle_sentence(experiment, rows, score(f)));
    }
    s.push_str(".\n");
    s
}

/// "1 seed", "5 seeds".
fn seeds_count(n: usize) -> String {
    format!("{n} {}", if n == 1 { "seed" } else { "seeds" })
}

/// "5 seeds", or their range "3-5 seeds" where the rows' seed counts differ.
pub(crate) fn seeds_span(rows: &[&Table4Row]) -> String {
    let most = rows.iter().map(|r| r.seeds).max().unwrap_or(0);
    let least = rows.iter().map(|r| r.seeds).min().unwrap_or(0);
    if least == most {
        seeds_count(most)
    } else {
        format!("{least}-{most} seeds")
    }
}

/// "5 seeds per unit", or the range while a set is still training.
fn seeds_text(rows: &[&Table4Row]) -> String {
    let still = if rows.windows(2).all(|w| w[0].seeds == w[1].seeds) {
        ""
    } else {
        ", still training"
    };
    format!("{} per unit{still}", seeds_span(rows))
}

/// A seed reaches the oracle when its final score is at least this share of
/// the oracle's return. Greedy evaluation is deterministic and the score
/// divides by the oracle's reward on the same episodes, so a protocol as good
/// as the oracle's scores exactly 1; the 1% allows a few episodes lost in the
/// final 10%'s evaluations (a lost episode costs about 0.1% of the score at
/// n = 4: 80 evaluations of 32 episodes; 0.15% at n = 3: 50 of 32).
pub const ORACLE_REACHED: f64 = 0.99;

/// Where the best return is an oracle's: how much of the gap from no-comm to
/// the oracle each unit closes (mean of its seeds' scores), how many of its
/// seeds reach the oracle, and which units reach it on every seed.
fn oracle_sentence(experiment: &str, rows: &[&Table4Row], floor: f64) -> String {
    let Some(e) = Experiment::from_name(experiment).filter(|e| e.entry().best_is_oracle) else {
        return String::new();
    };
    let best = e.entry().best_return;
    let score = mean_score;
    let mut units: Vec<&&Table4Row> = rows.iter().filter(|r| r.unit != UnitKind::NoComm.name()).collect();
    if units.is_empty() {
        return String::new();
    }
    units.sort_by(|a, b| score(b).total_cmp(&score(a)).then_with(|| a.unit.cmp(&b.unit)));
    let reached = |r: &Table4Row| r.scores.iter().filter(|&&x| x >= ORACLE_REACHED * best).count();
    let list: Vec<String> = units
        .iter()
        .map(|r| {
            let share = gap_share(100.0 * (score(r) - floor) / (best - floor));
            // A unit that ends below no-comm "closes" a negative share: say so.
            let below = if share.starts_with('-') { ", below no-comm" } else { "" };
            format!(
                "{} {share} ({} of {}{below})",
                label(&r.unit),
                reached(r),
                r.scores.len()
            )
        })
        .collect();
    let every: Vec<String> = units
        .iter()
        .filter(|r| !r.scores.is_empty() && reached(r) == r.scores.len())
        .map(|r| label(&r.unit))
        .collect();
    let verdict = if every.is_empty() {
        "no unit reaches it on every seed".to_string()
    } else {
        format!("on every seed: {}", every.join(", "))
    };
    format!(
        ". Share of the gap from no-comm to the oracle ({best}) each closes, and its seeds at the oracle (a final score >= {ORACLE_REACHED} of it): {}; {verdict}",
        list.join(", ")
    )
}

/// A share of the gap in percent: whole percents, one decimal under 1% (so
/// that a unit just below no-comm reads "-0.3%", not "-0%"); a share that
/// rounds to zero is 0, never "-0.0%".
fn gap_share(percent: f64) -> String {
    let p = if percent.abs() < 0.05 { 0.0 } else { percent };
    if p.abs() >= 0.95 {
        format!("{p:.0}%")
    } else {
        format!("{p:.1}%")
    }
}

/// How fast each unit learns: the first evaluated iteration at which its
/// mean curve over seeds reaches halfway from the no-comm score to the
/// experiment's best return, fastest first, then those that never do.
fn speed_sentence(experiment: &str, rows: &[&Table4Row], floor: f64, evidence: &Evidence) -> String {
    let (Some(e), Some(best)) = (
        Experiment::from_name(experiment),
        crate::experiments::registry::best_return(experiment),
    ) else {
        return String::new();
    };
    let half = floor + 0.5 * (best - floor);
    let mut reached: Vec<(usize, UnitKind)> = Vec::new();
    let mut never: Vec<UnitKind> = Vec::new();
    for u in rows.iter().filter_map(|r| UnitKind::from_name(&r.unit).ok()) {
        if u == UnitKind::NoComm {
            continue;
        }
        let curve = evidence.mean_curve(e, u);
        if curve.is_empty() {
            continue;
        }
        match curve.iter().find(|p| p.1 >= half) {
            Some(p) => reached.push((p.0, u)),
            None => never.push(u),
        }
    }
    if reached.is_empty() && never.is_empty() {
        return String::new();
    }
    reached.sort();
    let d = digits(experiment);
    let mut s = format!(". Halfway from no-comm to the best return ({half:.d$}),");
    let list: Vec<String> = reached.iter().map(|(i, u)| format!("{} {i}", u.label())).collect();
    if !list.is_empty() {
        s.push_str(&format!(
            " the mean curve over seeds first reaches it at iteration: {}",
            list.join(", ")
        ));
    }
    if !never.is_empty() {
        let names: Vec<&str> = never.iter().map(|u| u.label()).collect();
        s.push_str(&if list.is_empty() {
            format!(" no unit's mean curve over seeds reaches it: {}", names.join(", "))
        } else {
            format!("; never: {}", names.join(", "))
        });
    }
    s
}

/// The findings: one line per experiment, then one per claim.
pub fn findings(rows: &[Table4Row], judgements: &[Judgement], evidence: &Evidence) -> String {
    let mut experiments: Vec<&str> = rows.iter().map(|r| r.experiment.as_str()).collect();
    experiments.dedup();
    experiments.sort_by_key(|e| (table_rank(e), e.to_string()));
    experiments.dedup();
    // The paper's experiments, then (a block of their own, which the README
    // quotes) those beyond the paper, then the claims.
    let mut s = String::new();
    let beyond = |e: &str| Experiment::from_name(e).is_none_or(|x| !Experiment::PAPER.contains(&x));
    for block in [false, true] {
        let mut any = false;
        for &e in experiments.iter().filter(|e| beyond(e) == block) {
            let cell: Vec<&Table4Row> = rows.iter().filter(|r| r.experiment == e).collect();
            s.push_str(&experiment_line(e, &cell, evidence));
            any = true;
        }
        if any {
            s.push('\n');
        }
    }
    for j in judgements {
        s.push_str(&format!("- Claim {}: **{}**", j.id, j.verdict_text()));
        if !j.parts.is_empty() {
            s.push_str(" (");
            s.push_str(
                &j.parts
                    .iter()
                    .map(|p| {
                        format!(
                            "{}: {} at {}",
                            p.what,
                            p.verdict.label(),
                            crate::reports::claims::share_text(p.verdict, p.share)
                        )
                    })
                    .collect::<Vec<_>>()
                    .join("; "),
            );
            s.push(')');
        }
        s.push_str(".\n");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reports::claims::SeedRun;
    use std::sync::Arc;

    fn row(unit: &str, score: f64) -> Table4Row {
        Table4Row {
            experiment: "switch_riddle".into(),
            unit: unit.into(),
            mean: score,
            std: 0.0,
            iqm: score,
            ci: (score, score),
            seeds: 1,
            scores: vec![score],
            iterations: 400,
            points: 4,
            message_entropy: 0.0,
            speaker_consistency: 0.0,
            causal_influence: 0.0,
            mechanism: Default::default(),
        }
    }

    #[test]
    fn the_speed_sentence_lists_who_reaches_halfway_first_and_who_never_does() {
        // no-comm 0.7, best 1: halfway is 0.85.
        let curves = [
            ("dru", vec![0.7, 0.9, 1.0, 1.0]),
            ("rial", vec![0.7, 0.8, 0.84, 0.86]),
            ("ste", vec![0.7, 0.7, 0.8, 0.8]),
            ("no-comm", vec![0.7; 4]),
        ];
        let mut evidence = Evidence::default();
        let mut rows = Vec::new();
        for (unit, c) in curves {
            let curve: Vec<(usize, f64)> = c.iter().enumerate().map(|(i, &v)| ((i + 1) * 100, v)).collect();
            let run = SeedRun::new(0, curve, vec![0.0; 4]);
            rows.push(row(unit, run.score));
            evidence
                .cells
                .insert(("switch_riddle".into(), unit.into()), vec![Arc::new(run)]);
        }
        let refs: Vec<&Table4Row> = rows.iter().collect();
        let s = speed_sentence("switch_riddle", &refs, 0.7, &evidence);
        assert!(s.contains("(0.850)"), "{s}");
        assert!(s.contains("DRU 200, RIAL 400; never: STE"), "{s}");
        assert!(!s.contains("No comm"), "{s}");
        let slow: Vec<&Table4Row> = rows.iter().filter(|r| r.unit == "ste" || r.unit == "no-comm").collect();
        let s = speed_sentence("switch_riddle", &slow, 0.7, &evidence);
        assert!(
            s.ends_with("(0.850), no unit's mean curve over seeds reaches it: STE"),
            "{s}"
        );
    }

    #[test]
    fn the_oracle_sentence_says_how_far_each_unit_gets_and_who_reaches_it() {
        let mut dru = row("dru", 1.0);
        dru.scores = vec![1.0, 0.995];
        let mut ste = row("ste", 0.85);
        ste.scores = vec![1.0, 0.7];
        let mut gs = row("gs", 0.4);
        gs.scores = vec![0.4];
        let rows = [dru, ste, gs, row("no-comm", 0.7)];
        let refs: Vec<&Table4Row> = rows.iter().collect();
        let s = oracle_sentence("switch_riddle", &refs, 0.7);
        // DRU: mean 0.9975 closes 99% of 0.7 -> 1; STE: 0.85, 50%; GS
        // ends below no-comm: -100%, and the sentence says why it is negative.
        assert!(
            s.contains("DRU 99% (2 of 2), STE 50% (1 of 2), GS -100% (0 of 1, below no-comm)"),
            "{s}"
        );
        assert!(s.ends_with("on every seed: DRU"), "{s}");
        assert!(!s.contains("No comm"), "{s}");
        // Just below no-comm: a decimal, and the sign agrees with the words.
        assert_eq!(gap_share(-0.3), "-0.3%");
        assert_eq!(gap_share(-0.01), "0.0%");
        assert_eq!(gap_share(0.96), "1%");
        assert_eq!(gap_share(-142.4), "-142%");
        let mut st_gs = row("st-gs", 0.699);
        st_gs.scores = vec![0.699];
        let near = [st_gs, row("no-comm", 0.7)];
        let refs: Vec<&Table4Row> = near.iter().collect();
        let s = oracle_sentence("switch_riddle", &refs, 0.7);
        assert!(s.contains("ST-GS -0.3% (0 of 1, below no-comm)"), "{s}");
        let refs: Vec<&Table4Row> = rows[1..].iter().collect();
        assert!(oracle_sentence("switch_riddle", &refs, 0.7).ends_with("no unit reaches it on every seed"));
        // Only where the best return is an oracle's.
        assert_eq!(oracle_sentence("complex_matrix", &refs, 0.7), "");
    }

    #[test]
    fn a_set_still_training_says_so() {
        let mut five = row("dru", 1.0);
        five.seeds = 5;
        let (one, other) = (row("ste", 1.0), row("gs", 1.0));
        assert_eq!(seeds_text(&[&five, &one]), "1-5 seeds per unit, still training");
        assert_eq!(seeds_text(&[&one, &other]), "1 seed per unit");
        assert_eq!(seeds_text(&[&five]), "5 seeds per unit");
    }
}
