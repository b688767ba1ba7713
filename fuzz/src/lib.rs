//! What the fuzz targets share: a small configuration (each iteration must
//! be fast), an owned optimiser over the C ABI, and checks of its outputs.

use core::ptr;

use aces_core::{Config, Strategy};
use aces_ffi::aces_status::{self, *};
use aces_ffi::*;
use libfuzzer_sys::arbitrary::{Result, Unstructured};

/// The paper's defaults shrunk so that one selection takes milliseconds:
/// one context and two parameter inputs on the unit box, 6 trials.
pub fn small_config(strategy: u32) -> aces_config {
    let unit = Config::paper(&[0.0], &[1.0], &[0.0; 2], &[1.0; 2], Strategy::Random).unwrap();
    let small = Config {
        capacity: 6,
        n_contexts: 4,
        n_representers: 3,
        n_trial_points: 16,
        n_samples: 16,
        n_outcomes: 3,
        n_neighbours: 2,
        inner_evaluations: 12,
        initial_random: 2,
        n_local_representers: 2,
        inner_restarts: 0,
        ..unit
    };
    aces_config {
        strategy,
        ..aces_config::from_config(&small).unwrap()
    }
}

/// [`small_config`] with the strategy, kernel, refit rule (every 2 trials
/// when periodic; fixed hyperparameters when fixed), policy, hyperprior,
/// sample precision, fit restarts and seed taken from the fuzzer's bytes.
pub fn random_config(u: &mut Unstructured) -> Result<aces_config> {
    let mut c = small_config(u.int_in_range(0..=4)?);
    c.kernel = u.int_in_range(0..=2)?;
    c.refit = u.int_in_range(0..=2)?;
    c.refit_every = 2;
    c.policy = u.int_in_range(0..=2)?;
    c.hyperprior = u.int_in_range(0..=1)?;
    c.sample_precision = u.int_in_range(0..=1)?;
    c.fit_restarts = u.int_in_range(0..=2)?;
    c.seed = u.arbitrary()?;
    if c.refit == 2 {
        c.has_hyperparameters = 1;
        c.hyperparameters.length_scales = [0.3; ACES_MAX_DIM];
        c.hyperparameters.signal_variance = 1.0;
        c.hyperparameters.noise_variance = 0.01;
    }
    Ok(c)
}

/// Runs `step` at most `most` times, while the fuzzer's bytes last.
pub fn steps(
    u: &mut Unstructured,
    most: usize,
    mut step: impl FnMut(&mut Unstructured) -> Result<()>,
) -> Result<()> {
    for _ in 0..most {
        if u.is_empty() {
            break;
        }
        step(u)?;
    }
    Ok(())
}

/// An optimiser made by `aces_new`, freed on drop.
pub struct Opt {
    ptr: *mut aces_optimizer,
    pub config: aces_config,
}

impl Opt {
    pub fn new(config: &aces_config) -> Result<Opt, aces_status> {
        let mut ptr = ptr::null_mut();
        // SAFETY: a valid config and a writable out-pointer.
        match unsafe { aces_new(config, &mut ptr) } {
            ACES_OK => Ok(Opt {
                ptr,
                config: *config,
            }),
            e => Err(e),
        }
    }

    pub fn ptr(&self) -> *mut aces_optimizer {
        self.ptr
    }

    pub fn dims(&self) -> (usize, usize) {
        (
            self.config.context_dim as usize,
            self.config.param_dim as usize,
        )
    }

    /// The checkpoint: the whole state a call may change.
    pub fn save(&self) -> Vec<u8> {
        // SAFETY: a live optimiser.
        let n = unsafe { aces_checkpoint_bytes(self.ptr) };
        let mut buf = vec![0u8; n];
        let mut written = 0;
        // SAFETY: `n` writable bytes and a writable length.
        let s = unsafe { aces_save(self.ptr, buf.as_mut_ptr().cast(), n, &mut written) };
        assert_eq!(s, ACES_OK);
        assert_eq!(written, n);
        buf
    }

