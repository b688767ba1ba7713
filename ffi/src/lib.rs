//! C ABI over the `aces` crate; the header is `include/aces.h`, generated
//! from this crate by cbindgen.
//!
//! Memory stays in the caller's hands: `aces_init` places the optimiser and
//! all its storage in one caller-provided block of `aces_required_bytes`
//! bytes aligned to `aces_required_align()`. Every call checks its pointers
//! for null and alignment, its lengths against the configuration and its
//! numbers for finiteness and bounds before anything changes; a failed call
//! returns its code and leaves the optimiser and every output exactly as they
//! were. Hosted builds (feature `std`, on by default) also catch a panic at
//! the boundary and return `ACES_ERR_PANIC`; the bare-metal build is
//! `no_std` with no allocator and has no `aces_new`/`aces_free`.
#![cfg_attr(not(feature = "std"), no_std)]

mod config;
mod status;
mod version;

use core::ffi::{CStr, c_char, c_int, c_void};
use core::mem::{align_of, size_of};

use aces_core::{Error, Optimizer};

pub use config::{
    ACES_MAX_CONTEXT_DIM, ACES_MAX_DIM, ACES_MAX_PARAM_DIM, ACES_MAX_THREADS, aces_config,
    aces_gp_hyperparameters, aces_hyperprior, aces_kernel, aces_policy_type, aces_refit,
    aces_sample_precision, aces_strategy,
};
pub use status::aces_status;
use status::aces_status::*;
pub use version::{
    ACES_VERSION, ACES_VERSION_MAJOR, ACES_VERSION_MINOR, ACES_VERSION_PATCH, aces_version,
    aces_version_string,
};

/// An optimiser, opaque to C. It lives at the start of the block given to
/// `aces_init` (or allocated by `aces_new`); its storage follows it.
#[allow(non_camel_case_types)]
pub struct aces_optimizer {
    // 'static stands for "as long as the caller keeps the block".
    inner: Optimizer<'static>,
    // Size of the block when `aces_new` allocated it; 0 for `aces_init`.
    #[cfg_attr(not(feature = "std"), allow(dead_code))]
    allocated: usize,
}

/// Bytes before the f64 storage: the handle, rounded up to f64 alignment.
const HANDLE_BYTES: usize = size_of::<aces_optimizer>().next_multiple_of(align_of::<f64>());
const ALIGN: usize = if align_of::<aces_optimizer>() > align_of::<f64>() {
    align_of::<aces_optimizer>()
} else {
    align_of::<f64>()
};

type Status = Result<(), aces_status>;

fn done(r: Status) -> aces_status {
    r.err().unwrap_or(ACES_OK)
}

/// Runs one call; hosted builds turn a panic into `ACES_ERR_PANIC`.
fn guard<T>(on_panic: T, f: impl FnOnce() -> T) -> T {
    #[cfg(feature = "std")]
    {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or(on_panic)
    }
    #[cfg(not(feature = "std"))]
    {
        let _ = on_panic;
        f()
    }
}

fn check_ptr<T>(p: *const T) -> Status {
    if p.is_null() {
        Err(ACES_ERR_NULL_POINTER)
    } else if !p.is_aligned() {
        Err(ACES_ERR_MISALIGNED)
    } else {
        Ok(())
    }
}

/// `len` doubles at `p`, after the pointer and length checks.
///
/// # Safety
/// A non-null aligned `p` must point to `len` readable doubles.
unsafe fn input<'x>(p: *const f64, len: usize, expected: usize) -> Result<&'x [f64], aces_status> {
    check_ptr(p)?;
    if len != expected {
        return Err(Error::DimensionMismatch {
            expected,
            found: len,
        }
        .into());
    }
    // SAFETY: non-null, aligned, and the caller vouches for `len` elements.
    Ok(unsafe { core::slice::from_raw_parts(p, len) })
}

/// Checks an output array before the call computes into a local copy.
fn output(p: *mut f64, len: usize, expected: usize) -> Status {
    check_ptr(p.cast_const())?;
    if len != expected {
        return Err(Error::DimensionMismatch {
            expected,
            found: len,
        }
        .into());
    }
    Ok(())
}

/// The first `len` entries of a local output array; a configuration
/// allows no larger dimension, so the error cannot occur (it keeps the
/// bare-metal library free of a panic path).
fn local(a: &mut [f64], len: usize) -> Result<&mut [f64], aces_status> {
    a.get_mut(..len).ok_or(ACES_ERR_DIMENSION_MISMATCH)
}

/// Copies a computed result out; written only after the call succeeded.
///
/// # Safety
/// `p` must have passed [`output`] for `src.len()` writable doubles.
unsafe fn write_out(p: *mut f64, src: &[f64]) {
    // SAFETY: checked by `output`; `src` is a local array, so no overlap.
    unsafe { core::ptr::copy_nonoverlapping(src.as_ptr(), p, src.len()) }
}

/// # Safety
/// `opt` null or a pointer from `aces_init`/`aces_new`.
unsafe fn handle<'x>(opt: *mut aces_optimizer) -> Result<&'x mut aces_optimizer, aces_status> {
    check_ptr(opt.cast_const())?;
    // SAFETY: the caller passes a live optimiser.
    Ok(unsafe { &mut *opt })
}

/// # Safety
/// As [`handle`].
unsafe fn handle_ref<'x>(opt: *const aces_optimizer) -> Result<&'x aces_optimizer, aces_status> {
    check_ptr(opt)?;
    // SAFETY: the caller passes a live optimiser.
    Ok(unsafe { &*opt })
}

/// # Safety
/// `config` null or pointing to an `aces_config`.
unsafe fn read_config(config: *const aces_config) -> Result<aces_core::Config, aces_status> {
    check_ptr(config)?;
    // SAFETY: non-null and aligned; the caller vouches for the struct. A
    // copy, so later changes by the caller cannot reach the optimiser.
    let c = unsafe { *config };
    Ok(c.convert()?)
}

/// The optimiser's f64 storage for `c` and the bytes of its block with the
/// handle: `Optimizer::required_len` is the validation.
fn required_bytes(c: &aces_core::Config) -> Result<(usize, usize), aces_status> {
    let n = Optimizer::required_len(c)?;
    let bytes = n
        .checked_mul(size_of::<f64>())
        .and_then(|b| b.checked_add(HANDLE_BYTES))
        .ok_or(ACES_ERR_INVALID_CONFIG)?;
    Ok((n, bytes))
}

