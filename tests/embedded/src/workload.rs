//! The engine run of the embedded check, written once for both sides: the
//! bare-metal `ffi` program runs it against the static library on a
//! Cortex-M4F (under QEMU), the host check (`ffi/examples/embedded_report.rs`)
//! runs the same code against the host library, and the two must agree bit
//! for bit.
//! Only `core` and `libm`: f64 arithmetic is IEEE-exact on both (software
//! double precision on the M4F), so the runs are identical.
//!
//! The C ABI is declared here as a C program would see it (`include/aces.h`);
//! the host check asserts that the struct layouts match the library's.

use core::ffi::c_void;

use crate::digest::Digest;

/// `aces_gp_hyperparameters` of the header.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Hyperparameters {
    pub length_scales: [f64; 12],
    pub signal_variance: f64,
    pub noise_variance: f64,
}

/// `aces_config` of the header.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Config {
    pub context_dim: u32,
    pub param_dim: u32,
    pub context_lower: [f64; 4],
    pub context_upper: [f64; 4],
    pub param_lower: [f64; 8],
    pub param_upper: [f64; 8],
    pub strategy: u32,
    pub capacity: u32,
    pub n_contexts: u32,
    pub n_representers: u32,
    pub n_trial_points: u32,
    pub n_samples: u32,
    pub n_outcomes: u32,
    pub n_neighbours: u32,
    pub kappa: f64,
    pub inner_evaluations: u32,
    pub initial_random: u32,
    pub kernel: u32,
    pub refit: u32,
    pub refit_every: u32,
    pub has_hyperparameters: u32,
    pub hyperparameters: Hyperparameters,
    pub seed: u64,
    pub policy: u32,
    pub n_local_representers: u32,
    pub inner_restarts: u32,
    pub hyperprior: u32,
    pub threads: u32,
}

/// `aces_optimizer`, opaque.
#[repr(C)]
pub struct Optimizer {
    _opaque: [u8; 0],
}

unsafe extern "C" {
    fn aces_config_default(out: *mut Config) -> i32;
    fn aces_required_bytes(config: *const Config) -> usize;
    fn aces_init(
        mem: *mut c_void,
        len: usize,
        config: *const Config,
        out: *mut *mut Optimizer,
    ) -> i32;
    fn aces_select(opt: *mut Optimizer, s: *mut f64, ns: usize, t: *mut f64, nt: usize) -> i32;
    fn aces_tell(
        opt: *mut Optimizer,
        s: *const f64,
        ns: usize,
        t: *const f64,
        nt: usize,
        r: f64,
    ) -> i32;
    fn aces_policy(opt: *mut Optimizer, s: *const f64, ns: usize, t: *mut f64, nt: usize) -> i32;
    fn aces_save(opt: *const Optimizer, buf: *mut c_void, len: usize, written: *mut usize) -> i32;
    fn aces_load(opt: *mut Optimizer, buf: *const c_void, len: usize) -> i32;
}

/// Trial capacity of the configuration.
pub const TRIALS: u32 = 50;
/// Trials run: the 5 uniform ones and 3 chosen by ACES. Under QEMU a chosen
/// trial takes about 30 s (the M4F computes in double precision in
/// software, emulated), so all 50 would take over 20 minutes. The
/// checkpoint is taken after `CHECKPOINT_AT`, so ACES selections come both
/// before and after it.
pub const RUN: u32 = 8;
pub const CHECKPOINT_AT: u32 = 6;

/// The engine's embedded configuration: N_s = 16 contexts (ACES over all
/// 16), N_θ = 10, 100 trial points, 256 samples, 50 trials; everything else
/// the paper's.
pub fn embedded_config() -> Result<Config, i32> {
    let mut c = core::mem::MaybeUninit::<Config>::uninit();
    // SAFETY: writable memory for one config.
    let status = unsafe { aces_config_default(c.as_mut_ptr()) };
    if status != 0 {
        return Err(status);
    }
    // SAFETY: initialised by the successful call.
    let mut c = unsafe { c.assume_init() };
    c.n_contexts = 16;
    c.n_representers = 10;
    c.n_trial_points = 100;
    c.n_samples = 256;
    c.n_neighbours = 16;
    c.capacity = TRIALS;
    c.seed = 2015;
    Ok(c)
}

