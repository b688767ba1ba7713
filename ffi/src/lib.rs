//! C ABI over the `aces` crate; the header is `include/aces.h`.

/// The library version as a NUL-terminated string.
#[unsafe(no_mangle)]
pub extern "C" fn aces_version() -> *const core::ffi::c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}
