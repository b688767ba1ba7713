//! One validation path: for any configuration, `aces_config_validate`
//! succeeds exactly when `aces_required_bytes` is non-zero and exactly when
//! `aces_init` succeeds in a block of that size (and refuses a smaller one),
//! and every `ACES_ERR_INVALID_CONFIG` names a field. Configurations are
//! the small one with fields overwritten by the input, so most of them stay
//! near the valid region.
#![no_main]

use core::ffi::{CStr, c_char};

use aces_ffi::aces_status::*;
use aces_ffi::*;
use aces_fuzz::small_config;
use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;

/// Blocks larger than this are not allocated (validation is still checked).
const MAX_BLOCK: usize = 8 << 20;

fn count(u: &mut Unstructured) -> Result<u32> {
    Ok(match u.int_in_range(0..=7u8)? {
        0 => 0,
        1 => 1,
        2 => u.int_in_range(2..=8)?,
        3 => u.int_in_range(9..=300)?,
        4 => 1 << u.int_in_range(8..=31)?,
        5 => u32::MAX - u.int_in_range(0..=2)?,
        _ => u.arbitrary()?,
    })
}

fn real(u: &mut Unstructured) -> Result<f64> {
    Ok(match u.int_in_range(0..=9u8)? {
        0 => 0.0,
        1 => -1.0,
        2 => 1.0,
        3 => f64::NAN,
        4 => f64::INFINITY,
        5 => f64::MAX * if u.arbitrary()? { 1.0 } else { -1.0 },
        6 => f64::MIN_POSITIVE * f64::EPSILON,
        7 => f64::from(u.int_in_range(-1000..=1000)?) / 100.0,
        _ => f64::from_bits(u.arbitrary()?),
    })
}

fn mutate(c: &mut aces_config, u: &mut Unstructured) -> Result<()> {
    let i = usize::from(u.int_in_range(0..=3u8)?);
    match u.int_in_range(0..=32u8)? {
        0 => c.context_dim = count(u)?,
        1 => c.param_dim = count(u)?,
        2 => c.context_lower[i] = real(u)?,
        3 => c.context_upper[i] = real(u)?,
        4 => c.param_lower[i * 2] = real(u)?,
        5 => c.param_upper[i * 2 + 1] = real(u)?,
        6 => c.strategy = count(u)? % 7,
        7 => c.capacity = count(u)?,
        8 => c.n_contexts = count(u)?,
        9 => c.n_representers = count(u)?,
        10 => c.n_trial_points = count(u)?,
        11 => c.n_samples = count(u)?,
        12 => c.n_outcomes = count(u)?,
        13 => c.n_neighbours = count(u)?,
        14 => c.kappa = real(u)?,
        15 => c.inner_evaluations = count(u)?,
        16 => c.initial_random = count(u)?,
        17 => c.kernel = count(u)? % 5,
        18 => c.refit = count(u)? % 4,
        19 => c.refit_every = count(u)?,
        20 => c.has_hyperparameters = count(u)? % 3,
        21 => c.hyperparameters.length_scales[i * 3] = real(u)?,
        22 => c.hyperparameters.signal_variance = real(u)?,
        23 => c.hyperparameters.noise_variance = real(u)?,
        24 => c.seed = u.arbitrary()?,
        25 => c.policy = count(u)? % 5,
        26 => c.n_local_representers = count(u)?,
        27 => c.inner_restarts = count(u)?,
        28 => c.hyperprior = count(u)? % 4,
        29 => c.sample_precision = count(u)? % 4,
        30 => c.threads = count(u)? % 10,
        31 => c.fit_restarts = count(u)?,
        _ => {
            c.has_hyperparameters = 1;
            c.hyperparameters.length_scales = [0.3; ACES_MAX_DIM];
            c.hyperparameters.signal_variance = 1.0;
            c.hyperparameters.noise_variance = 0.01;
        }
    }
    Ok(())
}

fn run(data: &[u8]) -> Result<()> {
    let mut u = Unstructured::new(data);
    let mut c = small_config(u.int_in_range(0..=4)?);
    for _ in 0..u.int_in_range(0..=6u8)? {
        mutate(&mut c, &mut u)?;
    }
    check(&c);
    Ok(())
}

fn check(c: &aces_config) {
    let mut field: *const c_char = core::ptr::null();
    // SAFETY: a config and a writable field pointer.
    let status = unsafe { aces_config_validate(c, &mut field) };
    // SAFETY: a config.
    let bytes = unsafe { aces_required_bytes(c) };
    assert_eq!(status == ACES_OK, bytes > 0, "{status:?} {bytes} {c:?}");
    if status != ACES_OK {
        assert_eq!(status, ACES_ERR_INVALID_CONFIG, "{c:?}");
        assert!(!field.is_null());
        // SAFETY: a static NUL-terminated name.
        let name = unsafe { CStr::from_ptr(field) };
        assert_ne!(name.to_bytes(), b"(field)", "{c:?}");
        // `aces_init` refuses it too, whatever the block.
        let mut mem = vec![0u64; 1024];
        let mut out = core::ptr::null_mut();
        // SAFETY: 8 KiB of aligned writable memory and an out-pointer.
        let s = unsafe { aces_init(mem.as_mut_ptr().cast(), 8192, c, &mut out) };
        assert_eq!(s, ACES_ERR_INVALID_CONFIG, "{c:?}");
        return;
    }
    if bytes > MAX_BLOCK {
        return;
    }
    assert!(aces_required_align() <= 16);
    let mut mem = vec![0u128; bytes.div_ceil(16)];
    let mut out = core::ptr::null_mut();
    // SAFETY: a block of `bytes - 8` aligned writable bytes.
    let s = unsafe { aces_init(mem.as_mut_ptr().cast(), bytes - 8, c, &mut out) };
    assert_eq!(s, ACES_ERR_BUFFER_TOO_SMALL);
    assert!(out.is_null());
    // SAFETY: a block of `bytes` aligned writable bytes.
    let s = unsafe { aces_init(mem.as_mut_ptr().cast(), bytes, c, &mut out) };
    assert_eq!(s, ACES_OK, "{c:?}");
    // The optimiser keeps the configuration it was given.
    let mut back = core::mem::MaybeUninit::<aces_config>::uninit();
    // SAFETY: a live optimiser and a writable config.
    assert_eq!(unsafe { aces_get_config(out, back.as_mut_ptr()) }, ACES_OK);
    // SAFETY: written by the call above.
    let back = unsafe { back.assume_init() };
    // Compared as text: NaN in an unused bound equals itself there.
    assert_eq!(
        format!("{:?}", back.to_config()),
        format!("{:?}", c.to_config())
    );
}

fuzz_target!(|data: &[u8]| {
    let _ = run(data);
});
