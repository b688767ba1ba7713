//! Host side of `make embedded`.
//!
//! - The code and static-data size of each bare-metal program given (read
//!   from its ELF section headers), and the bytes the embedded configuration
//!   of the engine needs.
//! - `--gp OUTPUT`: the `gp` program must have computed on the part
//!   (under QEMU) the same bits as the host.
//! - `--ffi OUTPUT CHECKPOINT`: the output of the `ffi` program and the
//!   checkpoint it wrote on the way. The same workload runs here on the host
//!   library; the digests of both halves and the final policy reward must be
//!   bit-identical, and a host optimiser loaded from the part's
//!   checkpoint must continue exactly as the uninterrupted run did.
//!
//! - `--count OUTPUT`: the `count` program's ticks under QEMU's
//!   `-icount shift=0` (one instruction per nanosecond of emulated time),
//!   turned into instruction counts by its calibration loop, and into a
//!   time range on the part.
//! - `--part cortex-m4f|cortex-m7`: the part the programs were built for and
//!   ran on (default cortex-m4f), which names the lines and sets the clock.
//!
//! Usage: embedded_report [--part PART] [--gp OUTPUT] [--ffi OUTPUT
//! CHECKPOINT] [--count OUTPUT] ELF...

use std::process::ExitCode;

use aces_core::Optimizer;
use aces_core::random::Rng;
use aces_core::special::inverse_normal_cdf;

#[path = "../../tests/embedded/src/digest.rs"]
mod digest;
#[path = "../../tests/embedded/src/gp_run.rs"]
mod gp_run;
#[path = "../../tests/embedded/src/workload.rs"]
mod workload;

/// The C ABI for `workload`: on the host the library's own items (on the
/// target, bindgen's declarations from the header).
mod abi {
    pub use aces::aces_status::ACES_OK;
    /// As bindgen declares it from the header: a plain `u32`.
    pub const ACES_SAMPLE_PRECISION_F32: u32 =
        aces::aces_sample_precision::ACES_SAMPLE_PRECISION_F32 as u32;
    pub use aces::{
        aces_config, aces_config_default, aces_init, aces_load, aces_optimizer, aces_policy,
        aces_required_bytes, aces_save, aces_select, aces_status, aces_tell,
    };
}

use digest::Digest;
use workload::{CHECKPOINT_AT, RUN, Session, TRIALS};

const SHF_WRITE: u32 = 1;
const SHF_ALLOC: u32 = 2;
const SHF_EXECINSTR: u32 = 4;
const SHT_NOBITS: u32 = 8;

#[derive(Default, Debug)]
struct Sizes {
    code: u64,
    rodata: u64,
    data: u64,
    bss: u64,
}

fn u16_at(b: &[u8], o: usize) -> Option<u64> {
    Some(u64::from(u16::from_le_bytes(
        b.get(o..o + 2)?.try_into().ok()?,
    )))
}

fn u32_at(b: &[u8], o: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(o..o + 4)?.try_into().ok()?))
}

/// Section sizes of a 32-bit little-endian ELF file by kind: executable,
/// read-only, initialised writable, zero-initialised (ELF section header
/// table: e_shnum entries of e_shentsize bytes at e_shoff).
fn sizes(elf: &[u8]) -> Option<Sizes> {
    if elf.get(..6)? != b"\x7fELF\x01\x01" {
        return None;
    }
    let shoff = u64::from(u32_at(elf, 0x20)?);
    let (shentsize, shnum) = (u16_at(elf, 0x2E)?, u16_at(elf, 0x30)?);
    let mut s = Sizes::default();
    for i in 0..shnum {
        let h = usize::try_from(shoff + i * shentsize).ok()?;
        let (kind, flags) = (u32_at(elf, h + 4)?, u32_at(elf, h + 8)?);
        let size = u64::from(u32_at(elf, h + 20)?);
        if flags & SHF_ALLOC == 0 {
            continue;
        }
        let (nobits, write, exec) = (
            kind == SHT_NOBITS,
            flags & SHF_WRITE != 0,
            flags & SHF_EXECINSTR != 0,
        );
        match (nobits, write, exec) {
            (true, _, _) => s.bss += size,
            (false, true, _) => s.data += size,
            (false, false, true) => s.code += size,
            (false, false, false) => s.rodata += size,
        }
    }
    Some(s)
}

/// The value of `key=...` in a bare-metal program's output.
fn value<'a>(output: &'a str, key: &str) -> Option<&'a str> {
    output
        .lines()
        .find_map(|l| l.strip_prefix(key)?.strip_prefix('='))
}

fn hex(output: &str, key: &str) -> Option<u64> {
    u64::from_str_radix(value(output, key)?.strip_prefix("0x")?, 16).ok()
}

