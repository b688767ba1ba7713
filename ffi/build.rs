//! Gives the shared library a SONAME on Linux, so that a program linked
//! against libaces.so records the ABI it was built for and never loads an
//! incompatible one. `tools/install.sh` reads it back from the library and
//! installs libaces.so.MAJOR.MINOR.PATCH with the SONAME linked to it.
//!
//! The SONAME follows Cargo's semver compatibility: libaces.so.MAJOR from
//! 1.0 on, libaces.so.0.MINOR before (where every minor release may break).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let linux = std::env::var("CARGO_CFG_TARGET_OS").is_ok_and(|os| os == "linux");
    if linux {
        let major = env!("CARGO_PKG_VERSION_MAJOR");
        let soversion = if major == "0" {
            format!("0.{}", env!("CARGO_PKG_VERSION_MINOR"))
        } else {
            major.to_string()
        };
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libaces.so.{soversion}");
    }
}
