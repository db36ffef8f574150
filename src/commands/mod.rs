//! One module per subcommand.
pub mod bench;
pub mod browse;
pub mod card;
pub mod eval;
pub mod generate;
pub mod house;
pub mod houses;
pub mod merge;
pub mod predict;
pub mod profiles;
pub mod render;
pub mod reproduce;
pub mod rollout;
pub mod stats;
pub mod train;
pub mod verify;
