//! End-to-end checks of the DIAL trainer on the Matrix game.

use disco::analysis::final_mean;
use disco::channel::Channel;
use disco::config::TrainConfig;
use disco::dial::{run_matrix, MatrixSetup};
use disco::discretize::UnitKind;
use disco::presets::MatrixPreset;

fn simple_cfg(iterations: usize) -> TrainConfig {
    TrainConfig {
        iterations,
        eps_decay: iterations / 2,
        ..TrainConfig::default()
    }
}

/// Without communication the best an agent can do is a coin flip: N/2 = 1.5 for
/// the Simple Matrix. STE through DIAL must end well above that; a broken
/// gradient path (no inter-agent gradient) stays at 1.5.
#[test]
fn ste_learns_to_communicate_on_the_simple_matrix() {
    let setup = MatrixPreset::simple_matrix().setup;
    let out = run_matrix(&setup, &simple_cfg(4_000), UnitKind::Ste, 7, 5e-5, |_, _| {}).unwrap();
    let r = final_mean(&out.points);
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
        ..MatrixPreset::simple_matrix().setup
    };
    let out = run_matrix(&setup, &simple_cfg(4_000), UnitKind::Ste, 7, 5e-5, |_, _| {}).unwrap();
    let r = final_mean(&out.points);
    assert!((r - 1.5).abs() < 0.25, "cut channel ends at {r}");
}

/// A run depends only on its seed: same seed, same points bit for bit; another
/// seed, other points.
#[test]
fn runs_are_reproducible_from_their_seed() {
    let setup = MatrixPreset::error_correction().setup;
    let cfg = TrainConfig {
        iterations: 300,
        eval_every: 100,
        ..TrainConfig::default()
    };
    for unit in UnitKind::ALL {
        let a = run_matrix(&setup, &cfg, unit, 11, 5e-5, |_, _| {}).unwrap().points;
        let b = run_matrix(&setup, &cfg, unit, 11, 5e-5, |_, _| {}).unwrap().points;
        let c = run_matrix(&setup, &cfg, unit, 12, 5e-5, |_, _| {}).unwrap().points;
        assert_eq!(a, b, "{unit}");
        assert_ne!(a, c, "{unit}");
    }
}
