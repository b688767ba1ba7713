//! Instruction counts under QEMU: with `-icount shift=0` the emulated clock
//! advances one nanosecond per executed instruction, so a timer that runs on
//! that clock counts instructions. The mps2-an386 board's CMSDK APB timer 0
//! (at 0x4000_0000) counts down at the board's clock; a loop of known length
//! ([`spin`]) gives the instructions per tick, so the board's clock rate
//! need not be assumed.

use core::ptr::{read_volatile, write_volatile};

const TIMER0: usize = 0x4000_0000;
const CTRL: usize = TIMER0;
const VALUE: usize = TIMER0 + 0x4;
const RELOAD: usize = TIMER0 + 0x8;

/// The free-running timer, started from its largest value.
pub struct Timer(());

impl Timer {
    pub fn start() -> Self {
        // SAFETY: the timer's registers on mps2-an386; nothing else uses it.
        unsafe {
            write_volatile(RELOAD as *mut u32, u32::MAX);
            write_volatile(VALUE as *mut u32, u32::MAX);
            write_volatile(CTRL as *mut u32, 1);
        }
        Timer(())
    }

    /// The current count (it falls).
    pub fn now(&self) -> u32 {
        // SAFETY: as in `start`.
        unsafe { read_volatile(VALUE as *const u32) }
    }

    /// Ticks since the count `then` (one wrap of 2³² ticks at most).
    pub fn since(&self, then: u32) -> u32 {
        then.wrapping_sub(self.now())
    }
}

/// Runs `n` ≥ 1 iterations of a two-instruction loop (`subs`, `bne`): 2n
/// instructions.
pub fn spin(n: u32) {
    // SAFETY: register arithmetic and a branch, no memory.
    unsafe {
        core::arch::asm!(
            "1:",
            "subs {0}, {0}, #1",
            "bne 1b",
            inout(reg) n.max(1) => _,
            options(nomem, nostack),
        );
    }
}
