//! The digest both sides of the embedded check compute over their results.

/// FNV-1a over 64-bit words: a digest of every number of a run.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct Digest(pub u64);

impl Digest {
    pub const fn new() -> Self {
        Digest(0xCBF2_9CE4_8422_2325)
    }
    pub fn add(&mut self, v: f64) {
        for b in v.to_bits().to_le_bytes() {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3);
        }
    }
}

impl Default for Digest {
    fn default() -> Self {
        Self::new()
    }
}
