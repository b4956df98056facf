//! Greedy play (evaluation, the decision table, the communication metrics),
//! saved runs, and the [`Trainer`] and [`Task`] implementations.

use super::*;
use crate::learning::saved::{check_tag, TaskKind, SAVED_FORMAT};

/// What greedy play over some episodes measured.
#[derive(Debug, Clone)]
pub struct SwitchPlayed {
    /// Summed rewards.
    pub reward: f64,
    /// Summed oracle rewards of the same episodes.
    pub oracle: f64,
    /// Mean |logit| of the messages sent.
    pub amplitude: f64,
    /// The first episodes' messages: one row per (episode, day), the room
    /// agent's bit (0 once the episode is over).
    pub messages: Array2<u8>,
    /// The decision table as sent: counts\[situation x action\]\[message\] ([`table_row`]).
    pub sent: Array2<u64>,
    /// The same with the message as the next day's agent receives it.
    pub received: Array2<u64>,
    /// Per (episode, day >= 2) of a room agent, its greedy action with the
    /// incoming bit set to 0 and to 1 (when asked for).
    pub interventions: Vec<Vec<usize>>,
}

impl SwitchPlayed {
    /// The normalised score of the play.
    pub fn score(&self) -> f64 {
        normalised(self.reward, self.oracle)
    }
}

/// One batch's network state while playing greedily.
struct Greedy {
    state: RecurrentState,
    cache: StepCache,
    scratch: RecurrentScratch,
    inputs: DayInputs,
    previous: Vec<Vec<usize>>,
    incoming: Option<Vec<f32>>,
    /// The intervened day's buffers (the same day with the bits flipped).
    flipped: Option<(DayInputs, RecurrentState, StepCache)>,
}

impl SwitchTrainer {
    /// Plays `episodes` greedy episodes in batches of `batch` (units in
    /// evaluation mode, the run's channel), counting the decision table; with
    /// `intervene`, also the room agent's action under both incoming bits.
    pub fn play(&self, episodes: usize, rng: &mut Rng, intervene: bool) -> Result<SwitchPlayed> {
        self.play_mode(episodes, rng, intervene, UnitMode::Eval)
    }

    /// [`SwitchTrainer::play`] with the units in `mode`.
    pub fn play_mode(&self, episodes: usize, rng: &mut Rng, intervene: bool, mode: UnitMode) -> Result<SwitchPlayed> {
        let (days, rows) = (self.setup.days(), self.setup.table_rows());
        let shown = episodes.min(SHOWN_EPISODES);
        let mut played = SwitchPlayed {
            reward: 0.0,
            oracle: 0.0,
            amplitude: 0.0,
            messages: Array2::zeros((shown * days, 1)),
            sent: Array2::zeros((rows, 2)),
            received: Array2::zeros((rows, 2)),
            interventions: Vec::new(),
        };
        let (mut done, mut sent) = (0, 0usize);
        while done < episodes {
            let bs = self.cfg.batch.min(episodes - done);
            sent += self.play_batch(bs, done, rng, (intervene, mode), &mut played)?;
            done += bs;
        }
        played.amplitude /= sent.max(1) as f64;
        Ok(played)
    }

