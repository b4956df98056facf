//! The Matrix game (paper section 5.1, after Lowe et al.'s matrix communication games).
//!
//! N agents each get a number in `0..M`. With probability exactly 1/2 all get the
//! same number (drawn uniformly); otherwise the numbers are drawn uniformly among
//! the tuples that are not all equal. Each agent then answers "same" or
//! "different"; its reward is 1 if the answer is right, so the episode return
//! (the team reward) is the number of agents that answered right, at most N.

use rand::Rng as _;

use crate::error::{DiscoError, Result};
use crate::rng::{rng_from_seed, Rng};

/// Action: "all agents got the same number".
pub const SAME: usize = 0;
/// Action: "not all agents got the same number".
pub const DIFFERENT: usize = 1;

/// The game's rules for N agents and M numbers, with PettingZoo's parallel
/// shape: `reset(seed)` gives each agent its observation, `step(actions)`
/// every agent's reward, termination and truncation.
///
/// ```
/// use disco_core::environments::{MatrixGame, DIFFERENT, SAME};
///
/// let mut game = MatrixGame::new(3, 4)?;
/// let obs = game.reset(42);
/// let all_same = obs.numbers.iter().all(|&n| n == obs.numbers[0]);
/// let answer = if all_same { SAME } else { DIFFERENT };
/// let step = game.step(&[answer; 3])?;
/// assert_eq!(step.rewards, vec![1.0; 3]);
/// assert_eq!(step.terminations, vec![true; 3]);
/// assert!(game.step(&[SAME; 3]).is_err(), "the episode is over");
/// # Ok::<(), disco_core::DiscoError>(())
/// ```
#[derive(Debug, Clone)]
pub struct MatrixGame {
    n_agents: usize,
    n_numbers: usize,
    rng: Rng,
    numbers: Vec<usize>,
    done: bool,
}

/// Observations at reset: each agent's number.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MatrixObs {
    /// Agent i's number.
    pub numbers: Vec<usize>,
}

/// What `step` returns, per agent.
#[derive(Debug, Clone, PartialEq)]
pub struct MatrixStep {
    /// Observations after the step (the numbers do not change).
    pub observations: Vec<usize>,
    /// 1 for a right answer, 0 otherwise.
    pub rewards: Vec<f32>,
    /// Every agent terminates after its one answer.
    pub terminations: Vec<bool>,
    /// Never truncated.
    pub truncations: Vec<bool>,
}

impl MatrixGame {
    /// A game with `n_agents >= 2` agents and `n_numbers >= 2` numbers.
    pub fn new(n_agents: usize, n_numbers: usize) -> Result<Self> {
        Self::check(n_agents, n_numbers)?;
        Ok(Self {
            n_agents,
            n_numbers,
            rng: rng_from_seed(0),
            numbers: vec![0; n_agents],
            done: true,
        })
    }

    /// Validates N and M.
    pub fn check(n_agents: usize, n_numbers: usize) -> Result<()> {
        if n_agents < 2 {
            return Err(DiscoError::invalid(
                "agents",
                n_agents,
                "the Matrix game needs at least 2 agents",
            ));
        }
        if n_numbers < 2 {
            return Err(DiscoError::invalid(
                "numbers",
                n_numbers,
                "the Matrix game needs at least 2 numbers",
            ));
        }
        Ok(())
    }

    /// N.
    pub fn n_agents(&self) -> usize {
        self.n_agents
    }

    /// M.
    pub fn n_numbers(&self) -> usize {
        self.n_numbers
    }

    /// This episode's numbers, one per agent.
    pub fn numbers(&self) -> &[usize] {
        &self.numbers
    }

    /// Whether the episode is over (or not started): `step` needs a `reset` first.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Draws one episode's numbers into `out` (length N) from `rng`.
    pub fn sample_into(n_agents: usize, n_numbers: usize, rng: &mut Rng, out: &mut [usize]) {
        debug_assert_eq!(out.len(), n_agents);
        if rng.random_bool(0.5) {
            let v = rng.random_range(0..n_numbers);
            out.iter_mut().for_each(|o| *o = v);
        } else {
            // Uniform over the tuples that are not all equal, by rejection
            // (acceptance probability 1 - M^(1-N) >= 1/2).
            loop {
                out.iter_mut().for_each(|o| *o = rng.random_range(0..n_numbers));
                if out.iter().any(|&o| o != out[0]) {
                    break;
                }
            }
        }
    }

    /// Per-agent rewards of `actions` on `numbers`.
    pub fn rewards_into(numbers: &[usize], actions: &[usize], out: &mut [f32]) {
        let same = numbers.iter().all(|&n| n == numbers[0]);
        let right = if same { SAME } else { DIFFERENT };
        for (o, &a) in out.iter_mut().zip(actions) {
            *o = if a == right { 1.0 } else { 0.0 };
        }
    }

