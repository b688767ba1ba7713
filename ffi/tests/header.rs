//! The committed header is what cbindgen generates from this crate now.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test helpers: a failed setup is a failed test

use std::path::Path;

#[test]
fn committed_header_matches_a_fresh_generation() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).unwrap();
    let bindings = cbindgen::Builder::new()
        .with_crate(crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header");
    let mut fresh = Vec::new();
    bindings.write(&mut fresh);
    let fresh = String::from_utf8(fresh).unwrap();
    let path = crate_dir.join("../include/aces.h");
    if std::env::var_os("ACES_BLESS").is_some() {
        std::fs::write(&path, &fresh).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == fresh,
        "include/aces.h differs from cbindgen's output; regenerate with \
         `ACES_BLESS=1 cargo test -p aces-bo-ffi --test header`"
    );
}