/// Prints one comparison of target and host bits; true when identical.
fn compare(name: &str, target: Option<u64>, host: u64) -> bool {
    let same = target == Some(host);
    println!(
        "embedded cross_check={name} target={} host=0x{host:016x} identical={}",
        target.map_or("missing".to_owned(), |t| format!("0x{t:016x}")),
        u8::from(same)
    );
    same
}

/// The GP of 100 trials in 4-D: its bytes, and the `gp` program's digest
/// against the same run on the host.
fn gp_cross_check(output: &str) -> bool {
    let Ok((storage_len, work_len)) = gp_run::required_len() else {
        eprintln!("GP configuration invalid");
        return false;
    };
    println!(
        "embedded config=gp trials={} dim={} storage_bytes={} fit_work_bytes={}",
        gp_run::TRIALS,
        gp_run::DIM,
        storage_len * 8,
        work_len * 8
    );
    let (mut storage, mut work) = (vec![0.0; storage_len], vec![0.0; work_len]);
    match gp_run::run(&mut storage, &mut work) {
        Ok(digest) => compare("gp_digest", hex(output, "gp_digest"), digest.0),
        Err(e) => {
            eprintln!("host GP run failed: {e}");
            false
        }
    }
}

/// A zeroed 8-byte-aligned block of at least `len` bytes.
fn block(len: usize) -> Vec<u64> {
    vec![0u64; len.div_ceil(8)]
}

fn bytes(words: &mut [u64]) -> &mut [u8] {
    // SAFETY: u64 storage viewed as bytes, within its length.
    unsafe { std::slice::from_raw_parts_mut(words.as_mut_ptr().cast::<u8>(), words.len() * 8) }
}

/// The `ffi` program's workload on the host, uninterrupted and resumed
/// from the part's `checkpoint`.
fn ffi_cross_check(output: &str, checkpoint: &[u8]) -> Result<bool, abi::aces_status> {
    let config = workload::embedded_config()?;
    let need = workload::required_bytes(&config);
    let mut mem = block(need);
    let mut host = Session::new(bytes(&mut mem), &config)?;
    let (mut first, mut second) = (Digest::new(), Digest::new());
    host.run(1, CHECKPOINT_AT, &mut first)?;
    let mut saved = vec![0u8; checkpoint.len().max(1 << 16)];
    let n = host.save(&mut saved)?;
    host.run(CHECKPOINT_AT + 1, RUN, &mut second)?;
    let reward = host.policy_reward()?;

    let mut mem2 = block(need);
    let mut resumed = Session::new(bytes(&mut mem2), &config)?;
    resumed.load(checkpoint)?;
    let mut second_resumed = Digest::new();
    resumed.run(CHECKPOINT_AT + 1, RUN, &mut second_resumed)?;
    let reward_resumed = resumed.policy_reward()?;

    let mut ok = compare(
        "digest_before_checkpoint",
        hex(output, "digest_before_checkpoint"),
        first.0,
    );
    // The format does not depend on the platform: the same bytes.
    let same_bytes = saved[..n] == *checkpoint;
    println!(
        "embedded cross_check=checkpoint target_bytes={} host_bytes={n} identical={}",
        checkpoint.len(),
        u8::from(same_bytes)
    );
    ok &= same_bytes;
    ok &= compare(
        "digest_after_checkpoint",
        hex(output, "digest_after_checkpoint"),
        second.0,
    );
    ok &= compare(
        "policy_reward",
        hex(output, "policy_reward"),
        reward.to_bits(),
    );
    ok &= compare(
        "resumed_on_host_after_checkpoint",
        Some(second.0),
        second_resumed.0,
    );
    ok &= compare(
        "resumed_on_host_policy_reward",
        Some(reward.to_bits()),
        reward_resumed.to_bits(),
    );
    println!("embedded policy_reward={reward:.6}");
    Ok(ok)
}

/// The embedded configuration's bytes: the f64 storage (the same on every
/// target) and the whole block on this host and on the target.
fn print_required_bytes(ffi_output: Option<&str>) -> bool {
    let Ok(config) = workload::embedded_config() else {
        eprintln!("aces_config_default failed");
        return false;
    };
    let storage = config
        .to_config()
        .and_then(|rc| Optimizer::required_len(&rc))
        .map_or(0, |n| n * 8);
    let target = ffi_output
        .and_then(|o| value(o, "required_bytes"))
        .unwrap_or("not run");
    println!(
        "embedded config=engine_embedded contexts=16 neighbours=16 representers=10 trial_points=100 samples=256 capacity={TRIALS} run={RUN} storage_bytes={storage} host_required_bytes={} target_required_bytes={target}",
        workload::required_bytes(&config)
    );
    storage > 0
}