/// Bytes `init` needs for `config` (0 if invalid).
pub fn required_bytes(config: &Config) -> usize {
    // SAFETY: a valid pointer.
    unsafe { aces_required_bytes(config) }
}

/// The analytic throw of `examples/c/throw_env.h`, with libm.
pub fn throw_reward(s: [f64; 2], theta: [f64; 2]) -> f64 {
    let u = ((2.0 - theta[0]) / 1.6).max(0.0);
    let d = 0.8 + 3.7 * libm::pow(u, 1.5);
    let (dx, dy) = (
        s[0] - d * libm::cos(theta[1]),
        s[1] - d * libm::sin(theta[1]),
    );
    let v = 2.0 / theta[0];
    -(dx * dx + dy * dy) - 0.01 * v * v
}

/// An optimiser in a caller's block.
pub struct Session {
    opt: *mut Optimizer,
}

fn ok(status: i32) -> Result<(), i32> {
    if status == 0 { Ok(()) } else { Err(status) }
}

impl Session {
    /// Builds the optimiser in `mem`, which must outlive the session.
    pub fn new(mem: &mut [u8], config: &Config) -> Result<Self, i32> {
        let mut opt = core::ptr::null_mut();
        // SAFETY: `mem` is the caller's for the session's lifetime.
        ok(unsafe { aces_init(mem.as_mut_ptr().cast(), mem.len(), config, &mut opt) })?;
        Ok(Session { opt })
    }

    /// Runs trials `from..=to` of the throw, adding every selected value and
    /// reward to the digest.
    pub fn run(&mut self, from: u32, to: u32, digest: &mut Digest) -> Result<(), i32> {
        for _ in from..=to {
            let (mut s, mut t) = ([0.0; 2], [0.0; 2]);
            // SAFETY: arrays of the stated lengths.
            ok(unsafe { aces_select(self.opt, s.as_mut_ptr(), 2, t.as_mut_ptr(), 2) })?;
            let r = throw_reward(s, t);
            // SAFETY: as above.
            ok(unsafe { aces_tell(self.opt, s.as_ptr(), 2, t.as_ptr(), 2, r) })?;
            for v in [s[0], s[1], t[0], t[1], r] {
                digest.add(v);
            }
        }
        Ok(())
    }

    /// Mean reward of the policy over the 4 × 4 grid of test targets.
    pub fn policy_reward(&mut self) -> Result<f64, i32> {
        let mut sum = 0.0;
        for i in 0..4 {
            for j in 0..4 {
                let s = [
                    1.0 + 1.5 * (i as f64 + 0.5) / 4.0,
                    -1.0 + 2.0 * (j as f64 + 0.5) / 4.0,
                ];
                let mut t = [0.0; 2];
                // SAFETY: arrays of the stated lengths.
                ok(unsafe { aces_policy(self.opt, s.as_ptr(), 2, t.as_mut_ptr(), 2) })?;
                sum += throw_reward(s, t);
            }
        }
        Ok(sum / 16.0)
    }

    /// Writes a checkpoint into `buf`; returns its length.
    pub fn save(&self, buf: &mut [u8]) -> Result<usize, i32> {
        let mut n = 0;
        // SAFETY: `buf` is writable for its length.
        ok(unsafe { aces_save(self.opt, buf.as_mut_ptr().cast(), buf.len(), &mut n) })?;
        Ok(n)
    }

    pub fn load(&mut self, bytes: &[u8]) -> Result<(), i32> {
        // SAFETY: `bytes` is readable for its length.
        ok(unsafe { aces_load(self.opt, bytes.as_ptr().cast(), bytes.len()) })
    }
}