    /// One batch of [`SwitchTrainer::play`], its first episode being number
    /// `first`; returns the messages sent.
    fn play_batch(
        &self,
        bs: usize,
        first: usize,
        rng: &mut Rng,
        (intervene, mode): (bool, UnitMode),
        out: &mut SwitchPlayed,
    ) -> Result<usize> {
        let (n, days) = (self.setup.agents, self.setup.days());
        let (rows, spec) = (n * bs, *self.online.spec());
        let mut envs: Vec<SwitchRiddle> = (0..bs).map(|_| SwitchRiddle::new(n)).collect::<Result<_>>()?;
        for e in envs.iter_mut() {
            e.reset_with(rng);
            out.oracle += f64::from(e.oracle());
        }
        let mut g = Greedy {
            state: RecurrentState::zeros(&spec, rows),
            cache: StepCache::new(&spec, rows),
            scratch: RecurrentScratch::new(&spec, rows),
            inputs: DayInputs::new(n, bs),
            previous: vec![vec![0usize; n]; bs],
            incoming: None,
            flipped: intervene.then(|| {
                (
                    DayInputs::new(n, bs),
                    RecurrentState::zeros(&spec, rows),
                    StepCache::new(&spec, rows),
                )
            }),
        };
        let mut sent = 0;
        for t in 0..days {
            if envs.iter().all(SwitchRiddle::is_done) {
                break;
            }
            if let Some((_, before, _)) = g.flipped.as_mut() {
                before.h.iter_mut().zip(&g.state.h).for_each(|(b, h)| b.assign(h));
            }
            g.inputs.set(&envs, t, g.incoming.as_deref(), &g.previous);
            self.online
                .step(g.inputs.input(bs), &mut g.state, &mut g.cache, &mut g.scratch);
            if g.incoming.is_some() && g.flipped.is_some() {
                self.intervene(&mut g, &envs, t, out);
            }
            let q = g.cache.out.view();
            let x = Array2::from_shape_fn((bs, 1), |(b, _)| message_logit(q, envs[b].room_on(t) * bs + b));
            let m = self.unit.forward_mode(mode, x.view(), rng);
            let (received, _) = self.setup.channel.forward(m.view(), 1, rng);
            for (b, env) in envs.iter_mut().enumerate() {
                g.previous[b].iter_mut().for_each(|p| *p = 1);
                if env.is_done() {
                    continue;
                }
                let room = env.room_on(t);
                let a = greedy_action(q, room * bs + b);
                let incoming = g.incoming.as_deref().map_or(0, |inc| 1 + bit_of(inc[b]));
                let row = table_row(t, env.visited_before_today(room), incoming, a);
                out.sent[[row, bit_of(m[[b, 0]])]] += 1;
                out.received[[row, bit_of(received[[b, 0]])]] += 1;
                if first + b < out.messages.nrows() / days {
                    out.messages[[(first + b) * days + t, 0]] = bit_of(m[[b, 0]]) as u8;
                }
                out.amplitude += f64::from(x[[b, 0]].abs());
                sent += 1;
                g.previous[b][room] = 1 + a;
                let mut acts = vec![SwitchAction::None; n];
                acts[room] = SwitchAction::from_index(a);
                out.reward += f64::from(env.step(&acts)?.rewards[0]);
            }
            g.incoming = Some(received.column(0).to_vec());
        }
        Ok(sent)
    }

    /// The room agents' greedy actions of day `t` with the incoming bit as
    /// heard and flipped, from the state before the day (kept in
    /// `g.flipped`; the batch norm sees the flipped batch).
    fn intervene(&self, g: &mut Greedy, envs: &[SwitchRiddle], t: usize, out: &mut SwitchPlayed) {
        let bs = envs.len();
        let (Some(inc), Some((inputs, state, cache))) = (g.incoming.as_deref(), g.flipped.as_mut()) else {
            return;
        };
        let flipped: Vec<f32> = inc.iter().map(|&m| 1.0 - bit_of(m) as f32).collect();
        inputs.clone_from(&g.inputs);
        inputs.set_messages(envs, t, Some(&flipped));
        self.online.step(inputs.input(bs), state, cache, &mut g.scratch);
        for (b, env) in envs.iter().enumerate() {
            if env.is_done() {
                continue;
            }
            let r = env.room_on(t) * bs + b;
            let (heard, other) = (greedy_action(g.cache.out.view(), r), greedy_action(cache.out.view(), r));
            out.interventions.push(if bit_of(inc[b]) == 0 {
                vec![heard, other]
            } else {
                vec![other, heard]
            });
        }
    }
}

/// A trained Switch Riddle run as saved to disk (JSON).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedSwitchRun {
    /// Format version ([`SAVED_FORMAT`]; 1 from before the tag).
    pub format: u32,
    /// The task tag, `switch_riddle` (none in format 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<TaskKind>,
    /// The riddle (prisoners, message width, channel).
    pub switch_riddle: SwitchSetup,
    /// The trainer's configuration.
    pub train: TrainConfig,
    /// The unit.
    pub unit: UnitKind,
    /// The run's seed.
    pub seed: u64,
    /// Iterations trained.
    pub iterations: usize,
    /// The shared network's shape.
    pub spec: RecurrentSpec,
    /// Its parameters.
    pub params: Vec<f32>,
}

impl SwitchTrainer {
    /// Loads a run saved by [`Trainer::save`]; a missing, corrupt or
    /// ill-shaped file, or a run of another task, is a clear error naming it.
    pub fn load(path: &std::path::Path) -> Result<Self> {
        let malformed = |why: String| DiscoError::Malformed {
            path: path.to_path_buf(),
            why,
        };
        let saved: SavedSwitchRun = crate::learning::task::read_saved(path, "Switch Riddle")?;
        check_tag(saved.format, saved.task, TaskKind::SwitchRiddle).map_err(malformed)?;
        let train = saved.train.checked().map_err(|e| malformed(e.to_string()))?;
        let mut t = SwitchTrainer::new(saved.switch_riddle, train, saved.unit, saved.seed)
            .map_err(|e| malformed(e.to_string()))?;
        if saved.spec != *t.online.spec() {
            return Err(malformed(
                "the saved network does not fit the saved setup and configuration".into(),
            ));
        }
        t.online = t
            .online
            .with_params(saved.params)
            .map_err(|e| malformed(e.to_string()))?;
        t.target.copy_from(&t.online);
        t.iteration = saved.iterations;
        // The unit as the last trained iteration had it (on its schedule).
        crate::learning::dial::agent::schedule_unit(&mut t.unit, &t.cfg, t.iteration.saturating_sub(1));
        Ok(t)
    }
}

