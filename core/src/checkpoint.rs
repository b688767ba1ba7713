//! Checkpoints: a byte format that lets a learning run stop on one machine and
//! continue on another (a robot's microcontroller, a PC) bit-identically.
//!
//! Layout, every integer and float little-endian, independent of the
//! platform's endianness and pointer width (sizes are stored as `u64`):
//!
//! | offset | size | field                                                  |
//! |--------|------|--------------------------------------------------------|
//! | 0      | 4    | magic `b"ACES"`                                        |
//! | 4      | 4    | format version ([`FORMAT_VERSION`])                    |
//! | 8      | 8    | total length in bytes, header and checksum included    |
//! | 16     | n    | payload                                                |
//! | 16 + n | 4    | CRC-32 of bytes `0 .. 16 + n`                          |
//!
//! A reader checks, in this order: the buffer holds a header (else
//! [`Error::CheckpointTruncated`]), the magic ([`Error::CheckpointCorrupt`]),
//! the version ([`Error::CheckpointVersion`]), that the buffer holds the
//! declared length ([`Error::CheckpointTruncated`]) and the checksum
//! ([`Error::CheckpointCorrupt`]). Bytes after the declared length are
//! ignored, so a checkpoint may sit in a larger fixed region (a flash sector).

use crate::Error;

/// The first four bytes of every checkpoint.
pub const MAGIC: [u8; 4] = *b"ACES";
/// The format version this crate writes and reads. Version 2 appended the
/// configuration words of the fields added since version 1 (the policy kind,
/// n_local_representers, inner_restarts, the hyperprior; strategy code 4 is
/// ACES_local) and a failure flag to every observation; a version-1
/// checkpoint is refused, not misread.
pub const FORMAT_VERSION: u32 = 2;
/// Bytes before the payload: magic, version, total length.
pub const HEADER_LEN: usize = 16;
/// Bytes after the payload: the CRC-32.
pub const TRAILER_LEN: usize = 4;

/// Total checkpoint length for a payload of `payload_len` bytes.
pub const fn envelope_len(payload_len: usize) -> usize {
    HEADER_LEN + payload_len + TRAILER_LEN
}

/// CRC-32 as in IEEE 802.3, zlib and PNG: reflected polynomial 0xEDB88320,
/// initial value and final XOR 0xFFFFFFFF (check value of `b"123456789"`:
/// 0xCBF43926). Table-driven, one byte per step; the table is built at
/// compile time (1 KiB of read-only data).
pub fn crc32(bytes: &[u8]) -> u32 {
    !bytes.iter().fold(!0u32, |crc, &b| {
        CRC_TABLE[((crc ^ u32::from(b)) & 0xFF) as usize] ^ (crc >> 8)
    })
}

const CRC_TABLE: [u32; 256] = crc_table();

const fn crc_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    // Bound: 256 × 8 steps (a `while`: `for` is not allowed in a const fn).
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

/// Writes one checkpoint into a caller's buffer: header first, then the
/// payload field by field, then [`Writer::finish`] appends the checksum.
#[derive(Debug)]
pub struct Writer<'b> {
    buf: &'b mut [u8],
    pos: usize,
    end: usize,
}

impl<'b> Writer<'b> {
    /// Starts a checkpoint whose payload will be exactly `payload_len` bytes.
    ///
    /// Errors: `buf` shorter than [`envelope_len`]`(payload_len)`
    /// (`BufferTooSmall`); nothing is written then.
    pub fn begin(buf: &'b mut [u8], payload_len: usize) -> Result<Self, Error> {
        let total = envelope_len(payload_len);
        if buf.len() < total {
            return Err(Error::BufferTooSmall {
                required: total,
                provided: buf.len(),
            });
        }
        let mut w = Writer {
            buf,
            pos: 0,
            end: HEADER_LEN + payload_len,
        };
        w.raw(&MAGIC)?;
        w.u32(FORMAT_VERSION)?;
        w.u64(total as u64)?;
        Ok(w)
    }

    fn raw(&mut self, bytes: &[u8]) -> Result<(), Error> {
        let stop = self.pos + bytes.len();
        let dst = self
            .buf
            .get_mut(self.pos..stop)
            .filter(|_| stop <= self.end)
            .ok_or(Error::DimensionMismatch {
                expected: self.end,
                found: stop,
            })?;
        for (d, b) in dst.iter_mut().zip(bytes) {
            *d = *b;
        }
        self.pos = stop;
        Ok(())
    }

    /// Appends one byte.
    pub fn u8(&mut self, v: u8) -> Result<(), Error> {
        self.raw(&[v])
    }

    /// Appends a `u32`, little-endian.
    pub fn u32(&mut self, v: u32) -> Result<(), Error> {
        self.raw(&v.to_le_bytes())
    }

