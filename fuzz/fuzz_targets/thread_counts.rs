//! The same calls on an optimiser with one thread and on one with two to
//! four: every status, every output bit and every checkpoint agree (the
//! thread count is not part of the checkpoint), whatever the strategy,
//! kernel, refit rule, policy, sample precision, fit restarts and seed.
//! The selections of both are told back, so the runs go past the uniform
//! trials into the strategies' own choices; a resumption loads the
//! one-thread optimiser's checkpoint into a fresh many-thread one, which
//! then continues in step (a checkpoint moves between thread counts).
#![no_main]

use aces_ffi::aces_status::*;
use aces_ffi::*;
use aces_fuzz::{Opt, random_config, steps};
use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;

/// A point of the unit box (the boxes of `small_config`), bounds included.
fn point(u: &mut Unstructured, len: usize) -> Result<Vec<f64>> {
    (0..len)
        .map(|_| Ok(f64::from(u.arbitrary::<u8>()?) / 255.0))
        .collect()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The two optimisers, called alike.
struct Pair {
    one: Opt,
    many: Opt,
}

impl Pair {
    /// Calls `f` on both; the statuses and the outputs it returns agree.
    fn call(
        &mut self,
        mut f: impl FnMut(&mut Opt) -> (aces_status, Vec<f64>),
    ) -> (aces_status, Vec<f64>) {
        let (a, out_a) = f(&mut self.one);
        let (b, out_b) = f(&mut self.many);
        assert_ne!(a, ACES_ERR_PANIC);
        assert_eq!(a, b, "statuses differ");
        assert_eq!(bits(&out_a), bits(&out_b), "{out_a:?} vs {out_b:?}");
        (a, out_a)
    }

    fn tell(&mut self, s: &[f64], t: &[f64], reward: Option<f64>) {
        self.call(|o| {
            let status = match reward {
                Some(r) => o.tell(s, t, r),
                None => o.tell_failure(s, t),
            };
            (status, Vec::new())
        });
    }

    fn step(&mut self, u: &mut Unstructured) -> Result<()> {
        let (dc, dp) = self.one.dims();
        let reward = |u: &mut Unstructured| -> Result<Option<f64>> {
            Ok(match u.int_in_range(0..=7u8)? {
                0 => None,
                _ => Some(f64::from(u.int_in_range(-100..=100i8)?) / 10.0),
            })
        };
        match u.int_in_range(0..=4u8)? {
            0 | 1 => {
                let (status, chosen) = self.call(|o| {
                    let (mut s, mut t) = (vec![0.0; dc], vec![0.0; dp]);
                    let status = o.select(&mut s, &mut t);
                    (status, [s, t].concat())
                });
                if status == ACES_OK {
                    let r = reward(u)?;
                    let (s, t) = chosen.split_at(dc);
                    self.tell(s, t, r);
                }
            }
            2 => {
                let (s, t) = (point(u, dc)?, point(u, dp)?);
                let r = reward(u)?;
                self.tell(&s, &t, r);
            }
            3 => {
                let s = point(u, dc)?;
                let kind = u.int_in_range(0..=4u32)?;
                let params_call = u.ratio(1, 3)?;
                self.call(|o| {
                    let mut t = vec![0.0; dp];
                    // SAFETY: a live optimiser; arrays of their stated lengths.
                    let status = unsafe {
                        if params_call {
                            aces_select_params(o.ptr(), s.as_ptr(), dc, t.as_mut_ptr(), dp)
                        } else {
                            aces_policy_kind(o.ptr(), kind, s.as_ptr(), dc, t.as_mut_ptr(), dp)
                        }
                    };
                    (status, t)
                });
            }
            _ => {
                let mut resumed = Opt::new(&self.many.config).unwrap();
                assert_eq!(resumed.load(&self.one.save()), ACES_OK);
                self.many = resumed;
            }
        }
        assert_eq!(self.one.save(), self.many.save(), "checkpoints differ");
        Ok(())
    }
}

fn run(data: &[u8]) -> Result<()> {
    let mut u = Unstructured::new(data);
    let c = random_config(&mut u)?;
    let many = aces_config {
        threads: u.int_in_range(2..=4)?,
        ..c
    };
    let mut pair = Pair {
        one: Opt::new(&c).unwrap(),
        many: Opt::new(&many).unwrap(),
    };
    steps(&mut u, 16, |u| pair.step(u))
}

fuzz_target!(|data: &[u8]| {
    let _ = run(data);
});
