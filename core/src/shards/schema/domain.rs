//! The benchmark's vocabulary that the tables store by lower-case name: an instance's
//! difficulty and the kind of path an episode follows.

/// Instance difficulty (spec §4): hard when visibility < `spawn.hard_below`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Difficulty {
    /// Visibility ≥ hard_below.
    Easy,
    /// Visibility < hard_below.
    Hard,
}

impl Difficulty {
    /// Lower-case name stored in the shards.
    pub fn name(self) -> &'static str {
        match self {
            Difficulty::Easy => "easy",
            Difficulty::Hard => "hard",
        }
    }
    /// Parses a lower-case name.
    pub fn from_name(s: &str) -> Option<Difficulty> {
        match s {
            "easy" => Some(Difficulty::Easy),
            "hard" => Some(Difficulty::Hard),
            _ => None,
        }
    }
    /// The difficulty of a visibility given the profile's `hard_below`.
    pub fn of(visibility: f32, hard_below: f32) -> Difficulty {
        if visibility < hard_below {
            Difficulty::Hard
        } else {
            Difficulty::Easy
        }
    }
}

/// Which trajectory an episode follows (spec §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PathKind {
    /// Shortest path to the goal set, padded with turn-left/turn-right.
    Shortest,
    /// Uniformly random actions.
    Random,
    /// The learned policy's path.
    Active,
}

impl PathKind {
    /// Lower-case name stored in the shards.
    pub fn name(self) -> &'static str {
        match self {
            PathKind::Shortest => "shortest",
            PathKind::Random => "random",
            PathKind::Active => "active",
        }
    }
    /// Parses a lower-case name.
    pub fn from_name(s: &str) -> Option<PathKind> {
        match s {
            "shortest" => Some(PathKind::Shortest),
            "random" => Some(PathKind::Random),
            "active" => Some(PathKind::Active),
            _ => None,
        }
    }
}
