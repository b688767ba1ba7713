//! Golden digests of the paper's configuration, every field written out (no
//! defaults, so a change of default cannot move them): the selections, the
//! policy, the predictions and the checkpoint of each strategy on fixed
//! seeds. Restructuring must keep them bit for bit; a change that alters
//! numbers on purpose updates them in its own commit and says why.
//!
//! A digest is FNV-1a (64 bit) over the little-endian bits of every value,
//! so it depends on nothing but the numbers. On a mismatch the test prints
//! every digest it computed, ready to paste.
#![allow(clippy::expect_used)] // test helpers: a failed setup is a failed test

use aces::{
    Config, Hyperprior, KernelKind, MAX_CONTEXT_DIM, MAX_PARAM_DIM, Optimizer, PolicyKind, Refit,
    SamplePrecision, Strategy,
};

/// FNV-1a, 64 bit.
struct Digest(u64);

impl Digest {
    fn new() -> Self {
        Digest(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn f64s(&mut self, values: &[f64]) {
        for v in values {
            self.bytes(&v.to_bits().to_le_bytes());
        }
    }
}

/// The paper's settings (Metzen 2015, §III–IV) on the COMPI boxes, spelt out.
fn paper(strategy: Strategy, n_neighbours: usize, seed: u64) -> Config {
    let mut context_lower = [0.0; MAX_CONTEXT_DIM];
    let mut context_upper = [1.0; MAX_CONTEXT_DIM];
    let mut param_lower = [0.0; MAX_PARAM_DIM];
    let mut param_upper = [1.0; MAX_PARAM_DIM];
    context_lower[..2].copy_from_slice(&[1.0, -1.0]);
    context_upper[..2].copy_from_slice(&[2.5, 1.0]);
    param_lower[..2].copy_from_slice(&[0.4, -1.57]);
    param_upper[..2].copy_from_slice(&[2.0, 1.57]);
    Config {
        context_dim: 2,
        param_dim: 2,
        context_lower,
        context_upper,
        param_lower,
        param_upper,
        strategy,
        capacity: 100,
        n_contexts: 100,
        n_representers: 20,
        n_trial_points: 500,
        n_samples: 1000,
        n_outcomes: 10,
        n_neighbours,
        kappa: 5.0,
        inner_evaluations: 100,
        initial_random: 5,
        kernel: KernelKind::Matern52,
        refit: Refit::EveryTrial,
        hyperparameters: None,
        seed,
        policy: PolicyKind::Creps,
        n_local_representers: 10,
        inner_restarts: 0,
        hyperprior: Hyperprior::Flat,
        sample_precision: SamplePrecision::F64,
        fit_restarts: 1,
        threads: 1,
    }
}

/// A throw-like reward: the best τ falls with the distance, the best g0
/// follows the bearing, and the best reward falls with the distance
/// (incommensurable contexts).
fn reward(s: &[f64], th: &[f64]) -> f64 {
    let distance = s[0].hypot(s[1]);
    let tau = 2.2 - 0.7 * distance;
    let g0 = s[1].atan2(s[0]);
    -0.3 * distance - 2.0 * (th[0] - tau).powi(2) - (th[1] - g0).powi(2)
}

struct Digests {
    selections: u64,
    policy: u64,
    predictions: u64,
    checkpoint: u64,
}

/// `trials` select/tell rounds (selections hashed), then one
/// `select_params` in a given context, the policy at four contexts, the
/// posterior at two points and the checkpoint's bytes.
fn run(config: &Config, trials: usize) -> Digests {
    let mut buffer = vec![0.0; Optimizer::required_len(config).expect("valid")];
    let mut opt = Optimizer::new(config, &mut buffer).expect("buffer");
    let mut selections = Digest::new();
    for _ in 0..trials {
        let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
        opt.select(&mut s, &mut th).expect("select");
        selections.f64s(&s);
        selections.f64s(&th);
        opt.tell(&s, &th, reward(&s, &th)).expect("tell");
    }
    let mut th = [0.0; 2];
    opt.select_params(&[1.3, 0.4], &mut th)
        .expect("select_params");
    selections.f64s(&th);

    let mut policy = Digest::new();
    for s in [[1.0, -1.0], [2.5, 1.0], [1.75, 0.0], [1.2, 0.6]] {
        opt.policy(&s, &mut th).expect("policy");
        policy.f64s(&th);
    }
    let mut predictions = Digest::new();
    for (s, th) in [([1.5, 0.2], [1.0, 0.1]), ([2.4, -0.9], [0.5, -1.0])] {
        let (mean, variance) = opt.predict(&s, &th).expect("predict");
        predictions.f64s(&[mean, variance]);
    }
    let h = opt.hyperparameters().expect("hyperparameters");
    predictions.f64s(&h.length_scales[..4]);
    predictions.f64s(&[h.signal_variance, h.noise_variance]);

    let mut bytes = vec![0u8; opt.checkpoint_len()];
    let written = opt.save(&mut bytes).expect("save");
    let mut checkpoint = Digest::new();
    checkpoint.bytes(&bytes[..written]);
    Digests {
        selections: selections.0,
        policy: policy.0,
        predictions: predictions.0,
        checkpoint: checkpoint.0,
    }
}

/// (name, strategy, N_nn, seed, trials, [selections, policy, predictions,
/// checkpoint]).
type Case = (&'static str, Strategy, usize, u64, usize, [u64; 4]);

/// Trials per case: the 5 uniform ones and at least five chosen by the
/// strategy, within a debug build's patience for ACES_20.
const CASES: [Case; 6] = [
    (
        "random",
        Strategy::Random,
        20,
        11,
        12,
        [
            0x76f4513406b195d7,
            0xca9cfebf3f5c6f16,
            0x241927d1b4db52c2,
            0x6d518075123310f6,
        ],
    ),
    (
        "ucb",
        Strategy::Ucb,
        20,
        12,
        20,
        [
            0x68748cec51d8062e,
            0x00b61c415bc6dbe0,
            0x3f4f939c69b1daf6,
            0x0f5bebe469cbafbc,
        ],
    ),
    (
        "es",
        Strategy::EntropySearch,
        20,
        13,
        14,
        [
            0xa393c5cda4110b36,
            0xa95cdf85e2345e49,
            0x69f877204ca8e8c8,
            0x428b6d128f539e2e,
        ],
    ),
    (
        "aces_1",
        Strategy::Aces,
        1,
        14,
        10,
        [
            0xd7db318b5b396ffb,
            0x866c700fe7ffaa5f,
            0x81b3aac06cd331f3,
            0x1b1dc0e1133ade74,
        ],
    ),
    (
        "aces_20",
        Strategy::Aces,
        20,
        15,
        10,
        [
            0x80d16c99077298a4,
            0xe6db1550b6e5550f,
            0xf90242b6c5013d25,
            0x47eb8c6158be43b9,
        ],
    ),
    (
        "aces_local",
        Strategy::AcesLocal,
        20,
        16,
        10,
        [
            0x11b8ac8b182742db,
            0x2c1adb727e40e815,
            0xd98dde24f5219c38,
            0xd9426751c4062a3a,
        ],
    ),
];

#[test]
fn paper_configuration_digests_are_unchanged() {
    let mut report = String::new();
    let mut ok = true;
    for (name, strategy, n_nn, seed, trials, expected) in CASES {
        let d = run(&paper(strategy, n_nn, seed), trials);
        let got = [d.selections, d.policy, d.predictions, d.checkpoint];
        ok &= got == expected;
        report.push_str(&format!(
            "    (\"{name}\", Strategy::{strategy:?}, {n_nn}, {seed}, {trials}, [{:#018x}, {:#018x}, {:#018x}, {:#018x}]),\n",
            got[0], got[1], got[2], got[3]
        ));
    }
    assert!(ok, "golden digests differ; computed:\n{report}");
}

#[test]
fn the_same_seed_gives_the_same_digests() {
    let c = paper(Strategy::Ucb, 20, 3);
    let (a, b) = (run(&c, 8), run(&c, 8));
    assert_eq!(
        [a.selections, a.policy, a.predictions, a.checkpoint],
        [b.selections, b.policy, b.predictions, b.checkpoint]
    );
}

/// ACES spread over threads computes the same bits: the golden digests of
/// the ACES cases (the checkpoint as well, which does not hold the count).
#[cfg(feature = "std")]
#[test]
fn the_digests_are_the_same_on_two_and_three_threads() {
    for threads in [2, 3] {
        for (name, strategy, n_nn, seed, trials, expected) in CASES {
            if strategy != Strategy::Aces {
                continue;
            }
            let config = Config {
                threads,
                ..paper(strategy, n_nn, seed)
            };
            let d = run(&config, trials);
            let got = [d.selections, d.policy, d.predictions, d.checkpoint];
            assert_eq!(got, expected, "{name} on {threads} threads");
        }
    }
}
