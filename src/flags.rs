//! The flags every training binary shares: the trainer's ([`TrainArgs`], one
//! per hyperparameter of [`crate::learning::config`], made from its one
//! declaration), a Matrix game's ([`MatrixArgs`]) and Rerun's own
//! ([`ViewerArgs`]).

use std::path::{Path, PathBuf};

use crate::communication::channel::Channel;
use crate::communication::units::UnitKind;
use crate::error::{DiscoError, Result};
use crate::learning::config::{Schedule, TrainConfig};
use crate::learning::dial::MatrixSetup;
// The hyperparameters' types, as their declaration names them.
use crate::learning::dqn::{LossKind, Regime, ReinforceBaseline};
use crate::networks::{ClipMode, NetModel, OptimizerKind};

/// A flag that takes one of `names` (its `--help` lists them): a unit
/// (`choice::<UnitKind>(UnitKind::ALL.map(UnitKind::name))`) or any of the
/// core's named choices.
pub fn choice<T>(names: impl IntoIterator<Item = &'static str>) -> impl clap::builder::TypedValueParser<Value = T>
where
    T: std::str::FromStr + Clone + Send + Sync + 'static,
    <T as std::str::FromStr>::Err: Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
{
    use clap::builder::TypedValueParser as _;
    clap::builder::PossibleValuesParser::new(names).try_map(|s| s.parse::<T>())
}

/// The units' flag: any of [`UnitKind::ALL`] by name.
pub fn unit_choice() -> impl clap::builder::TypedValueParser<Value = UnitKind> {
    choice(UnitKind::ALL.map(UnitKind::name))
}

/// Makes [`TrainArgs`] from the core's one declaration of the hyperparameters.
macro_rules! train_args {
    ($( $(#[doc = $doc:literal])+ $field:ident : $ty:ty = $default:expr, $flag:literal, $shown:literal, $check:path; )+) => {
        /// The trainer's flags; each overrides the figure's default when given.
        #[derive(Debug, Clone, Default, clap::Args)]
        pub struct TrainArgs {
            $(
                $(#[doc = $doc])+
                #[arg(long = $flag, help = concat!($($doc),+, " [default: ", $shown, "]").trim_start())]
                pub $field: Option<$ty>,
            )+
        }

        impl TrainArgs {
            /// Sets every field whose flag was given (`--regime` only as a
            /// value: the regime's own defaults are [`TrainArgs::apply`]'s).
            pub fn apply_values(&self, cfg: &mut TrainConfig) {
                $( if let Some(v) = self.$field.clone() { cfg.$field = v; } )+
            }

            /// The flags given, by name.
            pub fn given(&self) -> Vec<&'static str> {
                let mut out = Vec::new();
                $( if self.$field.is_some() { out.push($flag); } )+
                out
            }
        }
    };
}

disco_core::with_hyperparameters!(train_args);

impl TrainArgs {
    /// An error when a flag that only some units read ([`crate::communication::units::UnitFacts::reads`])
    /// is given to a sweep of `units` none of which reads it (`--sigma` to a
    /// sweep of RIAL alone): a flag that changes nothing is a mistake.
    pub fn check_units(&self, units: &[UnitKind]) -> Result<()> {
        for flag in self.given() {
            let readers: Vec<&str> = UnitKind::ALL
                .iter()
                .filter(|u| u.facts().reads.contains(&flag))
                .map(|u| u.name())
                .collect();
            if !readers.is_empty() && !units.iter().any(|u| u.facts().reads.contains(&flag)) {
                let chosen: Vec<&str> = units.iter().map(|u| u.name()).collect();
                return Err(DiscoError::invalid(
                    flag,
                    "given",
                    format!(
                        "only {} read it, and none of this sweep's units ({}) does",
                        readers.join(", "),
                        chosen.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Applies the flags that were given onto `cfg`: `--regime` first
    /// (it sets its own defaults, [`TrainConfig::set_regime`]), then
    /// every other flag given, so a flag always wins over a regime's default.
    pub fn apply(&self, cfg: &mut TrainConfig) {
        if let Some(r) = self.regime {
            cfg.set_regime(r);
        }
        self.apply_values(cfg);
    }
}

/// A Matrix game from the command line: each flag replaces the experiment's
/// value (every Matrix binary takes them), so a new configuration needs no
/// code. The result is checked as the paper's setups are: enough messages for
/// the numbers, a valid channel.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct MatrixArgs {
    /// N, the number of agents [default: the experiment's]
    #[arg(long)]
    pub agents: Option<usize>,
    /// M, the numbers each agent can get [default: the experiment's]
    #[arg(long)]
    pub numbers: Option<usize>,
    /// Bits per message (2^bits must be at least M) [default: the experiment's]
    #[arg(long)]
    pub bits: Option<usize>,
    /// Probability that a message copy is corrupted by bit flips, in [0, 1] (a perfect channel becomes a bit-flip one) [default: the experiment's]
    #[arg(long)]
    pub flip_prob: Option<f64>,
    /// Bits flipped per corruption, 1..=bits [default: the experiment's, or 1]
    #[arg(long)]
    pub flip_bits: Option<usize>,
}

impl MatrixArgs {
    /// `base` with the flags given, checked.
    pub fn apply(&self, base: MatrixSetup) -> Result<MatrixSetup> {
        let mut setup = base;
        setup.agents = self.agents.unwrap_or(setup.agents);
        setup.numbers = self.numbers.unwrap_or(setup.numbers);
        setup.bits = self.bits.unwrap_or(setup.bits);
        match (&mut setup.channel, self.flip_prob, self.flip_bits) {
            (Channel::BitFlip { p, k }, prob, flips) => {
                *p = prob.unwrap_or(*p);
                *k = flips.unwrap_or(*k);
            }
            (Channel::Identity, Some(p), k) => setup.channel = Channel::BitFlip { p, k: k.unwrap_or(1) },
            (Channel::Identity, None, Some(k)) => {
                return Err(DiscoError::invalid(
                    "flip-bits",
                    k,
                    "this experiment's channel is perfect: give --flip-prob too",
                ))
            }
            (Channel::Identity | Channel::Cut, None, None) => {}
            (Channel::Cut, ..) => {
                return Err(DiscoError::invalid("flip-prob", "given", "the channel is cut"));
            }
        }
        setup.check()?;
        Ok(setup)
    }
}

/// Rerun's standard recording options (`rerun::clap::RerunArgs`, flattened
/// into every binary that records), plus which of them the user gave: with
/// none of `--connect`, `--spawn`, `--serve` and `--stdout`, the recording is
/// a file as before (Rerun's own default would spawn a viewer).
/// `--stdout` is refused, as the binaries print their tables there.
#[derive(Debug, Clone, Default)]
pub struct ViewerArgs {
    /// Rerun's options, kept when a live one was given.
    live: Option<(rerun::clap::RerunArgs, &'static str)>,
    /// `--save PATH`: the file to write (our `--recording PATH` by another name).
    pub save: Option<PathBuf>,
}

/// The live options of [`rerun::clap::RerunArgs`] (clap ids = its field
/// names); its `--stdout` is refused (see `from_arg_matches`).
const LIVE_OPTIONS: [&str; 3] = ["connect", "spawn", "serve"];

impl ViewerArgs {
    /// Rerun's options and the live option's name, when a live one was given.
    pub fn live_args(&self) -> Option<&(rerun::clap::RerunArgs, &'static str)> {
        self.live.as_ref()
    }

    /// The live option given (`connect`, `spawn` or `serve`), if any.
    pub fn live(&self) -> Option<&'static str> {
        self.live.as_ref().map(|(_, name)| *name)
    }

    /// The file to write: `--recording`, or `--save`; both naming different
    /// files, or either beside a live option, is an error.
    pub fn file(&self, recording: Option<&Path>) -> Result<Option<PathBuf>> {
        let path = match (recording, self.save.as_deref()) {
            (Some(a), Some(b)) if a != b => {
                return Err(DiscoError::invalid(
                    "save",
                    b.display(),
                    format!("--recording already names {}: give one of the two", a.display()),
                ))
            }
            (a, b) => a.or(b).map(Path::to_path_buf),
        };
        if let (Some(p), Some(live)) = (&path, self.live()) {
            return Err(DiscoError::invalid(
                live,
                "given",
                format!(
                    "--{live} sends the recording to a viewer, and {} names a file: choose one",
                    p.display()
                ),
            ));
        }
        Ok(path)
    }
}

impl clap::FromArgMatches for ViewerArgs {
    fn from_arg_matches(m: &clap::ArgMatches) -> std::result::Result<Self, clap::Error> {
        let given = |id: &str| m.value_source(id) == Some(clap::parser::ValueSource::CommandLine);
        if given("stdout") {
            // Our tables and outcome go to stdout, which would corrupt the stream.
            return Err(clap::Error::raw(
                clap::error::ErrorKind::ArgumentConflict,
                "--stdout: this binary prints its tables on stdout, which would mix with the recording; \
                 use --connect (to a viewer started with `rerun`), --spawn, --serve or --save\n",
            ));
        }
        let live = match LIVE_OPTIONS.into_iter().find(|id| given(id)) {
            Some(name) => Some((rerun::clap::RerunArgs::from_arg_matches(m)?, name)),
            None => None,
        };
        Ok(Self {
            live,
            save: m.get_one::<PathBuf>("save").cloned(),
        })
    }

    fn update_from_arg_matches(&mut self, m: &clap::ArgMatches) -> std::result::Result<(), clap::Error> {
        *self = Self::from_arg_matches(m)?;
        Ok(())
    }
}

impl clap::Args for ViewerArgs {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        let about = cmd.get_about().cloned();
        let cmd = rerun::clap::RerunArgs::augment_args(cmd.next_help_heading("Rerun viewer"))
            .mut_arg("stdout", |a| a.hide(true))
            .next_help_heading(None::<&'static str>);
        // RerunArgs carries rerun's own `about`: keep the binary's.
        match about {
            Some(a) => cmd.about(a),
            None => cmd,
        }
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every declared hyperparameter is a flag of its own, with its default in its help.
    #[test]
    fn every_hyperparameter_is_a_documented_flag() {
        use clap::CommandFactory;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            train: TrainArgs,
        }
        let cmd = Cli::command();
        let longs: Vec<&str> = cmd.get_arguments().filter_map(|a| a.get_long()).collect();
        assert_eq!(longs, TrainConfig::FLAGS);
        for a in cmd.get_arguments() {
            let help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
            assert!(help.contains("[default: "), "--{:?}: {help}", a.get_long());
        }
    }

    /// Every flag reaches the config: a flag that parses but is dropped would be a
    /// silent default.
    #[test]
    fn every_flag_overrides_its_default() {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            train: TrainArgs,
        }
        let cli = Cli::parse_from([
            "x",
            "--regime=dial",
            "--iterations=7",
            "--timesteps-per-iteration=8",
            "--rollout-fragment=2",
            "--weight-decay=0.01",
            "--target-update-every=31",
            "--double-q=true",
            "--dueling=37",
            "--loss=huber",
            "--prioritized-alpha=0.7",
            "--prioritized-beta=0.6",
            "--batch=3",
            "--optimizer=rmsprop",
            "--lr=0.5",
            "--grad-clip=2",
            "--c-hidden=5",
            "--a-hidden=6",
            "--eps-start=0.9",
            "--eps-end=0.2",
            "--eps-decay=11",
            "--sigma=1.5",
            "--tau=0.5",
            "--eval-every=13",
            "--eval-episodes=17",
            "--gamma=0.5",
            "--target-tau=0.3",
            "--replay=99",
            "--learning-starts=19",
            "--metric-draws=23",
            "--metric-contexts=29",
            "--grad-probe-episodes=3",
            "--grad-draws=41",
            "--clip=value",
            "--reinforce-baseline=none",
            "--reinforce-baseline-rate=0.25",
            "--entropy-coef=0.125",
            "--reinforce-sample-eval=true",
            "--sigma-schedule=linear",
            "--sigma-end=0.75",
            "--tau-schedule=exponential",
            "--tau-end=0.25",
            "--schedule-iterations=43",
            "--model=rllib",
            "--adam-eps=1e-4",
            "--momentum=0.5",
            "--update-every=3",
        ]);
        let mut c = TrainConfig::default();
        cli.train.apply(&mut c);
        let want = TrainConfig {
            regime: Regime::Dial,
            timesteps_per_iteration: 8,
            rollout_fragment: 2,
            weight_decay: 0.01,
            target_update_every: 31,
            double_q: true,
            dueling: 37,
            loss: LossKind::Huber,
            prioritized_alpha: 0.7,
            prioritized_beta: 0.6,
            iterations: 7,
            batch: 3,
            optimizer: OptimizerKind::Rmsprop,
            lr: 0.5,
            grad_clip: 2.0,
            clip: ClipMode::Value,
            c_hidden: 5,
            a_hidden: 6,
            eps_start: 0.9,
            eps_end: 0.2,
            eps_decay: 11,
            sigma: 1.5,
            tau: 0.5,
            eval_every: 13,
            eval_episodes: 17,
            gamma: 0.5,
            target_tau: 0.3,
            replay: 99,
            learning_starts: 19,
            metric_draws: 23,
            metric_contexts: 29,
            grad_probe_episodes: 3,
            grad_draws: 41,
            reinforce_baseline: ReinforceBaseline::None,
            reinforce_baseline_rate: 0.25,
            entropy_coef: 0.125,
            reinforce_sample_eval: true,
            sigma_schedule: Schedule::Linear,
            sigma_end: 0.75,
            tau_schedule: Schedule::Exponential,
            tau_end: 0.25,
            schedule_iterations: 43,
            model: NetModel::Rllib,
            adam_eps: 1e-4,
            momentum: 0.5,
            update_every: 3,
        };
        assert_eq!(c, want);
    }

    /// `--regime rllib` brings RLlib 1.x's DQN defaults, keeps the figure's
    /// budget, widths and units, and loses to every flag given beside it;
    /// `--regime dial` restores ours.
    #[test]
    fn regime_sets_its_defaults_and_flags_win() {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            train: TrainArgs,
        }
        let figure = TrainConfig {
            iterations: 30_000,
            eval_every: 50,
            sigma: 1.5,
            ..TrainConfig::default()
        };
        let mut c = figure.clone();
        Cli::parse_from(["x", "--regime=rllib", "--lr=1e-3"])
            .train
            .apply(&mut c);
        assert_eq!(c.regime, Regime::Rllib);
        assert_eq!((c.lr, c.grad_clip, c.eps_end, c.eps_decay), (1e-3, 40.0, 0.02, 10_000));
        assert_eq!(
            (c.prioritized_alpha, c.prioritized_beta, c.double_q, c.dueling),
            (0.6, 0.4, true, 256)
        );
        assert_eq!((c.loss, c.gamma, c.target_update_every), (LossKind::Huber, 0.99, 500));
        assert_eq!((c.iterations, c.eval_every, c.sigma), (30_000, 50, 1.5));
        assert_eq!(c.model, NetModel::Rllib, "the regime brings RLlib's model");
        c.check().unwrap();
        let mut ours = figure.clone();
        Cli::parse_from(["x", "--regime=rllib", "--model=dial"])
            .train
            .apply(&mut ours);
        assert_eq!((ours.regime, ours.model), (Regime::Rllib, NetModel::Dial));
        let mut back = c.clone();
        back.set_regime(Regime::Dial);
        assert_eq!(back, figure);
    }

    #[test]
    fn a_unit_only_flag_that_no_unit_of_the_sweep_reads_is_an_error() {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            train: TrainArgs,
        }
        let parse = |argv: &[&str]| Cli::parse_from(std::iter::once("x").chain(argv.iter().copied())).train;
        let rial = [UnitKind::Rial];
        for flag in [
            "--sigma=1",
            "--tau=0.5",
            "--entropy-coef=0.1",
            "--sigma-schedule=linear",
        ] {
            let err = parse(&[flag]).check_units(&rial).unwrap_err().to_string();
            let name = flag.trim_start_matches("--").split('=').next().unwrap();
            assert!(err.contains(name) && err.contains("rial"), "{flag}: {err}");
        }
        // Read by one unit of the sweep: fine; a flag every unit reads: fine.
        parse(&["--sigma=1"])
            .check_units(&[UnitKind::Rial, UnitKind::Dru])
            .unwrap();
        parse(&["--entropy-coef=0.1"])
            .check_units(&[UnitKind::Reinforce])
            .unwrap();
        parse(&["--lr=1e-3"]).check_units(&rial).unwrap();
        parse(&[]).check_units(&rial).unwrap();
    }
}
