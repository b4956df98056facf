use disco_core::communication::{channel::Channel, units::UnitKind};
use disco_core::learning::{config::TrainConfig, dial::MatrixSetup, task::train_run};

/// DIAL with the straight-through estimator on the paper's Complex Matrix game.
fn main() -> disco_core::Result<()> {
    let game = MatrixSetup {
        agents: 5,
        numbers: 256,
        bits: 8,
        channel: Channel::Identity,
    };
    let mut cfg = TrainConfig::default();
    (cfg.iterations, cfg.eval_every) = (20_000, 1_000);
    let run = train_run(&game, &cfg.checked()?, UnitKind::Ste, 0, 5e-5, |point, _| {
        println!("{:>6} iterations: return {:.3}", point.iteration, point.eval_return);
        Ok(())
    })?;
    run.trainer.save(&std::env::temp_dir().join("ste-seed0.json"))
}
