use super::*;

fn setup(agents: usize) -> SwitchSetup {
    SwitchSetup {
        agents,
        bits: 1,
        channel: Channel::Identity,
    }
}

/// DIAL's settings at a small width, for fast tests.
fn cfg(batch: usize, hidden: usize) -> Checked<TrainConfig> {
    let mut c = TrainConfig::default();
    super::dial_switch_defaults(&mut c);
    c.batch = batch;
    c.a_hidden = hidden;
    c.checked().unwrap()
}

/// The loss of one training batch played from `seed`, with a nudged logit;
/// the actions taken and the ReLU pattern of every day (a finite difference
/// is a derivative only if neither changes).
fn batch_loss(t: &mut SwitchTrainer, seed: u64, nudge: Option<Nudge>) -> (f64, (Vec<Vec<usize>>, Vec<bool>)) {
    let (loss, roll) = t.loss_and_gradient(&mut rng_from_seed(seed), nudge).unwrap();
    let relus = t.caches[..roll.days].iter().flat_map(|c| c.relu_pattern()).collect();
    (loss, (roll.action, relus))
}

/// A trainer that explores uniformly (epsilon 1), so that episodes of every
/// length occur and no nudge can change an action.
fn exploring(batch: usize, hidden: usize, unit: UnitKind, seed: u64) -> SwitchTrainer {
    let mut c = (*cfg(batch, hidden)).clone();
    c.eps_start = 1.0;
    c.eps_end = 1.0;
    let mut t = SwitchTrainer::new(setup(3), c.checked().unwrap(), unit, seed).unwrap();
    // Weights far larger than DIAL's GRU init (the message then moves the
    // loss by more than a float's rounding does).
    let mut rng = rng_from_seed(seed + 100);
    t.online
        .params
        .iter_mut()
        .for_each(|p| *p = rng.random_range(-0.5..0.5));
    t.target.copy_from(&t.online);
    t
}

/// The gradient reaching the first
/// day's message (through the next day's room agent, the batch norm, both
/// GRUs and every later day) matches a finite difference of the whole batch's
/// loss, for the differentiable units; a nudge to the logit of an agent
/// outside the room changes nothing at all.
#[test]
#[allow(clippy::needless_range_loop)]
fn the_gradient_reaching_the_first_days_message_matches_finite_differences() {
    for unit in [UnitKind::Dru, UnitKind::Continuous] {
        let mut t = exploring(10, 12, unit, 3);
        let seed = 11;
        let (_, base) = batch_loss(&mut t, seed, None);
        let (_, roll) = t.loss_and_gradient(&mut rng_from_seed(seed), None).unwrap();
        let analytic = t.d_logits[0].clone();
        let (mut checked, mut largest, mut kinks) = (0, 0.0f64, 0);
        for b in 0..10 {
            if roll.last[b] == 0 {
                continue; // told on day 1: nobody heard its message
            }
            let agent = roll.room[0][b];
            // Central differences at h and h/2, Richardson-extrapolated: the
            // batch norm of a group in which one row moves is strongly curved.
            let nudge = |by| {
                Some(Nudge {
                    day: 0,
                    agent,
                    episode: b,
                    by,
                })
            };
            let mut central = |h: f32| {
                let (lp, sp) = batch_loss(&mut t, seed, nudge(h));
                let (lm, sm) = batch_loss(&mut t, seed, nudge(-h));
                ((lp - lm) / (2.0 * f64::from(h)), sp == base && sm == base)
            };
            let ((f1, smooth1), (f2, smooth2)) = (central(5e-3), central(2.5e-3));
            if !(smooth1 && smooth2) {
                kinks += 1;
                continue;
            }
            let fd = (4.0 * f2 - f1) / 3.0;
            let an = f64::from(analytic[b]);
            assert!(
                (an - fd).abs() < 3e-2 * fd.abs() + 2e-5,
                "{unit} episode {b}: analytic {an} vs fd {fd}"
            );
            largest = largest.max(an.abs());
            checked += 1;
            let outside = (agent + 1) % 3;
            let quiet = Some(Nudge {
                day: 0,
                agent: outside,
                episode: b,
                by: 0.5,
            });
            let (l0, _) = batch_loss(&mut t, seed, None);
            assert_eq!(
                batch_loss(&mut t, seed, quiet).0,
                l0,
                "{unit}: an unheard message mattered"
            );
        }
        assert!(
            checked >= 3,
            "{unit}: only {checked} episodes lasted past day 1 without a kink ({kinks} kinks)"
        );
        assert!(
            largest > 1e-4,
            "{unit}: no gradient reached day 1's messages ({largest})"
        );
    }
}

