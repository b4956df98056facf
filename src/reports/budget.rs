//! Each claim over the optimisation budget, from the committed runs alone.
//!
//! Nothing in a run depends on its total budget (epsilon decays over a fixed
//! 5k iterations, the units' parameters are constant), so a run cut at a
//! share of its experiment's budget is a run with that budget. For each
//! learning-rate column (the sets that differ from the defaults only in
//! `--lr`) and each share of the paper's budgets, every claim is judged on
//! the runs cut there, its iteration windows ("STE near 5 after about 5k")
//! scaled by the same share, since the hypothesis is that the paper's
//! iteration is another amount of work than ours. The page
//! (`analysis/budget.md`) gives one table per claim (the shares of the
//! resamples in which it holds) and the cells where the most claims hold
//! together; `analysis/figures/budget_heatmaps.png` draws the tables
//! ([`heatmaps`]).

use std::sync::Arc;

use crate::experiments::registry::Experiment;
use crate::reports::claims::controls::SdReading;
use crate::reports::claims::{judge, rules, table4_text, Evidence, Judgement, SeedRun, Verdict};

/// The budgets, in percent of each experiment's paper budget.
pub const PERCENTS: [usize; 10] = [10, 20, 30, 40, 50, 60, 70, 80, 90, 100];

/// The evidence with every run cut at `percent` of its experiment's budget
/// (evaluation points at iterations up to that), the claims' windows scaled
/// by the same share. Final protocols are kept only at 100%: a cut run has
/// none, so the claim on them is not judged there.
pub fn truncated(ev: &Evidence, percent: usize) -> Evidence {
    let f = percent as f64 / 100.0;
    let cells = ev
        .cells
        .iter()
        .map(|((exp, unit), runs)| {
            let budget = Experiment::from_name(exp).map_or(f64::INFINITY, |e| e.entry().iterations as f64);
            let cut = f * budget;
            let runs = runs
                .iter()
                .map(|r| {
                    if percent >= 100 {
                        return r.clone();
                    }
                    let (curve, amplitude): (Vec<(usize, f64)>, Vec<f64>) = r
                        .curve
                        .iter()
                        .zip(&r.amplitude)
                        .filter(|(p, _)| p.0 as f64 <= cut)
                        .map(|(p, a)| (*p, *a))
                        .unzip();
                    Arc::new(SeedRun::new(r.seed, curve, amplitude))
                })
                .collect();
            ((exp.clone(), unit.clone()), runs)
        })
        .collect();
    Evidence {
        cells,
        responses: ev.responses.clone(),
        response_draws: ev.response_draws,
        time_scale: Some(f),
    }
}

/// Whether claim `id` can be judged on runs cut short: the protocols' claim
/// needs the final protocol, and the units' own claim does not train.
pub fn judged_when_cut(id: &str) -> bool {
    id != "7" && !rules::UNITS_ALONE.contains(&id)
}

/// The paper's own shares for claim `id`: on its Table 4 parts under each
/// reading of its std, as "70% / 100%" ("figure description only" when it
/// has no Table 4 part, "-" when there is no such claim).
fn paper_share(paper: &[(SdReading, Vec<Judgement>)], id: &str) -> String {
    let found: Vec<&Judgement> = paper
        .iter()
        .filter_map(|(_, js)| js.iter().find(|p| p.id == id))
        .collect();
    match found.first() {
        None => "-".to_string(),
        // Whether a claim has Table 4 parts does not depend on the reading.
        Some(p) if p.table4.is_none() => table4_text(p),
        Some(_) => found
            .iter()
            .map(|p| p.table4.map_or("-".to_string(), |t| format!("{:.0}%", 100.0 * t.share)))
            .collect::<Vec<_>>()
            .join(" / "),
    }
}

/// The readings of the paper's std, as the page names them ("std across seeds / std pooled ...").
fn readings_label(paper: &[(SdReading, Vec<Judgement>)]) -> String {
    paper.iter().map(|(r, _)| r.label()).collect::<Vec<_>>().join(" / ")
}

