//! Puts the linker scripts on the linker's path, and links the `ffi` program
//! against the bare-metal build of the ffi static library (built first by
//! `make embedded`; `ACES_FFI_LIB_DIR` overrides where it is).
use std::path::PathBuf;

fn main() {
    let here = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    println!("cargo:rustc-link-search={}", here.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=link.x");
    let lib_dir = std::env::var("ACES_FFI_LIB_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| here.join("../../target/thumbv7em-none-eabihf/release"));
    println!("cargo:rerun-if-env-changed=ACES_FFI_LIB_DIR");
    println!(
        "cargo:rerun-if-changed={}",
        lib_dir.join("libaces.a").display()
    );
    println!("cargo:rustc-link-arg-bin=ffi=-L{}", lib_dir.display());
    println!("cargo:rustc-link-arg-bin=ffi=-laces");
}