    pub fn load(&mut self, bytes: &[u8]) -> aces_status {
        // SAFETY: a live optimiser and `bytes.len()` readable bytes.
        unsafe { aces_load(self.ptr, bytes.as_ptr().cast(), bytes.len()) }
    }

    pub fn trials(&self) -> usize {
        // SAFETY: a live optimiser.
        unsafe { aces_trial_count(self.ptr) }
    }

    pub fn failures(&self) -> usize {
        // SAFETY: a live optimiser.
        unsafe { aces_failure_count(self.ptr) }
    }

    pub fn select(&mut self, s: &mut [f64], t: &mut [f64]) -> aces_status {
        // SAFETY: a live optimiser and arrays of their stated lengths.
        unsafe { aces_select(self.ptr, s.as_mut_ptr(), s.len(), t.as_mut_ptr(), t.len()) }
    }

    pub fn tell(&mut self, s: &[f64], t: &[f64], reward: f64) -> aces_status {
        // SAFETY: as `select`.
        unsafe { aces_tell(self.ptr, s.as_ptr(), s.len(), t.as_ptr(), t.len(), reward) }
    }

    pub fn tell_failure(&mut self, s: &[f64], t: &[f64]) -> aces_status {
        // SAFETY: as `select`.
        unsafe { aces_tell_failure(self.ptr, s.as_ptr(), s.len(), t.as_ptr(), t.len()) }
    }

    /// Asserts that the state is in the boxes and finite after `select`-like
    /// calls that returned OK.
    pub fn assert_in_boxes(&self, s: &[f64], t: &[f64]) {
        let c = &self.config;
        for (i, v) in s.iter().enumerate() {
            assert!(v.is_finite() && c.context_lower[i] <= *v && *v <= c.context_upper[i]);
        }
        for (i, v) in t.iter().enumerate() {
            assert!(v.is_finite() && c.param_lower[i] <= *v && *v <= c.param_upper[i]);
        }
    }
}

impl Drop for Opt {
    fn drop(&mut self) {
        // SAFETY: made by `aces_new`, not used afterwards.
        unsafe { aces_free(self.ptr) }
    }
}

/// Rewrites the CRC-32 of a checkpoint after its declared length (when the
/// buffer holds it), so that mutations reach the payload's parser.
pub fn reseal(buf: &mut [u8]) {
    let Some(len) = buf.get(8..16) else { return };
    let declared = u64::from_le_bytes(len.try_into().unwrap());
    let Ok(declared) = usize::try_from(declared) else {
        return;
    };
    if declared < 20 || declared > buf.len() {
        return;
    }
    let crc = aces_core::checkpoint::crc32(&buf[..declared - 4]);
    buf[declared - 4..declared].copy_from_slice(&crc.to_le_bytes());
}

