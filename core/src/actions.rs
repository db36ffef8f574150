//! The agent's six actions (spec §3): four translations in the agent's frame and two turns.
use serde::{Deserialize, Serialize};

/// The steps (1-based: after action t) at which the paper shows the distribution of the
/// actions taken (its figure `fig:action_dist`): the policy's validation report and the evaluator's figure both
/// use them; steps past T are left out.
pub const REPORTED_STEPS: [usize; 5] = [1, 3, 5, 7, 10];

/// One primitive action; the discriminant is the action index used in shards and by the policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[repr(u8)]
pub enum Action {
    Forward = 0,
    Backward = 1,
    Left = 2,
    Right = 3,
    TurnLeft = 4,
    TurnRight = 5,
}

impl Action {
    /// All actions in index order.
    pub const ALL: [Action; 6] = [
        Action::Forward,
        Action::Backward,
        Action::Left,
        Action::Right,
        Action::TurnLeft,
        Action::TurnRight,
    ];
    /// Number of actions.
    pub const COUNT: usize = 6;

    /// The action index (0..6).
    pub fn index(self) -> u8 {
        self as u8
    }
    /// The action with index `i`.
    pub fn from_index(i: u8) -> Option<Action> {
        Self::ALL.get(i as usize).copied()
    }
    /// Name as in the paper.
    pub fn name(self) -> &'static str {
        match self {
            Action::Forward => "forward",
            Action::Backward => "backward",
            Action::Left => "left",
            Action::Right => "right",
            Action::TurnLeft => "turn-left",
            Action::TurnRight => "turn-right",
        }
    }
    /// True for the four translations.
    pub fn is_move(self) -> bool {
        (self as u8) < 4
    }
    /// The move direction in the agent frame as (forward, right) units, or None for turns.
    pub fn move_dir(self) -> Option<(f32, f32)> {
        match self {
            Action::Forward => Some((1.0, 0.0)),
            Action::Backward => Some((-1.0, 0.0)),
            Action::Left => Some((0.0, -1.0)),
            Action::Right => Some((0.0, 1.0)),
            _ => None,
        }
    }
    /// The heading change in turn steps (+1 = one turn to the left), 0 for moves.
    pub fn turn_steps(self) -> i32 {
        match self {
            Action::TurnLeft => 1,
            Action::TurnRight => -1,
            _ => 0,
        }
    }
}

/// Sizes of the actions (profile parameters).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionConfig {
    /// Length of a move in metres (0.25).
    pub move_m: f32,
    /// Angle of a turn in degrees (2).
    pub turn_deg: f32,
    /// Agent radius for collisions, metres (0.2).
    pub agent_radius_m: f32,
}

impl Default for ActionConfig {
    fn default() -> Self {
        ActionConfig {
            move_m: 0.25,
            turn_deg: 2.0,
            agent_radius_m: 0.2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn indices_round_trip() {
        for (i, a) in Action::ALL.iter().enumerate() {
            assert_eq!(a.index() as usize, i);
            assert_eq!(Action::from_index(i as u8), Some(*a));
        }
        assert_eq!(Action::from_index(6), None);
        assert!(Action::Right.is_move() && !Action::TurnLeft.is_move());
    }
}
