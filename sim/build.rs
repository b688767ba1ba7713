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
        .unwrap_or_else(|e| {
            panic!(
                "bindgen failed on {} (is libmujoco-dev installed, and libclang?): {e}",
                header.display()
            )
        });

    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("mujoco.rs");
    bindings
        .write_to_file(&out)
        .unwrap_or_else(|e| panic!("cannot write {}: {e}", out.display()));
}
