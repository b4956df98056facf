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

/// One sentence per experiment: the paper's units best to worst with their
/// scores (mean of the per-seed scores), the baselines, and how many seeds of
/// the continuous baseline stay at the no-comm level.
fn experiment_line(experiment: &str, rows: &[&Table4Row], evidence: &Evidence) -> String {
    let d = digits(experiment);
    let score = |r: &Table4Row| r.scores.iter().sum::<f64>() / r.scores.len().max(1) as f64;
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
    let seeds = rows.iter().map(|r| r.seeds).max().unwrap_or(0);
    let mut s = format!("- **{}** ({seeds} seeds per unit):", title(experiment));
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
                " ({stuck} of its {} seeds below {:.d$}, a tenth of the way from no-comm to the best return {best})",
                c.scores.len(),
                near
            ));
        }
    }
    if let Some(top) = paper.first() {
        s.push_str(&format!(
            ". The best of the paper's units is {} ({:.d$})",
            label(&top.unit),
            score(top)
        ));
    }
    if let Some(f) = floor {
        s.push_str(&speed_sentence(experiment, rows, score(f), evidence));
    }
    s.push_str(".\n");
    s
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
    let mut s =
        format!(". Halfway from no-comm to the best return ({half:.d$}), the mean curve over seeds first at iteration");
    let list: Vec<String> = reached.iter().map(|(i, u)| format!("{} {i}", u.label())).collect();
    if !list.is_empty() {
        s.push_str(&format!(" {}", list.join(", ")));
    }
    if !never.is_empty() {
        let names: Vec<&str> = never.iter().map(|u| u.label()).collect();
        s.push_str(&format!(
            "{}never: {}",
            if list.is_empty() { " " } else { "; " },
            names.join(", ")
        ));
    }
    s
}

/// The findings: one line per experiment, then one per claim.
pub fn findings(rows: &[Table4Row], judgements: &[Judgement], evidence: &Evidence) -> String {
    let mut experiments: Vec<&str> = rows.iter().map(|r| r.experiment.as_str()).collect();
    experiments.dedup();
    experiments.sort_by_key(|e| (table_rank(e), e.to_string()));
    experiments.dedup();
    let mut s = String::new();
    for e in experiments {
        let cell: Vec<&Table4Row> = rows.iter().filter(|r| r.experiment == e).collect();
        s.push_str(&experiment_line(e, &cell, evidence));
    }
    s.push('\n');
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
    }
}
