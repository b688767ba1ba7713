//! The optimiser's checkpoint: round trips, corruptions, the format.

use super::*;
use crate::checkpoint::{FORMAT_VERSION, HEADER_LEN, TRAILER_LEN, crc32};
use crate::engine::tests::STRATEGIES;
use std::format;
use std::vec;
use std::vec::Vec;

/// A small ACES configuration: every part of the state is exercised,
/// fast enough for a debug build.
fn small_config(seed: u64) -> Config {
    let mut c = Config::paper(&[0.0, -1.0], &[1.0, 1.0], &[0.0], &[2.0], Strategy::Aces).unwrap();
    c.capacity = 14;
    c.n_contexts = 4;
    c.n_neighbours = 2;
    c.n_representers = 5;
    c.n_trial_points = 20;
    c.n_samples = 32;
    c.inner_evaluations = 16;
    c.initial_random = 3;
    c.seed = seed;
    c.validate().unwrap();
    c
}

fn reward(s: &[f64], t: &[f64]) -> f64 {
    -(t[0] - 1.0 - 0.5 * s[0]).powi(2) - 0.1 * s[1] * s[1]
}

/// Runs `trials` trials; returns every selected number and reward.
fn run(opt: &mut Optimizer<'_>, trials: usize) -> Vec<u64> {
    let mut bits = Vec::new();
    for _ in 0..trials {
        let (mut s, mut t) = ([0.0; 2], [0.0; 1]);
        opt.select(&mut s, &mut t).unwrap();
        let r = reward(&s, &t);
        opt.tell(&s, &t, r).unwrap();
        bits.extend([s[0], s[1], t[0], r].map(f64::to_bits));
    }
    bits
}

fn save(opt: &Optimizer<'_>) -> Vec<u8> {
    let mut buf = vec![0u8; opt.checkpoint_len()];
    assert_eq!(opt.save(&mut buf).unwrap(), buf.len());
    buf
}

/// Recomputes the CRC after a deliberate change of the contents.
fn reseal(buf: &mut [u8]) {
    let n = buf.len();
    let crc = crc32(&buf[..n - TRAILER_LEN]);
    buf[n - TRAILER_LEN..].copy_from_slice(&crc.to_le_bytes());
}

/// `good` with each word at byte `at` set to `v`, resealed.
fn resealed(good: &[u8], words: &[(usize, u64)]) -> Vec<u8> {
    let mut bad = good.to_vec();
    for &(at, v) in words {
        bad[at..at + 8].copy_from_slice(&v.to_le_bytes());
    }
    reseal(&mut bad);
    bad
}

/// Byte offsets of the words of a checkpoint of a configuration, as the
/// module doc lays them out: the state's, then each observation's.
struct Offsets {
    /// The trial count, the first state word.
    state: usize,
    /// The first observation's first word.
    rows: usize,
    /// context_dim + param_dim.
    dim: usize,
}

impl Offsets {
    fn of(c: &Config) -> Self {
        let dim = c.context_dim + c.param_dim;
        let state = HEADER_LEN + 8 * count_words(c).unwrap();
        Offsets {
            state,
            rows: state + 8 * state_words(dim),
            dim,
        }
    }

    /// State word k: 0 the trial count, then the counters, the length
    /// scales, σ², σ_n² and the jitter.
    fn state_word(&self, k: usize) -> usize {
        self.state + 8 * k
    }

    fn fitted_trials(&self) -> usize {
        self.state_word(2)
    }

    fn length_scale(&self, k: usize) -> usize {
        self.state_word(1 + COUNTERS + k)
    }

    fn signal_variance(&self) -> usize {
        self.length_scale(self.dim)
    }

    fn noise_variance(&self) -> usize {
        self.length_scale(self.dim + 1)
    }

    fn jitter(&self) -> usize {
        self.length_scale(self.dim + 2)
    }

    /// Word k of observation i: its joint input, then reward and flag.
    fn row_word(&self, i: usize, k: usize) -> usize {
        self.rows + 8 * (i * (self.dim + 2) + k)
    }

    fn reward(&self, i: usize) -> usize {
        self.row_word(i, self.dim)
    }

