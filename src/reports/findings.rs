//! The book's result sentences, generated: what each experiment's table
//! says and how each claim was decided, from Table 4's rows and the claims'
//! judgements. `table4` writes them to `findings.md` beside Table 4; the
//! book's Results page quotes the file between markers and `tests/readme.rs` checks that
//! the two are equal, so the prose cannot drift from the tables.

use crate::communication::units::UnitKind;
use crate::experiments::registry::{table_rank, Experiment};
use crate::reports::analysis::Table4Row;
use crate::reports::claims::Judgement;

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
fn experiment_line(experiment: &str, rows: &[&Table4Row]) -> String {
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
    s.push_str(".\n");
    s
}

/// The findings: one line per experiment, then one per claim.
pub fn findings(rows: &[Table4Row], judgements: &[Judgement]) -> String {
    let mut experiments: Vec<&str> = rows.iter().map(|r| r.experiment.as_str()).collect();
    experiments.dedup();
    experiments.sort_by_key(|e| (table_rank(e), e.to_string()));
    experiments.dedup();
    let mut s = String::new();
    for e in experiments {
        let cell: Vec<&Table4Row> = rows.iter().filter(|r| r.experiment == e).collect();
        s.push_str(&experiment_line(e, &cell));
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
