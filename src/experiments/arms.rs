//! The divergence study's arms: each a hypothesis about why our numbers
//! differ from the paper's, as trainer flags applied to the experiments that
//! test it (`analysis/divergences/hypotheses.md`, committed before any of
//! their runs, says why each is here and what it predicts).
//!
//! An arm's runs are a published set `analysis/runs/<arm>.*.csv.xz`, trained
//! and resumed by `claims_by_setting --train --arms <arm>` as the map's
//! settings are; `claims_by_setting` judges them into
//! `analysis/divergences.md` ([`crate::reports::divergences`]). The first
//! stage runs the arm on the experiments listed here; an arm that brings a
//! divergence into the paper's range earns a second stage, every experiment
//! at 10 seeds, as a column of the claims map.

use crate::communication::units::UnitKind;
use crate::experiments::registry::Experiment;

/// One arm of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Arm {
    /// Its name (the run set's file name and the page's row).
    pub name: &'static str,
    /// The hypothesis it tests (`H1` ... `H7`).
    pub hypothesis: &'static str,
    /// What it changes, in a few words.
    pub what: &'static str,
    /// The trainer flags it adds to every experiment it runs.
    pub flags: &'static [&'static str],
    /// The experiments of its first stage, each with its seeds.
    pub stages: &'static [(Experiment, usize)],
    /// Experiments run after the first stage to test divergences it does
    /// not reach, each with its seeds ([`D3_D4_CHECK`]): beyond the
    /// pre-registered plan, on predictions committed before them.
    pub checks: &'static [(Experiment, usize)],
    /// The speaker-listener's message bits (None: the paper's 3).
    pub bits: Option<usize>,
    /// What `hypotheses.md` predicts for D1 ... D5, in short.
    pub predicted: [&'static str; 5],
    /// An exact prediction: the map setting whose Complex Matrix runs this
    /// arm's must repeat, return for return (H5: nothing bootstraps there).
    pub identical_to: Option<&'static str>,
    /// The divergences whose committed results earned the arm its second
    /// stage ([`Arm::plan`]), by the rule `hypotheses.md` fixed before any
    /// run: an arm that brings a divergence into the paper's range and the
    /// defaults do not runs every experiment at [`SECOND_STAGE_SEEDS`] seeds
    /// and joins the claims map as a column. Written here by hand once the
    /// published set shows it; `analysis/divergences.md` recomputes it from
    /// the sets and says so when the two disagree (tested in `tests/claims.rs`).
    pub second_stage: &'static [&'static str],
}

/// The seeds of a second stage: every experiment at 10 (`hypotheses.md`).
pub const SECOND_STAGE_SEEDS: usize = 10;

/// One sweep of an arm's plan: an experiment, its seeds, its units.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Planned {
    /// The experiment.
    pub experiment: Experiment,
    /// Its seeds, `0..seeds`.
    pub seeds: usize,
    /// Its units.
    pub units: Vec<UnitKind>,
}

impl Arm {
    /// Every run the arm trains (the second stage always at
    /// [`SECOND_STAGE_SEEDS`]: `hypotheses.md`'s 5-seed allowance for an arm
    /// over about 4 core-hours is not modelled, as no such arm has earned one).
    /// Without a second stage: its first stage,
    /// then its checks, each on [`UNITS`]. With one: all four of the paper's
    /// experiments at [`SECOND_STAGE_SEEDS`] seeds on the units and baselines
    /// the claims map trains (the first stage's and the checks' runs among
    /// them, so none is trained twice).
    pub fn plan(&self) -> Vec<Planned> {
        if self.second_stage.is_empty() {
            self.stages
                .iter()
                .chain(self.checks)
                .map(|&(experiment, seeds)| Planned {
                    experiment,
                    seeds,
                    units: UNITS.to_vec(),
                })
                .collect()
        } else {
            Experiment::PAPER
                .into_iter()
                .map(|experiment| Planned {
                    experiment,
                    seeds: SECOND_STAGE_SEEDS,
                    units: map_units(),
                })
                .collect()
        }
    }
}

/// The units and baselines a column of the claims map trains: the paper's
/// five, no-comm and continuous.
pub fn map_units() -> Vec<UnitKind> {
    UnitKind::PAPER.into_iter().chain(UnitKind::BASELINES).collect()
}

/// Every how many evaluation points an arm's published set keeps of a run
/// of `binary` ([`crate::reports::published::export_thinned`]): every second
/// on the Complex Matrix (1,000 points a run at every 100 iterations), so
/// the study's sets fit the committed data's budget; all of them elsewhere.
pub fn thin(binary: &str) -> usize {
    if binary == Experiment::ComplexMatrix.entry().binary {
        2
    } else {
        1
    }
}