/// The same gradient through the network's parameters: a sample of the
/// message branch's and the first GRU's parameters against finite differences
/// of the batch loss (every path of BPTT and of the channel between agents).
#[test]
fn the_parameter_gradient_of_a_batch_matches_finite_differences() {
    let mut t = exploring(4, 8, UnitKind::Dru, 5);
    let seed = 21;
    let (_, base) = batch_loss(&mut t, seed, None);
    t.loss_and_gradient(&mut rng_from_seed(seed), None).unwrap();
    let grad = t.grad.clone();
    let n = t.online.n_params();
    let h = 5e-3;
    let (mut checked, mut skipped) = (0, 0);
    for i in (0..n).step_by(n / 150) {
        let o = t.online.params[i];
        t.online.params[i] = o + h;
        let (lp, ap) = batch_loss(&mut t, seed, None);
        t.online.params[i] = o - h;
        let (lm, am) = batch_loss(&mut t, seed, None);
        t.online.params[i] = o;
        if ap != base || am != base {
            skipped += 1;
            continue;
        }
        let fd = (lp - lm) / (2.0 * f64::from(h));
        let an = f64::from(grad[i]);
        assert!(
            (an - fd).abs() < 3e-2 * fd.abs() + 2e-4,
            "param {i}: analytic {an} vs fd {fd}"
        );
        checked += 1;
    }
    assert!(
        checked > 100 && skipped * 10 < checked,
        "{checked} checked, {skipped} skipped"
    );
}

/// Outside the room every action is None and no logit is trained; the room
/// agent's logit is, once someone heard it.
#[test]
fn only_the_room_agents_act_and_only_their_messages_get_gradient() {
    let mut t = SwitchTrainer::new(setup(4), cfg(8, 8), UnitKind::StDru, 2).unwrap();
    t.cfg = {
        let mut c = (*t.cfg).clone();
        c.eps_start = 1.0;
        c.eps_end = 1.0;
        c.checked().unwrap()
    };
    let (_, roll) = t.loss_and_gradient(&mut rng_from_seed(1), None).unwrap();
    for day in 0..roll.days {
        for r in 0..32 {
            if roll.room[day][r % 8] != r / 8 {
                assert_eq!(roll.action[day][r], 0, "day {day} row {r}");
            }
        }
    }
    let heard = (0..roll.days.saturating_sub(1)).any(|d| t.d_logits[d].iter().any(|&g| g != 0.0));
    assert!(heard, "no message got gradient");
}

/// RIAL's room agents learn their message Q-values from their own TD loss:
/// nothing comes back across the channel (a DIAL unit's does: the control),
/// and the head has RIAL's two message Q-values.
#[test]
fn rial_messages_get_no_gradient_through_the_channel() {
    for (unit, crosses) in [(UnitKind::Rial, false), (UnitKind::Ste, true)] {
        let mut t = exploring(8, 8, unit, 2);
        let (_, roll) = t.loss_and_gradient(&mut rng_from_seed(1), None).unwrap();
        let heard = (0..roll.days).any(|d| t.d_logits[d].iter().any(|&g| g != 0.0));
        assert_eq!(heard, crosses, "{unit}");
        assert!(t.grad.iter().any(|&g| g != 0.0), "{unit}: nothing learns");
        if unit == UnitKind::Rial {
            assert!(roll.sent.iter().flatten().all(|&m| m < 2));
            assert_eq!(t.online.spec().outputs, 4, "Q(None), Q(Tell), Q(m = 0), Q(m = 1)");
        }
    }
}

