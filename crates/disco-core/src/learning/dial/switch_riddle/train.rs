//! One training iteration: the batch played by the online and the target
//! networks (with the messages' caches kept), then backpropagation through
//! time and across agents.

use super::*;

/// The room agents' message logits of a day (one per episode), `nudge` added.
fn room_logits(out: &Array2<f32>, envs: &[SwitchRiddle], t: usize, nudge: Option<Nudge>) -> Array2<f32> {
    let bs = envs.len();
    let mut x = Array2::from_shape_fn((bs, 1), |(b, _)| message_logit(out.view(), envs[b].room_on(t) * bs + b));
    if let Some(n) = nudge.filter(|n| n.day == t && envs[n.episode].room_on(t) == n.agent) {
        x[[n.episode, 0]] += n.by;
    }
    x
}

/// The target network's side of a rollout: its state, buffers and messages
/// (kept by the trainer between iterations, so no iteration allocates them).
pub(super) struct TargetPlay {
    state: RecurrentState,
    cache: StepCache,
    scratch: RecurrentScratch,
    incoming: Option<Vec<f32>>,
}

impl TargetPlay {
    fn new(spec: &RecurrentSpec, rows: usize) -> Self {
        Self {
            state: RecurrentState::zeros(spec, rows),
            cache: StepCache::new(spec, rows),
            scratch: RecurrentScratch::new(spec, rows),
            incoming: None,
        }
    }

    /// Day 1 again: zero state, no message yet.
    fn restart(&mut self) {
        self.state.clear();
        self.incoming = None;
    }
}

impl SwitchTrainer {
    /// Plays one training batch (DIAL's training steps 1-2) and keeps what the loss needs.
    pub(super) fn rollout(&mut self, rng: &mut Rng, nudge: Option<Nudge>) -> Result<Rollout> {
        let (n, bs, days) = (self.setup.agents, self.cfg.batch, self.setup.days());
        let (rows, spec) = (n * bs, *self.online.spec());
        let mut envs: Vec<SwitchRiddle> = (0..bs).map(|_| SwitchRiddle::new(n)).collect::<Result<_>>()?;
        let oracle: f64 = envs
            .iter_mut()
            .map(|e| {
                e.reset_with(rng);
                f64::from(e.oracle())
            })
            .sum();
        if self.caches.len() < days {
            self.caches.resize_with(days, || StepCache::new(&spec, rows));
        }
        let mut state = RecurrentState::zeros(&spec, rows);
        let mut target = self.target_play.take().unwrap_or_else(|| TargetPlay::new(&spec, rows));
        target.restart();
        let mut inputs = DayInputs::new(n, bs);
        let mut previous = vec![vec![0usize; n]; bs];
        let mut incoming: Option<Vec<f32>> = None;
        let mut roll = Rollout {
            last: vec![days - 1; bs],
            ..Rollout::default()
        };
        let (mut amp, mut sent, mut reward) = (0.0, 0usize, 0.0);
        for t in 0..days {
            if envs.iter().all(SwitchRiddle::is_done) {
                break;
            }
            inputs.set(&envs, t, incoming.as_deref(), &previous);
            self.online
                .step(inputs.input(bs), &mut state, &mut self.caches[t], &mut self.scratch);
            let actions = self.explore(&envs, t, rng);
            let x = room_logits(&self.caches[t].out, &envs, t, nudge);
            let (received, cache) = if self.unit.discretizer().estimator() == Estimator::QLearning {
                // RIAL: the room agent's message epsilon-greedy on its two
                // message Q-values (the gap's sign is the greedy bit).
                let eps = f64::from(self.cfg.epsilon(self.iteration));
                let bits: Vec<usize> = (0..bs)
                    .map(|b| {
                        if rng.random_bool(eps) {
                            rng.random_range(0..2)
                        } else {
                            usize::from(x[[b, 0]] > 0.0)
                        }
                    })
                    .collect();
                let m = Array2::from_shape_fn((bs, 1), |(b, _)| bits[b] as f32);
                roll.sent.push(bits);
                (self.setup.channel.forward(m.view(), 1, rng).0, MessageCache::default())
            } else {
                send_train(&self.unit, &self.setup.channel, x.view(), 1, |m| m.to_owned(), rng)
            };
            incoming = Some(received.column(0).to_vec());
            let mut rewards = vec![0.0; bs];
            for (b, env) in envs.iter_mut().enumerate() {
                previous[b]
                    .iter_mut()
                    .enumerate()
                    .for_each(|(i, p)| *p = 1 + actions[i * bs + b]);
                if env.is_done() {
                    continue;
                }
                amp += f64::from(x[[b, 0]].abs());
                sent += 1;
                let acts: Vec<SwitchAction> = (0..n).map(|i| SwitchAction::from_index(actions[i * bs + b])).collect();
                let out = env.step(&acts)?;
                rewards[b] = out.rewards[0];
                reward += f64::from(out.rewards[0]);
                if out.terminations[0] {
                    roll.last[b] = t;
                }
            }
            let value = self.target_values(&mut target, &mut inputs, &envs, t, rng);
            roll.room.push(envs.iter().map(|e| e.room_on(t)).collect());
            roll.action.push(actions);
            roll.reward.push(rewards);
            roll.value.push(value);
            roll.messages.push(cache);
            roll.days = t + 1;
        }
        roll.amplitude = amp / sent.max(1) as f64;
        roll.normalised = normalised(reward, oracle);
        self.target_play = Some(target);
        Ok(roll)
    }

