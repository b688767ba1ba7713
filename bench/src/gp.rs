//! GP cases in 4-D at 50, 100 and 200 trials: one append (the n-th
//! observation), one prediction, one full hyperparameter fit with the
//! default restarts (`gp_fit`: warm start at the defaults + one random
//! restart, the engine's `Config::fit_restarts` = 1) and with the warm
//! start alone (`gp_fit_warm`: `fit_restarts` = 0).

use crate::{Filter, median, report, time_us};
use aces::gp::{Gp, GpConfig};
use aces::random::Rng;
use std::hint::black_box;

const DIM: usize = 4;
const LOWER: [f64; DIM] = [1.0, -1.0, 0.4, -1.5];
const UPPER: [f64; DIM] = [2.5, 1.0, 2.0, 1.5];

/// A smooth reward-like surface with noise, in user units.
fn observation(rng: &mut Rng) -> ([f64; DIM], f64) {
    let mut x = [0.0; DIM];
    for (i, xi) in x.iter_mut().enumerate() {
        *xi = rng.uniform_in(LOWER[i], UPPER[i]);
    }
    let y = -(x[0] - 1.5 * x[2]).powi(2) - 0.5 * (x[1] - x[3].sin()).powi(2)
        + 0.3 * (3.0 * x[2]).cos()
        + 0.01 * rng.normal();
    (x, y)
}

fn config(trials: usize) -> GpConfig {
    GpConfig::new(&LOWER, &UPPER, trials).expect("valid bench config")
}

/// A model holding `n` observations drawn from stream `stream`.
fn filled<'a>(c: &GpConfig, buf: &'a mut [f64], n: usize, stream: u64) -> Gp<'a> {
    let mut gp = Gp::new(c, buf).expect("buffer sized by required_len");
    let mut rng = Rng::new(1, stream);
    for _ in 0..n {
        let (x, y) = observation(&mut rng);
        gp.add(&x, y).expect("in-box observation");
    }
    gp
}

pub fn run(filter: &Filter) {
    for trials in filter.trials() {
        let c = config(trials);
        let len = Gp::required_len(&c).expect("valid bench config");
        if filter.wants("gp_append") {
            let mut buf = vec![0.0; len];
            let mut rng = Rng::new(2, 0);
            let times = (0..101)
                .map(|_| {
                    let mut gp = filled(&c, &mut buf, trials - 1, 0);
                    let (x, y) = observation(&mut rng);
                    time_us(|| gp.add(black_box(&x), black_box(y)).expect("room for one"))
                })
                .collect();
            report("gp_append", trials, median(times));
        }
        if filter.wants("gp_predict") {
            let mut buf = vec![0.0; len];
            let gp = filled(&c, &mut buf, trials, 0);
            let mut scratch = vec![0.0; trials];
            let mut rng = Rng::new(3, 0);
            let times = (0..2001)
                .map(|_| {
                    let (x, _) = observation(&mut rng);
                    time_us(|| {
                        gp.predict(black_box(&x), &mut scratch)
                            .expect("in-box point")
                    })
                })
                .collect();
            report("gp_predict", trials, median(times));
        }
        for (name, restarts) in [("gp_fit", 1), ("gp_fit_warm", 0)] {
            if !filter.wants(name) {
                continue;
            }
            let mut c = c;
            c.fit.restarts = restarts;
            let mut buf = vec![0.0; len];
            let mut work = vec![0.0; Gp::fit_work_len(&c)];
            let reps = if trials > 100 { 11 } else { 21 };
            let times = (0..reps)
                .map(|seed| {
                    let mut gp = filled(&c, &mut buf, trials, 0);
                    time_us(|| gp.fit(seed, 0, &mut work).expect("fit"))
                })
                .collect();
            report(name, trials, median(times));
        }
    }
}
