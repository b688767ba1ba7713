//! Random call sequences against a shadow model of the optimiser (its trial
//! and failure counts and its capacity). Every failed call leaves the state
//! (its checkpoint) and its outputs unchanged; every OK result is finite
//! and inside its box; a full optimiser refuses select and tell; a
//! checkpoint restores into a fresh optimiser that saves the same bytes and
//! selects the same next trial.
#![no_main]

use aces_ffi::aces_status::{self, *};
use aces_ffi::*;
use aces_fuzz::{Opt, random_config, steps};
use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;

/// Sentinel in output arrays: a failed call must not overwrite it.
const UNTOUCHED: f64 = -12345.0;

/// A coordinate: inside the unit box mostly, sometimes not, or not finite.
fn coordinate(u: &mut Unstructured) -> Result<f64> {
    Ok(match u.int_in_range(0..=15u8)? {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => -1e-9,
        3 => 1.0 + 1e-9,
        4 => 0.0,
        5 => 1.0,
        _ => f64::from(u.arbitrary::<u8>()?) / 255.0,
    })
}

fn reward(u: &mut Unstructured) -> Result<f64> {
    Ok(match u.int_in_range(0..=15u8)? {
        0 => f64::NAN,
        1 => f64::NEG_INFINITY,
        2 => f64::MAX,
        3 => -1e300,
        4 => 1e155,
        5 => 5e-324,
        6 => 0.0,
        _ => f64::from(u.int_in_range(-100..=100i8)?) / 10.0,
    })
}

/// An input array: usually of the right length, sometimes one longer.
fn point(u: &mut Unstructured, len: usize) -> Result<Vec<f64>> {
    let len = if u.ratio(1, 16)? { len + 1 } else { len };
    (0..len).map(|_| coordinate(u)).collect()
}

fn valid(v: &[f64], len: usize) -> bool {
    v.len() == len && v.iter().all(|x| (0.0..=1.0).contains(x))
}

struct Shadow {
    o: Opt,
    trials: usize,
    failures: usize,
    capacity: usize,
    last: Option<(Vec<f64>, Vec<f64>)>,
}

impl Shadow {
    /// Runs one call; on an error the checkpoint must be unchanged.
    fn call(&mut self, f: impl FnOnce(&mut Opt) -> aces_status) -> aces_status {
        let before = self.o.save();
        let status = f(&mut self.o);
        assert_ne!(status, ACES_ERR_PANIC);
        if status != ACES_OK {
            assert_eq!(self.o.save(), before, "{status:?} changed the state");
        }
        status
    }

    fn full(&self) -> bool {
        self.trials == self.capacity
    }