    /// The actions of day `t`: the room agent of a live episode acts
    /// epsilon-greedily over {None, Tell}; everyone else does None.
    fn explore(&self, envs: &[SwitchRiddle], t: usize, rng: &mut Rng) -> Vec<usize> {
        let bs = envs.len();
        let eps = f64::from(self.cfg.epsilon(self.iteration));
        let q = self.caches[t].out.view();
        let mut actions = vec![0; q.nrows()];
        for (b, env) in envs.iter().enumerate() {
            if env.is_done() {
                continue;
            }
            let r = env.room_on(t) * bs + b;
            actions[r] = if rng.random_bool(eps) {
                rng.random_range(0..2)
            } else {
                greedy_action(q, r)
            };
        }
        actions
    }

    /// The target network's day `t` on the same observations, its own state and
    /// its own messages: each row's bootstrap value, the largest target Q over
    /// the actions valid for it (both in the room, None outside), or with
    /// double Q the target's value of the online network's choice.
    fn target_values(
        &self,
        tp: &mut TargetPlay,
        inputs: &mut DayInputs,
        envs: &[SwitchRiddle],
        t: usize,
        rng: &mut Rng,
    ) -> Vec<f32> {
        let bs = envs.len();
        inputs.set_messages(envs, t, tp.incoming.as_deref());
        self.target
            .step(inputs.input(bs), &mut tp.state, &mut tp.cache, &mut tp.scratch);
        let (tq, q) = (tp.cache.out.view(), self.caches[t].out.view());
        let value = (0..tq.nrows())
            .map(|r| {
                let b = r % bs;
                if envs[b].room_on(t) != r / bs {
                    tq[[r, 0]]
                } else if self.cfg.double_q {
                    tq[[r, greedy_action(q, r)]]
                } else {
                    tq[[r, 0]].max(tq[[r, 1]])
                }
            })
            .collect();
        let x = room_logits(&tp.cache.out, envs, t, None);
        let (received, _) = send_train(&self.unit, &self.setup.channel, x.view(), 1, |m| m.to_owned(), rng);
        tp.incoming = Some(received.column(0).to_vec());
        value
    }

