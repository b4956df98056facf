//! End-to-end checks of the DIAL trainer on the Matrix game.

use dialbits::communication::channel::Channel;
use dialbits::communication::units::UnitKind;
use dialbits::experiments::registry;
use dialbits::learning::config::{Checked, TrainConfig};
use dialbits::learning::dial::MatrixSetup;
use dialbits::learning::task::train_run;
use dialbits::recording::tables::{frame, RunTable};
use dialbits::reports::analysis::table4_rows;
use dialbits::schema::EvalPoint;

fn simple_cfg(iterations: usize) -> Checked<TrainConfig> {
    TrainConfig {
        iterations,
        eps_decay: iterations / 2,
        ..TrainConfig::default()
    }
    .checked()
    .unwrap()
}

fn points(setup: &MatrixSetup, cfg: &Checked<TrainConfig>, unit: UnitKind, seed: u64) -> Vec<EvalPoint> {
    train_run(setup, cfg, unit, seed, 5e-5, |_, _| Ok(())).unwrap().points
}

/// The final-10% mean of a run, as Table 4 computes it.
fn final_mean(points: &[EvalPoint]) -> f64 {
    let df = frame(&[RunTable {
        experiment: "test",
        unit: "ste",
        seed: 0,
        points,
    }])
    .unwrap();
    table4_rows(df).unwrap()[0].mean
}

/// Without communication the best an agent can do is a coin flip: N/2 = 1.5 for
/// the Simple Matrix. STE through DIAL must end well above that; a broken
/// gradient path (no inter-agent gradient) stays at 1.5.
#[test]
fn ste_learns_to_communicate_on_the_simple_matrix() {
    let r = final_mean(&points(&registry::SIMPLE_MATRIX, &simple_cfg(4_000), UnitKind::Ste, 7));
    assert!(r > 2.6, "STE ends at {r}, not well above the no-communication 1.5");
}

/// The same budget with the channel cut cannot beat 1.5 by more than noise:
/// 100 evaluation episodes of 3 agents give a mean return whose standard error is
/// at most sqrt(3 * 0.25 * 3 / 100)... we pool the final 10% of points and allow
/// a wide 0.25.
#[test]
fn a_cut_channel_stays_at_the_no_communication_return() {
    let setup = MatrixSetup {
        channel: Channel::Cut,
        ..registry::SIMPLE_MATRIX
    };
    let r = final_mean(&points(&setup, &simple_cfg(4_000), UnitKind::Ste, 7));
    assert!((r - 1.5).abs() < 0.25, "cut channel ends at {r}");
}

/// A run depends only on its seed: same seed, same points bit for bit; another
/// seed, other points.
#[test]
fn runs_are_reproducible_from_their_seed() {
    let setup = registry::ERROR_CORRECTION;
    let cfg = TrainConfig {
        iterations: 300,
        eval_every: 100,
        ..TrainConfig::default()
    }
    .checked()
    .unwrap();
    for unit in UnitKind::ALL {
        let a = points(&setup, &cfg, unit, 11);
        let b = points(&setup, &cfg, unit, 11);
        let c = points(&setup, &cfg, unit, 12);
        assert_eq!(a, b, "{unit}");
        assert_ne!(a, c, "{unit}");
    }
}