    /// Appends a `u64`, little-endian.
    pub fn u64(&mut self, v: u64) -> Result<(), Error> {
        self.raw(&v.to_le_bytes())
    }

    /// Appends a size as a `u64`, so the format does not depend on the
    /// pointer width.
    pub fn usize(&mut self, v: usize) -> Result<(), Error> {
        self.u64(v as u64)
    }

    /// Appends an `f64` by its bits, so NaN payloads and signed zeros survive.
    pub fn f64(&mut self, v: f64) -> Result<(), Error> {
        self.u64(v.to_bits())
    }

    /// Appends every value of `vs`.
    pub fn f64s(&mut self, vs: &[f64]) -> Result<(), Error> {
        vs.iter().try_for_each(|&v| self.f64(v))
    }

    /// Appends the checksum and returns the checkpoint's total length.
    ///
    /// Errors: fewer payload bytes written than announced to
    /// [`Writer::begin`] (`DimensionMismatch`), a bug of the caller.
    pub fn finish(self) -> Result<usize, Error> {
        if self.pos != self.end {
            return Err(Error::DimensionMismatch {
                expected: self.end,
                found: self.pos,
            });
        }
        let crc = crc32(self.buf.get(..self.end).unwrap_or(&[]));
        let total = self.end + TRAILER_LEN;
        if let Some(dst) = self.buf.get_mut(self.end..total) {
            for (d, b) in dst.iter_mut().zip(crc.to_le_bytes()) {
                *d = b;
            }
        }
        Ok(total)
    }
}

/// Reads the payload of a checkpoint whose envelope has been verified.
#[derive(Debug, Clone)]
pub struct Reader<'b> {
    payload: &'b [u8],
    pos: usize,
}

impl<'b> Reader<'b> {
    /// Verifies the envelope of `bytes` (see the module documentation for
    /// the order of the checks) and returns a reader over its payload.
    pub fn open(bytes: &'b [u8]) -> Result<Self, Error> {
        let header = bytes.get(..HEADER_LEN).ok_or(Error::CheckpointTruncated)?;
        let mut head = Reader {
            payload: header,
            pos: 0,
        };
        if head.raw(4)? != MAGIC {
            return Err(Error::CheckpointCorrupt);
        }
        if head.u32()? != FORMAT_VERSION {
            return Err(Error::CheckpointVersion);
        }
        let total = head.u64()?;
        if total < envelope_len(0) as u64 {
            return Err(Error::CheckpointCorrupt);
        }
        if total > bytes.len() as u64 {
            return Err(Error::CheckpointTruncated);
        }
        // total ≤ bytes.len(), so it fits in usize.
        let body_end = total as usize - TRAILER_LEN;
        let body = bytes.get(..body_end).ok_or(Error::CheckpointTruncated)?;
        let stored = bytes
            .get(body_end..body_end + TRAILER_LEN)
            .and_then(|s| s.try_into().ok())
            .map(u32::from_le_bytes)
            .ok_or(Error::CheckpointTruncated)?;
        if crc32(body) != stored {
            return Err(Error::CheckpointCorrupt);
        }
        Ok(Reader {
            payload: body.get(HEADER_LEN..).unwrap_or(&[]),
            pos: 0,
        })
    }

    // Reading past the payload of a checkpoint whose checksum is right means
    // the payload does not have the shape its writer promised: corrupt.
    fn raw(&mut self, n: usize) -> Result<&'b [u8], Error> {
        let s = self
            .payload
            .get(self.pos..self.pos + n)
            .ok_or(Error::CheckpointCorrupt)?;
        self.pos += n;
        Ok(s)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], Error> {
        self.raw(N)?
            .try_into()
            .map_err(|_| Error::CheckpointCorrupt)
    }

    /// Reads one byte.
    pub fn u8(&mut self) -> Result<u8, Error> {
        Ok(self.array::<1>()?[0])
    }

    /// Reads a little-endian `u32`.
    pub fn u32(&mut self) -> Result<u32, Error> {
        self.array().map(u32::from_le_bytes)
    }

    /// Reads a little-endian `u64`.
    pub fn u64(&mut self) -> Result<u64, Error> {
        self.array().map(u64::from_le_bytes)
    }

    /// Reads a size written by [`Writer::usize`]; one that does not fit this
    /// platform's `usize` is corrupt (no valid configuration has one).
    pub fn usize(&mut self) -> Result<usize, Error> {
        usize::try_from(self.u64()?).map_err(|_| Error::CheckpointCorrupt)
    }

    /// Reads an `f64` by its bits.
    pub fn f64(&mut self) -> Result<f64, Error> {
        self.u64().map(f64::from_bits)
    }

    /// Fills `out` with consecutive `f64`s.
    pub fn f64s(&mut self, out: &mut [f64]) -> Result<(), Error> {
        out.iter_mut().try_for_each(|v| {
            *v = self.f64()?;
            Ok(())
        })
    }

    /// Payload bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.payload.len().saturating_sub(self.pos)
    }

    /// Succeeds when the whole payload has been read; trailing payload bytes
    /// mean the checkpoint has another shape than expected (`CheckpointCorrupt`).
    pub fn finish(self) -> Result<(), Error> {
        if self.remaining() == 0 {
            Ok(())
        } else {
            Err(Error::CheckpointCorrupt)
        }
    }
}

