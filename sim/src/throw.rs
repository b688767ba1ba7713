//! The ball-throwing task of the ACES paper (Metzen 2015, section 4): the
//! arm COMPI, mounted at the origin 0.8 m above the ground, throws a ball at
//! a target s on the ground.
//!
//! - Context s = (x, y) ∈ [1, 2.5] m × [−1, 1] m, the target.
//! - Parameters θ = (τ, g0): τ ∈ [0.4, 2] s the execution time of a
//!   joint-space DMP ([`crate::dmp`], all weights zero) from the start angles
//!   (0, −0.3, −0.3, 0, −0.3, 0) to the goal (g0, 0.3, 0.3, 0, 0.3, 0);
//!   g0 ∈ [−π/2, π/2] is the final angle of the vertical yaw joint.
//! - The ball is released by switching its weld off at t = 0.5 τ, when the
//!   three pitch joints pass through upright at their fastest.
//! - Reward (paper, section 4): r = −‖s − b‖² − 0.01 Σ_t v_t², with b the
//!   point where the ball reaches the ground and v_t the six joint
//!   velocities during the DMP's execution (t < τ).
//!
//! Control: the DMP is integrated in 1 ms Euler steps and feeds its
//! position and velocity to the joint servos at every 1 ms physics step (a
//! 1 kHz servo loop). The velocity penalty samples the joint velocities at
//! a rate that is a documented choice, [`VelocityPenalty`].

use std::f64::consts::FRAC_PI_2;
use std::fmt;
use std::path::PathBuf;

use crate::dmp::Dmp;
use crate::mujoco::{Data, Model, MujocoError};

/// The number of arm joints.
pub const JOINTS: usize = 6;
/// The target area: x ∈ [1, 2.5] m (ahead), y ∈ [−1, 1] m (sideways).
pub const CONTEXT_BOUNDS: [[f64; 2]; 2] = [[1.0, 2.5], [-1.0, 1.0]];
/// τ ∈ [0.4, 2] s, g0 ∈ [−π/2, π/2] rad.
pub const PARAMETER_BOUNDS: [[f64; 2]; 2] = [[0.4, 2.0], [-FRAC_PI_2, FRAC_PI_2]];

/// The MJCF model of COMPI shipped with the crate (`models/compi.xml`).
pub const COMPI_XML: &str = include_str!("../models/compi.xml");

/// Names the environment needs in the model.
const ARM_JOINTS: [&str; JOINTS] = ["j1", "j2", "j3", "j4", "j5", "j6"];
const BALL_JOINT: &str = "ball";
const LAST_LINK: &str = "link6";
const TOOL_SITE: &str = "tool";
const GRIP: &str = "grip";

/// Where the MuJoCo model comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelSource {
    /// The shipped COMPI model, [`COMPI_XML`].
    Compi,
    /// An MJCF file.
    File(PathBuf),
    /// MJCF text.
    Xml(String),
}

/// How the penalty's Σ_t v_t² samples the joint velocities. The paper does
/// not say, and the choice sets the penalty's weight against the distance
/// term (docs/algorithm.md §8.3, for the throws of the parameter box):
///
/// - over 1 ms physics steps 0.01 Σ v² is 8–133 and swamps the squared
///   distance (at most about 10 m²);
/// - over 10 ms control steps it is 0.8–13: comparable to the distance
///   term and clearly context-dependent, the incommensurable rewards the
///   paper describes, so this is the default;
/// - as ∫ v² dt it is 0.008–0.13, nearly negligible.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VelocityPenalty {
    /// Σ over the control steps (every `control_period`, t = 0 included).
    #[default]
    ControlSteps,
    /// Σ over every physics step.
    PhysicsSteps,
    /// ∫ v² dt, by the left rectangle rule over the physics steps.
    Integral,
}

