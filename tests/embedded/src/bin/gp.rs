//! The aces core on bare metal: a GP of 100 trials in 4-D in static
//! buffers, fitted and queried, after a check of the seeded normal draws and
//! the inverse normal CDF. The exact bits of the results go to the host,
//! which computes the same and compares.
#![no_std]
#![no_main]

use aces_core::random::Rng;
use aces_core::special::inverse_normal_cdf;
use aces_embedded::gp_run;
use aces_embedded::semihosting::{exit, write_bits, write_dec};

/// Room for the model and the fit's scratch (f64 elements); the program
/// stops if the configuration needs more.
const STORAGE_LEN: usize = 6144;
const WORK_LEN: usize = 10752;

static mut STORAGE: [f64; STORAGE_LEN] = [0.0; STORAGE_LEN];
static mut WORK: [f64; WORK_LEN] = [0.0; WORK_LEN];

#[unsafe(no_mangle)]
pub extern "C" fn main() -> ! {
    let mut rng = Rng::new(1, 0);
    let mut acc = 0.0;
    for _ in 0..100 {
        acc += rng.normal() + inverse_normal_cdf(rng.uniform());
    }
    write_bits("normal_sum", acc.to_bits());
    let Ok((storage_len, work_len)) = gp_run::required_len() else {
        exit(false)
    };
    write_dec("gp_storage_len", storage_len as u64);
    write_dec("gp_work_len", work_len as u64);
    if storage_len > STORAGE_LEN || work_len > WORK_LEN {
        exit(false)
    }
    // SAFETY: main runs once, nothing else touches the statics.
    let (storage, work) = unsafe {
        let (s, w) = (&raw mut STORAGE, &raw mut WORK);
        (&mut *s, &mut *w)
    };
    match gp_run::run(storage, work) {
        Ok(digest) => {
            write_bits("gp_digest", digest.0);
            exit(true)
        }
        Err(_) => exit(false),
    }
}