fn dims(opt: &aces_optimizer) -> (usize, usize) {
    let c = opt.inner.config();
    (c.context_dim, c.param_dim)
}

/// A static NUL-terminated message for a status code; any other integer
/// gives "unknown status". Never null.
#[unsafe(no_mangle)]
pub extern "C" fn aces_status_str(status: c_int) -> *const c_char {
    status::message(status).as_ptr().cast()
}

/// Writes the paper's defaults into `*out`: the throwing task's boxes
/// (context [1, 2.5] m × [−1, 1] m; parameters τ ∈ [0.4, 2] s, g0 ∈
/// [−π/2, π/2]), ACES_20, 100 contexts, 20 representers, 500 trial points,
/// 1000 samples, 10 outcomes, κ = 5, 100 inner evaluations, 5 random
/// trials, Matérn 5/2 refitted after every trial with one random restart of
/// the fit, seed 0, the C-REPS policy on the observed trials, 10
/// representers per evaluation of ACES_local.
///
/// # Safety
/// `out` null or pointing to writable memory for an `aces_config`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_config_default(out: *mut aces_config) -> aces_status {
    write_throwing_config(out, aces_core::Config::paper)
}

/// Writes the recommended settings into `*out`: those of
/// `aces_config_default` with the policy read off the model
/// (`ACES_POLICY_MODEL`), 6 inner restarts of 200 evaluations each and the
/// log-normal hyperprior (`ACES_HYPERPRIOR_LOG_NORMAL`). From about 30
/// trials on its policy's regret on the paper's experiment is several times
/// lower, and its inner search finds 97 % or more of the acquisition's best
/// value; a selection of ES or ACES makes 14 times the evaluations (README,
/// "Use from Rust").
///
/// # Safety
/// As [`aces_config_default`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_config_recommended(out: *mut aces_config) -> aces_status {
    write_throwing_config(out, aces_core::Config::recommended)
}

/// `Config::paper` or `Config::recommended`.
type Settings =
    fn(&[f64], &[f64], &[f64], &[f64], aces_core::Strategy) -> Result<aces_core::Config, Error>;

/// The configuration `settings` gives for the throwing task's boxes and
/// ACES, written into `*out`.
fn write_throwing_config(out: *mut aces_config, settings: Settings) -> aces_status {
    guard(ACES_ERR_PANIC, || {
        done((|| {
            check_ptr(out.cast_const())?;
            let half_pi = core::f64::consts::FRAC_PI_2;
            let c = settings(
                &[1.0, -1.0],
                &[2.5, 1.0],
                &[0.4, -half_pi],
                &[2.0, half_pi],
                aces_core::Strategy::Aces,
            )?;
            let c = aces_config::from_config(&c)?;
            // SAFETY: checked non-null and aligned.
            unsafe { out.write(c) };
            Ok(())
        })())
    })
}

/// Validates a configuration. On `ACES_ERR_INVALID_CONFIG`, `*field` (when
/// `field` is not null) receives the offending field's name as a static C
/// string.
///
/// # Safety
/// `config` null or pointing to an `aces_config`; `field` null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_config_validate(
    config: *const aces_config,
    field: *mut *const c_char,
) -> aces_status {
    guard(ACES_ERR_PANIC, || {
        check_ptr(config).map_or_else(
            |e| e,
            |()| {
                // SAFETY: checked non-null and aligned.
                let c = unsafe { *config };
                match c.to_config() {
                    Ok(_) => ACES_OK,
                    Err(e) => {
                        if let Error::InvalidConfig(name) = e
                            && !field.is_null()
                            && field.is_aligned()
                        {
                            // SAFETY: checked non-null and aligned.
                            unsafe { field.write(field_name(name)) };
                        }
                        e.into()
                    }
                }
            },
        )
    })
}

/// The fields `aces_config_validate` can name, as static C strings.
const FIELD_NAMES: [&CStr; 30] = [
    c"context_dim",
    c"param_dim",
    c"context_lower",
    c"context_upper",
    c"param_lower",
    c"param_upper",
    c"strategy",
    c"capacity",
    c"n_contexts",
    c"n_representers",
    c"n_trial_points",
    c"n_samples",
    c"n_outcomes",
    c"n_neighbours",
    c"kappa",
    c"inner_evaluations",
    c"initial_random",
    c"kernel",
    c"refit",
    c"refit_every",
    c"has_hyperparameters",
    c"hyperparameters",
    c"seed",
    c"policy",
    c"n_local_representers",
    c"inner_restarts",
    c"hyperprior",
    c"sample_precision",
    c"fit_restarts",
    c"threads",
];

/// The C string of a field's Rust name; "(field)" for any other name.
fn field_name(name: &str) -> *const c_char {
    FIELD_NAMES
        .iter()
        .find(|f| f.to_bytes() == name.as_bytes())
        .map_or(c"(field)".as_ptr(), |f| f.as_ptr())
}

/// Bytes of the block `aces_init` needs for `config`; 0 exactly when
/// `config` is null or `aces_config_validate` refuses it (and says why):
/// validation includes the sizing.
///
/// # Safety
/// `config` null or pointing to an `aces_config`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_required_bytes(config: *const aces_config) -> usize {
    guard(0, || {
        // SAFETY: forwarded contract.
        let c = unsafe { read_config(config) };
        c.and_then(|c| required_bytes(&c))
            .map_or(0, |(_, bytes)| bytes)
    })
}

/// Alignment in bytes that the block of `aces_init` must have.
#[unsafe(no_mangle)]
pub extern "C" fn aces_required_align() -> usize {
    ALIGN
}

/// Builds an optimiser inside `mem` (`len` bytes, at least
/// `aces_required_bytes(config)`, aligned to `aces_required_align()`) and
/// stores its address, which lies inside `mem`, in `*out`. The block must
/// outlive the optimiser; nothing needs freeing. `*out` is written only on
/// success.
///
/// # Safety
/// `mem` null or `len` writable bytes not used for anything else while the
/// optimiser lives; `config` null or an `aces_config`; `out` null or
/// writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_init(
    mem: *mut c_void,
    len: usize,
    config: *const aces_config,
    out: *mut *mut aces_optimizer,
) -> aces_status {
    guard(ACES_ERR_PANIC, || {
        // SAFETY: forwarded contract.
        done(unsafe { init(mem, len, config, out, 0) })
    })
}

