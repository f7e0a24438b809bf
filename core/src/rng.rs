//! Named random streams: everything random in a run derives from its one seed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The generator every component takes explicitly.
pub type RunRng = ChaCha8Rng;

/// One independent ChaCha8 stream per purpose, so that changing how often one
/// component draws never shifts another's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Network initialisation.
    Init = 1,
    /// Exploration noise and warm-up actions.
    Exploration = 2,
    /// Replay sampling.
    Replay = 3,
    /// Training episodes (starts, target motion, sensor noise).
    Environment = 4,
    /// Evaluation episodes.
    Evaluation = 5,
    /// The learner's target-action noise (TD3's target policy smoothing).
    TargetNoise = 6,
    /// The water current's Gauss-Markov part (SPEC §5), one window per episode.
    Current = 7,
}

/// The generator of `stream` for run seed `seed`.
pub fn stream(seed: u64, stream: Stream) -> RunRng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}

/// The generator of `stream` for run seed `seed` positioned at 0-based episode `episode`'s
/// own window of 2^32 words (far more than an episode draws): an episode's numbers depend
/// only on (seed, episode), so a resumed run or any evaluation order draws them again.
pub fn episode_stream(seed: u64, stream: Stream, episode: u64) -> RunRng {
    let mut rng = self::stream(seed, stream);
    rng.set_word_pos(u128::from(episode) << 32);
    rng
}