    fn flag(&self, i: usize) -> usize {
        self.row_word(i, self.dim + 1)
    }
}

/// The word at byte `at`.
fn word(bytes: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap())
}

/// A saved optimiser of `small_config(seed)` after `trials` trials.
fn saved(seed: u64, trials: usize) -> (Config, Vec<u8>) {
    let c = small_config(seed);
    let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
    let mut a = Optimizer::new(&c, &mut m).unwrap();
    run(&mut a, trials);
    (c, save(&a))
}

/// [`saved`], with the offsets of its words to alter.
fn saved_at(seed: u64, trials: usize) -> (Config, Vec<u8>, Offsets) {
    let (c, bytes) = saved(seed, trials);
    (c, bytes, Offsets::of(&c))
}

/// `f` of the optimiser of `c` loaded from `bytes` (which must load).
fn with_loaded<R>(c: &Config, bytes: &[u8], f: impl FnOnce(&mut Optimizer<'_>) -> R) -> R {
    let mut m = vec![0.0; Optimizer::required_len(c).unwrap()];
    f(&mut Optimizer::load(c, &mut m, bytes).unwrap())
}

/// Loads into a buffer of NaN sentinels; on failure the buffer must be
/// untouched.
fn load_fresh(c: &Config, bytes: &[u8]) -> Result<(), Error> {
    let len = Optimizer::required_len(c).unwrap();
    let mut m = vec![f64::from_bits(0x7FF8_DEAD_BEEF_0001); len];
    let r = Optimizer::load(c, &mut m, bytes).map(|_| ());
    if r.is_err() {
        assert!(m.iter().all(|v| v.to_bits() == 0x7FF8_DEAD_BEEF_0001));
    }
    r
}

/// Asserts that `bytes` are refused for `c` with `want` both by
/// [`load_fresh`] (the buffer left untouched) and by
/// `Optimizer::check_checkpoint`; `what` names the case.
fn assert_refused(c: &Config, bytes: &[u8], want: Error, what: &str) {
    assert_eq!(load_fresh(c, bytes), Err(want), "{what}");
    assert_eq!(Optimizer::check_checkpoint(c, bytes), Err(want), "{what}");
}

#[test]
fn every_accepted_trial_leaves_a_checkpoint_that_loads() {
    // The call_sequence fuzz target's finding: with fixed
    // hyperparameters the second of these rewards was accepted with an
    // overflowing model, so the checkpoint failed its rebuild.
    let mut c = small_config(3);
    c.refit = Refit::Fixed;
    c.hyperparameters = Some(Hyperparameters {
        length_scales: [0.3; MAX_DIM],
        signal_variance: 1.0,
        noise_variance: 0.01,
    });
    let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
    let mut a = Optimizer::new(&c, &mut m).unwrap();
    let (s, t) = ([0.0, -1.0], [2.0]);
    for reward in [f64::MAX, 1e155, f64::MAX / 2.0, -1e300] {
        if a.tell(&s, &t, reward).is_ok() {
            assert_eq!(load_fresh(&c, &save(&a)), Ok(()), "after {reward}");
        }
    }
    assert_eq!(a.tell(&s, &t, 1e155), Err(Error::RewardRange));
}

/// Two optimisers of `strategy` in the same state: the same prediction,
/// policy and checkpoint, bit for bit.
fn assert_same_state(a: &mut Optimizer<'_>, b: &mut Optimizer<'_>, strategy: Strategy) {
    let (s, th) = ([0.5, 0.0], [1.2]);
    let (ya, yb) = (a.predict(&s, &th).unwrap(), b.predict(&s, &th).unwrap());
    assert_eq!(ya, yb, "{strategy:?}");
    let (mut pa, mut pb) = ([0.0], [0.0]);
    a.policy(&s, &mut pa).unwrap();
    b.policy(&s, &mut pb).unwrap();
    assert_eq!(pa[0].to_bits(), pb[0].to_bits(), "{strategy:?}");
    assert_eq!(save(a), save(b), "{strategy:?}");
}

#[test]
fn a_loaded_optimiser_continues_bit_identically_to_one_that_never_stopped() {
    for strategy in STRATEGIES {
        let c = Config {
            strategy,
            ..small_config(5)
        };
        let len = Optimizer::required_len(&c).unwrap();
        let (mut ma, mut mb) = (vec![0.0; len], vec![0.0; len]);
        let mut a = Optimizer::new(&c, &mut ma).unwrap();
        run(&mut a, 6);
        let checkpoint = save(&a);
        let mut b = Optimizer::load(&c, &mut mb, &checkpoint).unwrap();
        assert_eq!(b.trial_count(), 6);
        assert_eq!(
            save(&b),
            checkpoint,
            "{strategy:?}: the loaded state saves to the same bytes"
        );
        assert_eq!(run(&mut a, 5), run(&mut b, 5), "{strategy:?}");
        assert_same_state(&mut a, &mut b, strategy);
    }
}

#[test]
fn fields_the_strategy_does_not_read_round_trip_bit_for_bit_and_must_match() {
    // UCB reads neither the ACES set nor ACES_local's representers.
    let c = Config {
        strategy: Strategy::Ucb,
        n_contexts: 0,
        n_neighbours: 0,
        n_local_representers: 0,
        n_samples: 0,
        ..small_config(9)
    };
    let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
    let mut a = Optimizer::new(&c, &mut m).unwrap();
    run(&mut a, 6);
    let checkpoint = save(&a);
    let mut mb = vec![0.0; Optimizer::required_len(&c).unwrap()];
    let mut b = Optimizer::load(&c, &mut mb, &checkpoint).unwrap();
    assert_eq!(save(&b), checkpoint);
    assert_eq!(run(&mut a, 4), run(&mut b, 4));
    // They are part of the configuration a checkpoint belongs to: a
    // different unread value is another configuration.
    let other = Config {
        n_neighbours: 3,
        ..c
    };
    assert_refused(&other, &checkpoint, Error::CheckpointMismatch, "");
}

/// As [`run`], a trial with θ > 1.5 failing (told by `tell_failure`).
fn run_failing(opt: &mut Optimizer<'_>, trials: usize) -> Vec<u64> {
    let mut bits = Vec::new();
    for _ in 0..trials {
        let (mut s, mut t) = ([0.0; 2], [0.0; 1]);
        opt.select(&mut s, &mut t).unwrap();
        if t[0] > 1.5 {
            opt.tell_failure(&s, &t).unwrap();
        } else {
            opt.tell(&s, &t, reward(&s, &t)).unwrap();
        }
        bits.extend([s[0], s[1], t[0]].map(f64::to_bits));
    }
    bits
}

/// A run of `c` over `m`: trials 1, 2 and 4 of the first five fail,
/// then `trials` more with the forbidden region.
fn failing<'b>(c: &Config, m: &'b mut [f64], trials: usize) -> Optimizer<'b> {
    let mut o = Optimizer::new(c, m).unwrap();
    for (i, t) in [0.3, 1.9, 1.7, 0.8, 2.0].into_iter().enumerate() {
        let s = [0.1 * i as f64, 0.0];
        if t > 1.5 {
            o.tell_failure(&s, &[t]).unwrap();
        } else {
            o.tell(&s, &[t], reward(&s, &[t])).unwrap();
        }
    }
    run_failing(&mut o, trials);
    o
}