// ---------------------------------------------------------------------------
// The optimiser's checkpoint (format version 2). Payload, every word a
// little-endian u64 (f64 by its bits):
//
// 1. the configuration, field by field in declaration order, only the used
//    entries of the bound arrays: dims, bounds, strategy code, sizes, κ,
//    kernel code, refit code and period, hyperparameters flag and values,
//    seed, policy code, n_local_representers, inner restarts, hyperprior
//    code ([`config_words`]);
// 2. the state: trial count n, the engine's counters, the GP's
//    hyperparameters (user units) and jitter;
// 3. the n observations, each context, parameters, reward and failure flag
//    (0: told by `tell`; 1: by `tell_failure`, and then the reward word is
//    +0.0: the imputed reward follows from the other trials on load).
//
// No generator state is stored: every random stream is derived from the
// seed and the counters (`crate::random`).

use crate::engine::{Config, Counters, Hyperprior, Optimizer, Refit, Strategy};
use crate::gp::{Hyperparameters, KernelKind, MAX_DIM};
use crate::policy::PolicyKind;

/// Engine counters stored: selections so far, trial count at the last fit.
const COUNTERS: usize = Counters::WORDS;

/// Calls `each` with every word of the configuration, in format order. The
/// writer and the comparison on load share this one definition.
fn config_words(c: &Config, mut each: impl FnMut(u64) -> Result<(), Error>) -> Result<(), Error> {
    let dims = (c.context_dim, c.param_dim);
    each(dims.0 as u64)?;
    each(dims.1 as u64)?;
    let bounds = [
        c.context_lower.get(..dims.0),
        c.context_upper.get(..dims.0),
        c.param_lower.get(..dims.1),
        c.param_upper.get(..dims.1),
    ];
    for b in bounds {
        for v in b.ok_or(Error::InvalidConfig("context_dim"))? {
            each(v.to_bits())?;
        }
    }
    each(match c.strategy {
        Strategy::Random => 0,
        Strategy::Ucb => 1,
        Strategy::EntropySearch => 2,
        Strategy::Aces => 3,
        Strategy::AcesLocal => 4,
    })?;
    for n in [
        c.capacity,
        c.n_contexts,
        c.n_representers,
        c.n_trial_points,
        c.n_samples,
        c.n_outcomes,
        c.n_neighbours,
    ] {
        each(n as u64)?;
    }
    each(c.kappa.to_bits())?;
    each(c.inner_evaluations as u64)?;
    each(c.initial_random as u64)?;
    each(match c.kernel {
        KernelKind::Matern52 => 0,
        KernelKind::Matern32 => 1,
        KernelKind::SquaredExponential => 2,
    })?;
    let (refit, every) = match c.refit {
        Refit::EveryTrial => (0, 0),
        Refit::Every(k) => (1, u64::from(k)),
        Refit::Fixed => (2, 0),
    };
    each(refit)?;
    each(every)?;
    match &c.hyperparameters {
        None => each(0)?,
        Some(h) => {
            each(1)?;
            hyperparameter_words(h, dims.0 + dims.1, &mut each)?;
        }
    }
    each(c.seed)?;
    // Since format version 2.
    each(match c.policy {
        PolicyKind::Creps => 0,
        PolicyKind::Model => 1,
        PolicyKind::CrepsModel => 2,
    })?;
    each(c.n_local_representers as u64)?;
    each(c.inner_restarts as u64)?;
    each(match c.hyperprior {
        Hyperprior::Flat => 0,
        Hyperprior::LogNormal => 1,
    })
}

fn hyperparameter_words(
    h: &Hyperparameters,
    dim: usize,
    each: &mut impl FnMut(u64) -> Result<(), Error>,
) -> Result<(), Error> {
    for l in h
        .length_scales
        .get(..dim)
        .ok_or(Error::InvalidConfig("param_dim"))?
    {
        each(l.to_bits())?;
    }
    each(h.signal_variance.to_bits())?;
    each(h.noise_variance.to_bits())
}

fn count_words(c: &Config) -> Result<usize, Error> {
    let mut n = 0;
    config_words(c, |_| {
        n += 1;
        Ok(())
    })?;
    Ok(n)
}

/// Words of the state before the observations: n, the counters, the
/// hyperparameters (length scales, σ², σ_n²), the jitter.
fn state_words(dim: usize) -> usize {
    1 + COUNTERS + dim + 2 + 1
}

