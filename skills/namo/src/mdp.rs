//! The NAMO-MDP (Sections III-B and IV-B): an abstract MDP whose states
//! are free-space regions and whose actions clear one obstacle to open a
//! neighbouring region. An action's Q-value is its manipulation reward,
//! eq. (3), plus the value of the region it reaches; values propagate
//! backwards from the goal region.

use serde::{Deserialize, Serialize};

/// The constants of eq. (3) and the MDP.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RewardParams {
    /// Magnitude of each cost term (the paper: 200 / 4 = 25).
    pub alpha: f64,
    /// Steepness (10).
    pub beta: f64,
    /// Shift (5).
    pub eta: f64,
    /// Reward of the goal region (200).
    pub terminal: f64,
    /// Discount of the reached region's value (1: the paper's expected
    /// rewards are the terminal reward minus the costs).
    pub gamma: f64,
    /// Nominal maxima of total time (s), total force (N s) and total torque
    /// (N m s) of a manipulation.
    pub maxima: (f64, f64, f64),
}

impl Default for RewardParams {
    fn default() -> Self {
        Self {
            alpha: 25.0,
            beta: 10.0,
            eta: 5.0,
            terminal: 200.0,
            gamma: 1.0,
            maxima: (0.355, 6.2, 4.0),
        }
    }
}

/// The manipulation part of eq. (3): `(1/3) sum alpha / (1 + exp(beta
/// (x_i / m_i - eta))) - alpha` for `x = (t_total, f_total, tau_total)`, in
/// `[-alpha, 0]`: 0 for an effortless action, `-alpha` for one far beyond
/// the nominal maxima.
pub fn manipulation_reward(p: &RewardParams, totals: (f64, f64, f64)) -> f64 {
    let x = [totals.0, totals.1, totals.2];
    let m = [p.maxima.0, p.maxima.1, p.maxima.2];
    let sum: f64 = x
        .iter()
        .zip(m)
        .map(|(x, m)| p.alpha / (1.0 + (p.beta * (x / m.max(1e-9) - p.eta)).exp()))
        .sum();
    sum / 3.0 - p.alpha
}

/// An abstract action: clear `obstacle` to go from region `from` to `to`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Action {
    /// Region the robot is in.
    pub from: usize,
    /// Region the action opens.
    pub to: usize,
    /// The obstacle to clear (an index of the planner's obstacle list).
    pub obstacle: usize,
    /// Its expected manipulation reward (eq. 3 without `V_s`), from the
    /// manipulation planner; `None` when no manipulation was found.
    pub reward: Option<f64>,
}

/// The solved MDP.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Solution {
    /// Value of each region.
    pub values: Vec<f64>,
    /// Best action out of each region (an index into the actions), `None`
    /// in the goal region or where none leads anywhere.
    pub policy: Vec<Option<usize>>,
}

impl Solution {
    /// The Q-value of action `a`.
    pub fn q(&self, p: &RewardParams, a: &Action) -> Option<f64> {
        a.reward.map(|r| r + p.gamma * self.values[a.to])
    }
}

/// Value iteration over `regions` regions, backwards from `goal`.
pub fn solve(p: &RewardParams, regions: usize, goal: usize, actions: &[Action]) -> Solution {
    let mut values = vec![f64::NEG_INFINITY; regions];
    if goal < regions {
        values[goal] = p.terminal;
    }
    let mut policy = vec![None; regions];
    // Each sweep extends the values by one action; regions bounds the
    // longest useful chain.
    for _ in 0..regions.max(1) {
        let mut changed = false;
        for (k, a) in actions.iter().enumerate() {
            if a.from == goal || a.from >= regions || a.to >= regions || !values[a.to].is_finite() {
                continue;
            }
            let Some(r) = a.reward else { continue };
            let q = r + p.gamma * values[a.to];
            if q > values[a.from] + 1e-12 {
                values[a.from] = q;
                policy[a.from] = Some(k);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    Solution { values, policy }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq_3_runs_from_zero_to_minus_alpha() {
        let p = RewardParams::default();
        assert!(manipulation_reward(&p, (0.0, 0.0, 0.0)).abs() < 1e-9);
        let (t, f, tau) = p.maxima;
        let mid = manipulation_reward(&p, (p.eta * t, p.eta * f, p.eta * tau));
        assert!((mid + p.alpha / 2.0).abs() < 1e-9, "{mid}");
        let far = manipulation_reward(&p, (100.0 * t, 100.0 * f, 100.0 * tau));
        assert!((far + p.alpha).abs() < 1e-9);
        // More effort never pays more.
        let a = manipulation_reward(&p, (5.0 * t, 4.0 * f, 4.0 * tau));
        let b = manipulation_reward(&p, (5.5 * t, 4.0 * f, 4.0 * tau));
        assert!(b < a);
    }

    #[test]
    fn the_cheaper_obstacle_is_chosen_and_values_propagate_from_the_goal() {
        let p = RewardParams::default();
        // Regions 0 (start) and 1 (goal) are separated by obstacle 0 (cheap)
        // and obstacle 1 (costly).
        let actions = [
            Action {
                from: 0,
                to: 1,
                obstacle: 1,
                reward: Some(-20.0),
            },
            Action {
                from: 0,
                to: 1,
                obstacle: 0,
                reward: Some(-16.4),
            },
        ];
        let s = solve(&p, 2, 1, &actions);
        assert_eq!(s.policy[0], Some(1));
        assert!((s.values[0] - 183.6).abs() < 1e-9);
        assert_eq!(s.values[1], 200.0);
        // A three-region chain: 0 -> 2 -> 1.
        let chain = [
            Action {
                from: 0,
                to: 2,
                obstacle: 0,
                reward: Some(-10.0),
            },
            Action {
                from: 2,
                to: 1,
                obstacle: 1,
                reward: Some(-5.0),
            },
            Action {
                from: 0,
                to: 1,
                obstacle: 2,
                reward: None,
            },
        ];
        let s = solve(&p, 3, 1, &chain);
        assert_eq!(s.policy[0], Some(0));
        assert!((s.values[0] - 185.0).abs() < 1e-9);
        assert_eq!(
            s.q(&p, &chain[2]),
            None,
            "an action with no manipulation has no Q-value"
        );
    }
}