/// # Safety
/// As [`aces_init`].
unsafe fn init(
    mem: *mut c_void,
    len: usize,
    config: *const aces_config,
    out: *mut *mut aces_optimizer,
    allocated: usize,
) -> Status {
    if mem.is_null() || out.is_null() {
        return Err(ACES_ERR_NULL_POINTER);
    }
    if !(mem as usize).is_multiple_of(ALIGN) || !out.is_aligned() {
        return Err(ACES_ERR_MISALIGNED);
    }
    // SAFETY: forwarded contract.
    let c = unsafe { read_config(config) }?;
    let (n, required) = required_bytes(&c)?;
    if len < required {
        return Err(Error::BufferTooSmall {
            required,
            provided: len,
        }
        .into());
    }
    let base = mem.cast::<u8>();
    // SAFETY: `required ≤ len` bytes are the caller's; HANDLE_BYTES is a
    // multiple of f64's alignment and `mem` is aligned to ALIGN ≥ that.
    let storage: &'static mut [f64] = unsafe {
        let p = base.add(HANDLE_BYTES).cast::<f64>();
        // Zeroed first: a reference must not point at uninitialised memory.
        core::ptr::write_bytes(p, 0, n);
        core::slice::from_raw_parts_mut(p, n)
    };
    let inner = Optimizer::new(&c, storage)?;
    let h = base.cast::<aces_optimizer>();
    // SAFETY: the first HANDLE_BYTES bytes are free and aligned for the handle.
    unsafe {
        h.write(aces_optimizer { inner, allocated });
        out.write(h);
    }
    Ok(())
}

/// Allocates and builds an optimiser with the system allocator (hosted
/// builds only); release it with `aces_free`. `*out` is written only on
/// success.
///
/// # Safety
/// `config` null or an `aces_config`; `out` null or writable.
#[cfg(feature = "std")]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_new(
    config: *const aces_config,
    out: *mut *mut aces_optimizer,
) -> aces_status {
    guard(ACES_ERR_PANIC, || {
        done((|| {
            check_ptr(out.cast_const())?;
            // SAFETY: forwarded contract.
            let (_, bytes) = required_bytes(&unsafe { read_config(config) }?)?;
            let layout = std::alloc::Layout::from_size_align(bytes, ALIGN)
                .map_err(|_| ACES_ERR_OUT_OF_MEMORY)?;
            // SAFETY: the layout is non-zero-sized (it holds the handle).
            let mem = unsafe { std::alloc::alloc(layout) };
            if mem.is_null() {
                return Err(ACES_ERR_OUT_OF_MEMORY);
            }
            // SAFETY: a fresh block of `bytes` bytes aligned to ALIGN.
            let r = unsafe { init(mem.cast(), bytes, config, out, bytes) };
            if r.is_err() {
                // SAFETY: allocated above with this layout, not handed out.
                unsafe { std::alloc::dealloc(mem, layout) };
            }
            r
        })())
    })
}

/// Releases an optimiser made by `aces_new`. Null, or an optimiser made by
/// `aces_init` (whose memory is the caller's), is left alone.
///
/// # Safety
/// `opt` null or a live optimiser, not used afterwards.
#[cfg(feature = "std")]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_free(opt: *mut aces_optimizer) {
    guard((), || {
        if opt.is_null() || !opt.is_aligned() {
            return;
        }
        // SAFETY: a live optimiser by contract.
        let bytes = unsafe { (*opt).allocated };
        if bytes == 0 {
            return;
        }
        if let Ok(layout) = std::alloc::Layout::from_size_align(bytes, ALIGN) {
            // SAFETY: allocated by `aces_new` with this layout.
            unsafe {
                core::ptr::drop_in_place(opt);
                std::alloc::dealloc(opt.cast(), layout);
            }
        }
    })
}

/// Chooses the next trial: context (`context_len` must equal
/// `context_dim`, else `ACES_ERR_DIMENSION_MISMATCH`) and parameters
/// (`params_len` = `param_dim`). Strategies that do not choose
/// the context (random, UCB, entropy search) draw it uniformly. Refuses
/// with `ACES_ERR_CAPACITY_EXHAUSTED` when `capacity` trials were told (the
/// trial could not be told). On `ACES_OK` every value is finite and inside
/// its box.
///
/// # Safety
/// `opt` null or live; each array null or holding its stated length.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_select(
    opt: *mut aces_optimizer,
    context: *mut f64,
    context_len: usize,
    params: *mut f64,
    params_len: usize,
) -> aces_status {
    guard(ACES_ERR_PANIC, || {
        done((|| {
            // SAFETY: forwarded contract.
            let o = unsafe { handle(opt) }?;
            let (dc, dp) = dims(o);
            output(context, context_len, dc)?;
            output(params, params_len, dp)?;
            let mut s = [0.0; ACES_MAX_CONTEXT_DIM];
            let mut t = [0.0; ACES_MAX_PARAM_DIM];
            let (s, t) = (local(&mut s, dc)?, local(&mut t, dp)?);
            o.inner.select(s, t)?;
            // SAFETY: both checked by `output`.
            unsafe {
                write_out(context, s);
                write_out(params, t);
            }
            Ok(())
        })())
    })
}

/// The shape `aces_select_params`, `aces_policy` and `aces_policy_kind`
/// share: a context in, parameters out, written only on success.
///
/// # Safety
/// As [`aces_select`].
unsafe fn context_to_params(
    opt: *mut aces_optimizer,
    context: *const f64,
    context_len: usize,
    params: *mut f64,
    params_len: usize,
    f: impl FnOnce(&mut Optimizer<'static>, &[f64], &mut [f64]) -> Result<(), Error>,
) -> aces_status {
    guard(ACES_ERR_PANIC, || {
        done((|| {
            // SAFETY: forwarded contract.
            let o = unsafe { handle(opt) }?;
            let (dc, dp) = dims(o);
            // SAFETY: forwarded contract.
            let s = unsafe { input(context, context_len, dc) }?;
            output(params, params_len, dp)?;
            let mut t = [0.0; ACES_MAX_PARAM_DIM];
            let t = local(&mut t, dp)?;
            f(&mut o.inner, s, t)?;
            // SAFETY: checked by `output`.
            unsafe { write_out(params, t) };
            Ok(())
        })())
    })
}

/// Chooses parameters for the given context (from the environment). The
/// context must be finite (`ACES_ERR_NON_FINITE`) and inside the context
/// box, bounds included (`ACES_ERR_OUT_OF_BOUNDS`); other errors as
/// `aces_select`.
///
/// # Safety
/// As [`aces_select`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_select_params(
    opt: *mut aces_optimizer,
    context: *const f64,
    context_len: usize,
    params: *mut f64,
    params_len: usize,
) -> aces_status {
    // SAFETY: forwarded contract.
    unsafe {
        context_to_params(
            opt,
            context,
            context_len,
            params,
            params_len,
            Optimizer::select_params,
        )
    }
}