/// The environment's settings, validated once by [`ThrowEnvironment::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct ThrowConfig {
    pub model: ModelSource,
    /// Joint angles at the start of the throw (rad).
    pub start_angles: [f64; JOINTS],
    /// Joint angles at the DMP's goal; the first is replaced by g0.
    pub goal_angles: [f64; JOINTS],
    /// The weld is switched off at the first physics step at or after this
    /// fraction of τ. On the 1 ms grid the landing point jumps by under a
    /// millimetre where the release moves to the next step (measured 0.8 mm
    /// at τ ≈ 1 s), small against the 5 cm grid of the coverage check.
    pub release_fraction: f64,
    pub velocity_penalty: VelocityPenalty,
    /// Period of the control steps the penalty samples at (s); a whole
    /// number of physics steps.
    pub control_period: f64,
    /// Weight of the velocity penalty (paper: 0.01).
    pub penalty_weight: f64,
    /// Height of the ball's centre when it touches the ground: its radius.
    pub landing_height: f64,
    /// Simulated time by which the ball must have landed (s).
    pub time_limit: f64,
    pub context_bounds: [[f64; 2]; 2],
    pub parameter_bounds: [[f64; 2]; 2],
}

impl Default for ThrowConfig {
    fn default() -> Self {
        Self {
            model: ModelSource::Compi,
            start_angles: [0.0, -0.3, -0.3, 0.0, -0.3, 0.0],
            goal_angles: [0.0, 0.3, 0.3, 0.0, 0.3, 0.0],
            release_fraction: 0.5,
            velocity_penalty: VelocityPenalty::ControlSteps,
            control_period: 0.01,
            penalty_weight: 0.01,
            landing_height: 0.03,
            time_limit: 5.0,
            context_bounds: CONTEXT_BOUNDS,
            parameter_bounds: PARAMETER_BOUNDS,
        }
    }
}

/// Why a throw (or building the environment) failed.
#[derive(Debug, Clone, PartialEq)]
pub enum ThrowError {
    /// A configuration field is invalid; its name.
    InvalidConfig(&'static str),
    /// MuJoCo refused: the loader's message, or a wrapper error.
    Model(MujocoError),
    /// The model lacks a named element the throw needs.
    MissingElement(&'static str),
    /// An input is NaN or infinite (`"context"` or `"parameters"`).
    NonFinite(&'static str),
    /// Coordinate `index` of an input lies outside its bounds.
    OutOfBounds {
        input: &'static str,
        index: usize,
        value: f64,
    },
    /// The ball had not reached the ground by the time limit.
    NeverLanded { time_limit: f64 },
    /// The simulation blew up: a MuJoCo warning or a non-finite state.
    Unstable { time: f64, reason: String },
}

impl fmt::Display for ThrowError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ThrowError::InvalidConfig(field) => write!(f, "invalid configuration field `{field}`"),
            ThrowError::Model(e) => write!(f, "model: {e}"),
            ThrowError::MissingElement(name) => write!(f, "the model has no `{name}`"),
            ThrowError::NonFinite(input) => write!(f, "{input} is NaN or infinite"),
            ThrowError::OutOfBounds {
                input,
                index,
                value,
            } => write!(f, "{input}[{index}] = {value} lies outside its bounds"),
            ThrowError::NeverLanded { time_limit } => {
                write!(f, "the ball did not land within {time_limit} s")
            }
            ThrowError::Unstable { time, reason } => {
                write!(f, "simulation unstable at t = {time} s: {reason}")
            }
        }
    }
}

impl std::error::Error for ThrowError {}

/// Where a throw lands and what it cost, independent of the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landing {
    /// b: the ball's centre (x, y) where it comes down to `landing_height`,
    /// interpolated linearly within the physics step.
    pub point: [f64; 2],
    /// Σ_t v_t² (or ∫ v² dt) as configured, over t < τ.
    pub velocity_sum: f64,
    /// When the weld was switched off (s).
    pub release_time: f64,
    /// When the ball reached the ground (s).
    pub landing_time: f64,
    /// Largest |force| of each joint's position servo during the throw
    /// (N m), to see how far the model's force limits are.
    pub peak_servo_force: [f64; JOINTS],
}

