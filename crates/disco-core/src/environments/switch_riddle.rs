//! The Switch Riddle (Foerster et al. 2016, DIAL's own benchmark): its rules
//! and its oracle, as below.
//!
//! n prisoners (n >= 3). Each day one of them, drawn uniformly and
//! independently every day, is in the interrogation room. The one in the room
//! may Tell ("everyone has been here") or do None; everyone else does None.
//! A Tell ends the episode with +1 for all if each prisoner has been in the
//! room on some day up to today (today counts), otherwise -1; after day
//! T = 4n - 6 without a Tell the episode ends with 0. The reward is shared.
//! The one-bit switch is not environment state here: it is DIAL's message,
//! which the trainer routes from the agent in the room on day t to the agent in
//! the room on day t + 1 (the semantics of DIAL's reference code).
//!
//! The oracle knows when everyone has been in: +1 if all n appear in the
//! schedule of days 1..T, else 0; no policy beats it per episode, so scores are
//! normalised by it ([`SwitchRiddle::oracle`], [`all_visited_probability`]).
//! Days are numbered from 1 in the docs and indexed from 0 in the code.

use rand::Rng as _;

use crate::error::{DiscoError, Result};
use crate::rng::{rng_from_seed, Rng};

/// What the agent in the room can do (everyone else does None).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SwitchAction {
    /// Wait.
    None,
    /// Claim that every prisoner has been in the room.
    Tell,
}

impl SwitchAction {
    /// The action of a Q-value index (0: None, 1: Tell).
    pub fn from_index(i: usize) -> Self {
        if i == 1 {
            SwitchAction::Tell
        } else {
            SwitchAction::None
        }
    }

    /// The Q-value index (0: None, 1: Tell).
    pub fn index(self) -> usize {
        match self {
            SwitchAction::None => 0,
            SwitchAction::Tell => 1,
        }
    }
}

/// One prisoner's observation on a day.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SwitchObs {
    /// Whether this prisoner is in the room today.
    pub in_room: bool,
    /// This prisoner's own action of yesterday (`None` on day 1).
    pub previous: Option<SwitchAction>,
}

/// What `step` returns, per prisoner.
#[derive(Debug, Clone, PartialEq)]
pub struct SwitchStep {
    /// Observations of the next day (meaningless once the episode is over).
    pub observations: Vec<SwitchObs>,
    /// The shared reward: +1 or -1 on a Tell, else 0.
    pub rewards: Vec<f32>,
    /// The episode is over (a Tell, or the last day).
    pub terminations: Vec<bool>,
    /// Never truncated: the last day ends the game itself.
    pub truncations: Vec<bool>,
}

/// One episode of the riddle.
#[derive(Debug, Clone)]
pub struct SwitchRiddle {
    agents: usize,
    /// The agent in the room on each day, drawn at reset.
    schedule: Vec<usize>,
    /// Index of today (0 = day 1).
    today: usize,
    visited: Vec<bool>,
    previous: Vec<Option<SwitchAction>>,
    done: bool,
}

impl SwitchRiddle {
    /// A riddle of `agents >= 3` prisoners.
    pub fn new(agents: usize) -> Result<Self> {
        Self::check(agents)?;
        Ok(Self {
            agents,
            schedule: vec![0; horizon(agents)],
            today: 0,
            visited: vec![false; agents],
            previous: vec![None; agents],
            done: true,
        })
    }

    /// The riddle needs at least 3 prisoners (with 2, the horizon 4n - 6 is 2
    /// days and "the other one has been here" is all there is to know).
    pub fn check(agents: usize) -> Result<()> {
        if agents < 3 {
            return Err(DiscoError::invalid(
                "agents",
                agents,
                "the Switch Riddle needs at least 3 prisoners (its horizon is 4n - 6 days)",
            ));
        }
        if agents > 64 {
            return Err(DiscoError::invalid(
                "agents",
                agents,
                "at most 64 prisoners (the horizon grows as 4n - 6 days)",
            ));
        }
        Ok(())
    }

    /// n.
    pub fn agents(&self) -> usize {
        self.agents
    }

    /// T = 4n - 6.
    pub fn days(&self) -> usize {
        self.schedule.len()
    }

    /// Starts an episode from `seed`; returns each prisoner's observation of day 1.
    pub fn reset(&mut self, seed: u64) -> Vec<SwitchObs> {
        self.reset_with(&mut rng_from_seed(seed))
    }

    /// Starts an episode, drawing the whole schedule from `rng` (one draw per day, in order).
    pub fn reset_with(&mut self, rng: &mut Rng) -> Vec<SwitchObs> {
        let n = self.agents;
        self.schedule.iter_mut().for_each(|s| *s = rng.random_range(0..n));
        self.start()
    }