/// The units every arm runs: the paper's five and the no-comm baseline.
pub const UNITS: [UnitKind; 6] = [
    UnitKind::Dru,
    UnitKind::Ste,
    UnitKind::Gs,
    UnitKind::StDru,
    UnitKind::StGs,
    UnitKind::NoComm,
];

const COMPLEX: &[(Experiment, usize)] = &[(Experiment::ComplexMatrix, 10)];
const SPEAKER: &[(Experiment, usize)] = &[(Experiment::SpeakerListener, 10)];
/// The soft-update arm predicts the Complex Matrix exactly (nothing there
/// bootstraps), so two seeds check it; the speaker-listener is its test.
const H5_STAGES: &[(Experiment, usize)] = &[(Experiment::ComplexMatrix, 2), (Experiment::SpeakerListener, 10)];

/// The error-correction check of D3 and D4. `hypotheses.md` predicted
/// them "if the arm reaches the second stage" (every experiment at 10
/// seeds, for an arm that brings a divergence into the paper's range);
/// after the first stages none had, which left D3 and D4 untested. So every arm that wrote a
/// prediction for them runs the error-correction game at 10 seeds after
/// its first stage, its predictions unchanged from the committed page.
/// `h2-rllib-model` predicted them too but is left out: its RLlib-sized
/// networks in the rllib regime make this check several core-hours.
pub const D3_D4_CHECK: &[(Experiment, usize)] = &[(Experiment::ErrorCorrection, 10)];

/// Not run (the arm's first stage does not reach that divergence).
const NOT_RUN: &str = "not run in the first stage";

