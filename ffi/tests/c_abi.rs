//! The C and C++ examples and the C ABI checks (bad inputs, version), built
//! with gcc and g++ against `include/aces.h` and the static library, run,
//! and their output checked; and a Python ctypes smoke test of the shared
//! library.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test helpers: a failed setup is a failed test

use std::path::{Path, PathBuf};
use std::process::Command;

/// Libraries the Rust standard library needs when linked statically into a C
/// program (`rustc --print native-static-libs` on Linux).
const NATIVE_LIBS: &[&str] = &[
    "-lgcc_s",
    "-lutil",
    "-lrt",
    "-lpthread",
    "-lm",
    "-ldl",
    "-lc",
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The directory of this build's libaces.a and libaces.so: `cargo test`
/// builds them beside the test executable, in `deps/`, with the same
/// profile and sources as the test itself.
fn lib_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().to_path_buf();
    assert!(
        dir.join("libaces.a").exists(),
        "no libaces.a in {}",
        dir.display()
    );
    dir
}

fn build(compiler: &str, std: &str, sources: &[&str], out: &str) -> PathBuf {
    build_with(compiler, &[std, "-O2"], sources, out)
}

fn build_with(compiler: &str, flags: &[&str], sources: &[&str], out: &str) -> PathBuf {
    let root = root();
    let exe = Path::new(env!("CARGO_TARGET_TMPDIR")).join(out);
    let mut cmd = Command::new(compiler);
    cmd.args(["-Wall", "-Wextra", "-Werror", "-pedantic"])
        .args(flags)
        .arg(format!("-I{}", root.join("include").display()))
        .arg(format!("-I{}", root.join("examples/c").display()));
    for s in sources {
        cmd.arg(root.join(s));
    }
    cmd.arg(lib_dir().join("libaces.a"))
        .args(NATIVE_LIBS)
        .arg("-o")
        .arg(&exe);
    let o = cmd
        .output()
        .unwrap_or_else(|e| panic!("{compiler} not found: {e}"));
    assert!(
        o.status.success(),
        "{compiler} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    exe
}

fn run(exe: &Path) -> String {
    run_with(exe, &[])
}

fn run_with(exe: &Path, env: &[(&str, &str)]) -> String {
    let o = Command::new(exe)
        .envs(env.iter().copied())
        .output()
        .unwrap();
    let stdout = String::from_utf8(o.stdout).unwrap();
    assert!(
        o.status.success(),
        "{} failed:\n{stdout}\n{}",
        exe.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    stdout
}

/// The numbers after `key` on the lines that start with `prefix`.
fn field(out: &str, prefix: &str, key: &str) -> Vec<f64> {
    out.lines()
        .filter(|l| l.starts_with(prefix))
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            w.by_ref().find(|t| *t == key)?;
            w.next()?.parse().ok()
        })
        .collect()
}

/// A learning run improves the policy and resumes from a checkpoint
/// bit-identically (the program compares every selected value).
fn check_learning_run(out: &str) -> Vec<f64> {
    let rewards = field(out, "trial", "policy_reward");
    assert_eq!(rewards.len(), 5, "{out}");
    let (first, last) = (rewards[0], rewards[rewards.len() - 1]);
    assert!(last > first, "policy reward did not improve: {rewards:?}");
    assert_eq!(field(out, "trials", "trials"), [50.0], "{out}");
    assert_eq!(field(out, "trials", "resumed_trials"), [50.0], "{out}");
    assert_eq!(field(out, "trials", "resumed_identical"), [1.0], "{out}");
    rewards
}

#[test]
fn c_example_learns_and_resumes_identically() {
    let out = run(&build(
        "gcc",
        "-std=c99",
        &["examples/c/throw.c"],
        "throw_c",
    ));
    check_learning_run(&out);
}