/// [`failing`] of `strategy` on `small_config(5)`, saved; and its
/// failure count.
fn saved_with_failures(strategy: Strategy, trials: usize) -> (Config, Vec<u8>, usize) {
    let c = Config {
        strategy,
        ..small_config(5)
    };
    let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
    let a = failing(&c, &mut m, trials);
    (c, save(&a), a.failure_count())
}

#[test]
fn a_checkpoint_keeps_the_failure_flags_and_the_loaded_run_continues_bit_identically() {
    for strategy in [Strategy::Ucb, Strategy::Aces] {
        let (c, bytes, failures) = saved_with_failures(strategy, 3);
        assert!(failures >= 3, "{strategy:?}");
        let len = Optimizer::required_len(&c).unwrap();
        let (mut ma, mut mb) = (vec![0.0; len], vec![0.0; len]);
        let mut a = Optimizer::load(&c, &mut ma, &bytes).unwrap();
        assert_eq!(a.failure_count(), failures, "{strategy:?}");
        assert_eq!(save(&a), bytes, "{strategy:?}: saves to the same bytes");
        let flags: Vec<bool> = (0..a.trial_count()).map(|i| a.is_failure(i)).collect();
        assert_eq!(flags[..5], [false, true, true, false, true]);
        // Against the optimiser that never stopped.
        let mut b = failing(&c, &mut mb, 3);
        assert_eq!(
            run_failing(&mut a, 4),
            run_failing(&mut b, 4),
            "{strategy:?}"
        );
        assert_same_state(&mut a, &mut b, strategy);
    }
}

