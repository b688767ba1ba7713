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
//!
//! This module is the envelope alone. The optimiser's payload, its
//! configuration, state and observations, is written and read beside the
//! engine by [`Optimizer::save`](crate::Optimizer::save) and
//! [`Optimizer::load`](crate::Optimizer::load), from the state the engine
//! gives.

use crate::Error;

/// The first four bytes of every checkpoint.
pub const MAGIC: [u8; 4] = *b"ACES";
/// The format version this crate writes and reads. Version 2 appended the
/// configuration words of the fields added since version 1 (the policy kind,
/// n_local_representers, inner_restarts, the hyperprior; strategy code 4 is
/// ACES_local) and a failure flag to every observation; a version-1
/// checkpoint is refused, not misread. Version 3 appended the sample
/// precision's word, version 4 the fit restarts' word; older versions are
/// refused likewise.
pub const FORMAT_VERSION: u32 = 4;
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
}
