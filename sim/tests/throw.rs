//! The throwing environment: determinism, input checks, failures reported
//! as errors, the reward's parts, and coverage of the target area.

use std::f64::consts::FRAC_PI_2;

use sim::throw::{
    COMPI_XML, CONTEXT_BOUNDS, ModelSource, PARAMETER_BOUNDS, ThrowConfig, ThrowEnvironment,
    ThrowError, VelocityPenalty,
};

fn env() -> ThrowEnvironment {
    ThrowEnvironment::compi().unwrap()
}

fn with_model(xml: String) -> Result<ThrowEnvironment, ThrowError> {
    ThrowEnvironment::new(ThrowConfig {
        model: ModelSource::Xml(xml),
        ..ThrowConfig::default()
    })
}

#[test]
fn the_same_throw_gives_bit_identical_results_in_one_and_in_two_environments() {
    let (mut a, mut b) = (env(), env());
    let (s, theta) = ([1.7, -0.4], [0.9, -0.5]);
    let first = a.throw(&s, &theta).unwrap();
    // A different throw in between must leave no trace (weld, warm start).
    a.throw(&[2.4, 0.9], &[0.45, 1.5]).unwrap();
    let again = a.throw(&s, &theta).unwrap();
    let other = b.throw(&s, &theta).unwrap();
    for o in [again, other] {
        assert_eq!(o.reward.to_bits(), first.reward.to_bits());
        assert_eq!(
            o.landing.point[0].to_bits(),
            first.landing.point[0].to_bits()
        );
        assert_eq!(
            o.landing.point[1].to_bits(),
            first.landing.point[1].to_bits()
        );
        assert_eq!(
            o.landing.velocity_sum.to_bits(),
            first.landing.velocity_sum.to_bits()
        );
    }
}

#[test]
fn environments_run_in_parallel_threads_with_the_same_results() {
    fn is_send<T: Send>() {}
    is_send::<ThrowEnvironment>();
    let theta = [1.3, 0.7];
    let here = env().landing_point(&theta).unwrap();
    let there = std::thread::spawn(move || env().landing_point(&theta).unwrap())
        .join()
        .unwrap();
    assert_eq!(here, there);
}

#[test]
fn invalid_inputs_are_errors_and_leave_the_environment_as_it_was() {
    let mut e = env();
    let before = e.throw(&[1.5, 0.2], &[1.0, 0.3]).unwrap();
    let bad: [([f64; 2], [f64; 2]); 8] = [
        ([f64::NAN, 0.0], [1.0, 0.0]),
        ([1.5, f64::INFINITY], [1.0, 0.0]),
        ([1.5, 0.0], [f64::NAN, 0.0]),
        ([1.5, 0.0], [1.0, f64::NEG_INFINITY]),
        ([0.99, 0.0], [1.0, 0.0]),
        ([1.5, 1.01], [1.0, 0.0]),
        ([1.5, 0.0], [0.39, 0.0]),
        ([1.5, 0.0], [1.0, FRAC_PI_2 + 1e-9]),
    ];
    for (s, theta) in bad {
        let err = e.throw(&s, &theta).unwrap_err();
        assert!(
            matches!(
                err,
                ThrowError::NonFinite(_) | ThrowError::OutOfBounds { .. }
            ),
            "{s:?} {theta:?}: {err:?}"
        );
    }
    assert!(matches!(
        e.landing_point(&[2.5, 0.0]),
        Err(ThrowError::OutOfBounds {
            input: "parameters",
            index: 0,
            ..
        })
    ));
    let after = e.throw(&[1.5, 0.2], &[1.0, 0.3]).unwrap();
    assert_eq!(after, before);
}

#[test]
fn the_bounds_are_the_papers() {
    let e = env();
    assert_eq!(e.context_bounds(), [[1.0, 2.5], [-1.0, 1.0]]);
    assert_eq!(e.parameter_bounds(), [[0.4, 2.0], [-FRAC_PI_2, FRAC_PI_2]]);
    assert_eq!(CONTEXT_BOUNDS, e.context_bounds());
    assert_eq!(PARAMETER_BOUNDS, e.parameter_bounds());
}

#[test]
fn the_reward_is_minus_the_squared_miss_minus_the_weighted_velocity_sum() {
    let mut e = env();
    let theta = [0.8, -0.6];
    let landing = e.landing_point(&theta).unwrap();
    for s in [[1.0, -1.0], [2.5, 1.0], [1.8, 0.0]] {
        let o = e.throw(&s, &theta).unwrap();
        // The landing point does not depend on the target.
        assert_eq!(o.landing, landing);
        let miss = (s[0] - landing.point[0]).powi(2) + (s[1] - landing.point[1]).powi(2);
        assert_eq!(o.distance_term, -miss);
        assert_eq!(o.velocity_term, -0.01 * landing.velocity_sum);
        assert_eq!(o.reward, o.distance_term + o.velocity_term);
    }
}