#[test]
fn a_failure_flag_other_than_0_or_1_or_a_failed_trials_reward_is_corrupt() {
    let (c, good, _) = saved_with_failures(Strategy::Ucb, 0);
    let at = Offsets::of(&c);
    // Trial 1 failed: its reward word (0) and flag (1).
    let (reward1, flag1) = (at.reward(1), at.flag(1));
    assert_eq!((word(&good, reward1), word(&good, flag1)), (0, 1));
    for (name, at, v) in [
        ("flag 2", flag1, 2),
        ("flag u64::MAX", flag1, u64::MAX),
        ("flag 2 of a success", at.flag(0), 2),
        ("reward 1.0 of a failure", reward1, 1.0f64.to_bits()),
        ("reward −0.0 of a failure", reward1, (-0.0f64).to_bits()),
    ] {
        let bad = resealed(&good, &[(at, v)]);
        assert_refused(&c, &bad, Error::CheckpointCorrupt, name);
    }
    assert_eq!(load_fresh(&c, &good), Ok(()));
}

#[test]
fn each_corruption_gives_its_own_error_and_leaves_the_buffer_untouched() {
    let (c, good) = saved(5, 4);
    let mut truncated = good.clone();
    truncated.pop();
    let mut altered = good.clone();
    altered[HEADER_LEN + 40] ^= 0x04;
    let mut version = good.clone();
    version[4..8].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    reseal(&mut version);
    let other = Config { kappa: 4.0, ..c };
    for (bytes, config, err) in [
        (&truncated[..], c, Error::CheckpointTruncated),
        (&good[..10], c, Error::CheckpointTruncated),
        (&altered[..], c, Error::CheckpointCorrupt),
        (&version[..], c, Error::CheckpointVersion),
        (&good[..], other, Error::CheckpointMismatch),
        (
            &good[..],
            Config { seed: 6, ..c },
            Error::CheckpointMismatch,
        ),
        (
            &good[..],
            Config {
                policy: PolicyKind::Model,
                ..c
            },
            Error::CheckpointMismatch,
        ),
        (
            &good[..],
            Config {
                inner_restarts: 1,
                ..c
            },
            Error::CheckpointMismatch,
        ),
        (
            &good[..],
            Config {
                n_local_representers: c.n_local_representers + 1,
                ..c
            },
            Error::CheckpointMismatch,
        ),
        (
            &good[..],
            Config {
                hyperprior: Hyperprior::LogNormal,
                ..c
            },
            Error::CheckpointMismatch,
        ),
        (
            &good[..],
            Config {
                sample_precision: SamplePrecision::F32,
                ..c
            },
            Error::CheckpointMismatch,
        ),
        (
            &good[..],
            Config {
                fit_restarts: c.fit_restarts + 1,
                ..c
            },
            Error::CheckpointMismatch,
        ),
    ] {
        assert_refused(&config, bytes, err, "");
    }
    assert_eq!(load_fresh(&c, &good), Ok(()));
}

/// Configuration words format version 4 appended to version 3's (the fit
/// restarts).
const WORDS_SINCE_VERSION_3: usize = 1;
/// Configuration words formats 3 and 4 appended to version 2's (format 3:
/// the sample precision).
const WORDS_SINCE_VERSION_2: usize = 1 + WORDS_SINCE_VERSION_3;
/// Configuration words formats 2 to 4 appended to version 1's (format 2:
/// the policy kind, n_local_representers, inner_restarts, the hyperprior).
const WORDS_SINCE_VERSION_1: usize = 4 + WORDS_SINCE_VERSION_2;