/// The result of one throw at a target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    pub landing: Landing,
    /// −‖s − b‖².
    pub distance_term: f64,
    /// −w Σ_t v_t², w the penalty weight.
    pub velocity_term: f64,
    /// r = distance_term + velocity_term.
    pub reward: f64,
}

/// One simulated COMPI with its own MuJoCo model (the weld switch lives in
/// the model in MuJoCo 2.2.2), so each thread owns one environment.
#[derive(Debug)]
pub struct ThrowEnvironment {
    config: ThrowConfig,
    model: Model,
    data: Data,
    arm_qpos: [usize; JOINTS],
    arm_dof: [usize; JOINTS],
    ball_qpos: usize,
    last_link: usize,
    tool: usize,
    grip: usize,
    steps_per_control: u64,
}

fn finite_box(b: &[[f64; 2]; 2]) -> bool {
    b.iter()
        .all(|[lo, hi]| lo.is_finite() && hi.is_finite() && lo <= hi)
}

impl ThrowEnvironment {
    /// Loads the model and checks the configuration against it.
    pub fn new(config: ThrowConfig) -> Result<Self, ThrowError> {
        let model = match &config.model {
            ModelSource::Compi => Model::from_xml_str(COMPI_XML),
            ModelSource::File(path) => Model::from_xml_file(path),
            ModelSource::Xml(xml) => Model::from_xml_str(xml),
        }
        .map_err(ThrowError::Model)?;

        let angles_ok = config
            .start_angles
            .iter()
            .chain(&config.goal_angles)
            .all(|a| a.is_finite());
        if !angles_ok {
            return Err(ThrowError::InvalidConfig("start_angles/goal_angles"));
        }
        if !(config.release_fraction > 0.0 && config.release_fraction < 1.0) {
            return Err(ThrowError::InvalidConfig("release_fraction"));
        }
        if !(config.penalty_weight.is_finite() && config.penalty_weight >= 0.0) {
            return Err(ThrowError::InvalidConfig("penalty_weight"));
        }
        if !(config.landing_height.is_finite() && config.landing_height >= 0.0) {
            return Err(ThrowError::InvalidConfig("landing_height"));
        }
        if !finite_box(&config.context_bounds) {
            return Err(ThrowError::InvalidConfig("context_bounds"));
        }
        let [[tau_lo, tau_hi], _] = config.parameter_bounds;
        if !finite_box(&config.parameter_bounds) || tau_lo <= 0.0 {
            return Err(ThrowError::InvalidConfig("parameter_bounds"));
        }
        if !(config.time_limit.is_finite() && config.time_limit > tau_hi) {
            return Err(ThrowError::InvalidConfig("time_limit"));
        }
        let dt = model.timestep();
        if !(dt.is_finite() && dt > 0.0 && tau_lo >= 2.0 * dt.max(0.001)) {
            return Err(ThrowError::InvalidConfig("model timestep"));
        }
        let ratio = config.control_period / dt;
        let steps_per_control = ratio.round();
        if !(steps_per_control >= 1.0 && (ratio - steps_per_control).abs() < 1e-9) {
            return Err(ThrowError::InvalidConfig("control_period"));
        }

        let mut arm_qpos = [0; JOINTS];
        let mut arm_dof = [0; JOINTS];
        for (j, name) in ARM_JOINTS.iter().enumerate() {
            let id = model.joint(name).ok_or(ThrowError::MissingElement(name))?;
            arm_qpos[j] = model.joint_qpos_address(id).map_err(ThrowError::Model)?;
            arm_dof[j] = model.joint_dof_address(id).map_err(ThrowError::Model)?;
        }
        let ball = model
            .joint(BALL_JOINT)
            .ok_or(ThrowError::MissingElement(BALL_JOINT))?;
        let ball_qpos = model.joint_qpos_address(ball).map_err(ThrowError::Model)?;
        if ball_qpos + 7 > model.nq() {
            return Err(ThrowError::MissingElement("ball free joint"));
        }
        if model.nu() != 2 * JOINTS {
            return Err(ThrowError::MissingElement(
                "12 actuators (6 position, 6 velocity servos)",
            ));
        }
        let last_link = model
            .body(LAST_LINK)
            .ok_or(ThrowError::MissingElement(LAST_LINK))?;
        let tool = model
            .site(TOOL_SITE)
            .ok_or(ThrowError::MissingElement(TOOL_SITE))?;
        let grip = model
            .equality(GRIP)
            .ok_or(ThrowError::MissingElement(GRIP))?;
        let data = Data::new(&model).map_err(ThrowError::Model)?;

        Ok(Self {
            config,
            model,
            data,
            arm_qpos,
            arm_dof,
            ball_qpos,
            last_link,
            tool,
            grip,
            steps_per_control: steps_per_control as u64,
        })
    }

