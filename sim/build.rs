//! Generates Rust bindings to the system's MuJoCo 2.2.2 (Debian's
//! `libmujoco-dev`: headers under `<include>/mujoco`, `libmujoco.so`, no
//! pkg-config file) and links it.
//!
//! `MUJOCO_INCLUDE_DIR` (the directory holding `mujoco/mujoco.h`) and
//! `MUJOCO_LIB_DIR` point at another installation; both default to the
//! system paths.

use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=MUJOCO_LIB_DIR");

    let include = env::var("MUJOCO_INCLUDE_DIR").unwrap_or_else(|_| "/usr/include".into());
    let header = PathBuf::from(&include).join("mujoco").join("mujoco.h");
    println!("cargo:rerun-if-changed={}", header.display());

    if !header.is_file() {
        fail(&format!(
            "{} not found: install Debian's libmujoco-dev (`make setup` does), \
             or set MUJOCO_INCLUDE_DIR",
            header.display()
        ));
    }
    if let Err(e) = clang_sys::load() {
        fail(&format!(
            "bindgen needs libclang, which is not installed: install Debian's libclang-dev \
             (`make setup` does), or set LIBCLANG_PATH ({e})"
        ));
    }

    if let Ok(dir) = env::var("MUJOCO_LIB_DIR") {
        println!("cargo:rustc-link-search=native={dir}");
    }
    println!("cargo:rustc-link-lib=dylib=mujoco");

    // Only MuJoCo's own names: without the allowlists the bindings drag in
    // libc and the platform headers.
    let bindings = bindgen::Builder::default()
        .header(header.to_string_lossy())
        .clang_arg(format!("-I{include}"))
        .allowlist_function("mju?_.*")
        .allowlist_type("mjt.*|mj(Model|Data|VFS)_?")
        .allowlist_var("mj.*")
        .default_enum_style(bindgen::EnumVariation::Consts)
        .prepend_enum_name(false)
        .derive_default(false)
        .layout_tests(true)
        .generate()
        .unwrap_or_else(|e| fail(&format!("bindgen failed on {}: {e}", header.display())));

    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("mujoco.rs");
    bindings
        .write_to_file(&out)
        .unwrap_or_else(|e| panic!("cannot write {}: {e}", out.display()));
}

/// Stops the build with one line on stderr, without a backtrace.
fn fail(message: &str) -> ! {
    eprintln!("error: {message}");
    std::process::exit(1)
}