/// `current` with `version` in its header, the configuration's last
/// `config_words` words left out and, when `flags` is false, every
/// observation's failure flag too, its length and CRC rewritten.
fn older_of(c: &Config, current: &[u8], version: u32, config_words: usize, flags: bool) -> Vec<u8> {
    let first_new = HEADER_LEN + 8 * (count_words(c).unwrap() - config_words);
    let end_new = first_new + 8 * config_words;
    let dim = c.context_dim + c.param_dim;
    let rows = HEADER_LEN + 8 * (count_words(c).unwrap() + state_words(dim));
    let mut old = current[..first_new].to_vec();
    old.extend_from_slice(&current[end_new..rows]);
    let kept = if flags { dim + 2 } else { dim + 1 };
    for row in current[rows..current.len() - TRAILER_LEN].chunks_exact(8 * (dim + 2)) {
        old.extend_from_slice(&row[..8 * kept]);
    }
    old.extend_from_slice(&[0; TRAILER_LEN]);
    old[4..8].copy_from_slice(&version.to_le_bytes());
    let total = old.len() as u64;
    old[8..16].copy_from_slice(&total.to_le_bytes());
    reseal(&mut old);
    old
}

/// The checkpoint format version 1 wrote for the state of `current`: the
/// same words without those appended since (the configuration's last
/// [`WORDS_SINCE_VERSION_1`] and every observation's failure flag).
fn version_1_of(c: &Config, current: &[u8]) -> Vec<u8> {
    older_of(c, current, 1, WORDS_SINCE_VERSION_1, false)
}

/// The checkpoint format version 2 wrote for the state of `current`: the
/// same words without the configuration's last [`WORDS_SINCE_VERSION_2`].
fn version_2_of(c: &Config, current: &[u8]) -> Vec<u8> {
    older_of(c, current, 2, WORDS_SINCE_VERSION_2, true)
}

/// The checkpoint format version 3 wrote for the state of `current`: the
/// same words without the configuration's last [`WORDS_SINCE_VERSION_3`].
fn version_3_of(c: &Config, current: &[u8]) -> Vec<u8> {
    older_of(c, current, 3, WORDS_SINCE_VERSION_3, true)
}

/// Byte offset of the configuration's `k`-th word from its end (0: the
/// last).
fn config_word_from_end(c: &Config, k: usize) -> usize {
    HEADER_LEN + 8 * (count_words(c).unwrap() - 1 - k)
}

#[test]
fn the_format_is_version_4() {
    assert_eq!(FORMAT_VERSION, 4);
    let (c, good) = saved(5, 4);
    assert_eq!(good[4..8], 4u32.to_le_bytes());
    // Version 4's configuration words: the dimensions, the four bounds'
    // entries, then 22 words, the last the fit restarts', the one before
    // it the sample precision's.
    let dim = c.context_dim + c.param_dim;
    assert_eq!(count_words(&c).unwrap(), 2 + 2 * dim + 22);
    assert_eq!(word(&good, config_word_from_end(&c, 0)), 1, "fit_restarts");
    assert_eq!(word(&good, config_word_from_end(&c, 1)), 0, "F64 is 0");
}

#[test]
fn checkpoints_of_older_versions_are_refused_as_another_version() {
    let (c, good) = saved(5, 4);
    let older = [
        (1, version_1_of(&c, &good), WORDS_SINCE_VERSION_1 + 4),
        (2, version_2_of(&c, &good), WORDS_SINCE_VERSION_2),
        (3, version_3_of(&c, &good), WORDS_SINCE_VERSION_3),
    ];
    for (version, old, fewer_words) in older {
        assert_eq!(old.len(), good.len() - 8 * fewer_words, "v{version}");
        assert_eq!(Reader::open(&old).err(), Some(Error::CheckpointVersion));
        assert_refused(&c, &old, Error::CheckpointVersion, &format!("v{version}"));
        // Read as the current version it would be misread: the trial count
        // would stand where the newer configuration words are.
        let mut relabelled = old.clone();
        relabelled[4..8].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
        reseal(&mut relabelled);
        assert_refused(
            &c,
            &relabelled,
            Error::CheckpointMismatch,
            &format!("v{version}"),
        );
    }
}

