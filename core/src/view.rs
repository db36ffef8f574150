//! Which episodes of a dataset a model reads (the paper's path kinds) and which frames of them:
//! the trainer's loader, `evr predict` and Table 1's rows all name a view this way.
use crate::shards::PathKind;

/// Which episodes, and which frames of them, a model reads (the paper's path kinds); `--paths`
/// and `run.json` name them in lower case.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Paths {
    /// PP: frame 0 of each instance only (from its shortest-path episode).
    Passive,
    /// SP: the shortest-path episodes.
    Shortest,
    /// RP: the random-path episodes (all k of each instance).
    Random,
    /// AP: the learned policy's episodes (a rollout directory).
    Active,
}

impl Paths {
    /// Name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Paths::Passive => "passive",
            Paths::Shortest => "shortest",
            Paths::Random => "random",
            Paths::Active => "active",
        }
    }

    /// The paths as the paper writes them: `Passive`, `ShortestPath`, ….
    pub fn paper(self) -> &'static str {
        match self {
            Paths::Passive => "Passive",
            Paths::Shortest => "ShortestPath",
            Paths::Random => "RandomPath",
            Paths::Active => "ActivePath",
        }
    }

    /// The stored path kind whose episodes this reads.
    pub fn kind(self) -> PathKind {
        match self {
            Paths::Passive | Paths::Shortest => PathKind::Shortest,
            Paths::Random => PathKind::Random,
            Paths::Active => PathKind::Active,
        }
    }
}

/// Paths plus the `Passive*` switch: with `replicate_first`, every sample is frame 0 repeated
/// T + 1 times (the paper's PP* test condition).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct View {
    /// Which episodes.
    pub paths: Paths,
    /// Frame 0 repeated T + 1 times instead of the episode's frames.
    pub replicate_first: bool,
}

impl View {
    /// A view without replication.
    pub fn of(paths: Paths) -> View {
        View {
            paths,
            replicate_first: false,
        }
    }

    /// Whether an episode row of this kind and index belongs to the view (passive: one
    /// episode per instance, its shortest path).
    pub fn wants(self, kind: PathKind, index: u32) -> bool {
        kind == self.paths.kind() && (self.paths != Paths::Passive || index == 0)
    }
}