#[test]
fn the_ball_is_released_at_half_the_execution_time() {
    let mut e = env();
    for tau in [0.4, 0.7351, 2.0] {
        let l = e.landing_point(&[tau, 0.0]).unwrap();
        // The first 1 ms step at or after τ/2.
        assert!(l.release_time >= 0.5 * tau - 1e-12 && l.release_time < 0.5 * tau + 0.001);
        assert!(l.landing_time > l.release_time);
    }
}

#[test]
fn longer_throws_land_closer_and_g0_turns_them_by_half_its_angle() {
    // Monotone in τ (a usable throw); the yaw at release is g0/2 because the
    // release comes halfway through the yaw joint's minimum-jerk motion.
    let mut e = env();
    let mut last = f64::INFINITY;
    for i in 0..=16 {
        let tau = 0.4 + 0.1 * i as f64;
        let p = e.landing_point(&[tau, 0.0]).unwrap().point;
        assert!(p[1].abs() < 1e-6, "straight ahead: {p:?}");
        assert!(p[0] < last, "tau {tau}: {} after {last}", p[0]);
        last = p[0];
    }
    for g0 in [-FRAC_PI_2, -0.6, 0.4, FRAC_PI_2] {
        let p = e.landing_point(&[1.0, g0]).unwrap().point;
        let angle = p[1].atan2(p[0]);
        assert!((angle - g0 / 2.0).abs() < 0.01, "g0 {g0}: angle {angle}");
    }
}

#[test]
fn the_position_servos_stay_below_their_force_limits() {
    // The limits in models/compi.xml, per joint (N m); the throws use at
    // most a third of them (measured peaks 24, 98, 60, 3, 26, 0.02).
    let limits = [250.0, 400.0, 250.0, 80.0, 80.0, 25.0];
    let mut e = env();
    for tau in [0.4, 2.0] {
        for g0 in [-FRAC_PI_2, 0.0, FRAC_PI_2] {
            let l = e.landing_point(&[tau, g0]).unwrap();
            for (j, (peak, limit)) in l.peak_servo_force.iter().zip(limits).enumerate() {
                assert!(*peak < 0.5 * limit, "tau {tau} g0 {g0} joint {j}: {peak}");
            }
        }
    }
}

fn velocity_sum(penalty: VelocityPenalty, theta: [f64; 2]) -> f64 {
    let config = ThrowConfig {
        velocity_penalty: penalty,
        ..ThrowConfig::default()
    };
    let mut e = ThrowEnvironment::new(config).unwrap();
    e.landing_point(&theta).unwrap().velocity_sum
}

#[test]
fn the_penalty_modes_sample_the_same_velocities_at_their_rates() {
    for theta in [[0.4, FRAC_PI_2], [1.0, 0.0], [2.0, -1.0]] {
        let physics = velocity_sum(VelocityPenalty::PhysicsSteps, theta);
        let control = velocity_sum(VelocityPenalty::ControlSteps, theta);
        let integral = velocity_sum(VelocityPenalty::Integral, theta);
        // ∫ v² dt by the rectangle rule is the physics-step sum times dt.
        assert!((integral - 0.001 * physics).abs() < 1e-12 * physics);
        // Every tenth sample of a smooth signal: a tenth of the sum, to 2 %.
        assert!((control / physics - 0.1).abs() < 0.002, "{theta:?}");
        // The servos track the minimum-jerk DMP, so ∫ v² dt is close to
        // its analytic value (10/7) Σ_j Δ_j²/τ (within 10 %: servo lag and
        // ringing).
        let [tau, g0] = theta;
        let analytic = 10.0 / 7.0 * (3.0 * 0.6f64.powi(2) + g0 * g0) / tau;
        assert!(
            (integral / analytic - 1.0).abs() < 0.1,
            "{theta:?}: {integral} vs {analytic}"
        );
    }
}