/// A configuration word the checkpoint keeps: a checkpoint of `kept`
/// holds `value` in the word `from_end` before the last, is refused by
/// each of `others` (the same buffer size, another setting) and, with the
/// word changed to `changed`, by `kept` itself; `kept` loads it with the
/// same bytes and continues identically.
fn assert_config_word_kept(
    kept: &Config,
    others: &[Config],
    (from_end, value, changed): (usize, u64, u64),
) {
    let what = format!("{:?}", kept.strategy);
    let len = Optimizer::required_len(kept).unwrap();
    let (mut ma, mut mb) = (vec![0.0; len], vec![0.0; len]);
    let mut a = Optimizer::new(kept, &mut ma).unwrap();
    run(&mut a, 5);
    let bytes = save(&a);
    let at = config_word_from_end(kept, from_end);
    assert_eq!(word(&bytes, at), value, "{what}");
    for other in others {
        assert_eq!(len, Optimizer::required_len(other).unwrap(), "{what}");
        assert_refused(other, &bytes, Error::CheckpointMismatch, &what);
    }
    assert_eq!(Optimizer::check_checkpoint(kept, &bytes), Ok(()));
    let mut b = Optimizer::load(kept, &mut mb, &bytes).unwrap();
    assert_eq!(save(&b), bytes, "{what}");
    assert_eq!(run(&mut a, 3), run(&mut b, 3), "{what}");
    assert_same_state(&mut a, &mut b, kept.strategy);
    let bad = resealed(&bytes, &[(at, changed)]);
    assert_refused(kept, &bad, Error::CheckpointMismatch, &what);
}

#[test]
fn the_sample_precision_is_saved_and_must_match() {
    for strategy in [Strategy::EntropySearch, Strategy::Aces, Strategy::AcesLocal] {
        let f32 = Config {
            strategy,
            sample_precision: SamplePrecision::F32,
            ..small_config(5)
        };
        let f64 = Config {
            sample_precision: SamplePrecision::F64,
            ..f32
        };
        // F32 is 1; a code other than 0 or 1 is another configuration.
        assert_config_word_kept(&f32, &[f64], (1, 1, 2));
    }
}

#[test]
fn the_fit_restarts_are_saved_and_must_match() {
    for strategy in [Strategy::Random, Strategy::Ucb, Strategy::Aces] {
        let none = Config {
            strategy,
            fit_restarts: 0,
            ..small_config(5)
        };
        let one = Config {
            fit_restarts: 1,
            ..none
        };
        let two = Config {
            fit_restarts: 2,
            ..none
        };
        // Refused by more restarts and by fewer; the word read as another
        // count is another configuration.
        assert_config_word_kept(&none, &[one, two], (0, 0, 2));
    }
}

#[test]
fn the_policy_kind_is_saved_and_must_match() {
    for policy in [PolicyKind::Creps, PolicyKind::Model, PolicyKind::CrepsModel] {
        let c = Config {
            policy,
            ..small_config(5)
        };
        let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
        let mut a = Optimizer::new(&c, &mut m).unwrap();
        run(&mut a, 4);
        let bytes = save(&a);
        assert_eq!(load_fresh(&c, &bytes), Ok(()), "{policy:?}");
        let other = Config {
            policy: if policy == PolicyKind::Creps {
                PolicyKind::CrepsModel
            } else {
                PolicyKind::Creps
            },
            ..c
        };
        assert_refused(
            &other,
            &bytes,
            Error::CheckpointMismatch,
            &format!("{policy:?}"),
        );
    }
}