/// Records the outcome of a trial: the reward observed at context and
/// parameters (both within their boxes, bounds included, else
/// `ACES_ERR_OUT_OF_BOUNDS`; all finite, else `ACES_ERR_NON_FINITE`, as is
/// a NaN or infinite reward). Every finite reward is accepted, except with
/// `ACES_REFIT_FIXED` one farther than DBL_MAX from the mean of the rewards
/// or whose model weights overflow (`ACES_ERR_REWARD_RANGE`).
///
/// # Safety
/// As [`aces_select`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_tell(
    opt: *mut aces_optimizer,
    context: *const f64,
    context_len: usize,
    params: *const f64,
    params_len: usize,
    reward: f64,
) -> aces_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_trial(opt, context, context_len, params, params_len, |o, s, t| {
            Ok(o.tell(s, t, reward)?)
        })
    }
}

/// Records a failed trial, one that gave no reward (a safety stop, a ball
/// that never landed, a simulation that diverged), at context and
/// parameters (both within their boxes, all finite). It counts against
/// `capacity` like any trial; the model is told an imputed reward, the
/// worst successful reward less one standard deviation of the successful
/// rewards (1 when they are all equal), revised as successes arrive, and 0
/// before the first success; C-REPS sees the same value. Errors as
/// `aces_tell`; with `ACES_REFIT_FIXED` an imputed reward farther than
/// DBL_MAX from the mean of the rewards is `ACES_ERR_REWARD_RANGE`.
///
/// # Safety
/// As [`aces_select`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_tell_failure(
    opt: *mut aces_optimizer,
    context: *const f64,
    context_len: usize,
    params: *const f64,
    params_len: usize,
) -> aces_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_trial(opt, context, context_len, params, params_len, |o, s, t| {
            Ok(o.tell_failure(s, t)?)
        })
    }
}

/// The shape `aces_tell`, `aces_tell_failure` and `aces_predict` share:
/// checks the handle and the two input arrays (a trial's context and
/// parameters), then runs `f` on them.
///
/// # Safety
/// As [`aces_select`].
unsafe fn with_trial(
    opt: *mut aces_optimizer,
    context: *const f64,
    context_len: usize,
    params: *const f64,
    params_len: usize,
    f: impl FnOnce(&mut Optimizer<'static>, &[f64], &[f64]) -> Status,
) -> aces_status {
    guard(ACES_ERR_PANIC, || {
        done((|| {
            // SAFETY: forwarded contract.
            let o = unsafe { handle(opt) }?;
            let (dc, dp) = dims(o);
            // SAFETY: forwarded contract.
            let (s, t) = unsafe {
                (
                    input(context, context_len, dc)?,
                    input(params, params_len, dp)?,
                )
            };
            f(&mut o.inner, s, t)
        })())
    })
}

/// Number of trials told so far, failed ones included; 0 for a null or
/// misaligned pointer.
///
/// # Safety
/// `opt` null or live.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_trial_count(opt: *const aces_optimizer) -> usize {
    guard(0, || {
        // SAFETY: forwarded contract.
        unsafe { handle_ref(opt) }.map_or(0, |o| o.inner.trial_count())
    })
}

/// Number of trials told by `aces_tell_failure`; 0 for a null or
/// misaligned pointer.
///
/// # Safety
/// `opt` null or live.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_failure_count(opt: *const aces_optimizer) -> usize {
    guard(0, || {
        // SAFETY: forwarded contract.
        unsafe { handle_ref(opt) }.map_or(0, |o| o.inner.failure_count())
    })
}

/// The parameters the configured upper-level policy (`aces_config.policy`)
/// gives for a context. A read never changes what `aces_select` chooses
/// next; a model policy read by the random strategy may refit the GP's
/// hyperparameters first when they are due (its selections never use
/// them).
/// On `ACES_OK` the parameters are finite and inside the parameter box.
/// Refuses a context outside the context box (`ACES_ERR_OUT_OF_BOUNDS`; the
/// bounds themselves are inside) or not finite (`ACES_ERR_NON_FINITE`), a
/// `context_len` or `params_len` other than the configured dimensions
/// (`ACES_ERR_DIMENSION_MISMATCH`), and any read before the first trial
/// (`ACES_ERR_NO_OBSERVATIONS`); `params` is then unchanged.
///
/// # Safety
/// As [`aces_select`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_policy(
    opt: *mut aces_optimizer,
    context: *const f64,
    context_len: usize,
    params: *mut f64,
    params_len: usize,
) -> aces_status {
    // SAFETY: forwarded contract.
    unsafe {
        context_to_params(
            opt,
            context,
            context_len,
            params,
            params_len,
            Optimizer::policy,
        )
    }
}

/// As `aces_policy`, for the policy `kind` (an `aces_policy_type`) instead
/// of the configured one, so one run can be evaluated under every kind. An
/// unknown `kind` is `ACES_ERR_INVALID_CONFIG`.
///
/// # Safety
/// As [`aces_select`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_policy_kind(
    opt: *mut aces_optimizer,
    kind: u32,
    context: *const f64,
    context_len: usize,
    params: *mut f64,
    params_len: usize,
) -> aces_status {
    // SAFETY: forwarded contract.
    unsafe {
        context_to_params(opt, context, context_len, params, params_len, |o, s, t| {
            o.policy_of(config::policy_kind(kind)?, s, t)
        })
    }
}