/// The same seed trains to the same network; another seed does not.
#[test]
fn runs_repeat_bit_for_bit_per_seed() {
    let run = |seed| {
        let mut t = SwitchTrainer::new(setup(3), cfg(4, 8), UnitKind::Gs, seed).unwrap();
        for _ in 0..5 {
            t.train_step().unwrap();
        }
        t.online.params
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

/// Evaluation messages are bits, the decision table counts one entry per
/// room agent per live day, and the table's days never pass the horizon.
#[test]
fn greedy_play_counts_every_live_day_once() {
    let t = SwitchTrainer::new(setup(3), cfg(5, 8), UnitKind::Dru, 4).unwrap();
    let p = t.play(12, &mut rng_from_seed(3), true).unwrap();
    assert_eq!(p.oracle.fract(), 0.0);
    assert!(p.oracle <= 12.0 && p.reward.abs() <= 12.0);
    let days: u64 = p.sent.sum();
    assert_eq!(days, p.received.sum());
    assert!((12..=72).contains(&days), "{days}");
    assert_eq!(p.messages.dim(), (4 * 6, 1));
    assert!(p.messages.iter().all(|&b| b <= 1));
    assert!(p.interventions.iter().all(|a| a.len() == 2 && a.iter().all(|&x| x < 2)));
    assert_eq!(
        p.interventions.len() as u64,
        days - 12,
        "one per room agent after day 1"
    );
}

#[test]
fn saved_runs_load_back_and_other_tasks_are_refused() {
    let mut t = SwitchTrainer::new(setup(3), cfg(4, 8), UnitKind::Dru, 5).unwrap();
    for _ in 0..3 {
        t.train_step().unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sw.json");
    t.save(&path).unwrap();
    let back = setup(3).load(&path).unwrap();
    let a = t.protocol(40, &mut rng_from_seed(8)).unwrap();
    let b = back.protocol(40, &mut rng_from_seed(8)).unwrap();
    assert_eq!((a.mean_return, a.sent), (b.mean_return, b.sent));
    let e = setup(4).load(&path).err().expect("another riddle").to_string();
    assert!(e.contains("sw.json") && e.contains("n = 3"), "{e}");
    // A saved run of another task.
    let sl = crate::learning::dial::SlTrainer::new(
        crate::learning::dial::SlSetup {
            bits: 3,
            channel: Channel::Identity,
            integration: crate::environments::Integration::V3,
        },
        TrainConfig::default().checked().unwrap(),
        UnitKind::Dru,
        1,
    )
    .unwrap();
    let other = dir.path().join("sl.json");
    sl.save(&other).unwrap();
    let e = setup(3).load(&other).err().expect("a speaker-listener run").to_string();
    assert!(
        e.contains("sl.json") && e.contains("not a saved Switch Riddle run"),
        "{e}"
    );
}

#[test]
fn bad_setups_and_configs_are_clear_errors() {
    let e = SwitchTrainer::new(setup(2), cfg(4, 8), UnitKind::Dru, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("at least 3"), "{e}");
    let mut s = setup(3);
    s.bits = 2;
    let e = s.check().unwrap_err().to_string();
    assert!(e.contains("bits") && e.contains("one bit"), "{e}");
    let mut c = (*cfg(4, 8)).clone();
    c.regime = Regime::Rllib;
    let e = setup(3).check_config(&c).unwrap_err().to_string();
    assert!(e.contains("regime"), "{e}");
    c.regime = Regime::Dial;
    c.dueling = 16;
    assert!(setup(3).check_config(&c).unwrap_err().to_string().contains("dueling"));
}

/// DIAL with DRU learns the riddle for n = 3 with DIAL's network and
/// settings: within 300 iterations of 32 episodes (6% of the paper's budget),
/// the greedy team beats the best no-communication policy reported for the
/// PyTorch port (0.722 normalised) by 0.06 on 2,000 episodes (a score's
/// standard error there is below 0.02). Seeds 1-4 all pass (checked when written); at width
/// 64 three of them do not, so the test keeps DIAL's width (128).
#[test]
fn dru_learns_to_beat_every_silent_policy() {
    let mut t = SwitchTrainer::new(setup(3), cfg(32, 128), UnitKind::Dru, 1).unwrap();
    for _ in 0..300 {
        t.train_step().unwrap();
    }
    let p = t.play(2_000, &mut rng_from_seed(2), false).unwrap();
    assert!(p.score() > 0.722 + 0.06, "normalised {:.3}", p.score());
}