#[test]
fn a_resealed_checkpoint_with_impossible_contents_is_corrupt() {
    let (c, good, at) = saved_at(5, 3);
    let n = good.len();
    let mut cases: Vec<(&str, Vec<u8>)> = Vec::new();
    let mut set = |name, at: usize, v: u64| cases.push((name, resealed(&good, &[(at, v)])));
    set("count beyond capacity", at.state, c.capacity as u64 + 1);
    set("count beyond the data", at.state, 3 + 1);
    set("fitted beyond the count", at.fitted_trials(), 4);
    set("NaN length scale", at.length_scale(0), f64::NAN.to_bits());
    set(
        "NaN last length scale",
        at.length_scale(at.dim - 1),
        f64::NAN.to_bits(),
    );
    set("negative noise", at.noise_variance(), (-1.0f64).to_bits());
    set("another jitter", at.jitter(), 0.5f64.to_bits());
    set("negative jitter", at.jitter(), (-0.5f64).to_bits());
    set("infinite jitter", at.jitter(), f64::INFINITY.to_bits());
    set("context above its box", at.row_word(0, 0), 2.0f64.to_bits());
    set(
        "context below its box",
        at.row_word(0, 0),
        (-2.0f64).to_bits(),
    );
    set("NaN context", at.row_word(0, 1), f64::NAN.to_bits());
    set(
        "parameter above its box",
        at.row_word(0, at.dim - 1),
        3.0f64.to_bits(),
    );
    set("infinite reward", at.reward(0), f64::INFINITY.to_bits());
    set("failure flag 2", at.flag(0), 2);
    set("failure flag of a trial with a reward", at.flag(0), 1);
    let mut longer = good[..n - TRAILER_LEN].to_vec();
    longer.extend_from_slice(&[0u8; 8 + TRAILER_LEN]);
    let total = longer.len() as u64;
    longer[8..16].copy_from_slice(&total.to_le_bytes());
    reseal(&mut longer);
    cases.push(("a word too many", longer));
    assert_eq!(at.row_word(3, 0) + TRAILER_LEN, n, "three rows");
    let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
    for (name, bytes) in &cases {
        assert_eq!(
            Optimizer::load(&c, &mut m, bytes).err(),
            Some(Error::CheckpointCorrupt),
            "{name}"
        );
        // Only the rebuild sees a jitter that the observations do not give.
        let parsed = Optimizer::check_checkpoint(&c, bytes);
        if *name == "another jitter" {
            assert_eq!(parsed, Ok(()), "{name}");
        } else {
            assert_eq!(parsed, Err(Error::CheckpointCorrupt), "{name}");
        }
    }
}

#[test]
fn explicit_hyperparameters_belong_to_the_configuration_down_to_the_last_length_scale() {
    let mut c = small_config(4);
    c.hyperparameters = Some(Hyperparameters {
        length_scales: [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4],
        signal_variance: 1.0,
        noise_variance: 0.01,
    });
    let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
    let mut a = Optimizer::new(&c, &mut m).unwrap();
    run(&mut a, 2);
    let checkpoint = save(&a);
    assert_eq!(load_fresh(&c, &checkpoint), Ok(()));
    let dim = c.context_dim + c.param_dim;
    let mut other = c;
    if let Some(h) = other.hyperparameters.as_mut() {
        h.length_scales[dim - 1] = 0.55;
    }
    assert_refused(&other, &checkpoint, Error::CheckpointMismatch, "last");
    // Entries beyond the inputs are not read, so they are no part of it.
    let mut unread = c;
    if let Some(h) = unread.hyperparameters.as_mut() {
        h.length_scales[dim] = 7.0;
    }
    assert_eq!(load_fresh(&unread, &checkpoint), Ok(()));
}

#[test]
fn a_valid_checkpoint_into_a_short_buffer_is_too_small_not_corrupt() {
    let (c, good) = saved(6, 3);
    let len = Optimizer::required_len(&c).unwrap();
    let mut m = vec![f64::from_bits(0x7FF8_DEAD_BEEF_0002); len - 1];
    assert!(matches!(
        Optimizer::load(&c, &mut m, &good).err(),
        Some(Error::BufferTooSmall { .. })
    ));
    assert!(m.iter().all(|v| v.to_bits() == 0x7FF8_DEAD_BEEF_0002));
}

