//! The ffi static library on bare metal: an optimiser of the engine's
//! embedded configuration (capacity 50 trials) in static memory learns the
//! throw through the C ABI for `RUN` trials. After `CHECKPOINT_AT` trials it
//! writes a checkpoint to the host (semihosting), so the host check can
//! continue the run on the PC. It prints the digests of both parts and the
//! final policy reward as exact bits.
#![no_std]
#![no_main]

use aces_embedded::digest::Digest;
use aces_embedded::semihosting::{finish, write, write_bits, write_dec, write_file};
use aces_embedded::workload::{CHECKPOINT_AT, RUN, Session, embedded_config, required_bytes};

/// Room for the optimiser; the program stops if the configuration needs more.
const MEM_BYTES: usize = 240 * 1024;
const CHECKPOINT_BYTES: usize = 4 * 1024;

#[repr(align(8))]
struct Block<const N: usize>([u8; N]);

static mut MEM: Block<MEM_BYTES> = Block([0; MEM_BYTES]);
static mut CHECKPOINT: Block<CHECKPOINT_BYTES> = Block([0; CHECKPOINT_BYTES]);

/// Ok, or the failing call's status (above 1000: this program's own steps).
fn run() -> Result<(), u64> {
    let config = embedded_config()?;
    let need = required_bytes(&config);
    write_dec("required_bytes", need as u64);
    // SAFETY: main runs once, nothing else touches the statics.
    let (mem, ckpt) = unsafe {
        let (m, c) = (&raw mut MEM, &raw mut CHECKPOINT);
        (&mut (*m).0, &mut (*c).0)
    };
    let mut session = Session::new(mem, &config)?;
    let (mut first, mut second) = (Digest::new(), Digest::new());
    session.run(1, CHECKPOINT_AT, &mut first)?;
    let n = session.save(ckpt)?;
    write_dec("checkpoint_bytes", n as u64);
    if !write_file("aces-embedded.ckpt", &ckpt[..n]) {
        write(b"cannot write the checkpoint file\n");
        return Err(1001);
    }
    session.run(CHECKPOINT_AT + 1, RUN, &mut second)?;
    write_bits("digest_before_checkpoint", first.0);
    write_bits("digest_after_checkpoint", second.0);
    write_bits("policy_reward", session.policy_reward()?.to_bits());
    Ok(())
}

#[unsafe(no_mangle)]
pub extern "C" fn main() -> ! {
    finish(run())
}