/// What the first part of `tests/embedded/src/bin/gp.rs` computes.
fn normal_sum_on_host() -> f64 {
    let mut rng = Rng::new(1, 0);
    let mut acc = 0.0;
    for _ in 0..100 {
        acc += rng.normal() + inverse_normal_cdf(rng.uniform());
    }
    acc
}

/// A part the programs run on: its name in the report and its clock.
struct Part {
    name: &'static str,
    mhz: f64,
}

/// The M4F's software double precision and the M7's hardware one; the
/// typical top clocks of the two (an STM32F4 and an STM32F7/H7-class part).
const PARTS: [Part; 2] = [
    Part {
        name: "cortex-m4f",
        mhz: 168.0,
    },
    Part {
        name: "cortex-m7",
        mhz: 400.0,
    },
];

/// Instructions of the `count` program's measured parts (the part's own
/// instructions), each printed with the time it would take on `part` at 1
/// to 2 cycles per instruction: single-cycle ALU and FPU operations at one
/// end, loads, branches and flash wait states at the other. The M7 can issue
/// two instructions a cycle, so its lower end is conservative.
fn print_instruction_counts(output: &str, part: &Part) -> bool {
    let get = |key: &str| value(output, key).and_then(|v| v.parse::<u64>().ok());
    let (Some(instructions), Some(ticks)) =
        (get("calibration_instructions"), get("calibration_ticks"))
    else {
        eprintln!("count: no calibration in the output");
        return false;
    };
    if ticks == 0 {
        eprintln!("count: the timer did not advance (QEMU without -icount?)");
        return false;
    }
    let per_tick = instructions as f64 / ticks as f64;
    println!(
        "embedded part={} instructions_per_tick={per_tick:.3}",
        part.name
    );
    let mut ok = true;
    for case in ["gp_fit", "aces_trial", "aces_trial_f64"] {
        let Some(t) = get(&format!("{case}_ticks")) else {
            eprintln!("count: {case}_ticks missing");
            ok = false;
            continue;
        };
        let n = t as f64 * per_tick;
        let cycles_per_ms = part.mhz * 1e3;
        println!(
            "embedded instructions part={} case={case} count={n:.0} at_{:.0}mhz_ms={:.0}..{:.0}",
            part.name,
            part.mhz,
            n / cycles_per_ms,
            2.0 * n / cycles_per_ms
        );
    }
    ok
}

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut option = |name: &str, n: usize| -> Option<Vec<String>> {
        let i = args.iter().position(|a| a == name)?;
        (i + n < args.len()).then(|| args.drain(i..=i + n).skip(1).collect())
    };
    let gp_output = option("--gp", 1).map(|v| v[0].clone());
    let ffi_run = option("--ffi", 2);
    let count_output = option("--count", 1).map(|v| v[0].clone());
    let part_name = option("--part", 1).map_or("cortex-m4f".to_owned(), |v| v[0].clone());
    let Some(part) = PARTS.iter().find(|p| p.name == part_name) else {
        eprintln!("--part {part_name}: not one of cortex-m4f, cortex-m7");
        return ExitCode::FAILURE;
    };
    println!("embedded part={}", part.name);
    let mut ok = true;
    for path in &args {
        let name = path.rsplit('/').next().unwrap_or(path);
        match std::fs::read(path).ok().as_deref().and_then(sizes) {
            Some(s) => println!(
                "embedded program={name} flash_bytes={} code={} rodata={} data={} ram_static_bytes={} bss={}",
                s.code + s.rodata + s.data,
                s.code,
                s.rodata,
                s.data,
                s.data + s.bss,
                s.bss
            ),
            None => {
                eprintln!("{path}: not a 32-bit little-endian ELF file");
                ok = false;
            }
        }
    }
    if let Some(path) = gp_output {
        let output = std::fs::read_to_string(&path).unwrap_or_default();
        ok &= compare(
            "normal_sum",
            hex(&output, "normal_sum"),
            normal_sum_on_host().to_bits(),
        );
        ok &= gp_cross_check(&output);
    }
    let ffi_output = ffi_run
        .as_ref()
        .map(|v| std::fs::read_to_string(&v[0]).unwrap_or_default());
    ok &= print_required_bytes(ffi_output.as_deref());
    if let (Some(v), Some(output)) = (&ffi_run, &ffi_output) {
        let checkpoint = std::fs::read(&v[1]).unwrap_or_default();
        match ffi_cross_check(output, &checkpoint) {
            Ok(same) => ok &= same,
            Err(status) => {
                eprintln!("host run failed with status {status:?}");
                ok = false;
            }
        }
    }
    if let Some(path) = count_output {
        ok &= print_instruction_counts(&std::fs::read_to_string(&path).unwrap_or_default(), part);
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