#[test]
fn an_envelope_without_its_payload_is_refused() {
    let (c, good) = saved(6, 3);
    let mut empty = good[..HEADER_LEN].to_vec();
    empty[8..16].copy_from_slice(&((HEADER_LEN + TRAILER_LEN) as u64).to_le_bytes());
    empty.extend_from_slice(&[0u8; TRAILER_LEN]);
    reseal(&mut empty);
    assert_refused(&c, &empty, Error::CheckpointCorrupt, "empty payload");
}

#[test]
fn a_resealed_subnormal_signal_variance_loads_and_selects_in_bounded_time() {
    // σ² = 4.9e-324 with the fit not due: the next ACES selection reached
    // the jitter loop that never ended.
    let (c, good, at) = saved_at(5, 6);
    let s2 = (at.signal_variance(), 4.9e-324f64.to_bits());
    let bad = resealed(&good, &[(at.fitted_trials(), 6), s2]);
    with_loaded(&c, &bad, |o| {
        assert_eq!(o.state().hyperparameters().signal_variance, 4.9e-324);
        let (mut s, mut t) = ([0.0; 2], [0.0; 1]);
        o.select(&mut s, &mut t).unwrap();
        assert!(t[0].is_finite() && (0.0..=2.0).contains(&t[0]));
    });
}

#[test]
fn a_resealed_checkpoint_whose_variance_overflows_predicts_an_error_not_infinity() {
    // σ² = 1e300 in standardised units and rewards a million times
    // larger: the variance in reward units is beyond f64::MAX, and
    // `predict` returned it as inf.
    let (c, good, at) = saved_at(5, 6);
    let mut words = vec![(at.signal_variance(), 1e300f64.to_bits())];
    for i in 0..6 {
        let r = f64::from_bits(word(&good, at.reward(i)));
        words.push((at.reward(i), (r * 1e6).to_bits()));
    }
    with_loaded(&c, &resealed(&good, &words), |o| {
        let (_, scale) = o.gp.output_standardisation();
        let overflow = scale * scale * 1e300 > f64::MAX;
        assert!(overflow, "the test needs an overflow");
        let predicted = o.predict(&[1.0, 1.0], &[2.0]);
        assert_eq!(predicted.err(), Some(Error::NumericalFailure));
        assert_eq!(o.hyperparameters().err(), Some(Error::NumericalFailure));
    });
}

#[test]
fn random_resealed_mutations_never_panic() {
    let (c, good) = saved(9, 4);
    let len = Optimizer::required_len(&c).unwrap();
    let mut m = vec![0.0; len];
    let mut rng = crate::random::Rng::new(3, 3);
    for _ in 0..300 {
        let mut bad = good.clone();
        for _ in 0..1 + rng.below(3) {
            let at = HEADER_LEN + rng.below(good.len() - HEADER_LEN - TRAILER_LEN);
            bad[at] = rng.next_u64() as u8;
        }
        reseal(&mut bad);
        let checked = Optimizer::check_checkpoint(&c, &bad);
        let loaded = Optimizer::load(&c, &mut m, &bad).map(|_| ());
        // A failed check means a failed load with the same error.
        if checked.is_err() {
            assert_eq!(loaded, checked);
        }
    }
}

#[test]
fn save_refuses_a_short_buffer_without_writing() {
    let c = small_config(1);
    let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
    let mut a = Optimizer::new(&c, &mut m).unwrap();
    run(&mut a, 2);
    let need = a.checkpoint_len();
    let mut buf = vec![0xA5u8; need - 1];
    assert_eq!(
        a.save(&mut buf),
        Err(Error::BufferTooSmall {
            required: need,
            provided: need - 1
        })
    );
    assert!(buf.iter().all(|&b| b == 0xA5));
}

#[test]
fn checkpoint_length_grows_by_one_row_per_trial() {
    let c = small_config(1);
    let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
    let mut a = Optimizer::new(&c, &mut m).unwrap();
    let empty = a.checkpoint_len();
    run(&mut a, 3);
    assert_eq!(a.checkpoint_len(), empty + 3 * 8 * (2 + 1 + 1 + 1));
    assert_eq!(save(&a).len(), a.checkpoint_len());
}
