//! Puts the linker scripts on the linker's path, and links the `ffi` and
//! `count` programs against the bare-metal build of the ffi static library
//! (built first by `make embedded`, which passes its directory in
//! `ACES_FFI_LIB_DIR`).
use std::path::PathBuf;

fn main() {
    let here = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    println!("cargo:rustc-link-search={}", here.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=link.x");
    // `make embedded` passes the directory cargo reports; by hand, the main
    // workspace's target directory (CARGO_TARGET_DIR if set) is assumed.
    let main_target = std::env::var("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| here.join("../../target"));
    let lib_dir = std::env::var("ACES_FFI_LIB_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| main_target.join("thumbv7em-none-eabihf/release"));
    println!("cargo:rerun-if-env-changed=ACES_FFI_LIB_DIR");
    println!("cargo:rerun-if-env-changed=CARGO_TARGET_DIR");
    println!(
        "cargo:rerun-if-changed={}",
        lib_dir.join("libaces.a").display()
    );
    for bin in ["ffi", "count"] {
        println!("cargo:rustc-link-arg-bin={bin}=-L{}", lib_dir.display());
        println!("cargo:rustc-link-arg-bin={bin}=-laces");
    }
}
