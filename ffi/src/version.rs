//! The library's version for C: macros in the header for the version a
//! program was compiled against, `aces_version()` for the one it runs with.

use core::ffi::c_char;

/// Major version (semver) of the library; the three parts are the crate's
/// version from Cargo.toml.
pub const ACES_VERSION_MAJOR: u32 = 0;
/// Minor version; below 100 (see `ACES_VERSION`).
pub const ACES_VERSION_MINOR: u32 = 1;
/// Patch version; below 100 (see `ACES_VERSION`).
pub const ACES_VERSION_PATCH: u32 = 0;
/// The version as one number, MAJOR * 10000 + MINOR * 100 + PATCH (0.1.0
/// is 100), what `aces_version()` returns; it orders versions as semver
/// does for release versions.
pub const ACES_VERSION: u32 =
    ACES_VERSION_MAJOR * 10000 + ACES_VERSION_MINOR * 100 + ACES_VERSION_PATCH;

/// The crate's version from Cargo.toml, encoded as `ACES_VERSION`.
const CRATE_VERSION: u32 = decimal(env!("CARGO_PKG_VERSION_MAJOR")) * 10000
    + decimal(env!("CARGO_PKG_VERSION_MINOR")) * 100
    + decimal(env!("CARGO_PKG_VERSION_PATCH"));

// cbindgen copies the literals above into the header, so they are literals;
// a version change in Cargo.toml stops the build here until they follow it
// (then regenerate the header).
const _: () = assert!(ACES_VERSION_MAJOR == decimal(env!("CARGO_PKG_VERSION_MAJOR")));
const _: () = assert!(ACES_VERSION_MINOR == decimal(env!("CARGO_PKG_VERSION_MINOR")));
const _: () = assert!(ACES_VERSION_PATCH == decimal(env!("CARGO_PKG_VERSION_PATCH")));
// Two decimal digits each, or the encoding would not be unique.
const _: () = assert!(ACES_VERSION_MINOR < 100 && ACES_VERSION_PATCH < 100);
const _: () = assert!(ACES_VERSION == CRATE_VERSION);

/// The number written in decimal digits in `s`. Only evaluated at compile
/// time, where a non-digit or an overflow is a build error.
const fn decimal(s: &str) -> u32 {
    let digits = s.as_bytes();
    let mut value = 0;
    let mut i = 0;
    // Bound: one step per byte of `s`.
    while i < digits.len() {
        assert!(digits[i].is_ascii_digit());
        value = value * 10 + (digits[i] - b'0') as u32;
        i += 1;
    }
    value
}

/// The version of the library the program runs with, as `ACES_VERSION`
/// encodes it: MAJOR * 10000 + MINOR * 100 + PATCH. A program compiled
/// against this header can compare it with `ACES_VERSION`.
#[unsafe(no_mangle)]
pub extern "C" fn aces_version() -> u32 {
    CRATE_VERSION
}

/// The library version as a static NUL-terminated string, e.g. "0.1.0"
/// (with any pre-release or build suffix of the crate's version).
#[unsafe(no_mangle)]
pub extern "C" fn aces_version_string() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_number_is_the_crate_version_encoded() {
        let parts: Vec<u32> = env!("CARGO_PKG_VERSION")
            .split(['.', '-', '+'])
            .take(3)
            .map(|p| p.parse().unwrap())
            .collect();
        assert_eq!(aces_version(), parts[0] * 10000 + parts[1] * 100 + parts[2]);
    }

    #[test]
    fn version_string_is_the_crate_version() {
        // SAFETY: a static NUL-terminated string.
        let s = unsafe { core::ffi::CStr::from_ptr(aces_version_string()) };
        assert_eq!(s.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
    }

    #[test]
    fn decimal_reads_digits() {
        assert_eq!(decimal("0"), 0);
        assert_eq!(decimal("17"), 17);
        assert_eq!(decimal("4294967295"), u32::MAX);
    }
}