    /// The environment with the default configuration (the paper's task).
    pub fn compi() -> Result<Self, ThrowError> {
        Self::new(ThrowConfig::default())
    }

    /// The configuration, as validated.
    pub fn config(&self) -> &ThrowConfig {
        &self.config
    }

    /// Bounds of the context (target), per coordinate [lo, hi].
    pub fn context_bounds(&self) -> [[f64; 2]; 2] {
        self.config.context_bounds
    }

    /// Bounds of the parameters (τ, g0), per coordinate [lo, hi].
    pub fn parameter_bounds(&self) -> [[f64; 2]; 2] {
        self.config.parameter_bounds
    }

    /// Throws at `context` with `params`: landing point, reward and its two
    /// terms. Inputs are checked before anything is simulated.
    pub fn throw(&mut self, context: &[f64; 2], params: &[f64; 2]) -> Result<Outcome, ThrowError> {
        check_input("context", context, &self.config.context_bounds)?;
        let landing = self.landing_point(params)?;
        let [dx, dy] = [context[0] - landing.point[0], context[1] - landing.point[1]];
        let distance_term = -(dx * dx + dy * dy);
        let velocity_term = -self.config.penalty_weight * landing.velocity_sum;
        Ok(Outcome {
            landing,
            distance_term,
            velocity_term,
            reward: distance_term + velocity_term,
        })
    }