/// The committed seed corpus: per target, what `seeds` writes. `cargo test`
/// in this directory checks it; `ACES_BLESS=1` rewrites it.
pub fn seeds(target: &str) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    match target {
        "checkpoint_load" => {
            // Checkpoints of the target's configuration after 0, 2 and 5
            // trials, one of them failed; mode byte 0 (taken as is).
            let mut o = Opt::new(&small_config(3)).unwrap();
            let trials: [(f64, [f64; 2], Option<f64>); 5] = [
                (0.5, [0.2, 0.7], Some(1.0)),
                (0.1, [0.9, 0.3], Some(-0.5)),
                (0.8, [0.4, 0.4], None),
                (0.3, [0.6, 0.1], Some(2.0)),
                (0.9, [0.1, 0.8], Some(0.0)),
            ];
            for (i, (s, t, r)) in trials.iter().enumerate() {
                if matches!(i, 0 | 2) {
                    out.push((format!("trials-{i}"), [&[0u8][..], &o.save()].concat()));
                }
                let status = match r {
                    Some(r) => o.tell(&[*s], t, *r),
                    None => o.tell_failure(&[*s], t),
                };
                assert_eq!(status, ACES_OK);
            }
            out.push(("trials-5".into(), [&[0u8][..], &o.save()].concat()));
        }
        "config_validate" => {
            // Each strategy unchanged, then a few single-field changes.
            for s in 0..5u8 {
                out.push((format!("strategy-{s}"), vec![s, 0]));
            }
            out.push(("capacity-max".into(), vec![1, 1, 7, 5, 0]));
            out.push(("fixed-hyperparameters".into(), vec![2, 2, 29, 0, 18, 2]));
        }
        "call_sequence" => {
            // Per strategy: select, tell what was selected, twice, then a
            // prediction, a policy read and a resume; the samples in double
            // precision, and for the three entropy-search strategies also
            // in single precision (the sixth byte); the fit with its
            // default restart (the seventh byte), and for UCB and ACES also
            // with the warm start alone.
            let f64s = (0..5u8).map(|s| (s, 0u8, 1u8));
            let f32s = (2..5u8).map(|s| (s, 1u8, 1u8));
            let warm = [1u8, 3].map(|s| (s, 0u8, 0u8));
            for (s, precision, fit) in f64s.chain(f32s).chain(warm) {
                let mut seq = vec![s, 0, 0, 0, 1, precision, fit, 2, 3, 4, 5, 6, 7, 8];
                for _ in 0..2 {
                    seq.extend([0, 2, 1, 9, 0]);
                }
                seq.extend([6, 0, 10, 20, 4, 5, 4, 1, 30, 9]);
                let name = match (precision, fit) {
                    (0, 1) => format!("strategy-{s}"),
                    (_, 1) => format!("strategy-{s}-f32"),
                    _ => format!("strategy-{s}-fit0"),
                };
                out.push((name, seq));
            }
        }
        "thread_counts" => {
            // Per strategy, on two threads (three for ES and ACES_local):
            // six selections each told back (the fifth a failure), with a
            // resumption from the one-thread checkpoint after the third,
            // then a policy read and a selection in a given context; the
            // samples also in single precision for the three
            // entropy-search strategies.
            let f64s = (0..5u8).map(|s| (s, 0u8));
            let f32s = (2..5u8).map(|s| (s, 1u8));
            for (s, precision) in f64s.chain(f32s) {
                let threads = u8::from(s == 2 || s == 4);
                let mut seq = vec![s, 0, 0, 0, 0, precision, 1, 1, 2, 3, 4, 5, 6, 7, 8];
                seq.push(threads);
                for i in 0..6u8 {
                    if i == 3 {
                        seq.push(4);
                    }
                    let reward = if i == 4 { 0 } else { 1 + i };
                    seq.extend([0, reward, 40 + 20 * i]);
                }
                seq.extend([3, 200, 0, 1, 3, 60, 0, 3]);
                let name = match precision {
                    0 => format!("strategy-{s}"),
                    _ => format!("strategy-{s}-f32"),
                };
                out.push((name, seq));
            }
        }
        _ => panic!("no target {target}"),
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn committed_seed_corpus_is_what_the_generator_writes() {
        let bless = std::env::var_os("ACES_BLESS").is_some();
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus");
        for target in [
            "checkpoint_load",
            "config_validate",
            "call_sequence",
            "thread_counts",
        ] {
            let dir = root.join(target);
            for (name, bytes) in seeds(target) {
                let path = dir.join(name);
                if bless {
                    std::fs::create_dir_all(&dir).unwrap();
                    std::fs::write(&path, &bytes).unwrap();
                } else {
                    let committed = std::fs::read(&path).unwrap_or_else(|e| {
                        panic!("{}: {e} (ACES_BLESS=1 writes it)", path.display())
                    });
                    assert!(
                        committed == bytes,
                        "{} is stale (ACES_BLESS=1)",
                        path.display()
                    );
                }
            }
        }
    }
}