/// One row of the heatmaps: a learning rate and its judgements at each budget.
pub struct Row {
    /// The row's label (the learning rate and its set).
    pub label: String,
    /// The judgements at each of [`PERCENTS`].
    pub judged: Vec<Vec<Judgement>>,
}

/// Judges `ev` at every budget of [`PERCENTS`].
pub fn rows_of(label: String, ev: &Evidence) -> Row {
    Row {
        label,
        judged: PERCENTS.iter().map(|&p| judge(&truncated(ev, p))).collect(),
    }
}

/// A cell's text: the share, bold where the claim holds; "-" not judged.
fn cell(j: &Judgement, percent: usize) -> String {
    if j.verdict == Verdict::NotJudged || (percent < 100 && !judged_when_cut(j.id)) {
        return "-".to_string();
    }
    let share = format!("{:.0}%", 100.0 * j.share);
    if j.verdict == Verdict::Holds {
        format!("**{share}**")
    } else {
        share
    }
}

/// How many claims judged on cut runs hold at one budget of one row.
fn holding(judged: &[Judgement], percent: usize) -> Vec<&'static str> {
    judged
        .iter()
        .filter(|j| j.verdict == Verdict::Holds && (percent == 100 || judged_when_cut(j.id)))
        .filter(|j| rules::counted(j.id))
        .map(|j| j.id)
        .collect()
}

/// The page: one table per claim (rows the learning rates, columns the
/// budgets, the paper's own share beside it), then the cells where the
/// most claims hold together.
pub fn page(rows: &[Row], paper: &[(SdReading, Vec<Judgement>)]) -> String {
    let mut md = String::from(
        "# The claims over the optimisation budget\n\n\
         Generated by `cargo run --bin claims_by_setting` from the published run sets alone. Each row is a \
         learning rate (a set that differs from the defaults only in `--lr`); each column a budget, in percent \
         of the paper's (the Complex Matrix's 100k, the Simple Matrix's 80k, the error-correction game's 50k, \
         the speaker-listener's 20k iterations): every run cut there, Table 4's score its final 10% before the \
         cut, and the claims' iteration windows (claim 2's \"after about 5k\", \"until about 15k\") scaled by \
         the same share. A cell is the share of the 2,000 bootstrap resamples in which the whole claim holds, \
         **bold** where it holds (>= 95%); `-`: not judged (no runs of a unit the claim names, or the final \
         protocols claim 7 reads, which a cut run does not have). Claim 8 (the units alone) does not depend on \
         training and is left out.\n\n",
    );
    let Some(first) = rows.first().and_then(|r| r.judged.first()) else {
        md.push_str("No learning-rate sets are published yet.\n");
        return md;
    };
    for (i, claim) in first.iter().enumerate() {
        if rules::UNITS_ALONE.contains(&claim.id) {
            continue;
        }
        let paper_share = paper_share(paper, claim.id);
        let title = if claim.id == rules::LATER {
            "The 2023 finding (beside the claims, not counted among them)".to_string()
        } else {
            format!("Claim {}", claim.id)
        };
        md.push_str(&format!(
            "## {title}\n\nThe paper's own Table 4 ({}): {paper_share}.\n\n| lr |",
            readings_label(paper)
        ));
        for p in PERCENTS {
            md.push_str(&format!(" {p}% |"));
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(PERCENTS.len()));
        md.push('\n');
        for r in rows {
            md.push_str(&format!("| {} |", r.label));
            for (k, &p) in PERCENTS.iter().enumerate() {
                md.push_str(&format!(" {} |", cell(&r.judged[k][i], p)));
            }
            md.push('\n');
        }
        md.push('\n');
    }
    let mut best: Vec<(usize, &str, usize, Vec<&str>)> = Vec::new();
    for r in rows {
        for (k, &p) in PERCENTS.iter().enumerate() {
            let h = holding(&r.judged[k], p);
            best.push((h.len(), r.label.as_str(), p, h));
        }
    }
    let most = best.iter().map(|b| b.0).max().unwrap_or(0);
    md.push_str(&format!(
        "## Where the most claims hold together\n\nThe most of the paper's claims judged on training that hold in one cell: {most}.\n\n| lr | budget | claims that hold |\n|---|---|---|\n"
    ));
    for (n, label, p, h) in best.iter().filter(|b| b.0 == most && most > 0) {
        md.push_str(&format!("| {label} | {p}% | {n}: {} |\n", h.join(", ")));
    }
    if most == 0 {
        md.push_str("| (none) | | no claim holds in any cell |\n");
    }
    md
}