    /// Starts an episode on a given schedule (one agent per day, each < n).
    pub fn reset_to(&mut self, schedule: &[usize]) -> Result<Vec<SwitchObs>> {
        if schedule.len() != self.days() || schedule.iter().any(|&a| a >= self.agents) {
            return Err(DiscoError::invalid(
                "schedule",
                format!("{schedule:?}"),
                format!("one agent in 0..{} per day for {} days", self.agents, self.days()),
            ));
        }
        self.schedule.copy_from_slice(schedule);
        Ok(self.start())
    }

    fn start(&mut self) -> Vec<SwitchObs> {
        self.today = 0;
        self.visited.iter_mut().for_each(|v| *v = false);
        self.visited[self.schedule[0]] = true;
        self.previous.iter_mut().for_each(|p| *p = None);
        self.done = false;
        self.observations()
    }

    fn observations(&self) -> Vec<SwitchObs> {
        let room = self.schedule[self.today.min(self.days() - 1)];
        (0..self.agents)
            .map(|i| SwitchObs {
                in_room: i == room,
                previous: self.previous[i],
            })
            .collect()
    }

    /// Prisoner `i`'s own action of yesterday (`None` on day 1).
    pub fn previous(&self, i: usize) -> Option<SwitchAction> {
        self.previous[i]
    }

    /// The agent in the room today.
    pub fn room(&self) -> usize {
        self.schedule[self.today.min(self.days() - 1)]
    }

    /// Today's index (0 = day 1).
    pub fn today(&self) -> usize {
        self.today
    }

    /// The agent in the room on day index `d`.
    pub fn room_on(&self, d: usize) -> usize {
        self.schedule[d]
    }

    /// Whether the episode is over.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Whether agent `i` has been in the room on some day up to today (today counts).
    pub fn has_visited(&self, i: usize) -> bool {
        self.visited[i]
    }

    /// Whether `i` was in the room on some day before today.
    pub fn visited_before_today(&self, i: usize) -> bool {
        self.schedule[..self.today].contains(&i)
    }

    /// Distinct prisoners who have been in the room up to today.
    pub fn distinct_visitors(&self) -> usize {
        self.visited.iter().filter(|&&v| v).count()
    }

    /// The oracle's reward for this schedule: 1 if every prisoner is drawn on
    /// some day 1..T, else 0 (it never tells wrongly).
    pub fn oracle(&self) -> f32 {
        let mut seen = vec![false; self.agents];
        self.schedule.iter().for_each(|&a| seen[a] = true);
        if seen.iter().all(|&s| s) {
            1.0
        } else {
            0.0
        }
    }

    /// One day: every prisoner acts; only the room's action counts (the
    /// others are forced to None whatever they chose).
    pub fn step(&mut self, actions: &[SwitchAction]) -> Result<SwitchStep> {
        if self.done {
            return Err(DiscoError::invalid("step", "after the end", "call reset before step"));
        }
        if actions.len() != self.agents {
            return Err(DiscoError::invalid(
                "actions",
                actions.len(),
                format!("expected one action per prisoner ({})", self.agents),
            ));
        }
        let room = self.room();
        let told = actions[room] == SwitchAction::Tell;
        let reward = match (told, self.visited.iter().all(|&v| v)) {
            (true, true) => 1.0,
            (true, false) => -1.0,
            (false, _) => 0.0,
        };
        for (i, p) in self.previous.iter_mut().enumerate() {
            *p = Some(if i == room { actions[room] } else { SwitchAction::None });
        }
        let last = self.today + 1 == self.days();
        self.done = told || last;
        if !self.done {
            self.today += 1;
            self.visited[self.schedule[self.today]] = true;
        }
        let n = self.agents;
        Ok(SwitchStep {
            observations: self.observations(),
            rewards: vec![reward; n],
            terminations: vec![self.done; n],
            truncations: vec![false; n],
        })
    }
}

/// The horizon T = 4n - 6.
pub fn horizon(agents: usize) -> usize {
    (4 * agents).saturating_sub(6).max(1)
}

/// The probability that all n prisoners have been in the room by day t:
/// sum over k of (-1)^k C(n, k) (1 - k/n)^t (inclusion-exclusion).
pub fn all_visited_probability(agents: usize, day: usize) -> f64 {
    let n = agents as f64;
    let mut binom = 1.0;
    let mut total = 0.0;
    for k in 0..=agents {
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        total += sign * binom * (1.0 - k as f64 / n).powi(day as i32);
        binom = binom * (n - k as f64) / (k as f64 + 1.0);
    }
    total
}