/// The failure flag of an observation's last word; None if neither 0 nor 1.
fn failure_flag(word: u64) -> Option<bool> {
    match word {
        0 => Some(false),
        1 => Some(true),
        _ => None,
    }
}

fn corrupt_unless(ok: bool) -> Result<(), Error> {
    if ok {
        Ok(())
    } else {
        Err(Error::CheckpointCorrupt)
    }
}

/// A checkpoint's state, checked against a configuration; the
/// observations are still to be read.
struct State<'b> {
    trials: usize,
    counters: Counters,
    hyperparameters: Hyperparameters,
    jitter: f64,
    observations: Reader<'b>,
}

/// Checks everything of a checkpoint that can be checked without building
/// an optimiser (see [`Optimizer::load`]).
fn parse<'b>(c: &Config, bytes: &'b [u8]) -> Result<State<'b>, Error> {
    let (dc, dp) = (c.context_dim, c.param_dim);
    let mut r = Reader::open(bytes)?;
    config_words(c, |x| {
        if r.u64()? == x {
            Ok(())
        } else {
            Err(Error::CheckpointMismatch)
        }
    })?;
    let trials = r.usize()?;
    corrupt_unless(trials <= c.capacity)?;
    let mut words = [0u64; COUNTERS];
    for w in &mut words {
        *w = r.u64()?;
    }
    let counters = Counters::from_words(words).ok_or(Error::CheckpointCorrupt)?;
    corrupt_unless(counters.fitted_trials <= trials)?;
    let mut h = Hyperparameters {
        length_scales: [0.0; MAX_DIM],
        signal_variance: 0.0,
        noise_variance: 0.0,
    };
    r.f64s(
        h.length_scales
            .get_mut(..dc + dp)
            .ok_or(Error::CheckpointCorrupt)?,
    )?;
    h.signal_variance = r.f64()?;
    h.noise_variance = r.f64()?;
    // The GP's one hyperparameter rule, in its stored units.
    corrupt_unless(crate::gp::validate_hyperparameters(&h, dc + dp).is_ok())?;
    let jitter = r.f64()?;
    corrupt_unless(jitter.is_finite() && jitter >= 0.0)?;
    let observations = r.clone();
    let in_box = |v: f64, lo: f64, hi: f64| v.is_finite() && lo <= v && v <= hi;
    for _ in 0..trials {
        for (lo, hi) in c.context_lower.iter().zip(&c.context_upper).take(dc) {
            corrupt_unless(in_box(r.f64()?, *lo, *hi))?;
        }
        for (lo, hi) in c.param_lower.iter().zip(&c.param_upper).take(dp) {
            corrupt_unless(in_box(r.f64()?, *lo, *hi))?;
        }
        let reward = r.f64()?;
        let failed = failure_flag(r.u64()?).ok_or(Error::CheckpointCorrupt)?;
        corrupt_unless(if failed {
            reward.to_bits() == 0
        } else {
            reward.is_finite()
        })?;
    }
    r.finish()?;
    Ok(State {
        trials,
        counters,
        hyperparameters: h,
        jitter,
        observations,
    })
}

impl<'a> Optimizer<'a> {
    /// Bytes [`Optimizer::save`] writes now; it grows by
    /// 8 (context_dim + param_dim + 2) bytes per trial.
    pub fn checkpoint_len(&self) -> usize {
        let c = self.config();
        let row = c.context_dim + c.param_dim + 2;
        let words = count_words(c).unwrap_or(0)
            + state_words(c.context_dim + c.param_dim)
            + self.trial_count() * row;
        envelope_len(8 * words)
    }

    /// Writes a checkpoint of the whole state into `out` and returns its
    /// length ([`Optimizer::checkpoint_len`]): the configuration, the
    /// observations with their failure flags, the GP's hyperparameters (in its internal standardised
    /// units, so that nothing is rounded) and jitter, and the counters that
    /// derive every random stream. A run saved on one platform continues on
    /// any other.
    ///
    /// Errors: `out` shorter than `checkpoint_len()` (`BufferTooSmall`);
    /// nothing is written then.
    pub fn save(&self, out: &mut [u8]) -> Result<usize, Error> {
        let c = *self.config();
        let dim = c.context_dim + c.param_dim;
        let total = self.checkpoint_len();
        let mut w = Writer::begin(out, total - envelope_len(0))?;
        config_words(&c, |x| w.u64(x))?;
        w.usize(self.trial_count())?;
        for k in self.counters.to_words() {
            w.u64(k)?;
        }
        let h = self.gp.standardised_hyperparameters();
        hyperparameter_words(&h, dim, &mut |x| w.u64(x))?;
        w.f64(self.gp.jitter())?;
        for i in 0..self.trial_count() {
            let x = self.gp.input(i).and_then(|x| x.get(..dim));
            let y = self.gp.output(i);
            let (x, y) = x.zip(y).ok_or(Error::NumericalFailure)?;
            let failed = self.is_failure(i);
            w.f64s(x)?;
            w.f64(if failed { 0.0 } else { y })?;
            w.u64(u64::from(failed))?;
        }
        w.finish()
    }

