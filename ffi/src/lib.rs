//! C ABI over the `aces` crate; the header is `include/aces.h`, generated
//! from this crate by cbindgen.
//!
//! Hosted builds (feature `std`, on by default) link the standard library;
//! the bare-metal build is `no_std` with no allocator.
#![cfg_attr(not(feature = "std"), no_std)]

mod status;

use core::ffi::{c_char, c_int};

pub use status::aces_status;

/// The library version as a NUL-terminated string.
#[unsafe(no_mangle)]
pub extern "C" fn aces_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// A static NUL-terminated message for a status code; any other integer
/// gives "unknown status". Never null.
#[unsafe(no_mangle)]
pub extern "C" fn aces_status_str(status: c_int) -> *const c_char {
    status::message(status).as_ptr().cast()
}

/// Bare metal: a panic (a bug; none is reachable from checked inputs) halts.
#[cfg(all(not(feature = "std"), not(test)))]
#[panic_handler]
fn halt(_: &core::panic::PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