/// The oracle's expected reward P_n(T) = [`all_visited_probability`] at the horizon.
pub fn oracle_expectation(agents: usize) -> f64 {
    all_visited_probability(agents, horizon(agents))
}

/// A scripted prisoner, for exact checks: its action and message on a day
/// from what it knows (the day index, whether it was in before, the incoming
/// bit; `None` on day 1). Out-of-room prisoners are not asked.
pub type ScriptedPolicy = fn(day: usize, visited_before: bool, incoming: Option<bool>) -> (SwitchAction, bool);

/// A counting protocol for n = 3 (DIAL's paper draws the one its agents
/// learn as a decision tree; this is that protocol as we read it): the bulb is On when exactly two different prisoners have been in.
pub fn paper_protocol_n3(day: usize, visited_before: bool, incoming: Option<bool>) -> (SwitchAction, bool) {
    match (day, visited_before, incoming) {
        (0, _, _) => (SwitchAction::None, false),
        (1, true, _) => (SwitchAction::None, false),
        (1, false, _) => (SwitchAction::None, true),
        (_, true, bulb) => (SwitchAction::None, bulb.unwrap_or(false)),
        (_, false, Some(true)) => (SwitchAction::Tell, false),
        (_, false, _) => (SwitchAction::None, true),
    }
}

/// The mean reward of a scripted policy over every schedule of n prisoners
/// (n^T of them, each equally likely): the policy's exact expected reward.
pub fn exact_value(agents: usize, policy: ScriptedPolicy) -> Result<f64> {
    let days = horizon(agents);
    let count = (agents as u64)
        .checked_pow(days as u32)
        .filter(|&c| c <= 1 << 22)
        .ok_or_else(|| DiscoError::invalid("agents", agents, "too many schedules to enumerate (at most 4)"))?;
    let mut env = SwitchRiddle::new(agents)?;
    let mut schedule = vec![0; days];
    let mut total = 0.0;
    for code in 0..count {
        let mut c = code;
        for s in schedule.iter_mut() {
            *s = (c % agents as u64) as usize;
            c /= agents as u64;
        }
        total += f64::from(play_scripted(&mut env, &schedule, policy)?);
    }
    Ok(total / count as f64)
}

