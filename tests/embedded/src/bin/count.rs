//! Instruction counts on the Cortex-M4F, run by `make embedded` under QEMU
//! with `-icount shift=0` (see `clock`): the GP check's hyperparameter fit
//! (100 trials, 4-D) and one ACES trial of the embedded configuration after
//! `CHECKPOINT_AT` trials: its selection (with the hyperparameter refit, as
//! the paper's settings refit at every trial) and the tell, with the
//! configuration's f32 samples and again with f64 ones. Prints the raw
//! ticks and a calibration; the host report turns them into instructions.
#![no_std]
#![no_main]

use aces_embedded::abi::{ACES_SAMPLE_PRECISION_F64, aces_config as Config};
use aces_embedded::clock::{Timer, spin};
use aces_embedded::digest::Digest;
use aces_embedded::gp_run;
use aces_embedded::semihosting::{finish, write_dec};
use aces_embedded::workload::{CHECKPOINT_AT, Session, embedded_config};

/// One block for both parts in turn: the GP with its fit scratch, then the
/// optimiser (the `ffi` program's 240 KiB).
const MEM_F64: usize = 30 * 1024;
const CALIBRATION: u32 = 10_000_000;

static mut MEM: [f64; MEM_F64] = [0.0; MEM_F64];

/// Ok, or the failing call's status (above 1000: this program's own steps).
fn run() -> Result<(), u64> {
    let timer = Timer::start();
    let t = timer.now();
    spin(CALIBRATION);
    write_dec("calibration_instructions", 2 * u64::from(CALIBRATION));
    write_dec("calibration_ticks", u64::from(timer.since(t)));

    // SAFETY: main runs once, nothing else touches the static.
    let mem: &mut [f64; MEM_F64] = {
        let m = &raw mut MEM;
        unsafe { &mut *m }
    };
    let (storage_len, work_len) = gp_run::required_len().map_err(|_| 1001u64)?;
    if storage_len + work_len > MEM_F64 {
        return Err(1002);
    }
    let (storage, work) = mem.split_at_mut(storage_len);
    let (mut gp, _) = gp_run::build(storage).map_err(|_| 1003u64)?;
    let t = timer.now();
    gp_run::fit(&mut gp, work).map_err(|_| 1004u64)?;
    write_dec("gp_fit_ticks", u64::from(timer.since(t)));

    // SAFETY: the f64 block viewed as bytes (alignment 8, the optimiser's);
    // the GP above is no longer used.
    let bytes =
        unsafe { core::slice::from_raw_parts_mut(mem.as_mut_ptr().cast::<u8>(), MEM_F64 * 8) };
    let config = embedded_config()?;
    let f64_config = Config {
        sample_precision: ACES_SAMPLE_PRECISION_F64,
        ..config
    };
    for (case, config) in [
        ("aces_trial_ticks", config),
        ("aces_trial_f64_ticks", f64_config),
    ] {
        let mut session = Session::new(bytes, &config)?;
        session.run(1, CHECKPOINT_AT, &mut Digest::new())?;
        let t = timer.now();
        session.run(CHECKPOINT_AT + 1, CHECKPOINT_AT + 1, &mut Digest::new())?;
        write_dec(case, u64::from(timer.since(t)));
    }
    Ok(())
}

#[unsafe(no_mangle)]
pub extern "C" fn main() -> ! {
    finish(run())
}
