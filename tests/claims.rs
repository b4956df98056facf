//! The claims on the committed data: the negative control on the real
//! no-comm runs, and every committed table rebuilt from the published sets.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use dialbits::learning::config::TrainConfig;
use dialbits::reports::claims::{controls, judge_with, Verdict};

mod common;

const TABLE4: &str = env!("CARGO_BIN_EXE_table4");
const MAP: &str = env!("CARGO_BIN_EXE_claims_by_setting");

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn set(name: &str) -> PathBuf {
    root().join("analysis/runs").join(name)
}

/// Negative control on our own runs: with every unit's runs replaced by the
/// no-comm baseline's (and the units' responses by the no-comm unit's), no
/// claim and no part holds, at 5 seeds and at 20.
#[test]
fn nothing_holds_when_every_unit_is_our_no_comm_baseline() {
    for seeds in [Some(5), None] {
        let published = dialbits::reports::published::read(&[set("defaults")], seeds).unwrap();
        let ev = published.evidence(TrainConfig::default().unit_params()).unwrap();
        let control = controls::no_comm_control(&ev).unwrap();
        for j in judge_with(&control, 500, 3) {
            assert_ne!(j.verdict, Verdict::NotJudged, "claim {}", j.id);
            assert!(
                !matches!(j.verdict, Verdict::Holds | Verdict::Partly),
                "{seeds:?} seeds: claim {} is `{}` with every unit as no-comm",
                j.id,
                j.verdict_text()
            );
            for p in &j.parts {
                assert!(
                    !p.holds && p.verdict != Verdict::Holds,
                    "claim {} part `{}`: {}",
                    j.id,
                    p.what,
                    p.numbers
                );
            }
        }
    }
}

/// The same control with the units told apart by seed noise: at 20 seeds
/// each of the paper's units gets its own 4 of the no-comm baseline's seeds,
/// so an ordering part meets two samples of one method rather than an exact
/// tie, and still no claim and no part may hold.
#[test]
fn nothing_holds_when_the_units_are_disjoint_seeds_of_no_comm() {
    let published = dialbits::reports::published::read(&[set("defaults")], None).unwrap();
    let ev = published.evidence(TrainConfig::default().unit_params()).unwrap();
    let control = controls::no_comm_blocks_control(&ev)
        .unwrap()
        .expect("20 no-comm seeds");
    let mut held = Vec::new();
    for j in judge_with(&control, 2000, 3) {
        assert_ne!(j.verdict, Verdict::NotJudged, "claim {}", j.id);
        if matches!(j.verdict, Verdict::Holds | Verdict::Partly) {
            held.push(format!("claim {} is `{}`", j.id, j.verdict_text()));
        }
        for p in &j.parts {
            if p.holds || p.verdict == Verdict::Holds {
                held.push(format!(
                    "claim {} part `{}` ({}): {}",
                    j.id,
                    p.what,
                    p.verdict.label(),
                    p.numbers
                ));
            }
        }
    }
    assert!(
        held.is_empty(),
        "with the units as disjoint no-comm seeds:\n{}",
        held.join("\n")
    );
}

fn table4_from(sets: &[&str], seeds: Option<usize>, out: &Path) {
    let mut args: Vec<String> = sets.iter().map(|s| format!("--from={}", set(s).display())).collect();
    if let Some(n) = seeds {
        args.push(format!("--seeds={n}"));
    }
    args.push(format!("--output={}", out.join("table4.md").display()));
    let o = Command::new(TABLE4).args(&args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `analysis/table4.md`, `claims.md` and `findings.md` (5 seeds, with the
/// Switch Riddle) and `analysis/seeds20/` are what `table4 --from` makes of
/// the committed sets, byte for byte; so is `analysis/claims_by_setting.md`.
#[test]
fn the_committed_tables_are_rebuilt_from_the_committed_sets() {
    let dir = common::tmp("disco-claims-committed");
    // The defaults' sets (the paper's units and baselines, and the methods
    // beyond the paper in a file of their own); the 5-seed tables also have
    // the Switch Riddle's rows, each once its set is published.
    let published = |name: &&str| dialbits::reports::published::points_path(&set(name)).exists();
    let twenty: Vec<&str> = ["defaults", "beyond"].into_iter().filter(published).collect();
    let five: Vec<&str> = ["defaults", "beyond", "switch", "switch4"]
        .into_iter()
        .filter(published)
        .collect();
    table4_from(&five, Some(5), &dir.join("5"));
    table4_from(&twenty, None, &dir.join("20"));
    for (out, committed) in [("5", "analysis"), ("20", "analysis/seeds20")] {
        for f in ["table4.md", "claims.md", "findings.md"] {
            let made = fs::read_to_string(dir.join(out).join(f)).unwrap();
            let kept = fs::read_to_string(root().join(committed).join(f)).unwrap();
            assert!(made == kept, "{committed}/{f} is not what the published sets give");
        }
    }
    let map = dir.join("map.md");
    let divergences = dir.join("divergences.md");
    let budget = dir.join("budget.md");
    let budget_png = dir.join("budget_heatmaps.png");
    let o = Command::new(MAP)
        .args([
            format!("--runs-dir={}", root().join("analysis/runs").display()),
            format!("--output={}", map.display()),
            format!("--divergences={}", divergences.display()),
            format!("--budget={}", budget.display()),
            format!("--budget-figure={}", budget_png.display()),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        fs::read_to_string(&map).unwrap(),
        fs::read_to_string(root().join("analysis/claims_by_setting.md")).unwrap()
    );
    // The divergence study's page, from the same sets (the arms' among them).
    assert!(
        fs::read_to_string(&divergences).unwrap()
            == fs::read_to_string(root().join("analysis/divergences.md")).unwrap(),
        "analysis/divergences.md is not what the published sets give"
    );
    // Which arms the sets earn a second stage (the study's rule) is what
    // `arms.rs` plans: the page names any disagreement.
    let page = fs::read_to_string(&divergences).unwrap();
    assert!(
        !page.contains("DISAGREES"),
        "an arm's second stage disagrees with its sets"
    );
    assert!(page.contains("earned by D4: every experiment x 10 seeds"));
    assert!(
        fs::read_to_string(&budget).unwrap() == fs::read_to_string(root().join("analysis/budget.md")).unwrap(),
        "analysis/budget.md is not what the published sets give"
    );
    assert!(
        fs::read(&budget_png).unwrap() == fs::read(root().join("analysis/figures/budget_heatmaps.png")).unwrap(),
        "analysis/figures/budget_heatmaps.png is not what the published sets give"
    );
}