/// The study's arms, in the order of `hypotheses.md`.
pub const ARMS: [Arm; 13] = [
    Arm {
        name: "h1-lr1e-4",
        hypothesis: "H1",
        what: "Adam lr 1e-4",
        flags: &["--lr", "1e-4"],
        stages: COMPLEX,
        checks: D3_D4_CHECK,
        bits: None,
        predicted: [
            "STE 0.15-0.3, noisy units 3-6: not within 1.5x",
            "STE 4.95-5.0, the others 4.8-4.95: not in range",
            "between h1-every11's 5-7 and the defaults'",
            "between 40-60% and the defaults'",
            NOT_RUN,
        ],
        identical_to: None,
        second_stage: &[],
    },
    Arm {
        name: "h1-lr2e-4",
        hypothesis: "H1",
        what: "Adam lr 2e-4",
        flags: &["--lr", "2e-4"],
        stages: COMPLEX,
        checks: D3_D4_CHECK,
        bits: None,
        predicted: [
            "STE 0.2-0.5, noisy units 6-12: not within 1.5x",
            "the others 4.9-4.98: not in range",
            "between h1-every11's 5-7 and the defaults'",
            "between 40-60% and the defaults'",
            NOT_RUN,
        ],
        identical_to: None,
        second_stage: &[],
    },
    Arm {
        name: "h1-every11",
        hypothesis: "H1",
        what: "Adam lr 1e-3, one update every 11 iterations",
        flags: &["--lr", "1e-3", "--update-every", "11"],
        stages: COMPLEX,
        checks: D3_D4_CHECK,
        bits: None,
        predicted: [
            "STE 0.1-0.3, noisy units 1.5-4: within 1.5x for at least three units, not all five",
            "STE >= 4.9, the others 4.4-4.8: in range (STE below 4.5 at 5k)",
            "STE 5-7",
            "40-60%",
            NOT_RUN,
        ],
        identical_to: None,
        second_stage: &[],
    },
    Arm {
        name: "h2-rllib-model",
        hypothesis: "H2",
        what: "the rllib regime with RLlib's default model",
        flags: &["--regime", "rllib", "--model", "rllib"],
        stages: &[(Experiment::ComplexMatrix, 5)],
        checks: &[],
        bits: None,
        predicted: [
            "noisy units above 10, STE above 0.5: not in range",
            "every unit >= 4.9: not in range",
            "STE above 9: not in range",
            "below 30%",
            "no change in the order",
        ],
        identical_to: None,
        second_stage: &[],
    },
    Arm {
        name: "h3-wd1e-5",
        hypothesis: "H3",
        what: "L2 weight decay 1e-5",
        flags: &["--weight-decay", "1e-5"],
        stages: COMPLEX,
        checks: D3_D4_CHECK,
        bits: None,
        predicted: [
            "noisy units 3-8, STE 0.1-0.4: not within 1.5x",
            "every unit >= 4.9: not in range",
            "no change in kind",
            "no change in kind",
            NOT_RUN,
        ],
        identical_to: None,
        second_stage: &[],
    },
    Arm {
        name: "h3-wd1e-6",
        hypothesis: "H3",
        what: "L2 weight decay 1e-6",
        flags: &["--weight-decay", "1e-6"],
        stages: COMPLEX,
        checks: D3_D4_CHECK,
        bits: None,
        predicted: [
            "noisy units 6-15, STE 0.1-0.4: not within 1.5x",
            "every unit >= 4.9: not in range",
            "no change in kind",
            "no change in kind",
            NOT_RUN,
        ],
        identical_to: None,
        second_stage: &[],
    },
    Arm {
        name: "h4-sgd-momentum",
        hypothesis: "H4",
        what: "SGD lr 0.03 with momentum 0.9",
        flags: &["--optimizer", "sgd", "--momentum", "0.9", "--lr", "0.03"],
        stages: COMPLEX,
        checks: &[],
        bits: None,
        predicted: [
            "noisy units below 3, STE below 0.5",
            "STE 3.5-4.9, noisy units 2.5-3.5: not in range",
            NOT_RUN,
            NOT_RUN,
            NOT_RUN,
        ],
        identical_to: None,
        second_stage: &[],
    },
    Arm {
        name: "h5-rllib-soft",
        hypothesis: "H5",
        what: "the rllib regime with the paper's soft target update after every iteration",
        flags: &[
            "--regime",
            "rllib",
            "--model",
            "dial",
            "--target-update-every",
            "0",
            "--target-tau",
            "0.01",
        ],
        stages: H5_STAGES,
        checks: &[],
        bits: None,
        predicted: [
            "identical to the rllib column",
            "identical to the rllib column",
            NOT_RUN,
            NOT_RUN,
            "each unit within 2 of the rllib column, the same order",
        ],
        identical_to: Some("rllib"),
        second_stage: &[],
    },
    Arm {
        name: "h6-steps10x-bits1",
        hypothesis: "H6",
        what: "the speaker-listener with 10x the steps, 1 bit",
        flags: &["--iterations", "200000", "--eval-every", "500"],
        stages: SPEAKER,
        checks: &[],
        bits: Some(1),
        predicted: [
            NOT_RUN,
            NOT_RUN,
            NOT_RUN,
            NOT_RUN,
            "every unit 3 or more below its 3-bit median; no-comm -33 to -35",
        ],
        identical_to: None,
        second_stage: &[],
    },
    Arm {
        name: "h6-steps10x-bits2",
        hypothesis: "H6",
        what: "the speaker-listener with 10x the steps, 2 bits",
        flags: &["--iterations", "200000", "--eval-every", "500"],
        stages: SPEAKER,
        checks: &[],
        bits: Some(2),
        predicted: [
            NOT_RUN,
            NOT_RUN,
            NOT_RUN,
            NOT_RUN,
            "within 2 of the 3-bit medians; no-comm -33 to -35",
        ],
        identical_to: None,
        second_stage: &[],
    },
    Arm {
        name: "h6-steps10x-bits3",
        hypothesis: "H6",
        what: "the speaker-listener with 10x the steps, 3 bits",
        flags: &["--iterations", "200000", "--eval-every", "500"],
        stages: SPEAKER,
        checks: &[],
        bits: Some(3),
        predicted: [
            NOT_RUN,
            NOT_RUN,
            NOT_RUN,
            NOT_RUN,
            "DRU and GS within 2 of the best, not the paper's order; no-comm -33 to -35",
        ],
        identical_to: None,
        second_stage: &[],
    },
    Arm {
        name: "h6-rllib-tpi40",
        hypothesis: "H6",
        what: "the speaker-listener in the rllib regime, 40 timesteps per iteration",
        flags: &[
            "--regime",
            "rllib",
            "--model",
            "dial",
            "--timesteps-per-iteration",
            "40",
        ],
        stages: SPEAKER,
        checks: &[],
        bits: None,
        predicted: [
            NOT_RUN,
            NOT_RUN,
            NOT_RUN,
            NOT_RUN,
            "not the paper's order; no-comm -33 to -35",
        ],
        identical_to: None,
        second_stage: &[],
    },
    Arm {
        name: "h7-adam-eps1e-4",
        hypothesis: "H7",
        what: "Adam's epsilon 1e-4",
        flags: &["--adam-eps", "1e-4"],
        stages: COMPLEX,
        checks: D3_D4_CHECK,
        bits: None,
        predicted: [
            "noisy units 1.5-5 (at least two within 1.5x), STE 0.1-0.4",
            "noisy units 4.7-4.95, STE >= 4.9: likely not in range",
            "STE 6-8: not in range",
            "no change in kind",
            "no change in the order",
        ],
        identical_to: None,
        // Its error-correction check (9e09cc8): STE on one message for both
        // inputs on 60% [30, 90] of the seeds, the paper's "more than half".
        second_stage: &["D4"],
    },
];

