//! The smallest runtime a Cortex-M4F program needs, without cortex-m-rt: the
//! vector table, a reset handler that enables the FPU, initialises `.data`
//! and `.bss` and calls the program's `main`, a panic handler that loops,
//! and semihosting output for runs under QEMU.
#![no_std]

pub mod clock;
pub mod digest;
pub mod gp_run;
pub mod workload;

// Reset: enable the FPU (CPACR, CP10 and CP11 full access) before any
// floating-point instruction, copy .data from flash, zero .bss, run main.
core::arch::global_asm!(
    ".section .text.Reset, \"ax\"",
    ".global Reset",
    ".type Reset, %function",
    ".thumb_func",
    "Reset:",
    "    ldr r0, =0xE000ED88",
    "    ldr r1, [r0]",
    "    orr r1, r1, #0x00F00000",
    "    str r1, [r0]",
    "    dsb",
    "    isb",
    "    ldr r0, =__sdata",
    "    ldr r1, =__edata",
    "    ldr r2, =__sidata",
    "1:  cmp r0, r1",
    "    bhs 2f",
    "    ldr r3, [r2], #4",
    "    str r3, [r0], #4",
    "    b 1b",
    "2:  ldr r0, =__sbss",
    "    ldr r1, =__ebss",
    "    movs r2, #0",
    "3:  cmp r0, r1",
    "    bhs 4f",
    "    str r2, [r0], #4",
    "    b 3b",
    "4:  bl main",
    "    b .",
);

unsafe extern "C" {
    fn Reset() -> !;
}

extern "C" fn halt() -> ! {
    loop {
        core::hint::spin_loop();
    }
}

/// Entries 1..16 of the vector table (entry 0, the initial stack pointer, is
/// written by the linker script): Reset, then every system exception halts.
#[unsafe(link_section = ".vector_table")]
#[unsafe(no_mangle)]
#[used]
pub static __VECTORS: [unsafe extern "C" fn() -> !; 15] = {
    let mut v: [unsafe extern "C" fn() -> !; 15] = [halt; 15];
    v[0] = Reset;
    v
};

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    halt()
}

/// Semihosting (ARM, "Semihosting for AArch32 and AArch64"): calls a
/// debugger or QEMU services with `bkpt 0xAB`, operation in r0, argument in
/// r1. Without a debugger attached the breakpoint faults, so these are only
/// for runs under QEMU or a probe.
pub mod semihosting {
    const SYS_OPEN: usize = 0x01;
    const SYS_CLOSE: usize = 0x02;
    const SYS_WRITE: usize = 0x05;
    const SYS_WRITE0: usize = 0x04;
    const SYS_EXIT: usize = 0x18;
    const ADP_STOPPED_APPLICATION_EXIT: usize = 0x20026;
    const ADP_STOPPED_RUN_TIME_ERROR: usize = 0x20023;

    fn call(op: usize, arg: usize) -> usize {
        let mut r0 = op;
        // SAFETY: the semihosting ABI; the host reads memory at `arg` only.
        unsafe {
            core::arch::asm!("bkpt #0xAB", inout("r0") r0, in("r1") arg, options(nostack));
        }
        r0
    }

    /// Writes bytes to the host's console, in chunks through a NUL-ended
    /// stack buffer.
    pub fn write(s: &[u8]) {
        for chunk in s.chunks(63) {
            let mut buf = [0u8; 64];
            buf[..chunk.len()].copy_from_slice(chunk);
            call(SYS_WRITE0, buf.as_ptr() as usize);
        }
    }

    /// Ends the run; QEMU exits with status 0 for success, 1 otherwise.
    pub fn exit(success: bool) -> ! {
        let reason = if success {
            ADP_STOPPED_APPLICATION_EXIT
        } else {
            ADP_STOPPED_RUN_TIME_ERROR
        };
        call(SYS_EXIT, reason);
        loop {
            core::hint::spin_loop();
        }
    }

    /// Writes `bytes` to the host file `name` (created or truncated),
    /// relative to the debugger's or QEMU's working directory.
    pub fn write_file(name: &str, bytes: &[u8]) -> bool {
        let mut path = [0u8; 64];
        if name.len() >= path.len() {
            return false;
        }
        path[..name.len()].copy_from_slice(name.as_bytes());
        const MODE_WB: usize = 5;
        let open = [path.as_ptr() as usize, MODE_WB, name.len()];
        let handle = call(SYS_OPEN, open.as_ptr() as usize);
        if handle == usize::MAX {
            return false;
        }
        let write = [handle, bytes.as_ptr() as usize, bytes.len()];
        let unwritten = call(SYS_WRITE, write.as_ptr() as usize);
        let close = [handle];
        call(SYS_CLOSE, close.as_ptr() as usize);
        unwritten == 0
    }

    /// Writes `label=<decimal>` and a newline.
    pub fn write_dec(label: &str, mut v: u64) {
        let mut digits = [0u8; 20];
        let mut i = digits.len();
        loop {
            i -= 1;
            digits[i] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        write(label.as_bytes());
        write(b"=");
        write(&digits[i..]);
        write(b"\n");
    }

    /// Writes `label=0x<16 hex digits>` and a newline: the exact bits of
    /// `v`, for comparison with a host run.
    pub fn write_bits(label: &str, v: u64) {
        let mut line = [0u8; 96];
        let n = label.len().min(60);
        line[..n].copy_from_slice(&label.as_bytes()[..n]);
        line[n..n + 3].copy_from_slice(b"=0x");
        for i in 0..16 {
            let d = ((v >> (60 - 4 * i)) & 0xF) as u8;
            line[n + 3 + i] = if d < 10 { b'0' + d } else { b'a' + d - 10 };
        }
        line[n + 19] = b'\n';
        write(&line[..n + 20]);
    }
}