/// The GP's posterior mean and variance of the reward at context and
/// parameters (finite and inside their boxes, as for `aces_tell`), in
/// reward units: finite on `ACES_OK`, and
/// `ACES_ERR_NUMERICAL_FAILURE` when either exceeds DBL_MAX (the variance
/// of rewards of order 1e154 and above).
///
/// # Safety
/// As [`aces_select`]; `mean` and `variance` null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_predict(
    opt: *mut aces_optimizer,
    context: *const f64,
    context_len: usize,
    params: *const f64,
    params_len: usize,
    mean: *mut f64,
    variance: *mut f64,
) -> aces_status {
    let predict = |o: &mut Optimizer<'static>, s: &[f64], t: &[f64]| {
        output(mean, 1, 1)?;
        output(variance, 1, 1)?;
        let (m, v) = o.predict(s, t)?;
        // SAFETY: both checked by `output`.
        unsafe {
            mean.write(m);
            variance.write(v);
        }
        Ok(())
    };
    // SAFETY: forwarded contract.
    unsafe { with_trial(opt, context, context_len, params, params_len, predict) }
}

/// The GP's current hyperparameters, in user units: finite on `ACES_OK`,
/// and `ACES_ERR_NUMERICAL_FAILURE` when the signal or noise variance
/// exceeds DBL_MAX in reward units (rewards of order 1e154 and above).
///
/// # Safety
/// `opt` null or live; `out` null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_hyperparameters(
    opt: *const aces_optimizer,
    out: *mut aces_gp_hyperparameters,
) -> aces_status {
    // SAFETY: forwarded contract.
    unsafe {
        read_into(opt, out, |o| {
            Ok(aces_gp_hyperparameters::from_rust(&o.hyperparameters()?))
        })
    }
}

/// The optimiser's configuration.
///
/// # Safety
/// `opt` null or live; `out` null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_get_config(
    opt: *const aces_optimizer,
    out: *mut aces_config,
) -> aces_status {
    // SAFETY: forwarded contract.
    unsafe { read_into(opt, out, |o| Ok(aces_config::from_config(o.config())?)) }
}

/// The shape `aces_hyperparameters` and `aces_get_config` share: checks the
/// handle, then `out`, and writes what `read` gives into `*out`, only on
/// success.
///
/// # Safety
/// `opt` null or live; `out` null or writable.
unsafe fn read_into<T>(
    opt: *const aces_optimizer,
    out: *mut T,
    read: impl FnOnce(&Optimizer<'static>) -> Result<T, aces_status>,
) -> aces_status {
    guard(ACES_ERR_PANIC, || {
        done((|| {
            // SAFETY: forwarded contract.
            let o = unsafe { handle_ref(opt) }?;
            check_ptr(out.cast_const())?;
            let v = read(&o.inner)?;
            // SAFETY: checked non-null and aligned.
            unsafe { out.write(v) };
            Ok(())
        })())
    })
}

/// Bytes `aces_save` writes now (it grows with the trials); 0 for null.
///
/// # Safety
/// `opt` null or live.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_checkpoint_bytes(opt: *const aces_optimizer) -> usize {
    guard(0, || {
        // SAFETY: forwarded contract.
        unsafe { handle_ref(opt) }.map_or(0, |o| o.inner.checkpoint_len())
    })
}

/// Writes a checkpoint (versioned, little-endian, CRC-32) into `buf` and
/// its length into `*written` (when not null). `len` must be at least
/// `aces_checkpoint_bytes(opt)` (`ACES_ERR_BUFFER_TOO_SMALL`, nothing
/// written). The format is the same on
/// every platform: a run saved on a robot continues on a PC and back.
///
/// # Safety
/// `opt` null or live; `buf` null or `len` writable bytes; `written` null
/// or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_save(
    opt: *const aces_optimizer,
    buf: *mut c_void,
    len: usize,
    written: *mut usize,
) -> aces_status {
    guard(ACES_ERR_PANIC, || {
        done((|| {
            // SAFETY: forwarded contract.
            let o = unsafe { handle_ref(opt) }?;
            if buf.is_null() {
                return Err(ACES_ERR_NULL_POINTER);
            }
            if !written.is_null() && !written.is_aligned() {
                return Err(ACES_ERR_MISALIGNED);
            }
            // SAFETY: non-null; the caller vouches for `len` bytes (a slice
            // may not exceed isize::MAX bytes; no checkpoint comes near).
            let bytes = unsafe {
                core::slice::from_raw_parts_mut(buf.cast::<u8>(), len.min(isize::MAX as usize))
            };
            let n = o.inner.save(bytes)?;
            if !written.is_null() {
                // SAFETY: checked non-null and aligned.
                unsafe { written.write(n) };
            }
            Ok(())
        })())
    })
}

/// Restores the state saved by `aces_save` into an optimiser of the same
/// configuration, which then continues exactly as the saved one would have.
/// Rejected, changing nothing: a truncated buffer
/// (`ACES_ERR_CHECKPOINT_TRUNCATED`), altered bytes
/// (`ACES_ERR_CHECKPOINT_CORRUPT`), another format version
/// (`ACES_ERR_CHECKPOINT_VERSION`), another configuration
/// (`ACES_ERR_CHECKPOINT_MISMATCH`). One case changes the optimiser: a
/// checkpoint altered together with its checksum so that it passes every
/// check but does not rebuild (`ACES_ERR_CHECKPOINT_CORRUPT`); the
/// optimiser is then empty, as after `aces_init`, never half-loaded.
///
/// # Safety
/// `opt` null or live; `buf` null or `len` readable bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aces_load(
    opt: *mut aces_optimizer,
    buf: *const c_void,
    len: usize,
) -> aces_status {
    guard(ACES_ERR_PANIC, || {
        done((|| {
            check_ptr(opt.cast_const())?;
            if buf.is_null() {
                return Err(ACES_ERR_NULL_POINTER);
            }
            // SAFETY: non-null; the caller vouches for `len` bytes (at most
            // isize::MAX are looked at; bytes past a checkpoint are ignored).
            let bytes = unsafe {
                core::slice::from_raw_parts(buf.cast::<u8>(), len.min(isize::MAX as usize))
            };
            // SAFETY: a live optimiser by contract.
            let config = unsafe { *(*opt).inner.config() };
            Optimizer::check_checkpoint(&config, bytes)?;
            // The rebuild reuses the optimiser's own storage, the block
            // after the handle (the layout of `init`); the old state is
            // not used again.
            let n = Optimizer::required_len(&config)?;
            let storage = || -> &'static mut [f64] {
                // SAFETY: `init` placed `n` f64 of storage HANDLE_BYTES
                // after the handle; only one slice over it is live at a time.
                unsafe {
                    let p = opt.cast::<u8>().add(HANDLE_BYTES).cast::<f64>();
                    core::slice::from_raw_parts_mut(p, n)
                }
            };
            let (inner, result) = match Optimizer::load(&config, storage(), bytes) {
                Ok(o) => (o, Ok(())),
                Err(e) => (Optimizer::new(&config, storage())?, Err(e.into())),
            };
            // SAFETY: live handle; the old `inner` has no destructor.
            unsafe { core::ptr::addr_of_mut!((*opt).inner).write(inner) };
            result
        })())
    })
}