/// An arm by name; an unknown name is an error listing the known ones.
pub fn by_name(name: &str) -> crate::Result<Arm> {
    ARMS.iter().copied().find(|a| a.name == name).ok_or_else(|| {
        crate::DiscoError::invalid(
            "arms",
            name,
            format!(
                "expected one of {}",
                ARMS.iter().map(|a| a.name).collect::<Vec<_>>().join(", ")
            ),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A check tests only what the arm predicted before it ran: every arm
    /// with the error-correction check wrote D3's and D4's predictions, and
    /// no check repeats a first-stage experiment.
    #[test]
    fn a_check_runs_only_on_predictions_written_before_it() {
        let checked: Vec<&str> = ARMS.iter().filter(|a| !a.checks.is_empty()).map(|a| a.name).collect();
        assert_eq!(
            checked,
            [
                "h1-lr1e-4",
                "h1-lr2e-4",
                "h1-every11",
                "h3-wd1e-5",
                "h3-wd1e-6",
                "h7-adam-eps1e-4"
            ]
        );
        for a in ARMS.iter().filter(|a| !a.checks.is_empty()) {
            assert_eq!(a.checks, D3_D4_CHECK, "{}", a.name);
            for d in [2, 3] {
                assert_ne!(a.predicted[d], NOT_RUN, "{} has no D{} prediction", a.name, d + 1);
            }
            for (e, _) in a.checks {
                assert!(a.stages.iter().all(|(s, _)| s != e), "{} runs {:?} twice", a.name, e);
            }
        }
        // The arms that predicted nothing for D3 and D4 are not checked on them.
        for a in ARMS.iter().filter(|a| a.predicted[2] == NOT_RUN) {
            assert!(a.checks.is_empty(), "{}", a.name);
        }
    }

    /// A second stage's plan holds every run of the arm's first stage and
    /// checks (so the published runs are imported, not trained again), all
    /// four experiments at 10 seeds on the map's seven methods; an arm
    /// without one plans its first stage and checks on the six units.
    #[test]
    fn a_second_stage_plans_every_experiment_and_keeps_the_first_stages_runs() {
        let h7 = by_name("h7-adam-eps1e-4").unwrap();
        let plan = h7.plan();
        let experiments: Vec<Experiment> = plan.iter().map(|p| p.experiment).collect();
        assert_eq!(experiments, Experiment::PAPER);
        assert!(plan.iter().all(|p| p.seeds == 10 && p.units.len() == 7));
        for a in ARMS.iter().filter(|a| !a.second_stage.is_empty()) {
            assert_eq!(
                a.bits, None,
                "{}: a second stage runs the paper's speaker-listener",
                a.name
            );
            let plan = a.plan();
            for &(e, seeds) in a.stages.iter().chain(a.checks) {
                let p = plan.iter().find(|p| p.experiment == e).unwrap();
                assert!(seeds <= p.seeds, "{} {:?}", a.name, e);
                assert!(UNITS.iter().all(|u| p.units.contains(u)), "{} {:?}", a.name, e);
            }
            assert!(a
                .second_stage
                .iter()
                .all(|d| ["D1", "D2", "D3", "D4", "D5"].contains(d)));
        }
        let h1 = by_name("h1-lr1e-4").unwrap();
        assert_eq!(
            h1.plan(),
            vec![
                Planned {
                    experiment: Experiment::ComplexMatrix,
                    seeds: 10,
                    units: UNITS.to_vec()
                },
                Planned {
                    experiment: Experiment::ErrorCorrection,
                    seeds: 10,
                    units: UNITS.to_vec()
                },
            ]
        );
    }

    /// Every arm is in the committed hypotheses with its flags, so the page
    /// of predictions and the code that runs them cannot drift apart.
    #[test]
    fn every_arm_is_written_in_the_hypotheses_with_its_flags() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let md = std::fs::read_to_string(root.join("analysis/divergences/hypotheses.md")).unwrap();
        // The page wraps lines: compare with whitespace collapsed.
        let flat = md.split_whitespace().collect::<Vec<_>>().join(" ");
        for a in ARMS {
            assert!(
                flat.contains(&format!("`{}`", a.name)),
                "{} is not in hypotheses.md",
                a.name
            );
            for pair in a.flags.chunks(2) {
                let flag = pair.join(" ");
                assert!(flat.contains(&flag), "{}: `{flag}` is not in hypotheses.md", a.name);
            }
            assert!(flat.contains(&format!("### {}", a.hypothesis)), "{}", a.hypothesis);
        }
        let names: std::collections::BTreeSet<&str> = ARMS.iter().map(|a| a.name).collect();
        assert_eq!(names.len(), ARMS.len(), "arm names are unique");
        assert!(by_name("h7-adam-eps1e-4").is_ok());
        assert!(by_name("h9").unwrap_err().to_string().contains("h1-lr1e-4"));
    }
}
