//! Host side of `make embedded`: the code and static-data size of each
//! bare-metal program given (read from its ELF section headers), and, with
//! `--gp OUTPUT`, the bytes of the GP of 100 trials in 4-D and the check
//! that the `gp` program computed on the Cortex-M4F (under QEMU) the same
//! bits as the host.
//!
//! Usage: embedded_report [--gp OUTPUT] ELF...

use std::process::ExitCode;

use aces_core::random::Rng;
use aces_core::special::inverse_normal_cdf;

#[path = "../../tests/embedded/src/digest.rs"]
mod digest;
#[path = "../../tests/embedded/src/gp_run.rs"]
mod gp_run;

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

/// The value of `key=0x...` in a bare-metal program's output.
fn hex(output: &str, key: &str) -> Option<u64> {
    let v = output
        .lines()
        .find_map(|l| l.strip_prefix(key)?.strip_prefix('='))?;
    u64::from_str_radix(v.strip_prefix("0x")?, 16).ok()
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

/// What the first part of `tests/embedded/src/bin/gp.rs` computes.
fn normal_sum_on_host() -> f64 {
    let mut rng = Rng::new(1, 0);
    let mut acc = 0.0;
    for _ in 0..100 {
        acc += rng.normal() + inverse_normal_cdf(rng.uniform());
    }
    acc
}

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let gp_output = if args.first().map(String::as_str) == Some("--gp") && args.len() >= 2 {
        Some(args.drain(..2).nth(1).unwrap_or_default())
    } else {
        None
    };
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
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