/// Bare metal: a panic (a bug; none is reachable from checked inputs) halts.
#[cfg(all(not(feature = "std"), not(test), not(aces_panic_never)))]
#[panic_handler]
fn halt(_: &core::panic::PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}

/// The panic check's build (`--cfg aces_panic_never`, `make panic-check`):
/// the handler calls a symbol that nothing defines, so linking the library
/// with every `aces_*` as a root fails while any panic stays reachable.
#[cfg(all(not(feature = "std"), not(test), aces_panic_never))]
#[panic_handler]
fn unreachable_panic(_: &core::panic::PanicInfo) -> ! {
    unsafe extern "C" {
        fn aces_panic_is_reachable() -> !;
    }
    // SAFETY: never defined: a program that can reach this does not link.
    unsafe { aces_panic_is_reachable() }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;

    /// The configuration `aces_config_default` writes.
    fn default_config() -> aces_config {
        let mut c = core::mem::MaybeUninit::<aces_config>::uninit();
        // SAFETY: a valid pointer to writable memory for the struct.
        assert_eq!(unsafe { aces_config_default(c.as_mut_ptr()) }, ACES_OK);
        // SAFETY: initialised by the call above.
        unsafe { c.assume_init() }
    }

    #[test]
    fn a_panic_inside_a_call_becomes_the_panic_status() {
        // The panic's message on stderr is expected.
        let status = guard(ACES_ERR_PANIC, || -> aces_status {
            panic!("a simulated bug")
        });
        assert_eq!(status, ACES_ERR_PANIC);
        assert_eq!(guard(ACES_ERR_PANIC, || ACES_OK), ACES_OK);
    }

    #[test]
    fn validation_succeeds_exactly_when_required_bytes_is_nonzero() {
        let base = default_config();
        let counts = [0, 1, 7, 1 << 16, 1 << 24, u32::MAX / 2, u32::MAX];
        let mut configs = vec![base];
        for &v in &counts {
            for set in [
                (|c: &mut aces_config, v| c.capacity = v) as fn(&mut aces_config, u32),
                |c, v| c.n_contexts = v,
                |c, v| c.n_trial_points = v,
                |c, v| c.n_samples = v,
                |c, v| c.n_outcomes = v,
                |c, v| c.inner_evaluations = v,
                |c, v| c.strategy = v % 5,
                |c, v| c.threads = v,
                |c, v| c.fit_restarts = v,
            ] {
                let mut c = base;
                set(&mut c, v);
                configs.push(c);
                c.strategy = 1;
                configs.push(c);
            }
        }
        for (lo, hi) in [(-1e308, 1e308), (0.0, 1e-300), (1.0, 1.0)] {
            let mut c = base;
            c.context_lower[0] = lo;
            c.context_upper[0] = hi;
            configs.push(c);
        }
        let (mut valid, mut invalid) = (0, 0);
        for c in &configs {
            let mut field: *const c_char = core::ptr::null();
            // SAFETY: valid pointers to a config and a writable field.
            let status = unsafe { aces_config_validate(c, &mut field) };
            // SAFETY: as above.
            let bytes = unsafe { aces_required_bytes(c) };
            assert_eq!(status == ACES_OK, bytes > 0, "{c:?}");
            if status == ACES_OK {
                valid += 1;
            } else {
                assert_eq!(status, ACES_ERR_INVALID_CONFIG);
                // SAFETY: a static NUL-terminated name from `field_name`.
                let name = unsafe { core::ffi::CStr::from_ptr(field) };
                assert_ne!(name.to_bytes(), b"(field)", "{c:?}");
                invalid += 1;
            }
        }
        assert!(
            valid > 10 && invalid > 10,
            "{valid} valid, {invalid} invalid"
        );
    }

    /// ACES on two threads through the C ABI: more bytes, the same trials.
    #[test]
    // Whole selections at the paper's sizes: too slow under Miri, whose run
    // (`make miri`) covers the same unsafe paths on a tiny run.
    #[cfg_attr(miri, ignore)]
    fn two_threads_choose_the_same_trials_as_one() {
        let run = |threads: u32| {
            let mut c = default_config();
            (c.n_contexts, c.n_trial_points, c.n_samples, c.capacity) = (12, 60, 200, 10);
            (c.n_neighbours, c.n_representers, c.inner_evaluations) = (4, 8, 30);
            c.threads = threads;
            // SAFETY: a valid config.
            let bytes = unsafe { aces_required_bytes(&c) };
            let mut opt: *mut aces_optimizer = core::ptr::null_mut();
            // SAFETY: valid pointers.
            assert_eq!(unsafe { aces_new(&c, &mut opt) }, ACES_OK);
            let mut trials = Vec::new();
            for _ in 0..8 {
                let (mut s, mut t) = ([0.0; 2], [0.0; 2]);
                // SAFETY: a live optimiser and buffers of the stated lengths.
                let status = unsafe { aces_select(opt, s.as_mut_ptr(), 2, t.as_mut_ptr(), 2) };
                assert_eq!(status, ACES_OK);
                let r = -(t[0] - 0.5 * s[0]).powi(2) - (t[1] - s[1]).powi(2);
                // SAFETY: as above.
                let status = unsafe { aces_tell(opt, s.as_ptr(), 2, t.as_ptr(), 2, r) };
                assert_eq!(status, ACES_OK);
                trials.extend([s, t].iter().flatten().map(|v| v.to_bits()));
            }
            // SAFETY: created by aces_new, freed once.
            unsafe { aces_free(opt) };
            (bytes, trials)
        };
        let (one, two) = (run(1), run(2));
        assert!(
            two.0 > one.0,
            "{} bytes on two threads, {} on one",
            two.0,
            one.0
        );
        assert_eq!(one.1, two.1);
    }

    /// Six trials through `aces_new`, `aces_select` and `aces_tell`: the
    /// bits of each selection.
    fn selections(c: &aces_config) -> Vec<u64> {
        let mut opt: *mut aces_optimizer = core::ptr::null_mut();
        // SAFETY: valid pointers to a config and a writable handle.
        assert_eq!(unsafe { aces_new(c, &mut opt) }, ACES_OK);
        let mut bits = Vec::new();
        for _ in 0..6 {
            let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
            // SAFETY: a live optimiser and arrays of the stated lengths.
            let st = unsafe { aces_select(opt, s.as_mut_ptr(), 2, th.as_mut_ptr(), 2) };
            assert_eq!(st, ACES_OK);
            let reward = -(s[0] - th[0]).powi(2) - (s[1] - th[1]).powi(2);
            // SAFETY: as above.
            let st = unsafe { aces_tell(opt, s.as_ptr(), 2, th.as_ptr(), 2, reward) };
            assert_eq!(st, ACES_OK);
            bits.extend(s.iter().chain(&th).map(|v| v.to_bits()));
        }
        // SAFETY: made by aces_new, not used afterwards.
        unsafe { aces_free(opt) };
        bits
    }

    #[test]
    // Whole selections at the paper's sizes: too slow under Miri, whose run
    // (`make miri`) covers the same unsafe paths on a tiny run.
    #[cfg_attr(miri, ignore)]
    fn fields_a_strategy_does_not_read_are_ignored_through_the_c_abi() {
        let mut base = default_config();
        // Small sets, so that six entropy-search selections are quick.
        base.n_trial_points = 40;
        base.n_samples = 50;
        base.initial_random = 2;
        for strategy in [0, 1, 2] {
            let c = aces_config { strategy, ..base };
            let mut unread = aces_config {
                n_contexts: 0,
                n_neighbours: 0,
                n_local_representers: 0,
                ..c
            };
            if strategy != 1 {
                unread.kappa = f64::NAN;
            }
            if strategy != 2 {
                unread.n_representers = 0;
                unread.n_samples = 0;
            }
            let mut field: *const c_char = core::ptr::null();
            // SAFETY: valid pointers to a config and a writable field.
            let status = unsafe { aces_config_validate(&unread, &mut field) };
            assert_eq!(status, ACES_OK);
            assert!(field.is_null(), "strategy {strategy}");
            // SAFETY: valid pointers to configs.
            let (a, b) = unsafe { (aces_required_bytes(&unread), aces_required_bytes(&c)) };
            assert_eq!(a, b, "strategy {strategy}");
            let (u, k) = (selections(&unread), selections(&c));
            assert_eq!(
                u.len(),
                6 * 4,
                "strategy {strategy}: six trials of four words"
            );
            assert_eq!(u, k, "strategy {strategy}");
        }
        // ACES reads its set: the same n_neighbours is refused there.
        let aces = aces_config {
            n_neighbours: 0,
            ..base
        };
        // SAFETY: a valid pointer to a config.
        let st = unsafe { aces_config_validate(&aces, core::ptr::null_mut()) };
        assert_eq!(st, ACES_ERR_INVALID_CONFIG);
    }

    /// The unsafe paths end to end on a tiny run (fast enough for Miri):
    /// `aces_init` in a caller's block and `aces_new`, select and tell, a
    /// prediction, a save, loads that succeed, fail before the rebuild and
    /// fail in it (which rebuilds an empty optimiser in the same storage),
    /// and `aces_free`.
    #[test]
    fn a_small_run_through_the_c_abi_saves_loads_and_frees() {
        let mut c = default_config();
        c.context_dim = 1;
        c.param_dim = 1;
        c.strategy = 0;
        c.capacity = 4;
        c.refit = 2;
        c.has_hyperparameters = 1;
        c.hyperparameters.length_scales = [0.5; ACES_MAX_DIM];
        c.hyperparameters.signal_variance = 1.0;
        c.hyperparameters.noise_variance = 0.01;
        // SAFETY: a valid config.
        let bytes = unsafe { aces_required_bytes(&c) };
        assert!(bytes > 0);
        let mut block = vec![0u64; bytes.div_ceil(8)];
        const { assert!(ALIGN <= 8) };
        let mut a = core::ptr::null_mut();
        // SAFETY: `bytes` aligned writable bytes, a config, an out-pointer.
        let s = unsafe { aces_init(block.as_mut_ptr().cast(), bytes, &c, &mut a) };
        assert_eq!(s, ACES_OK);
        let (mut ctx, mut th) = ([0.0], [0.0]);
        for k in 0..3 {
            // SAFETY: a live optimiser and arrays of their stated lengths.
            unsafe {
                assert_eq!(
                    aces_select(a, ctx.as_mut_ptr(), 1, th.as_mut_ptr(), 1),
                    ACES_OK
                );
                let told = if k == 1 {
                    aces_tell_failure(a, ctx.as_ptr(), 1, th.as_ptr(), 1)
                } else {
                    aces_tell(a, ctx.as_ptr(), 1, th.as_ptr(), 1, ctx[0] - th[0])
                };
                assert_eq!(told, ACES_OK);
            }
        }
        let (mut mean, mut var) = (0.0, 0.0);
        // SAFETY: as above; `mean` and `var` writable.
        let s = unsafe { aces_predict(a, ctx.as_ptr(), 1, th.as_ptr(), 1, &mut mean, &mut var) };
        assert_eq!(s, ACES_OK);
        assert!(mean.is_finite() && var.is_finite());
        let save = |o: *const aces_optimizer| {
            // SAFETY: a live optimiser, then a buffer of the length it asks.
            unsafe {
                let mut buf = vec![0u8; aces_checkpoint_bytes(o)];
                let mut n = 0;
                assert_eq!(
                    aces_save(o, buf.as_mut_ptr().cast(), buf.len(), &mut n),
                    ACES_OK
                );
                assert_eq!(n, buf.len());
                buf
            }
        };
        let saved = save(a);
        let mut b = core::ptr::null_mut();
        // SAFETY: a config and an out-pointer; then live optimisers and
        // buffers of their stated lengths.
        unsafe {
            assert_eq!(aces_new(&c, &mut b), ACES_OK);
            assert_eq!(aces_load(b, saved.as_ptr().cast(), saved.len()), ACES_OK);
        }
        assert_eq!(save(b), saved);
        // Truncated: refused before the rebuild, nothing changes.
        // SAFETY: as above.
        let s = unsafe { aces_load(b, saved.as_ptr().cast(), saved.len() - 1) };
        assert_eq!(s, ACES_ERR_CHECKPOINT_TRUNCATED);
        assert_eq!(save(b), saved);
        // The jitter word (before the 3 observations of 4 words) changed
        // and resealed passes every check but the rebuild: b is then empty.
        let mut altered = saved.clone();
        let at = altered.len() - 4 - 3 * 4 * 8 - 8;
        altered[at..at + 8].copy_from_slice(&1.0f64.to_le_bytes());
        let crc = aces_core::checkpoint::crc32(&altered[..altered.len() - 4]);
        let n = altered.len();
        altered[n - 4..].copy_from_slice(&crc.to_le_bytes());
        // SAFETY: as above.
        let s = unsafe { aces_load(b, altered.as_ptr().cast(), altered.len()) };
        assert_eq!(s, ACES_ERR_CHECKPOINT_CORRUPT);
        // SAFETY: live optimisers.
        unsafe {
            assert_eq!(aces_trial_count(b), 0);
            assert_eq!(aces_trial_count(a), 3);
            assert_eq!(aces_failure_count(a), 1);
            aces_free(b);
            // An `aces_init` optimiser is the caller's: left alone.
            aces_free(a);
        }
        assert_eq!(save(a), saved);
    }

    #[test]
    fn every_status_has_its_message_and_any_other_integer_the_unknown_one() {
        let text = |code: c_int| {
            let p = aces_status_str(code);
            assert!(!p.is_null(), "{code}");
            // SAFETY: aces_status_str returns a static NUL-terminated string.
            unsafe { CStr::from_ptr(p) }.to_str().unwrap()
        };
        assert_eq!(text(ACES_OK as c_int), "ok");
        assert_eq!(
            text(ACES_ERR_CHECKPOINT_CORRUPT as c_int),
            status::message(ACES_ERR_CHECKPOINT_CORRUPT as i32).trim_end_matches('\0')
        );
        assert_eq!(text(-1), "unknown status");
        assert_eq!(text(c_int::MAX), "unknown status");
    }

    #[test]
    fn validation_names_the_first_invalid_field_as_the_header_spells_it() {
        let base = default_config();
        for (name, bad) in [
            (
                "n_samples",
                aces_config {
                    n_samples: 0,
                    ..base
                },
            ),
            (
                "capacity",
                aces_config {
                    capacity: 0,
                    ..base
                },
            ),
            (
                "strategy",
                aces_config {
                    strategy: 9,
                    ..base
                },
            ),
        ] {
            let mut field: *const c_char = core::ptr::null();
            // SAFETY: valid pointers to a config and a writable field.
            let status = unsafe { aces_config_validate(&bad, &mut field) };
            assert_eq!(status, ACES_ERR_INVALID_CONFIG, "{name}");
            assert!(!field.is_null(), "{name}");
            // SAFETY: field_name hands out static NUL-terminated strings.
            assert_eq!(unsafe { CStr::from_ptr(field) }.to_str(), Ok(name));
        }
    }

    #[test]
    fn every_enumerator_decodes_to_its_rust_value_and_back() {
        use aces_core::gp::KernelKind;
        use aces_core::{Config, Hyperprior, PolicyKind, Refit, SamplePrecision, Strategy};
        let base = Config::paper(&[0.0], &[1.0], &[0.0], &[1.0], Strategy::Aces).unwrap();
        let strategies = [
            Strategy::Random,
            Strategy::Ucb,
            Strategy::EntropySearch,
            Strategy::Aces,
            Strategy::AcesLocal,
        ];
        let kernels = [
            KernelKind::Matern52,
            KernelKind::Matern32,
            KernelKind::SquaredExponential,
        ];
        let refits = [Refit::EveryTrial, Refit::Every(3), Refit::Fixed];
        let policies = [PolicyKind::Creps, PolicyKind::Model, PolicyKind::CrepsModel];
        let priors = [Hyperprior::Flat, Hyperprior::LogNormal];
        let precisions = [SamplePrecision::F64, SamplePrecision::F32];
        // Each enumeration's C field, and configurations holding its
        // values in the header's order.
        type Word = fn(&aces_config) -> u32;
        // Struct-update syntax inside these closures makes rustc 1.95 panic
        // (broken MIR), so each copy of `base` is edited in place.
        let with = |edit: &dyn Fn(&mut Config)| {
            let mut c = base;
            edit(&mut c);
            c
        };
        let cases: [(&str, Word, Vec<Config>); 6] = [
            (
                "strategy",
                |c| c.strategy,
                strategies
                    .iter()
                    .map(|&v| with(&|c| c.strategy = v))
                    .collect(),
            ),
            (
                "kernel",
                |c| c.kernel,
                kernels.iter().map(|&v| with(&|c| c.kernel = v)).collect(),
            ),
            (
                "refit",
                |c| c.refit,
                refits.iter().map(|&v| with(&|c| c.refit = v)).collect(),
            ),
            (
                "policy",
                |c| c.policy,
                policies.iter().map(|&v| with(&|c| c.policy = v)).collect(),
            ),
            (
                "hyperprior",
                |c| c.hyperprior,
                priors
                    .iter()
                    .map(|&v| with(&|c| c.hyperprior = v))
                    .collect(),
            ),
            (
                "sample_precision",
                |c| c.sample_precision,
                precisions
                    .iter()
                    .map(|&v| with(&|c| c.sample_precision = v))
                    .collect(),
            ),
        ];
        for (field, word, configs) in cases {
            for (value, config) in configs.into_iter().enumerate() {
                let c = aces_config::from_config(&config).unwrap();
                assert_eq!(
                    word(&c),
                    value as u32,
                    "{field} {value}: the header's number"
                );
                assert_eq!(c.to_config(), Ok(config), "{field} {value}");
            }
        }
    }

    #[test]
    fn handle_and_storage_are_laid_out_within_the_reported_alignment() {
        assert_eq!(HANDLE_BYTES % align_of::<f64>(), 0);
        assert!(HANDLE_BYTES >= size_of::<aces_optimizer>());
        assert!(ALIGN.is_power_of_two() && ALIGN >= align_of::<aces_optimizer>());
        assert_eq!(aces_required_align(), ALIGN);
    }
}