    /// Simulates one throw with `params` = (τ, g0): where the ball lands and
    /// the velocity sum, both independent of the target.
    pub fn landing_point(&mut self, params: &[f64; 2]) -> Result<Landing, ThrowError> {
        check_input("parameters", params, &self.config.parameter_bounds)?;
        let [tau, g0] = *params;
        let dt = self.model.timestep();
        let mut goal = self.config.goal_angles;
        goal[0] = g0;
        let dmp = Dmp::new(self.config.start_angles, goal, tau, dt)
            .map_err(|_| ThrowError::InvalidConfig("parameter_bounds"))?;
        self.start_pose()?;

        let release_step = step_at_or_after(self.config.release_fraction * tau, dt);
        let penalty_steps = step_at_or_after(tau, dt);
        let mut state = dmp.initial_state();
        let mut velocity_sum = 0.0;
        let mut released = false;
        let mut release_time = 0.0;
        let mut landed: Option<([f64; 2], f64)> = None;
        let mut peak_servo_force = [0.0f64; JOINTS];

        let mut k: u64 = 0;
        loop {
            // Done once the ball is down and the penalty window is over.
            if let Some((point, landing_time)) = landed
                && k >= penalty_steps
            {
                return Ok(Landing {
                    point,
                    velocity_sum,
                    release_time,
                    landing_time,
                    peak_servo_force,
                });
            }
            let t = k as f64 * dt;
            if t > self.config.time_limit {
                return Err(ThrowError::NeverLanded {
                    time_limit: self.config.time_limit,
                });
            }
            let ctrl = self.data.ctrl_mut();
            ctrl[..JOINTS].copy_from_slice(&state.y);
            ctrl[JOINTS..].copy_from_slice(&state.yd);
            if k < penalty_steps {
                velocity_sum += self.penalty_sample(k, dt);
            }
            if k == release_step {
                self.model
                    .set_eq_active(self.grip, false)
                    .map_err(ThrowError::Model)?;
                released = true;
                release_time = t;
            }
            let before = self.ball_position();
            self.data.step(&self.model).map_err(|e| match e {
                MujocoError::Unstable { warning, time } => ThrowError::Unstable {
                    time,
                    reason: warning.to_string(),
                },
                other => ThrowError::Model(other),
            })?;
            dmp.step(&mut state);
            k += 1;
            for (peak, force) in peak_servo_force.iter_mut().zip(self.data.actuator_force()) {
                *peak = peak.max(force.abs());
            }

            let after = self.ball_position();
            if !after.iter().chain(self.data.qvel()).all(|v| v.is_finite()) {
                return Err(ThrowError::Unstable {
                    time: t,
                    reason: "non-finite state".into(),
                });
            }
            let h = self.config.landing_height;
            if released && landed.is_none() && after[2] <= h {
                // Linear interpolation to the crossing within this step.
                let s = if before[2] > after[2] {
                    ((before[2] - h) / (before[2] - after[2])).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let point = [
                    before[0] + s * (after[0] - before[0]),
                    before[1] + s * (after[1] - before[1]),
                ];
                landed = Some((point, t + s * dt));
            }
        }
    }

    /// Resets to the start angles at rest with the ball in the hand.
    fn start_pose(&mut self) -> Result<(), ThrowError> {
        self.model
            .set_eq_active(self.grip, true)
            .map_err(ThrowError::Model)?;
        self.data.reset(&self.model).map_err(ThrowError::Model)?;
        let start = self.config.start_angles;
        let qpos = self.data.qpos_mut();
        for (&adr, &angle) in self.arm_qpos.iter().zip(&start) {
            qpos[adr] = angle;
        }
        self.data.forward(&self.model).map_err(ThrowError::Model)?;
        // The weld's relative pose is the reference pose's: ball centre at
        // the tool point, orientation that of the last link.
        let position = self.data.site_xpos(self.tool).map_err(ThrowError::Model)?;
        let orientation = self.data.xquat(self.last_link).map_err(ThrowError::Model)?;
        let b = self.ball_qpos;
        let qpos = self.data.qpos_mut();
        qpos[b..b + 3].copy_from_slice(&position);
        qpos[b + 3..b + 7].copy_from_slice(&orientation);
        self.data.forward(&self.model).map_err(ThrowError::Model)
    }

    fn ball_position(&self) -> [f64; 3] {
        let q = self.data.qpos();
        [
            q[self.ball_qpos],
            q[self.ball_qpos + 1],
            q[self.ball_qpos + 2],
        ]
    }

    /// This physics step's contribution to the velocity sum.
    fn penalty_sample(&self, k: u64, dt: f64) -> f64 {
        let qvel = self.data.qvel();
        let v2: f64 = self.arm_dof.iter().map(|&i| qvel[i] * qvel[i]).sum();
        match self.config.velocity_penalty {
            VelocityPenalty::PhysicsSteps => v2,
            VelocityPenalty::ControlSteps if k.is_multiple_of(self.steps_per_control) => v2,
            VelocityPenalty::ControlSteps => 0.0,
            VelocityPenalty::Integral => v2 * dt,
        }
    }
}

/// The first step k with k dt ≥ t (a relative 10⁻⁹ slack absorbs rounding
/// in t/dt, so a time on the grid maps to its own step).
fn step_at_or_after(t: f64, dt: f64) -> u64 {
    ((t / dt) * (1.0 - 1e-9)).ceil() as u64
}

fn check_input(
    input: &'static str,
    values: &[f64; 2],
    bounds: &[[f64; 2]; 2],
) -> Result<(), ThrowError> {
    if !values.iter().all(|v| v.is_finite()) {
        return Err(ThrowError::NonFinite(input));
    }
    for (index, (&value, &[lo, hi])) in values.iter().zip(bounds).enumerate() {
        if value < lo || value > hi {
            return Err(ThrowError::OutOfBounds {
                input,
                index,
                value,
            });
        }
    }
    Ok(())
}