impl Trainer for SwitchTrainer {
    fn train_iteration(&mut self, window: &mut TrainWindow) -> Result<()> {
        let (loss, amp, ret) = self.train_step()?;
        window.update(loss, amp);
        window.training_return(ret);
        Ok(())
    }

    /// The normalised score over `episodes` greedy episodes.
    fn evaluate(&self, episodes: usize, rng: &mut Rng) -> Result<Evaluation> {
        let p = self.play(episodes, rng, false)?;
        Ok(Evaluation {
            mean_return: p.score(),
            amplitude: p.amplitude,
            messages: p.messages,
            scenes: Vec::new(),
        })
    }

    /// The normalised score with the units in training mode.
    fn train_mode_return(&self, episodes: usize, rng: &mut Rng) -> Result<f64> {
        Ok(self.play_mode(episodes, rng, false, UnitMode::Train)?.score())
    }

    /// One batch of greedy episodes: H(m) and I(situation, action; m) of the
    /// room agents' messages, and the causal influence of the incoming bit on
    /// the room agent's action (both bits tried from the same state).
    fn comm_metrics(&self, rng: &mut Rng) -> Result<CommMetrics> {
        let p = self.play(self.cfg.batch, rng, true)?;
        Ok(CommMetrics::from_counts_and_actions(&p.sent, &p.interventions, 2))
    }

    fn protocol(&self, episodes: usize, rng: &mut Rng) -> Result<Protocol> {
        let p = self.play(episodes, rng, false)?;
        Ok(Protocol {
            mean_return: p.score(),
            sent: p.sent,
            received: p.received,
        })
    }

    fn save(&self, path: &std::path::Path) -> Result<()> {
        crate::io::write_json(
            path,
            &SavedSwitchRun {
                format: SAVED_FORMAT,
                task: Some(TaskKind::SwitchRiddle),
                switch_riddle: self.setup.clone(),
                train: (*self.cfg).clone(),
                unit: self.unit.kind(),
                seed: self.seed,
                iterations: self.iteration,
                spec: *self.online.spec(),
                params: self.online.params.clone(),
            },
        )
    }

    /// The no-communication baseline's channel stays cut.
    fn set_channel(&mut self, channel: Channel) -> Result<()> {
        self.setup.channel = crate::learning::dial::agent::channel_for(self.unit.kind(), channel, self.setup.bits)?;
        Ok(())
    }
}

impl Task for SwitchSetup {
    /// Every method: the switch is one bit, which RIAL's two Q-values cover.
    fn check_unit(&self, unit: UnitKind, train: &TrainConfig) -> Result<()> {
        unit.build(train.unit_params()).map(|_| ())
    }

    fn cost_per_iteration(&self, train: &TrainConfig) -> f64 {
        // Every day: two GRU layers (six H x H maps each) and the head, for
        // every agent of every episode, online and target forward plus the
        // backward (about 4 x the forward).
        let h = train.a_hidden as f64;
        let per_row = 2.0 * 6.0 * h * h + h * h + 3.0 * h;
        4.0 * (self.days() * self.agents * train.batch) as f64 * per_row
    }

    fn describe(&self) -> String {
        format!(
            "Switch Riddle n = {} ({} days), {}-bit switch, channel {}",
            self.agents,
            self.days(),
            self.bits,
            self.channel.label()
        )
    }

    fn to_json(&self) -> serde_json::Value {
        serde_json::json!({ "switch-riddle": self })
    }

    fn check(&self) -> Result<()> {
        SwitchSetup::check(self)
    }

    fn check_config(&self, train: &TrainConfig) -> Result<()> {
        SwitchSetup::check_config(self, train)
    }

    fn protocol_axes(&self) -> [&'static str; 2] {
        ["day x visit x incoming bit x action (room agent)", "message"]
    }

    fn noisy_channel(&self) -> bool {
        self.channel != Channel::Identity
    }

    fn build(&self, train: &Checked<TrainConfig>, unit: UnitKind, seed: u64) -> Result<Box<dyn Trainer>> {
        Ok(Box::new(SwitchTrainer::new(self.clone(), train.clone(), unit, seed)?))
    }

    /// Loads a saved run and checks that it is of this setup.
    fn load(&self, path: &std::path::Path) -> Result<Box<dyn Trainer>> {
        let t = SwitchTrainer::load(path)?;
        let mut want = self.clone();
        want.channel = t.unit.kind().channel(want.channel);
        crate::learning::task::expect_setup(path, &t.setup, &want)?;
        Ok(Box::new(t))
    }
}