    /// Checks a checkpoint against `config` without building anything:
    /// `Ok` means [`Optimizer::load`] gets past every check but the
    /// rebuild itself.
    pub fn check_checkpoint(config: &Config, bytes: &[u8]) -> Result<(), Error> {
        parse(config.check()?.config(), bytes).map(|_| ())
    }

    /// An optimiser over `buffer` (as for [`Optimizer::new`]) restored from
    /// a checkpoint that [`Optimizer::save`] wrote for the same `config`;
    /// it continues bit-identically to the one that was saved. The GP is
    /// rebuilt from the observations row by row and refactorised once under
    /// the saved hyperparameters, without refitting.
    ///
    /// Checked before `buffer` is touched: the envelope
    /// (`CheckpointTruncated`, `CheckpointCorrupt`, `CheckpointVersion`),
    /// the configuration, every field bit for bit (`CheckpointMismatch`),
    /// then the shape and values of the state (`CheckpointCorrupt`: a count
    /// beyond the capacity, impossible counters, non-finite or non-positive
    /// hyperparameters, observations outside the boxes, a failure flag
    /// other than 0 or 1, a failed trial's reward word other than +0.0, a
    /// word too many or too few). Last, a rebuild that does not reproduce the saved jitter is
    /// `CheckpointCorrupt` too: only a checkpoint altered with its checksum
    /// recomputed gets there.
    pub fn load(config: &Config, buffer: &'a mut [f64], bytes: &[u8]) -> Result<Self, Error> {
        let valid = config.check()?;
        let state = parse(valid.config(), bytes)?;
        let mut obs = state.observations;
        Optimizer::restore(
            &valid,
            buffer,
            state.trials,
            |x| {
                obs.f64s(x)?;
                let reward = obs.f64()?;
                let failed = failure_flag(obs.u64()?).ok_or(Error::CheckpointCorrupt)?;
                Ok((!failed).then_some(reward))
            },
            &state.hyperparameters,
            state.jitter,
            state.counters,
        )
        .map_err(|e| match e {
            e @ (Error::BufferTooSmall { .. } | Error::InvalidConfig(_)) => e,
            // The configuration matched and every value passed its check:
            // a state that still does not rebuild was altered.
            _ => Error::CheckpointCorrupt,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec;
    use std::vec::Vec;

    /// The CRC as its definition reads: polynomial division bit by bit.
    fn crc32_bitwise(bytes: &[u8]) -> u32 {
        let mut crc = 0xFFFF_FFFFu32;
        for &b in bytes {
            crc ^= u32::from(b);
            for _ in 0..8 {
                let lsb = crc & 1;
                crc >>= 1;
                if lsb == 1 {
                    crc ^= 0xEDB8_8320;
                }
            }
        }
        !crc
    }

    fn sample() -> Vec<u8> {
        let payload = 1 + 4 + 8 + 8 + 3 * 8;
        let mut buf = vec![0u8; envelope_len(payload)];
        let mut w = Writer::begin(&mut buf, payload).unwrap();
        w.u8(7).unwrap();
        w.u32(0xDEAD_BEEF).unwrap();
        w.usize(123_456_789).unwrap();
        w.f64(-0.0).unwrap();
        w.f64s(&[1.5, f64::MIN_POSITIVE, -3.25e300]).unwrap();
        assert_eq!(w.finish().unwrap(), buf.len());
        buf
    }

    #[test]
    fn crc32_matches_the_standard_check_value_and_the_bitwise_definition() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        let data: Vec<u8> = (0..1000u32).map(|i| (i * 131 + 7) as u8).collect();
        for len in [0, 1, 2, 3, 17, 255, 256, 1000] {
            assert_eq!(crc32(&data[..len]), crc32_bitwise(&data[..len]));
        }
    }

    #[test]
    fn written_values_read_back_bit_for_bit() {
        let buf = sample();
        let mut r = Reader::open(&buf).unwrap();
        assert_eq!(r.u8().unwrap(), 7);
        assert_eq!(r.u32().unwrap(), 0xDEAD_BEEF);
        assert_eq!(r.usize().unwrap(), 123_456_789);
        assert_eq!(r.f64().unwrap().to_bits(), (-0.0f64).to_bits());
        let mut vs = [0.0; 3];
        r.f64s(&mut vs).unwrap();
        assert_eq!(vs, [1.5, f64::MIN_POSITIVE, -3.25e300]);
        r.finish().unwrap();
    }

    #[test]
    fn layout_is_little_endian_with_magic_version_length_and_trailing_crc() {
        let buf = sample();
        assert_eq!(&buf[..4], b"ACES");
        assert_eq!(buf[4..8], FORMAT_VERSION.to_le_bytes());
        assert_eq!(buf[8..16], (buf.len() as u64).to_le_bytes());
        assert_eq!(buf[16], 7);
        assert_eq!(buf[17..21], [0xEF, 0xBE, 0xAD, 0xDE]);
        let n = buf.len();
        assert_eq!(buf[n - 4..], crc32(&buf[..n - 4]).to_le_bytes());
    }

    #[test]
    fn every_truncation_is_rejected_as_truncated() {
        let buf = sample();
        for len in 0..buf.len() {
            assert_eq!(
                Reader::open(&buf[..len]).err(),
                Some(Error::CheckpointTruncated),
                "length {len}"
            );
        }
    }

    #[test]
    fn every_single_bit_flip_is_rejected() {
        let buf = sample();
        for i in 0..buf.len() {
            for bit in 0..8 {
                let mut bad = buf.clone();
                bad[i] ^= 1 << bit;
                let err = Reader::open(&bad).err();
                let expected = match i {
                    4..=7 => Error::CheckpointVersion,
                    // A larger declared length runs past the buffer.
                    8..=15
                        if u64::from_le_bytes(bad[8..16].try_into().unwrap())
                            > buf.len() as u64 =>
                    {
                        Error::CheckpointTruncated
                    }
                    _ => Error::CheckpointCorrupt,
                };
                assert_eq!(err, Some(expected), "byte {i} bit {bit}");
            }
        }
    }

    #[test]
    fn another_version_is_rejected_even_with_a_valid_checksum() {
        let mut buf = sample();
        buf[4..8].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
        let n = buf.len();
        let crc = crc32(&buf[..n - 4]);
        buf[n - 4..].copy_from_slice(&crc.to_le_bytes());
        assert_eq!(Reader::open(&buf).err(), Some(Error::CheckpointVersion));
    }

    #[test]
    fn trailing_bytes_after_the_declared_length_are_ignored() {
        let mut buf = sample();
        buf.extend_from_slice(&[0xAB; 9]);
        let r = Reader::open(&buf).unwrap();
        assert_eq!(r.remaining(), buf.len() - 9 - HEADER_LEN - TRAILER_LEN);
    }

    #[test]
    fn reading_past_the_payload_or_leaving_bytes_is_corrupt() {
        let buf = sample();
        let mut r = Reader::open(&buf).unwrap();
        let mut all = [0.0; 6];
        assert_eq!(r.f64s(&mut all), Err(Error::CheckpointCorrupt));
        let r = Reader::open(&buf).unwrap();
        assert_eq!(r.finish(), Err(Error::CheckpointCorrupt));
    }

    #[test]
    fn a_short_buffer_is_refused_before_anything_is_written() {
        let mut buf = vec![0x55u8; envelope_len(8) - 1];
        assert_eq!(
            Writer::begin(&mut buf, 8).err(),
            Some(Error::BufferTooSmall {
                required: envelope_len(8),
                provided: envelope_len(8) - 1
            })
        );
        assert!(buf.iter().all(|&b| b == 0x55));
    }

    #[test]
    fn writing_more_or_less_than_announced_is_an_error() {
        let mut buf = vec![0u8; 64];
        let mut w = Writer::begin(&mut buf, 4).unwrap();
        assert!(w.u64(1).is_err());
        w.u32(1).unwrap();
        assert!(w.u8(1).is_err());
        assert_eq!(w.finish(), Ok(envelope_len(4)));
        let mut w = Writer::begin(&mut buf, 4).unwrap();
        w.u8(1).unwrap();
        assert!(w.finish().is_err());
    }

    // ---- the optimiser's checkpoint ----

    use crate::engine::tests::STRATEGIES;
    use crate::engine::{Config, Optimizer, Strategy};

    /// A small ACES configuration: every part of the state is exercised,
    /// fast enough for a debug build.
    fn small_config(seed: u64) -> Config {
        let mut c =
            Config::paper(&[0.0, -1.0], &[1.0, 1.0], &[0.0], &[2.0], Strategy::Aces).unwrap();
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

    /// Where a checkpoint of `c` has its state words and its first
    /// observation.
    fn state_and_observations(c: &Config) -> (usize, usize) {
        let state = HEADER_LEN + 8 * count_words(c).unwrap();
        (state, state + 8 * state_words(c.context_dim + c.param_dim))
    }

    /// A saved optimiser of `small_config(seed)` after `trials` trials.
    fn saved(seed: u64, trials: usize) -> (Config, Vec<u8>) {
        let c = small_config(seed);
        let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
        let mut a = Optimizer::new(&c, &mut m).unwrap();
        run(&mut a, trials);
        (c, save(&a))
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
            assert_eq!(
                a.predict(&[0.5, 0.0], &[1.2]).unwrap(),
                b.predict(&[0.5, 0.0], &[1.2]).unwrap()
            );
            let (mut pa, mut pb) = ([0.0], [0.0]);
            a.policy(&[0.5, 0.0], &mut pa).unwrap();
            b.policy(&[0.5, 0.0], &mut pb).unwrap();
            assert_eq!(pa[0].to_bits(), pb[0].to_bits(), "{strategy:?}");
            assert_eq!(save(&a), save(&b), "{strategy:?}");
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
        assert_eq!(
            load_fresh(&other, &checkpoint),
            Err(Error::CheckpointMismatch)
        );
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
            assert_eq!(save(&a), save(&b), "{strategy:?}");
            assert_eq!(
                a.predict(&[0.5, 0.0], &[1.2]).unwrap(),
                b.predict(&[0.5, 0.0], &[1.2]).unwrap()
            );
            let (mut pa, mut pb) = ([0.0], [0.0]);
            a.policy(&[0.5, 0.0], &mut pa).unwrap();
            b.policy(&[0.5, 0.0], &mut pb).unwrap();
            assert_eq!(pa[0].to_bits(), pb[0].to_bits(), "{strategy:?}");
        }
    }

    #[test]
    fn a_failure_flag_other_than_0_or_1_or_a_failed_trials_reward_is_corrupt() {
        let (c, good, _) = saved_with_failures(Strategy::Ucb, 0);
        let dim = c.context_dim + c.param_dim;
        let (_, obs) = state_and_observations(&c);
        // Trial 1 failed: its reward word (0) and flag (1).
        let row1 = obs + 8 * (dim + 2);
        let (reward1, flag1) = (row1 + 8 * dim, row1 + 8 * (dim + 1));
        let word = |at: usize| u64::from_le_bytes(good[at..at + 8].try_into().unwrap());
        assert_eq!((word(reward1), word(flag1)), (0, 1));
        for (name, at, v) in [
            ("flag 2", flag1, 2),
            ("flag u64::MAX", flag1, u64::MAX),
            ("flag 2 of a success", obs + 8 * (dim + 1), 2),
            ("reward 1.0 of a failure", reward1, 1.0f64.to_bits()),
            ("reward −0.0 of a failure", reward1, (-0.0f64).to_bits()),
        ] {
            let bad = resealed(&good, &[(at, v)]);
            assert_eq!(
                load_fresh(&c, &bad),
                Err(Error::CheckpointCorrupt),
                "{name}"
            );
            assert_eq!(
                Optimizer::check_checkpoint(&c, &bad),
                Err(Error::CheckpointCorrupt),
                "{name}"
            );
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
        ] {
            assert_eq!(load_fresh(&config, bytes), Err(err));
            assert_eq!(Optimizer::check_checkpoint(&config, bytes), Err(err));
        }
        assert_eq!(load_fresh(&c, &good), Ok(()));
    }

    /// Configuration words format version 2 appended to version 1's.
    const WORDS_SINCE_VERSION_1: usize = 4;

    /// The checkpoint format version 1 wrote for the state of `v2`: the
    /// same words without those appended since (the configuration's last
    /// [`WORDS_SINCE_VERSION_1`] and every observation's failure flag).
    fn version_1_of(c: &Config, v2: &[u8]) -> Vec<u8> {
        let first_new = HEADER_LEN + 8 * (count_words(c).unwrap() - WORDS_SINCE_VERSION_1);
        let end_new = first_new + 8 * WORDS_SINCE_VERSION_1;
        let dim = c.context_dim + c.param_dim;
        let rows = HEADER_LEN + 8 * (count_words(c).unwrap() + state_words(dim));
        let mut v1 = v2[..first_new].to_vec();
        v1.extend_from_slice(&v2[end_new..rows]);
        for row in v2[rows..v2.len() - TRAILER_LEN].chunks_exact(8 * (dim + 2)) {
            v1.extend_from_slice(&row[..8 * (dim + 1)]);
        }
        v1.extend_from_slice(&[0; TRAILER_LEN]);
        v1[4..8].copy_from_slice(&1u32.to_le_bytes());
        let total = v1.len() as u64;
        v1[8..16].copy_from_slice(&total.to_le_bytes());
        reseal(&mut v1);
        v1
    }

    #[test]
    fn a_version_1_checkpoint_is_refused_as_another_version() {
        let (c, good) = saved(5, 4);
        let v1 = version_1_of(&c, &good);
        assert_eq!(v1.len(), good.len() - 8 * (WORDS_SINCE_VERSION_1 + 4));
        assert_eq!(Reader::open(&v1).err(), Some(Error::CheckpointVersion));
        assert_eq!(load_fresh(&c, &v1), Err(Error::CheckpointVersion));
        assert_eq!(
            Optimizer::check_checkpoint(&c, &v1),
            Err(Error::CheckpointVersion)
        );
        // Read as version 2 it would be misread: the trial count would
        // stand where the new configuration words are.
        let mut relabelled = v1.clone();
        relabelled[4..8].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
        reseal(&mut relabelled);
        assert_eq!(load_fresh(&c, &relabelled), Err(Error::CheckpointMismatch));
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
            assert_eq!(
                load_fresh(&other, &bytes),
                Err(Error::CheckpointMismatch),
                "{policy:?}"
            );
        }
    }

    #[test]
    fn a_resealed_checkpoint_with_impossible_contents_is_corrupt() {
        let (c, good) = saved(5, 3);
        let (state, obs) = state_and_observations(&c);
        let n = good.len();
        let mut cases: Vec<(&str, Vec<u8>)> = Vec::new();
        let mut set = |name, at: usize, v: u64| cases.push((name, resealed(&good, &[(at, v)])));
        set("count beyond capacity", state, c.capacity as u64 + 1);
        set("count beyond the data", state, 3 + 1);
        set("fitted beyond the count", state + 16, 4);
        set(
            "NaN length scale",
            state + 8 * (1 + COUNTERS),
            f64::NAN.to_bits(),
        );
        set(
            "negative noise",
            state + 8 * (1 + COUNTERS + 4),
            (-1.0f64).to_bits(),
        );
        set(
            "another jitter",
            state + 8 * (1 + COUNTERS + 5),
            0.5f64.to_bits(),
        );
        set("context outside its box", obs, 2.0f64.to_bits());
        set("infinite reward", obs + 8 * 3, f64::INFINITY.to_bits());
        set("failure flag 2", obs + 8 * 4, 2);
        set("failure flag of a trial with a reward", obs + 8 * 4, 1);
        let mut longer = good[..n - TRAILER_LEN].to_vec();
        longer.extend_from_slice(&[0u8; 8 + TRAILER_LEN]);
        let total = longer.len() as u64;
        longer[8..16].copy_from_slice(&total.to_le_bytes());
        reseal(&mut longer);
        cases.push(("a word too many", longer));
        for (name, bytes) in &cases {
            let len = Optimizer::required_len(&c).unwrap();
            let mut m = vec![0.0; len];
            assert_eq!(
                Optimizer::load(&c, &mut m, bytes).err(),
                Some(Error::CheckpointCorrupt),
                "{name}"
            );
        }
    }

    #[test]
    fn a_resealed_subnormal_signal_variance_loads_and_selects_in_bounded_time() {
        // σ² = 4.9e-324 with the fit not due: the next ACES selection reached
        // the jitter loop that never ended.
        let (c, good) = saved(5, 6);
        let (state, _) = state_and_observations(&c);
        let s2 = state + 8 * (1 + COUNTERS + 3);
        let bad = resealed(&good, &[(state + 16, 6), (s2, 4.9e-324f64.to_bits())]);
        let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
        let mut o = Optimizer::load(&c, &mut m, &bad).unwrap();
        assert_eq!(
            o.gp.standardised_hyperparameters().signal_variance,
            4.9e-324
        );
        let (mut s, mut t) = ([0.0; 2], [0.0; 1]);
        o.select(&mut s, &mut t).unwrap();
        assert!(t[0].is_finite() && (0.0..=2.0).contains(&t[0]));
    }

    #[test]
    fn a_resealed_checkpoint_whose_variance_overflows_predicts_an_error_not_infinity() {
        // σ² = 1e300 in standardised units and rewards a million times
        // larger: the variance in reward units is beyond f64::MAX, and
        // `predict` returned it as inf.
        let (c, good) = saved(5, 6);
        let (state, obs) = state_and_observations(&c);
        let mut words = vec![(state + 8 * (1 + COUNTERS + 3), 1e300f64.to_bits())];
        for i in 0..6 {
            let at = obs + 8 * (5 * i + 3);
            let r = f64::from_le_bytes(good[at..at + 8].try_into().unwrap());
            words.push((at, (r * 1e6).to_bits()));
        }
        let bad = resealed(&good, &words);
        let mut m = vec![0.0; Optimizer::required_len(&c).unwrap()];
        let mut o = Optimizer::load(&c, &mut m, &bad).unwrap();
        let (_, scale) = o.gp.output_standardisation();
        assert!(
            scale * scale * 1e300 > f64::MAX,
            "the test needs an overflow"
        );
        assert_eq!(
            o.predict(&[1.0, 1.0], &[2.0]).err(),
            Some(Error::NumericalFailure)
        );
        assert_eq!(o.hyperparameters().err(), Some(Error::NumericalFailure));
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
}
