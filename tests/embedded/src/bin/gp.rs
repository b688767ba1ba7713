//! The aces core on bare metal: seeded normal draws and the inverse normal
//! CDF; the exact bits of the result go to the host, which computes the
//! same and compares.
#![no_std]
#![no_main]

use aces_core::random::Rng;
use aces_core::special::inverse_normal_cdf;
use aces_embedded::semihosting;

#[unsafe(no_mangle)]
pub extern "C" fn main() -> ! {
    let mut rng = Rng::new(1, 0);
    let mut acc = 0.0;
    for _ in 0..100 {
        acc += rng.normal() + inverse_normal_cdf(rng.uniform());
    }
    semihosting::write_bits("normal_sum", acc.to_bits());
    semihosting::exit(true)
}
