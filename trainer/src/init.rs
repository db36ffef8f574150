//! Model initialisation and libtorch's one process-wide random generator.
//!
//! A model's initial weights are drawn from libtorch's default CPU generator, which every
//! thread of the process shares. `evr reproduce` runs its jobs side by side in one process, so
//! two runs seeding and initialising at the same moment would interleave their draws, and a
//! model being built for a prediction would take draws from a run's seeded stream. Every model
//! construction therefore holds one lock: a seeded one seeds the generator and builds under it,
//! so a run's initial weights are a function of its seed alone, whatever runs beside it
//! (`tests/perception.rs`, two runs side by side against the same runs one after the other).
//! Nothing else in training draws from this generator (the loader's order and stage 2's
//! actions come from `evr_core::rng` streams).
use std::sync::Mutex;

/// Held while a model is built (and the generator seeded for it).
static GENERATOR: Mutex<()> = Mutex::new(());

/// Runs `build` holding the generator, after seeding it with `seed` when there is one (a model
/// about to be trained); `None` for a model whose weights are loaded next.
pub fn with_generator<T>(seed: Option<u64>, build: impl FnOnce() -> T) -> T {
    // A panic while building leaves nothing half-done behind the lock: ignore its poison.
    let _held = GENERATOR.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(seed) = seed {
        tch::manual_seed(seed as i64);
    }
    build()
}