/// One heatmap per claim (rows the learning rates, columns the budgets,
/// cells the share of resamples in which the claim holds, white 0 or not
/// judged, darkest 100%), the paper's own share in each title, into `path`.
pub fn heatmaps(rows: &[Row], paper: &[(SdReading, Vec<Judgement>)], path: &std::path::Path) -> crate::Result<()> {
    let Some(first) = rows.first().and_then(|r| r.judged.first()) else {
        return Ok(());
    };
    let mut panels = Vec::new();
    for (i, claim) in first.iter().enumerate() {
        if rules::UNITS_ALONE.contains(&claim.id) {
            continue;
        }
        let values = ndarray::Array2::from_shape_fn((rows.len(), PERCENTS.len()), |(r, k)| {
            let j = &rows[r].judged[k][i];
            let judged = j.verdict != Verdict::NotJudged && (PERCENTS[k] == 100 || judged_when_cut(j.id));
            if judged {
                j.share
            } else {
                0.0
            }
        });
        let own = paper_share(paper, claim.id);
        let name = if claim.id == rules::LATER {
            "the 2023 finding".to_string()
        } else {
            format!("claim {}", claim.id)
        };
        panels.push(crate::reports::plot::HeatPanel {
            title: format!("{name} (the paper's Table 4: {own})"),
            values,
            x_label: "budget, % of the paper's".into(),
            y_label: "Adam lr".into(),
            x_ticks: PERCENTS.iter().map(|p| p.to_string()).collect(),
            y_ticks: rows
                .iter()
                .map(|r| r.label.split_whitespace().next().unwrap_or_default().to_string())
                .collect(),
            max: Some(1.0),
        });
    }
    crate::reports::plot::heatmaps_png(
        path,
        "The claims over the optimisation budget: share of resamples in which each holds (white: 0% or not judged)",
        &panels,
        3,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::communication::units::UnitKind;

    /// A cut keeps the points up to the share of the experiment's budget,
    /// rescores them, drops the protocols and scales the windows.
    #[test]
    fn a_cut_run_is_a_run_with_the_smaller_budget() {
        let mut ev = Evidence::default();
        let e = Experiment::ComplexMatrix;
        let curve: Vec<(usize, f64)> = (1..=1000)
            .map(|k| (k * 100, if k <= 300 { 2.5 } else { 5.0 }))
            .collect();
        let amp: Vec<f64> = (1..=1000).map(|k| k as f64).collect();
        ev.cells.insert(
            (e.entry().name.to_string(), UnitKind::Ste.name().to_string()),
            vec![Arc::new(SeedRun::new(0, curve, amp))],
        );
        let cut = truncated(&ev, 30);
        let r = &cut.seeds(e, UnitKind::Ste)[0];
        assert_eq!(r.curve.last().unwrap().0, 30_000);
        assert_eq!(r.curve.len(), 300);
        assert_eq!(r.score, 2.5, "the final 10% of 30k is still the plateau");
        assert_eq!(r.amplitude_peak(), 300.0);
        assert_eq!(cut.time_scale, Some(0.3));
        let full = truncated(&ev, 100);
        assert_eq!(full.seeds(e, UnitKind::Ste)[0].score, 5.0);
        assert!(judged_when_cut("2") && !judged_when_cut("7") && !judged_when_cut("8"));
    }
}