    /// Starts an episode from `seed`; returns each agent's observation.
    pub fn reset(&mut self, seed: u64) -> MatrixObs {
        self.rng = rng_from_seed(seed);
        Self::sample_into(self.n_agents, self.n_numbers, &mut self.rng, &mut self.numbers);
        self.done = false;
        MatrixObs {
            numbers: self.numbers.clone(),
        }
    }

    /// Every agent answers; the episode ends.
    pub fn step(&mut self, actions: &[usize]) -> Result<MatrixStep> {
        if self.done {
            return Err(DiscoError::invalid("step", "after the end", "call reset before step"));
        }
        if actions.len() != self.n_agents {
            return Err(DiscoError::invalid(
                "actions",
                actions.len(),
                format!("expected one action per agent ({})", self.n_agents),
            ));
        }
        if let Some(&bad) = actions.iter().find(|&&a| a > DIFFERENT) {
            return Err(DiscoError::invalid(
                "action",
                bad,
                "actions are 0 (same) or 1 (different)",
            ));
        }
        let mut rewards = vec![0.0; self.n_agents];
        Self::rewards_into(&self.numbers, actions, &mut rewards);
        self.done = true;
        Ok(MatrixStep {
            observations: self.numbers.clone(),
            rewards,
            terminations: vec![true; self.n_agents],
            truncations: vec![false; self.n_agents],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_same_rate_is_one_half_and_others_are_never_all_equal() {
        for (n, m) in [(3, 4), (5, 256), (10, 2), (2, 2)] {
            let mut rng = rng_from_seed(17);
            let draws = 20_000;
            let mut same = 0;
            let mut buf = vec![0; n];
            let mut counts = vec![0usize; m];
            for _ in 0..draws {
                MatrixGame::sample_into(n, m, &mut rng, &mut buf);
                if buf.iter().all(|&x| x == buf[0]) {
                    same += 1;
                }
                assert!(buf.iter().all(|&x| x < m));
                counts[buf[0]] += 1;
            }
            let p = same as f64 / draws as f64;
            let tol = 5.0 * (0.25f64 / draws as f64).sqrt();
            assert!((p - 0.5).abs() < tol, "N={n} M={m}: all-same rate {p}");
            // Agent 0's number is uniform in 0..M (chi-square would be stricter; a
            // five-sigma bound per bin is enough to catch an off-by-one range).
            if m <= 4 {
                let e = draws as f64 / m as f64;
                for &c in &counts {
                    let sd = (e * (1.0 - 1.0 / m as f64)).sqrt();
                    assert!((c as f64 - e).abs() < 5.0 * sd, "N={n} M={m}: counts {counts:?}");
                }
            }
        }
    }

    #[test]
    fn rewards_count_correct_agents() {
        let mut r = vec![0.0; 3];
        MatrixGame::rewards_into(&[2, 2, 2], &[SAME, SAME, DIFFERENT], &mut r);
        assert_eq!(r, vec![1.0, 1.0, 0.0]);
        MatrixGame::rewards_into(&[2, 1, 2], &[SAME, DIFFERENT, DIFFERENT], &mut r);
        assert_eq!(r, vec![0.0, 1.0, 1.0]);
        // Paper Table 3 (N = 2): same numbers, (S, S) -> 2, (S, D) -> 1, (D, D) -> 0.
        let mut r2 = vec![0.0; 2];
        for (acts, total) in [
            ([SAME, SAME], 2.0),
            ([SAME, DIFFERENT], 1.0),
            ([DIFFERENT, DIFFERENT], 0.0),
        ] {
            MatrixGame::rewards_into(&[0, 0], &acts, &mut r2);
            assert_eq!(r2.iter().sum::<f32>(), total);
            MatrixGame::rewards_into(&[0, 1], &acts, &mut r2);
            assert_eq!(r2.iter().sum::<f32>(), 2.0 - total);
        }
    }

    #[test]
    fn parallel_api_reset_and_step() {
        let mut g = MatrixGame::new(3, 4).unwrap();
        let o1 = g.reset(5);
        assert_eq!(o1, g.clone().reset(5), "same seed, same episode");
        let s = g.step(&[SAME, SAME, SAME]).unwrap();
        assert_eq!(s.observations, o1.numbers);
        assert!(s.terminations.iter().all(|&t| t));
        assert!(s.truncations.iter().all(|&t| !t));
        assert!(g.step(&[SAME, SAME, SAME]).is_err(), "step after the end");
        g.reset(6);
        assert!(g.step(&[SAME, 2, SAME]).is_err());
        assert!(g.step(&[SAME]).is_err());
    }

    #[test]
    fn bad_sizes_are_clear_errors() {
        assert!(MatrixGame::new(1, 4).unwrap_err().to_string().contains("agents"));
        assert!(MatrixGame::new(3, 1).unwrap_err().to_string().contains("numbers"));
    }
}