    fn step(&mut self, u: &mut Unstructured) -> Result<()> {
        // Only a told trial changes the counts (checked after the previous
        // step, whatever it was).
        assert_eq!(self.o.trials(), self.trials);
        assert_eq!(self.o.failures(), self.failures);
        let (dc, dp) = self.o.dims();
        match u.int_in_range(0..=9u8)? {
            0 | 1 => {
                let (mut s, mut t) = (vec![UNTOUCHED; dc], vec![UNTOUCHED; dp]);
                let status = self.call(|o| o.select(&mut s, &mut t));
                if self.full() {
                    assert_eq!(status, ACES_ERR_CAPACITY_EXHAUSTED);
                }
                if status == ACES_OK {
                    self.o.assert_in_boxes(&s, &t);
                    self.last = Some((s, t));
                } else {
                    assert!(s.iter().chain(&t).all(|&v| v == UNTOUCHED));
                }
            }
            2 | 3 => {
                let (s, t) = match self.last.take() {
                    Some(st) if u.arbitrary()? => st,
                    _ => (point(u, dc)?, point(u, dp)?),
                };
                let r = reward(u)?;
                let good = valid(&s, dc) && valid(&t, dp);
                let failure = u.ratio(1, 4)?;
                // A reward is checked before the capacity.
                let good = good && (failure || r.is_finite());
                let status = if failure {
                    let status = self.call(|o| o.tell_failure(&s, &t));
                    self.failures += usize::from(status == ACES_OK);
                    status
                } else {
                    let status = self.call(|o| o.tell(&s, &t, r));
                    if !r.is_finite() {
                        assert_ne!(status, ACES_OK);
                    }
                    status
                };
                if status == ACES_OK {
                    assert!(good && !self.full());
                    self.trials += 1;
                } else if good && self.full() {
                    assert_eq!(status, ACES_ERR_CAPACITY_EXHAUSTED);
                }
            }
            4 | 5 => {
                let s = point(u, dc)?;
                let kind = u.int_in_range(0..=4u32)?;
                let params_call = u.ratio(1, 3)?;
                let mut t = vec![UNTOUCHED; dp];
                let status = self.call(|o| unsafe {
                    // SAFETY: a live optimiser; arrays of their stated lengths.
                    if params_call {
                        aces_select_params(o.ptr(), s.as_ptr(), s.len(), t.as_mut_ptr(), dp)
                    } else if kind == 4 {
                        aces_policy(o.ptr(), s.as_ptr(), s.len(), t.as_mut_ptr(), dp)
                    } else {
                        aces_policy_kind(o.ptr(), kind, s.as_ptr(), s.len(), t.as_mut_ptr(), dp)
                    }
                });
                if status == ACES_OK {
                    assert!(valid(&s, dc) && kind <= 4);
                    self.o.assert_in_boxes(&[], &t);
                } else {
                    assert!(t.iter().all(|&v| v == UNTOUCHED));
                }
            }
            6 => {
                let (s, t) = (point(u, dc)?, point(u, dp)?);
                let (mut m, mut v) = (UNTOUCHED, UNTOUCHED);
                let status = self.call(|o| unsafe {
                    // SAFETY: as above; `m` and `v` writable.
                    aces_predict(
                        o.ptr(),
                        s.as_ptr(),
                        s.len(),
                        t.as_ptr(),
                        t.len(),
                        &mut m,
                        &mut v,
                    )
                });
                if status == ACES_OK {
                    assert!(valid(&s, dc) && valid(&t, dp));
                    assert!(m.is_finite() && v.is_finite() && v >= 0.0, "{m} {v}");
                } else {
                    assert!(m == UNTOUCHED && v == UNTOUCHED);
                }
            }
            7 => {
                let mut h = core::mem::MaybeUninit::<aces_gp_hyperparameters>::uninit();
                // SAFETY: a live optimiser and a writable struct.
                let status =
                    self.call(|o| unsafe { aces_hyperparameters(o.ptr(), h.as_mut_ptr()) });
                if status == ACES_OK {
                    // SAFETY: written on OK.
                    let h = unsafe { h.assume_init() };
                    let used = &h.length_scales[..dc + dp];
                    for x in used.iter().chain([&h.signal_variance, &h.noise_variance]) {
                        assert!(x.is_finite() && *x > 0.0, "{h:?}");
                    }
                }
            }
            8 => {
                // A truncated or too small save refuses and changes nothing.
                let n = self.o.save().len();
                let mut buf = vec![0u8; n - 1];
                let mut written = 7usize;
                let status = self.call(|o| unsafe {
                    // SAFETY: `n - 1` writable bytes and a writable length.
                    aces_save(o.ptr(), buf.as_mut_ptr().cast(), n - 1, &mut written)
                });
                assert_eq!(status, ACES_ERR_BUFFER_TOO_SMALL);
                assert_eq!(written, 7);
            }
            _ => {
                // Resume: a fresh optimiser from the checkpoint continues
                // exactly as this one.
                let bytes = self.o.save();
                let mut copy = Opt::new(&self.o.config).unwrap();
                assert_eq!(copy.load(&bytes), ACES_OK);
                assert_eq!(copy.save(), bytes);
                if !self.full() {
                    let (mut s1, mut t1) = (vec![0.0; dc], vec![0.0; dp]);
                    let (mut s2, mut t2) = (vec![0.0; dc], vec![0.0; dp]);
                    let a = self.call(|o| o.select(&mut s1, &mut t1));
                    let b = copy.select(&mut s2, &mut t2);
                    assert_eq!(a, b);
                    assert_eq!((s1, t1), (s2, t2));
                    assert_eq!(copy.save(), self.o.save());
                }
            }
        }
        Ok(())
    }
}

fn run(data: &[u8]) -> Result<()> {
    let mut u = Unstructured::new(data);
    let c = random_config(&mut u)?;
    let capacity = c.capacity as usize;
    let mut shadow = Shadow {
        o: Opt::new(&c).unwrap(),
        trials: 0,
        failures: 0,
        capacity,
        last: None,
    };
    steps(&mut u, 24, |u| shadow.step(u))
}

fuzz_target!(|data: &[u8]| {
    let _ = run(data);
});