    /// The TD loss of every live (agent, day) of a rollout, scaled by
    /// 1 / (n x batch), and its gradient into `self.grad` (DIAL's training steps
    /// 3-5 without the clip), from the last day to the first. Keeps each day's
    /// dL/d(room logit) in `self.d_logits`.
    pub(super) fn backward(&mut self, roll: &Rollout) -> f64 {
        let (n, bs) = (self.setup.agents, self.cfg.batch);
        let rows = n * bs;
        let scale = 1.0 / rows as f32;
        self.grad.iter_mut().for_each(|g| *g = 0.0);
        let mut d_state = RecurrentState::zeros(self.online.spec(), rows);
        let mut d_out = Array2::<f32>::zeros((rows, self.online.spec().outputs));
        let mut d_msg = vec![0.0; rows];
        let mut d_received: Option<Vec<f32>> = None;
        self.d_logits = vec![vec![0.0; bs]; roll.days];
        let mut loss = 0.0;
        // The score-function method: each episode's loss of the days after
        // the current one (what a message sent today can change), and the
        // messages' weights (L - b) / rows.
        let score = self.unit.discretizer().estimator() == Estimator::ScoreFunction;
        let rial = self.unit.discretizer().estimator() == Estimator::QLearning;
        let heard = self.setup.channel != Channel::Cut;
        let base = self.baseline.get(self.cfg.reinforce_baseline);
        let mut later = vec![0.0f64; bs];
        let (mut sender_total, mut senders) = (0.0f64, 0usize);
        for t in (0..roll.days).rev() {
            d_out.fill(0.0);
            let q = &self.caches[t].out;
            for r in 0..rows {
                let b = r % bs;
                if t > roll.last[b] {
                    continue;
                }
                let y = if t == roll.last[b] {
                    roll.reward[t][b]
                } else {
                    roll.value[t + 1][r]
                };
                let a = roll.action[t][r];
                let (l, dl) = self.cfg.loss.value_and_grad(q[[r, a]] - y);
                loss += f64::from(l * scale);
                d_out[[r, a]] = dl * scale;
            }
            if rial {
                // RIAL: the room agent's Q-value of the message it sent takes
                // the target of its action (the team's return from tomorrow
                // on, by the target network); no gradient crosses the channel.
                for b in 0..bs {
                    if t > roll.last[b] {
                        continue;
                    }
                    let r = roll.room[t][b] * bs + b;
                    let y = if t == roll.last[b] {
                        roll.reward[t][b]
                    } else {
                        roll.value[t + 1][r]
                    };
                    let m = 2 + roll.sent[t][b];
                    d_out[[r, m]] = self.cfg.loss.value_and_grad(q[[r, m]] - y).1 * scale;
                }
            } else if score {
                // Today's messages reach tomorrow's room agent: L is every later day's loss.
                let sc = roll.messages[t].score();
                for b in 0..bs {
                    if t < roll.last[b] && heard {
                        let w = (later[b] - base) as f32 * scale;
                        d_out[[roll.room[t][b] * bs + b, 2]] = w * sc[[b, 0]];
                        self.d_logits[t][b] = w * sc[[b, 0]];
                        (sender_total, senders) = (sender_total + later[b], senders + 1);
                    }
                }
                for r in 0..rows {
                    let b = r % bs;
                    if t <= roll.last[b] {
                        let a = roll.action[t][r];
                        let y = if t == roll.last[b] {
                            roll.reward[t][b]
                        } else {
                            roll.value[t + 1][r]
                        };
                        later[b] += f64::from(self.cfg.loss.value_and_grad(q[[r, a]] - y).0);
                    }
                }
            } else if let Some(dr) = &d_received {
                let dr = ArrayView2::from_shape((bs, 1), dr).expect("one per episode");
                let d = send_backward(&self.unit, &self.setup.channel, &roll.messages[t], dr, |d| d.to_owned());
                for b in 0..bs {
                    d_out[[roll.room[t][b] * bs + b, 2]] = d[[b, 0]];
                    self.d_logits[t][b] = d[[b, 0]];
                }
            }
            self.online.backward(
                &self.caches[t],
                d_out.view(),
                &mut d_state,
                &mut self.grad,
                &mut self.scratch,
                &mut d_msg,
            );
            d_received = (t > 0).then(|| (0..bs).map(|b| d_msg[roll.room[t][b] * bs + b]).collect());
        }
        if senders > 0 {
            self.baseline
                .update(sender_total / senders as f64, self.cfg.reinforce_baseline_rate);
        }
        loss
    }
}