/// One episode of a scripted policy on a schedule; its reward.
pub fn play_scripted(env: &mut SwitchRiddle, schedule: &[usize], policy: ScriptedPolicy) -> Result<f32> {
    env.reset_to(schedule)?;
    let mut bulb: Option<bool> = None;
    loop {
        let (day, room) = (env.today(), env.room());
        let (action, message) = policy(day, env.visited_before_today(room), bulb);
        let mut actions = vec![SwitchAction::None; env.agents()];
        actions[room] = action;
        let out = env.step(&actions)?;
        if out.terminations[0] {
            return Ok(out.rewards[0]);
        }
        bulb = Some(message);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horizon_and_bad_sizes() {
        assert_eq!((horizon(3), horizon(4)), (6, 10));
        let e = SwitchRiddle::new(2).unwrap_err().to_string();
        assert!(e.contains("agents") && e.contains("at least 3"), "{e}");
        assert_eq!(SwitchRiddle::new(5).unwrap().days(), 14);
    }

    /// The exact probabilities that everyone has been in by day d, and the oracle's expectation.
    #[test]
    fn all_visited_probabilities_are_exact() {
        let n3 = [2.0 / 9.0, 4.0 / 9.0, 50.0 / 81.0, 20.0 / 27.0];
        for (d, p) in (3..=6).zip(n3) {
            assert!((all_visited_probability(3, d) - p).abs() < 1e-12, "day {d}");
        }
        let n4 = [
            3.0 / 32.0,
            15.0 / 64.0,
            195.0 / 512.0,
            525.0 / 1024.0,
            5103.0 / 8192.0,
            11655.0 / 16384.0,
            102_315.0 / 131_072.0,
        ];
        for (d, p) in (4..=10).zip(n4) {
            assert!((all_visited_probability(4, d) - p).abs() < 1e-12, "day {d}");
        }
        assert!(all_visited_probability(3, 2).abs() < 1e-12);
        assert!((oracle_expectation(3) - 20.0 / 27.0).abs() < 1e-12);
    }

    /// Invariants 1, 3, 4, 5: episode length, shared rewards only on the last
    /// day, +1 exactly when today's set is complete, forced None outside the room.
    #[test]
    fn rules_hold_on_every_schedule_of_three() {
        let mut env = SwitchRiddle::new(3).unwrap();
        for code in 0..729usize {
            let schedule: Vec<usize> = (0..6).map(|d| code / 3usize.pow(d as u32) % 3).collect();
            // Nobody tells (everyone outside the room "tries" to): T days, reward 0.
            env.reset_to(&schedule).unwrap();
            for d in 0..6 {
                let mut a = vec![SwitchAction::Tell; 3];
                a[env.room()] = SwitchAction::None;
                let out = env.step(&a).unwrap();
                assert_eq!(out.rewards, vec![0.0; 3]);
                assert_eq!(out.terminations[0], d == 5, "{schedule:?} day {d}");
                assert!(out.truncations.iter().all(|&t| !t));
            }
            assert!(env.step(&[SwitchAction::None; 3]).is_err());
            // A Tell on day t: +1 iff days 1..t hold all three.
            for t in 0..6 {
                env.reset_to(&schedule).unwrap();
                for _ in 0..t {
                    env.step(&[SwitchAction::None; 3]).unwrap();
                }
                let out = env.step(&[SwitchAction::Tell; 3]).unwrap();
                let complete = (0..3).all(|i| schedule[..=t].contains(&i));
                assert_eq!(out.rewards, vec![if complete { 1.0 } else { -1.0 }; 3]);
                assert!(out.terminations.iter().all(|&x| x));
                if t < 2 {
                    assert_eq!(out.rewards[0], -1.0);
                }
            }
            let oracle = (0..3).all(|i| schedule.contains(&i));
            assert_eq!(env.oracle(), if oracle { 1.0 } else { 0.0 });
        }
    }

    /// Each day's prisoner is uniform and independent of the
    /// previous day's (chi-square over the n x n pairs of consecutive days;
    /// 8 degrees of freedom, the 0.1% critical value is 26.12).
    #[test]
    fn the_daily_draw_is_uniform_and_independent() {
        let mut env = SwitchRiddle::new(3).unwrap();
        let mut rng = rng_from_seed(5);
        let mut pairs = [[0u64; 3]; 3];
        let episodes = 20_000;
        for _ in 0..episodes {
            env.reset_with(&mut rng);
            for d in 0..5 {
                pairs[env.room_on(d)][env.room_on(d + 1)] += 1;
            }
        }
        let expected = (episodes * 5) as f64 / 9.0;
        let chi2: f64 = pairs
            .iter()
            .flatten()
            .map(|&c| (c as f64 - expected).powi(2) / expected)
            .sum();
        assert!(chi2 < 26.12, "chi2 {chi2}: {pairs:?}");
    }

    /// Exact values of scripted policies, and the counting
    /// protocol earns exactly the oracle.
    #[test]
    fn scripted_policies_have_their_exact_values() {
        fn never(_: usize, _: bool, _: Option<bool>) -> (SwitchAction, bool) {
            (SwitchAction::None, false)
        }
        fn first_day(_: usize, _: bool, _: Option<bool>) -> (SwitchAction, bool) {
            (SwitchAction::Tell, false)
        }
        fn last_day(day: usize, _: bool, _: Option<bool>) -> (SwitchAction, bool) {
            (SwitchAction::from_index(usize::from(day == 5)), false)
        }
        assert_eq!(exact_value(3, never).unwrap(), 0.0);
        assert_eq!(exact_value(3, first_day).unwrap(), -1.0);
        assert!((exact_value(3, last_day).unwrap() - 13.0 / 27.0).abs() < 1e-12);
        assert!((exact_value(3, paper_protocol_n3).unwrap() - 20.0 / 27.0).abs() < 1e-12);
        let mut env = SwitchRiddle::new(3).unwrap();
        for code in 0..729usize {
            let schedule: Vec<usize> = (0..6).map(|d| code / 3usize.pow(d as u32) % 3).collect();
            env.reset_to(&schedule).unwrap();
            let oracle = env.oracle();
            assert_eq!(play_scripted(&mut env, &schedule, paper_protocol_n3).unwrap(), oracle);
        }
    }

    #[test]
    fn observations_say_who_is_in_and_what_each_did() {
        let mut env = SwitchRiddle::new(3).unwrap();
        let obs = env.reset_to(&[1, 1, 0, 2, 2, 0]).unwrap();
        assert_eq!(obs.iter().map(|o| o.in_room).collect::<Vec<_>>(), [false, true, false]);
        assert!(obs.iter().all(|o| o.previous.is_none()));
        let out = env
            .step(&[SwitchAction::Tell, SwitchAction::None, SwitchAction::None])
            .unwrap();
        assert_eq!(out.rewards[0], 0.0, "a Tell outside the room is forced to None");
        assert!(out.observations[1].in_room && env.visited_before_today(1));
        assert_eq!(out.observations[0].previous, Some(SwitchAction::None));
        assert_eq!(env.distinct_visitors(), 1);
    }
}
