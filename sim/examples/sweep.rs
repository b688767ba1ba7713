//! Measures the environment over an n × n sweep of the parameter box: time
//! per episode, landing distances and angles, penalty range.
//!
//! `cargo run --release -p sim --example sweep [n]` (default 41).

use std::time::Instant;

use sim::throw::{PARAMETER_BOUNDS, ThrowEnvironment};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = match std::env::args().nth(1) {
        Some(arg) => arg.parse()?,
        None => 41,
    };
    if n < 2 {
        return Err("n must be at least 2".into());
    }
    let mut env = ThrowEnvironment::compi()?;
    let [[t_lo, t_hi], [g_lo, g_hi]] = PARAMETER_BOUNDS;
    let (mut d_lo, mut d_hi) = (f64::INFINITY, 0.0f64);
    let (mut a_lo, mut a_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut p_lo, mut p_hi) = (f64::INFINITY, 0.0f64);
    let start = Instant::now();
    for i in 0..n {
        for j in 0..n {
            let tau = t_lo + (t_hi - t_lo) * i as f64 / (n - 1) as f64;
            let g0 = g_lo + (g_hi - g_lo) * j as f64 / (n - 1) as f64;
            let l = env.landing_point(&[tau, g0])?;
            let d = l.point[0].hypot(l.point[1]);
            let a = l.point[1].atan2(l.point[0]).to_degrees();
            let p = env.config().penalty_weight * l.velocity_sum;
            (d_lo, d_hi) = (d_lo.min(d), d_hi.max(d));
            (a_lo, a_hi) = (a_lo.min(a), a_hi.max(a));
            (p_lo, p_hi) = (p_lo.min(p), p_hi.max(p));
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    println!(
        "{n} x {n} episodes in {elapsed:.2} s: {:.2} ms per episode",
        1e3 * elapsed / (n * n) as f64
    );
    println!("landing distance {d_lo:.3} .. {d_hi:.3} m, angle {a_lo:.1} .. {a_hi:.1} deg");
    println!("velocity penalty w * sum v^2: {p_lo:.3} .. {p_hi:.3}");
    Ok(())
}
