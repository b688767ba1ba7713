//! Puts the linker scripts on the linker's path, links the `ffi` and `count`
//! programs against the bare-metal build of the ffi static library (built
//! first by `make embedded`, which passes its directory in
//! `ACES_FFI_LIB_DIR`), and generates the C ABI's Rust declarations from
//! `include/aces.h` for the target (bindgen, clang's layout of the target).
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
    bindings(&here.join("../../include/aces.h"));
}

/// `$OUT_DIR/aces.rs`: the header's `aces_*` types, functions and `ACES_*`
/// constants as clang lays them out for the bare-metal target, with
/// bindgen's layout assertions.
fn bindings(header: &std::path::Path) {
    println!("cargo:rerun-if-changed={}", header.display());
    if let Err(e) = clang_sys::load() {
        eprintln!(
            "bindgen needs libclang, which is not installed: install Debian's libclang-dev \
             (`make setup` does), or set LIBCLANG_PATH ({e})"
        );
        std::process::exit(1);
    }
    let target = std::env::var("TARGET").unwrap_or_default();
    let mut args = vec![format!("--target={target}"), "-ffreestanding".to_owned()];
    // A bare-metal target has no system headers: the header's stddef.h,
    // stdint.h and stdbool.h are clang's own, beside the libclang loaded.
    if let Some(dir) = clang_resource_include() {
        args.push(format!("-isystem{}", dir.display()));
    }
    let generated = bindgen::Builder::default()
        .header(header.to_string_lossy())
        .clang_args(args)
        .allowlist_function("aces_.*")
        .allowlist_type("aces_.*")
        .allowlist_var("ACES_.*")
        .default_enum_style(bindgen::EnumVariation::Consts)
        .prepend_enum_name(false)
        .use_core()
        .layout_tests(true)
        .generate();
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("aces.rs");
    match generated {
        Ok(b) => {
            if let Err(e) = b.write_to_file(&out) {
                eprintln!("cannot write {}: {e}", out.display());
                std::process::exit(1);
            }
        }
        Err(e) => {
            eprintln!("bindgen failed on {}: {e}", header.display());
            std::process::exit(1);
        }
    }
}

/// `lib/clang/<version>/include` of the LLVM installation whose libclang
/// clang-sys loaded: beside the library (an LLVM tree), or Debian's
/// /usr/lib/llvm-N for a libclang-N.so found in the multiarch directory.
fn clang_resource_include() -> Option<PathBuf> {
    let library = clang_sys::get_library()?;
    let path = library.path();
    let mut roots = vec![path.parent()?.join("clang")];
    let name = path.file_name()?.to_str()?;
    if let Some(major) = name
        .strip_prefix("libclang-")
        .and_then(|rest| rest.split('.').next())
    {
        roots.push(PathBuf::from(format!("/usr/lib/llvm-{major}/lib/clang")));
    }
    roots.into_iter().find_map(|root| {
        std::fs::read_dir(root)
            .ok()?
            .filter_map(|e| e.ok().map(|e| e.path().join("include")))
            .find(|dir| dir.join("stddef.h").is_file())
    })
}