#[test]
fn a_simulation_that_blows_up_is_an_error() {
    // Velocity gain far beyond explicit Euler's stability limit at 1 ms.
    let xml = COMPI_XML.replace(r#"kv="250""#, r#"kv="1e8""#);
    let mut e = with_model(xml).unwrap();
    let err = e.throw(&[1.5, 0.0], &[1.0, 0.0]).unwrap_err();
    match err {
        // It diverges during the throw, not at the start.
        ThrowError::Unstable { time, .. } => assert!(time > 0.0 && time < 1.0, "{time}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_ball_that_never_lands_is_an_error() {
    let xml = COMPI_XML.replace(r#"gravity="0 0 -9.81""#, r#"gravity="0 0 0""#);
    let mut e = with_model(xml).unwrap();
    let err = e.throw(&[1.5, 0.0], &[1.0, 0.0]).unwrap_err();
    assert_eq!(err, ThrowError::NeverLanded { time_limit: 5.0 });
}

#[test]
fn a_bad_model_or_configuration_is_refused_with_the_reason() {
    match with_model("<mujoco><worldbody><bogus/></worldbody></mujoco>".into()) {
        Err(ThrowError::Model(e)) => assert!(e.to_string().contains("bogus"), "{e}"),
        other => panic!("{other:?}"),
    }
    let no_grip = COMPI_XML.replace(r#"name="grip""#, r#"name="hand""#);
    assert_eq!(
        with_model(no_grip).unwrap_err(),
        ThrowError::MissingElement("grip")
    );
    let bad = [
        (
            ThrowConfig {
                control_period: 0.0105,
                ..ThrowConfig::default()
            },
            "control_period",
        ),
        (
            ThrowConfig {
                release_fraction: 1.0,
                ..ThrowConfig::default()
            },
            "release_fraction",
        ),
        (
            ThrowConfig {
                time_limit: 1.5,
                ..ThrowConfig::default()
            },
            "time_limit",
        ),
        (
            ThrowConfig {
                parameter_bounds: [[0.0, 2.0], [-1.0, 1.0]],
                ..ThrowConfig::default()
            },
            "parameter_bounds",
        ),
        (
            ThrowConfig {
                context_bounds: [[1.0, f64::NAN], [-1.0, 1.0]],
                ..ThrowConfig::default()
            },
            "context_bounds",
        ),
    ];
    for (config, field) in bad {
        assert_eq!(
            ThrowEnvironment::new(config).unwrap_err(),
            ThrowError::InvalidConfig(field)
        );
    }
}

/// Landing points of an n × n sweep over the parameter box, with the
/// velocity sums.
fn sweep(n: usize) -> Vec<([f64; 2], f64)> {
    let mut e = env();
    let [[t_lo, t_hi], [g_lo, g_hi]] = PARAMETER_BOUNDS;
    let mut out = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            let tau = t_lo + (t_hi - t_lo) * i as f64 / (n - 1) as f64;
            let g0 = g_lo + (g_hi - g_lo) * j as f64 / (n - 1) as f64;
            let l = e.landing_point(&[tau, g0]).unwrap();
            out.push((l.point, l.velocity_sum));
        }
    }
    out
}

#[test]
fn a_41_by_41_sweep_of_the_parameters_reaches_the_whole_target_area() {
    let landings = sweep(41);
    let distances: Vec<f64> = landings.iter().map(|(p, _)| p[0].hypot(p[1])).collect();
    let nearest = distances.iter().copied().fold(f64::INFINITY, f64::min);
    let farthest = distances.iter().copied().fold(0.0, f64::max);
    // Every target on a 5 cm grid over [1, 2.5] × [−1, 1]: the distance to
    // the nearest landing point, and the best and worst reward there.
    let [[x_lo, x_hi], [y_lo, y_hi]] = CONTEXT_BOUNDS;
    let mut worst_gap: f64 = 0.0;
    let (mut best_lo, mut best_hi, mut worst) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for a in 0..=30 {
        for b in 0..=40 {
            let s = [
                x_lo + (x_hi - x_lo) * a as f64 / 30.0,
                y_lo + (y_hi - y_lo) * b as f64 / 40.0,
            ];
            let gap = landings
                .iter()
                .map(|(p, _)| (p[0] - s[0]).hypot(p[1] - s[1]))
                .fold(f64::INFINITY, f64::min);
            worst_gap = worst_gap.max(gap);
            let rewards = landings
                .iter()
                .map(|(p, v)| -((p[0] - s[0]).powi(2) + (p[1] - s[1]).powi(2)) - 0.01 * v);
            let best = rewards.clone().fold(f64::NEG_INFINITY, f64::max);
            best_lo = best_lo.min(best);
            best_hi = best_hi.max(best);
            worst = worst.min(rewards.fold(f64::INFINITY, f64::min));
        }
    }
    println!(
        "landing distance {nearest:.3}..{farthest:.3} m; coverage {worst_gap:.4} m; \
         best reward per target {best_lo:.3}..{best_hi:.3}; worst reward {worst:.3}"
    );
    // Measured: 0.77..4.25 m, coverage 0.091 m (worst at the far edge x =
    // 2.5, where the range changes fastest with τ; 0.060 m with 61 × 61).
    assert!(nearest < 0.8 && farthest > 4.0);
    assert!(
        worst_gap < 0.1,
        "a target is {worst_gap} m from every landing point"
    );
}