#[test]
fn cpp_example_learns_throws_on_bad_input_and_matches_the_c_run() {
    let cpp = run(&build(
        "g++",
        "-std=c++17",
        &["examples/cpp/throw.cpp"],
        "throw_cpp",
    ));
    let rewards = check_learning_run(&cpp);
    // Every policy kind reads the run; Creps is the configured one.
    let kinds: Vec<f64> = ["creps", "model", "creps_model"]
        .iter()
        .flat_map(|k| field(&cpp, "kinds", &format!("policy_reward_{k}")))
        .collect();
    assert_eq!(kinds.len(), 3, "{cpp}");
    assert!(kinds.iter().all(|r| r.is_finite() && *r < 0.0), "{cpp}");
    assert_eq!(kinds[0], rewards[rewards.len() - 1], "{cpp}");
    // NaN reward: ACES_ERR_NON_FINITE, trial count 1 before and after.
    assert!(
        cpp.lines()
            .any(|l| l.starts_with("bad_reward status 6 ") && l.ends_with("trials 1 -> 1")),
        "{cpp}"
    );
    // A failed trial outside the box: ACES_ERR_OUT_OF_BOUNDS, nothing told.
    assert!(
        cpp.lines()
            .any(|l| l.starts_with("bad_failure status 7 ")
                && l.ends_with("failures 0 trials 1 -> 1")),
        "{cpp}"
    );
    let c = run(&build(
        "gcc",
        "-std=c99",
        &["examples/c/throw.c"],
        "throw_c_for_cpp",
    ));
    assert_eq!(
        rewards,
        field(&c, "trial", "policy_reward"),
        "same seed, same run"
    );
}

#[test]
fn header_version_macros_match_the_library_and_the_crate() {
    let out = run(&build(
        "gcc",
        "-std=c99",
        &["tests/c_abi/version.c"],
        "version",
    ));
    let triple = format!(
        "{}.{}.{}",
        env!("CARGO_PKG_VERSION_MAJOR"),
        env!("CARGO_PKG_VERSION_MINOR"),
        env!("CARGO_PKG_VERSION_PATCH")
    );
    let number: u32 = triple
        .split('.')
        .map(|p| p.parse::<u32>().unwrap())
        .fold(0, |v, p| v * 100 + p);
    assert_eq!(
        out.trim_end(),
        format!(
            "version {triple} number {number} string {}",
            env!("CARGO_PKG_VERSION")
        )
    );
}

#[test]
fn every_bad_input_gives_its_code_and_changes_nothing() {
    let out = run(&build(
        "gcc",
        "-std=c99",
        &["tests/c_abi/bad_inputs.c"],
        "bad_inputs",
    ));
    let checks: Vec<&str> = out.lines().filter(|l| l.starts_with("check ")).collect();
    assert!(checks.len() >= 40, "{out}");
    assert!(checks.iter().all(|l| l.ends_with(" ok")), "{out}");
    assert!(
        out.lines()
            .any(|l| l == format!("{} passed, 0 failed", checks.len())),
        "{out}"
    );
    // Each failure code of the API is exercised at least once.
    for code in [1, 2, 3, 4, 5, 6, 7, 8, 10, 11, 12, 13, 14, 15, 18] {
        let needle = format!("expected {code} ");
        assert!(
            checks.iter().any(|l| l.contains(&needle)),
            "code {code} untested"
        );
    }
}

#[test]
fn c_and_cpp_calls_are_clean_under_address_and_undefined_behaviour_sanitizers() {
    // The C side is instrumented: a write past an array the library was
    // given, or a read of memory it should not touch, aborts the program.
    let sanitize = [
        "-g",
        "-fsanitize=address,undefined",
        "-fno-sanitize-recover=all",
    ];
    let c = [&["-std=c99"][..], &sanitize].concat();
    let exe = build_with("gcc", &c, &["tests/c_abi/bad_inputs.c"], "bad_inputs_asan");
    // `aces_new` of a configuration larger than memory must see malloc fail.
    run_with(&exe, &[("ASAN_OPTIONS", "allocator_may_return_null=1")]);
    let cpp = [&["-std=c++17"][..], &sanitize].concat();
    let out = run(&build_with(
        "g++",
        &cpp,
        &["examples/cpp/throw.cpp"],
        "throw_cpp_asan",
    ));
    check_learning_run(&out);
}

#[test]
fn python_ctypes_drives_the_shared_library() {
    let so = lib_dir().join("libaces.so");
    let o = Command::new("python3")
        .arg(root().join("tests/c_abi/smoke.py"))
        .arg(&so)
        .output()
        .expect("python3 runs");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("smoke ok"), "{stdout}");
}
