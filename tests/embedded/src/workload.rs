//! The engine run of the embedded check, written once for both sides: the
//! bare-metal `ffi` program runs it against the static library on a
//! Cortex-M4F (under QEMU), the host check (`ffi/examples/embedded_report.rs`)
//! runs the same code against the host library, and the two must agree bit
//! for bit.
//! Only `core` and `libm`: f64 arithmetic is IEEE-exact on both (software
//! double precision on the M4F), so the runs are identical.
//!
//! The C ABI comes from `crate::abi`: on the target the declarations bindgen
//! generates from `include/aces.h`, on the host the library's own items, so
//! neither side holds a copy of the header's structs.

use crate::abi::{
    ACES_OK, ACES_SAMPLE_PRECISION_F32, aces_config as Config, aces_config_default, aces_init,
    aces_load, aces_optimizer as Optimizer, aces_policy, aces_required_bytes, aces_save,
    aces_select, aces_status as Status, aces_tell,
};
use crate::digest::Digest;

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
/// 16), N_θ = 10, 100 trial points, 256 samples in single precision (the
/// M4F's FPU; f64 is software), 50 trials; everything else the paper's.
pub fn embedded_config() -> Result<Config, Status> {
    let mut c = core::mem::MaybeUninit::<Config>::uninit();
    // SAFETY: writable memory for one config.
    let status = unsafe { aces_config_default(c.as_mut_ptr()) };
    if status != ACES_OK {
        return Err(status);
    }
    // SAFETY: initialised by the successful call.
    let mut c = unsafe { c.assume_init() };
    c.n_contexts = 16;
    c.n_representers = 10;
    c.n_trial_points = 100;
    c.n_samples = 256;
    c.n_neighbours = 16;
    c.sample_precision = ACES_SAMPLE_PRECISION_F32;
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

fn ok(status: Status) -> Result<(), Status> {
    if status == ACES_OK {
        Ok(())
    } else {
        Err(status)
    }
}

impl Session {
    /// Builds the optimiser in `mem`, which must outlive the session.
    pub fn new(mem: &mut [u8], config: &Config) -> Result<Self, Status> {
        let mut opt = core::ptr::null_mut();
        // SAFETY: `mem` is the caller's for the session's lifetime.
        ok(unsafe { aces_init(mem.as_mut_ptr().cast(), mem.len(), config, &mut opt) })?;
        Ok(Session { opt })
    }

    /// Runs trials `from..=to` of the throw, adding every selected value and
    /// reward to the digest.
    pub fn run(&mut self, from: u32, to: u32, digest: &mut Digest) -> Result<(), Status> {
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
    pub fn policy_reward(&mut self) -> Result<f64, Status> {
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
    pub fn save(&self, buf: &mut [u8]) -> Result<usize, Status> {
        let mut n = 0;
        // SAFETY: `buf` is writable for its length.
        ok(unsafe { aces_save(self.opt, buf.as_mut_ptr().cast(), buf.len(), &mut n) })?;
        Ok(n)
    }

    pub fn load(&mut self, bytes: &[u8]) -> Result<(), Status> {
        // SAFETY: `bytes` is readable for its length.
        ok(unsafe { aces_load(self.opt, bytes.as_ptr().cast(), bytes.len()) })
    }
}
