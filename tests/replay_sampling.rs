//! Samplers against their exact probabilities (chi-square goodness of fit), importance
//! weights against the formula, and priorities through FIFO wrap-around.

use auvtrack::replay::{
    Adaptive, AlphaSchedule, Lap, Prioritized, ReplayBuffer, ReplayConfig, Sampler, ScheduleShape,
    Uniform,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const L: usize = 10;
/// Upper 0.1 % point of the chi-square distribution with 9 degrees of freedom.
const CHI2_9DF_P001: f64 = 27.877;
const BATCH: usize = 64;
const BATCHES: usize = 4000;

/// |delta| for the L slots: a spread of three orders of magnitude.
const TD: [f32; L] = [0.001, 0.01, 0.05, 0.1, 0.2, 0.3, 0.5, 0.8, 1.0, 2.0];

fn cfg(alpha: f64, b: f64) -> ReplayConfig {
    ReplayConfig {
        capacity: L,
        alpha: AlphaSchedule {
            shape: ScheduleShape::Constant,
            end: alpha,
            ..AlphaSchedule::default()
        },
        offset_b: b,
        per_alpha: alpha,
        ..ReplayConfig::default()
    }
}

/// Fills the sampler's L slots and gives each its TD error.
fn prime(s: &mut dyn Sampler) {
    for slot in 0..L {
        s.on_insert(slot, slot + 1);
    }
    let idx: Vec<usize> = (0..L).collect();
    s.update_priorities(&idx, &TD);
}

/// Draws BATCHES batches without updating priorities; returns the counts per slot.
fn counts(s: &mut dyn Sampler, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut idx = vec![0; BATCH];
    let mut c = vec![0.0; L];
    for _ in 0..BATCHES {
        s.sample(L, &mut rng, &mut idx);
        for &i in &idx {
            assert!(i < L, "sampled an empty slot {i}");
            c[i] += 1.0;
        }
    }
    c
}

/// Draws a batch and, where the sampler weighs, its importance weights; true if it weighs.
fn draw(
    s: &mut dyn Sampler,
    len: usize,
    rng: &mut ChaCha8Rng,
    idx: &mut [usize],
    w: &mut [f32],
) -> bool {
    s.sample(len, rng, idx);
    if s.weighted() {
        s.importance_weights(len, idx, w);
    }
    s.weighted()
}

fn chi_square(counts: &[f64], probs: &[f64]) -> f64 {
    let n: f64 = counts.iter().sum();
    assert!((probs.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    counts
        .iter()
        .zip(probs)
        .map(|(o, p)| (o - n * p).powi(2) / (n * p))
        .sum()
}

fn proportional(alpha: f64, eps: f64) -> Vec<f64> {
    let w: Vec<f64> = TD
        .iter()
        .map(|&d| (d.abs() as f64 + eps).powf(alpha))
        .collect();
    let total: f64 = w.iter().sum();
    w.iter().map(|v| v / total).collect()
}

fn assert_fits(what: &str, c: &[f64], probs: &[f64]) {
    let x2 = chi_square(c, probs);
    assert!(x2 < CHI2_9DF_P001, "{what}: chi-square {x2:.2} >= {CHI2_9DF_P001} (9 df, 0.1 %)\ncounts {c:?}\nprobs {probs:?}");
}

#[test]
fn uniform_sampler_is_uniform() {
    let mut s = Uniform::new();
    prime(&mut s);
    assert_fits("uniform", &counts(&mut s, 1), &[1.0 / L as f64; L]);
}

#[test]
fn per_follows_priorities_at_alpha_0_6() {
    let c = cfg(0.6, 0.0);
    let mut s = Prioritized::new(&c, 10);
    prime(&mut s);
    let probs = proportional(0.6, c.eps);
    for (i, p) in probs.iter().enumerate() {
        assert!((s.probability(i) - p).abs() < 1e-9);
    }
    assert_fits("PER alpha 0.6", &counts(&mut s, 2), &probs);
}

/// LAP's law max(|delta_i|, m)^0.4 / sum, computed from TD alone.
fn lap_law(m: f64) -> Vec<f64> {
    let w: Vec<f64> = TD.iter().map(|&d| (d as f64).max(m).powf(0.4)).collect();
    let total: f64 = w.iter().sum();
    w.iter().map(|v| v / total).collect()
}

#[test]
fn lap_follows_floored_priorities_without_weights() {
    // m = 0.15 floors the four smallest |delta| (0.001 to 0.1) to one priority.
    let c = ReplayConfig {
        capacity: L,
        lap_min_priority: 0.15,
        ..ReplayConfig::default()
    };
    let mut s = Lap::new(&c);
    prime(&mut s);
    let probs = lap_law(0.15);
    for (i, p) in probs.iter().enumerate() {
        assert!((s.probability(i) - p).abs() < 1e-12, "slot {i}");
    }
    assert_eq!(probs[0], probs[3]);
    assert_fits("LAP m 0.15", &counts(&mut s, 11), &probs);
    assert!(!s.weighted());

    // A floor above every |delta| is uniform replay (and the chi-square test would see
    // LAP's law there if it were not).
    let c = ReplayConfig {
        lap_min_priority: 5.0,
        ..c
    };
    let mut s = Lap::new(&c);
    prime(&mut s);
    assert_fits("LAP m 5", &counts(&mut s, 12), &[1.0 / L as f64; L]);
    let mut s = Lap::new(&ReplayConfig {
        lap_min_priority: 0.15,
        ..c
    });
    prime(&mut s);
    let uniform = [1.0 / L as f64; L];
    assert!(chi_square(&counts(&mut s, 13), &uniform) > 1000.0);
}

#[test]
fn lap_gives_a_new_slot_the_largest_priority_so_far_starting_at_m() {
    let c = ReplayConfig {
        capacity: 4,
        lap_min_priority: 0.1,
        ..ReplayConfig::default()
    };
    let mut s = Lap::new(&c);
    s.on_insert(0, 1);
    s.on_insert(1, 2);
    assert!((s.probability(0) - 0.5).abs() < 1e-15);
    s.update_priorities(&[0, 1], &[0.02, -0.9]);
    s.on_insert(2, 3);
    // Slot 2 enters at max(0.9, m) = 0.9, as slot 1 holds; slot 0 at the floor 0.1.
    let (p0, p1, p2) = (s.probability(0), s.probability(1), s.probability(2));
    assert!((p1 - p2).abs() < 1e-15);
    assert!(
        (p1 / p0 - (0.9f32 as f64 / 0.1).powf(0.4)).abs() < 1e-12,
        "{p1} / {p0}"
    );
}

/// The exact AERDPG probability mu p_i^alpha / sum + (1 - mu) / L, mu = 1/(1 + L b).
fn mixture(alpha: f64, b: f64, eps: f64) -> Vec<f64> {
    let mu = 1.0 / (1.0 + L as f64 * b);
    proportional(alpha, eps)
        .iter()
        .map(|p| mu * p + (1.0 - mu) / L as f64)
        .collect()
}

#[test]
fn aerdpg_follows_the_mixture_at_every_alpha_and_offset() {
    for alpha in [0.0, 0.5, 1.0] {
        for b in [0.0, 0.05] {
            let c = cfg(alpha, b);
            let mut s = Adaptive::new(&c, 10);
            prime(&mut s);
            let probs = mixture(alpha, b, c.eps);
            for (i, p) in probs.iter().enumerate() {
                assert!(
                    (s.probability(i, L) - p).abs() < 1e-9,
                    "alpha {alpha} b {b} slot {i}"
                );
            }
            assert_fits(
                &format!("AERDPG alpha {alpha} b {b}"),
                &counts(&mut s, 3),
                &probs,
            );
        }
    }
}

#[test]
fn aerdpg_at_alpha_zero_and_at_large_b_is_uniform() {
    let uniform = [1.0 / L as f64; L];
    for (alpha, b) in [(0.0, 0.0), (1.0, 1e6)] {
        let mut s = Adaptive::new(&cfg(alpha, b), 10);
        prime(&mut s);
        for i in 0..L {
            assert!((s.probability(i, L) - 0.1).abs() < 1e-6);
        }
        assert_fits(
            &format!("AERDPG alpha {alpha} b {b} vs uniform"),
            &counts(&mut s, 4),
            &uniform,
        );
    }
    // And a small b does not look uniform at alpha 1 (the test has power).
    let mut s = Adaptive::new(&cfg(1.0, 0.0), 10);
    prime(&mut s);
    assert!(chi_square(&counts(&mut s, 5), &uniform) > 1000.0);
}

#[test]
fn aerdpg_rederives_the_tree_when_alpha_changes() {
    let c = ReplayConfig {
        alpha: AlphaSchedule {
            shape: ScheduleShape::Linear,
            start: 0.0,
            end: 1.0,
            begin_episode: 0,
            end_episode: 10,
            ..AlphaSchedule::default()
        },
        ..cfg(0.0, 0.0)
    };
    let mut s = Adaptive::new(&c, 20);
    prime(&mut s);
    assert!((s.probability(9, L) - 0.1).abs() < 1e-12);
    s.begin_episode(5);
    assert_eq!(s.alpha(), 0.5);
    let probs = mixture(0.5, 0.0, c.eps);
    for (i, p) in probs.iter().enumerate() {
        assert!((s.probability(i, L) - p).abs() < 1e-9);
    }
}

#[test]
fn importance_weights_equal_the_formula() {
    // PER: w_i = (L P(i))^-beta / max_batch w.
    let mut c = cfg(0.6, 0.0);
    c.beta_start = 0.4;
    let mut s = Prioritized::new(&c, 10);
    prime(&mut s);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let (mut idx, mut w) = (vec![0; 8], vec![0.0f32; 8]);
    assert!(draw(&mut s, L, &mut rng, &mut idx, &mut w));
    let probs = proportional(0.6, c.eps);
    let raw: Vec<f64> = idx
        .iter()
        .map(|&i| (L as f64 * probs[i]).powf(-0.4))
        .collect();
    let max = raw.iter().copied().fold(0.0, f64::max);
    for k in 0..8 {
        assert!(
            (w[k] as f64 - raw[k] / max).abs() < 1e-6,
            "{k}: {} vs {}",
            w[k],
            raw[k] / max
        );
    }
    // Hand-computed case: two slots with P = 0.8 and 0.2, L = 2, beta = 1:
    // (2 * 0.8)^-1 = 0.625, (2 * 0.2)^-1 = 2.5 -> normalised 0.25 and 1.
    let mut c2 = cfg(1.0, 0.0);
    c2.capacity = 2;
    c2.eps = 0.0;
    c2.beta_start = 1.0;
    let mut s2 = Prioritized::new(&c2, 1);
    s2.on_insert(0, 1);
    s2.on_insert(1, 2);
    s2.update_priorities(&[0, 1], &[0.8, 0.2]);
    let (mut idx2, mut w2) = (vec![0; 64], vec![0.0f32; 64]);
    assert!(draw(&mut s2, 2, &mut rng, &mut idx2, &mut w2));
    assert!(idx2.contains(&0) && idx2.contains(&1));
    for (i, w) in idx2.iter().zip(&w2) {
        let expect = if *i == 0 { 0.25 } else { 1.0 };
        assert!((*w as f64 - expect).abs() < 1e-6);
    }
    // AERDPG with importance sampling uses the exact mixture probability.
    let mut c3 = cfg(1.0, 0.05);
    c3.importance_sampling = true;
    c3.beta_start = 0.7;
    let mut s3 = Adaptive::new(&c3, 10);
    prime(&mut s3);
    assert!(draw(&mut s3, L, &mut rng, &mut idx, &mut w));
    let probs = mixture(1.0, 0.05, c3.eps);
    let raw: Vec<f64> = idx
        .iter()
        .map(|&i| (L as f64 * probs[i]).powf(-0.7))
        .collect();
    let max = raw.iter().copied().fold(0.0, f64::max);
    for k in 0..8 {
        assert!((w[k] as f64 - raw[k] / max).abs() < 1e-6);
    }
    // Without importance sampling the paper's AERDPG reports no weights.
    let mut s4 = Adaptive::new(&cfg(1.0, 0.05), 10);
    prime(&mut s4);
    assert!(!draw(&mut s4, L, &mut rng, &mut idx, &mut w));
}

#[test]
fn priorities_follow_their_slots_through_fifo_wrap_around() {
    let mut c = cfg(1.0, 0.0);
    c.capacity = 4;
    c.eps = 0.0;
    // The buffer tells its sampler of every push.
    let mut buffer = ReplayBuffer::new(4, 2, Prioritized::new(&c, 1));
    let state = [0.0; 7];
    let mut batch = auvtrack::agent::Batch::zeros(2);
    for k in 0..4 {
        buffer.push(&state, [0.0, 0.0], k as f64, &state);
    }
    // A batch drawn from slots 1 and 3 (all at priority 1: the strata are slots 0-1 and 2-3)
    // gets their TD errors back as priorities.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let sample = buffer.sample(&mut rng, &mut batch);
    let slots = sample.indices.to_vec();
    assert!(sample.weights.is_some());
    assert_eq!(
        batch.rewards,
        slots.iter().map(|&i| i as f32).collect::<Vec<_>>()
    );
    buffer.update_priorities(&[3.0, 1.0]);
    let s = buffer.sampler();
    let total = 3.0 + 1.0 + 1.0 + 1.0;
    assert!(
        (s.probability(slots[0]) - 3.0 / total).abs() < 1e-12,
        "{slots:?}"
    );
    // Set the priorities of all four by hand: 0.5, 3.0, 0.25, 1.0.
    let mut buffer = ReplayBuffer::new(4, 4, Prioritized::new(&c, 1));
    for k in 0..4 {
        buffer.push(&state, [0.0, 0.0], k as f64, &state);
    }
    let mut batch = auvtrack::agent::Batch::zeros(4);
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    // Four strata of equal priority, one slot each: the batch is slots 0 to 3 in order.
    assert_eq!(buffer.sample(&mut rng, &mut batch).indices, [0, 1, 2, 3]);
    buffer.update_priorities(&[0.5, 3.0, 0.25, 1.0]);
    // Two more transitions overwrite the two oldest slots, at the running max priority 3.
    for k in 4..6 {
        let slot = buffer.push(&state, [0.0, 0.0], k as f64, &state);
        assert_eq!(slot, k - 4);
    }
    assert_eq!(buffer.len(), 4);
    let storage = buffer.storage();
    assert_eq!(
        (storage.reward(0), storage.reward(1), storage.reward(2)),
        (4.0, 5.0, 2.0)
    );
    let s = buffer.sampler();
    let total = 3.0 + 3.0 + 0.25 + 1.0;
    let expect = [3.0 / total, 3.0 / total, 0.25 / total, 1.0 / total];
    for (i, p) in expect.iter().enumerate() {
        assert!((s.probability(i) - p).abs() < 1e-12, "slot {i}");
    }
}

#[test]
fn alpha_schedules_have_their_shapes() {
    let base = AlphaSchedule {
        start: 0.0,
        end: 1.0,
        begin_episode: 100,
        end_episode: 300,
        time_constant: 50.0,
        shape: ScheduleShape::Linear,
    };
    assert_eq!(base.at(0), 0.0);
    assert_eq!(base.at(200), 0.5);
    assert_eq!(base.at(400), 1.0);
    let step = AlphaSchedule {
        shape: ScheduleShape::Step,
        ..base
    };
    assert_eq!((step.at(299), step.at(300)), (0.0, 1.0));
    let exp = AlphaSchedule {
        shape: ScheduleShape::Exponential,
        ..base
    };
    assert_eq!(exp.at(50), 0.0);
    assert!((exp.at(150) - (1.0 - (-1.0f64).exp())).abs() < 1e-12);
    let constant = AlphaSchedule {
        shape: ScheduleShape::Constant,
        ..base
    };
    assert_eq!((constant.at(0), constant.at(1000)), (1.0, 1.0));
}
