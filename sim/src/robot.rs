//! The robot: a 350 mm sphere at constant altitude with planar dynamics
//! (surge, sway, yaw), driven by leg setpoints through the mixer's inverse.
//!
//! # Model
//! World frame as in [`crate::scenario`] (x, y on the floor, z down). The
//! state is the position p, the velocity v (world frame), the heading ψ and
//! the yaw rate r. A sphere is isotropic: its rigid-body mass, its added mass
//! and its drag are the same in every horizontal direction, so the
//! translational equation can be written in the world frame without Coriolis
//! or Munk terms:
//!
//! ```text
//! (m + m_a) · dv/dt = R(ψ)·F_jets − (D_l + D_q·|v_r|) · v_r,   v_r = v − v_current
//! I_z · dr/dt       = M_jets − (N_l + N_q·|r|) · r
//! dp/dt = v,  dψ/dt = r
//! ```
//!
//! with D_q = ½ ρ C_d A (A = π D²/4, the sphere's frontal area). In a
//! uniform, steady current the added mass acts on the relative acceleration,
//! which equals dv/dt, and the pressure-gradient force of the current is
//! zero, so the current enters only through the drag.
//!
//! F_jets and M_jets are the planar part of
//! [`pipetrack_motion::Mixer::inverse`] applied to the legs' *actual* joint
//! angles and thrusts. The actuators follow the commanded setpoints after a
//! dead time (`actuator_delay_s`): each joint moves toward its setpoint at
//! most at `joint_speed_rad_s`, each jet's thrust follows with a first-order
//! lag (`thrust_time_constant_s`), clamped to [0, `max_thrust_n`]; joints are
//! clamped to the leg geometry's limits.
//!
//! Integration: semi-implicit Euler with a fixed step of at most `step_s`
//! (velocities first, then positions with the new velocities). In a pool the
//! sphere stays inside the walls: a step that would push its centre closer
//! than its radius to a wall is clamped there and the velocity into the wall
//! is zeroed.

use std::collections::VecDeque;

use pipetrack_common::config::InvalidConfig;
use pipetrack_common::{LegSetpoint, LEG_COUNT};
use pipetrack_motion::{Mixer, MixerConfig};
use serde::{Deserialize, Serialize};

/// The robot's physical constants: the `[physics]` section of a scenario.
/// Every field has a default; the reasoning behind each is in its doc.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotPhysics {
    /// Sphere diameter, metres. Default 0.35 (the robot's hull).
    pub diameter_m: f64,
    /// Water density, kg/m³. Default 1000 (fresh water in the pool; sea water
    /// is ≈1025, a 2.5 % difference that is below the uncertainty of the
    /// other constants).
    pub water_density_kg_m3: f64,
    /// Rigid-body mass, kg. Default 22.4: the sphere's volume is
    /// π/6·0.35³ = 22.4 L, and a robot trimmed neutrally buoyant weighs as
    /// much as the water it displaces (ρV = 22.4 kg).
    pub mass_kg: f64,
    /// Added mass in surge and sway, kg. Default 11.2: potential flow around
    /// a sphere gives exactly half the displaced mass, ½ρV, in every
    /// direction (the legs add a little more, neglected).
    pub added_mass_kg: f64,
    /// Yaw moment of inertia, kg·m². Default 0.30: a uniform sphere has
    /// ⅖mR² = 0.4·22.4·0.175² = 0.27; the legs and jets on the equator at
    /// 0.22 m add roughly 4·0.05 kg·0.22² ≈ 0.01, rounded up for the pumps and
    /// battery. A sphere turning in place displaces no water, so the added
    /// inertia in yaw is 0.
    pub yaw_inertia_kg_m2: f64,
    /// Drag coefficient of the sphere. Default 0.47: the subcritical value
    /// for a smooth sphere, valid for Re = vD/ν from about 10³ to 2·10⁵
    /// (0.02–0.5 m/s here: Re ≈ 7·10³–1.7·10⁵ with ν = 10⁻⁶ m²/s).
    /// Quadratic drag ½ρC_dA = 22.6 N/(m/s)²: 2.0 N at 0.3 m/s, the value
    /// the mixer's `surge_n_per_mps` = 7 linearises.
    pub drag_coefficient: f64,
    /// Linear drag in surge and sway, N/(m/s). Default 1.0: Stokes drag of
    /// the bare sphere (6πμR ≈ 0.003 N/(m/s)) is negligible, but the legs,
    /// nozzles and the boundary layer at the lowest speeds give small
    /// vehicles a linear term of the order of the quadratic one at
    /// 0.05 m/s (22.6·0.05 ≈ 1.1); it decides how a slow drift dies out.
    pub linear_drag_n_per_mps: f64,
    /// Linear yaw damping, N·m/(rad/s). Default 0.05: viscous torque on the
    /// rotating hull and legs at low rates (Stokes' 8πμR³ ≈ 10⁻⁴ for the bare
    /// sphere, the legs dominate).
    pub yaw_linear_drag_nm_per_radps: f64,
    /// Quadratic yaw damping, N·m/(rad/s)². Default 0.10: four legs and
    /// nozzles of about 4 × 10 cm (A ≈ 0.004 m², bluff-body C_d ≈ 1.2) at
    /// r = 0.22 m moving edgewise: 4·½ρC_dA·r³ ≈ 0.10.
    pub yaw_quadratic_drag_nm_per_radps2: f64,
    /// Dead time between a setpoint leaving the controller and the legs
    /// starting to act on it, seconds. Default 0.05: serial frame at 115 200
    /// baud (≈2 ms), the leg controller's servo update period (20 ms for hobby
    /// servos), and the pump's electrical response.
    pub actuator_delay_s: f64,
    /// Time constant of a jet's thrust following its setpoint, seconds.
    /// Default 0.15: a small pump motor and the water column in the nozzle
    /// spin up in a few tenths of a second.
    pub thrust_time_constant_s: f64,
    /// Top speed of the hip and nozzle joints, rad/s. Default 5.2 (0.2 s per
    /// 60°, a typical waterproof hobby servo under load).
    pub joint_speed_rad_s: f64,
    /// Largest thrust of one jet, newtons. Default 2.0 (the mixer's
    /// `max_thrust_n`; the commanded thrust is clamped to it).
    pub max_thrust_n: f64,
    /// Integration step, seconds. Default 0.001 (the fastest dynamics, the
    /// thrust lag and the drag at top speed, are ≥ 100 times slower).
    pub step_s: f64,
    /// Leg geometry (azimuths, radius, joint limits): the same data as the
    /// motion stage's `[motion.mixer]` section, so the two agree by default.
    pub legs: MixerConfig,
}

impl Default for RobotPhysics {
    fn default() -> Self {
        RobotPhysics {
            diameter_m: 0.35,
            water_density_kg_m3: 1000.0,
            mass_kg: 22.4,
            added_mass_kg: 11.2,
            yaw_inertia_kg_m2: 0.30,
            drag_coefficient: 0.47,
            linear_drag_n_per_mps: 1.0,
            yaw_linear_drag_nm_per_radps: 0.05,
            yaw_quadratic_drag_nm_per_radps2: 0.10,
            actuator_delay_s: 0.05,
            thrust_time_constant_s: 0.15,
            joint_speed_rad_s: 5.2,
            max_thrust_n: 2.0,
            step_s: 0.001,
            legs: MixerConfig::default(),
        }
    }
}

impl RobotPhysics {
    /// Checks the constants: diameter, density, masses, inertia, drag
    /// coefficient, thrust limit, time constant, joint speed and step finite
    /// and > 0; the linear/yaw damping terms and the delay finite and ≥ 0;
    /// `step_s` ≤ 0.01; the leg geometry ([`Mixer::new`], keys
    /// `physics.legs.*` reported as the mixer names them). First failure wins.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        for (name, v) in [
            ("physics.diameter_m", self.diameter_m),
            ("physics.water_density_kg_m3", self.water_density_kg_m3),
            ("physics.mass_kg", self.mass_kg),
            ("physics.added_mass_kg", self.added_mass_kg),
            ("physics.yaw_inertia_kg_m2", self.yaw_inertia_kg_m2),
            ("physics.drag_coefficient", self.drag_coefficient),
            ("physics.thrust_time_constant_s", self.thrust_time_constant_s),
            ("physics.joint_speed_rad_s", self.joint_speed_rad_s),
            ("physics.max_thrust_n", self.max_thrust_n),
            ("physics.step_s", self.step_s),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(InvalidConfig::new(name, format!("must be finite and > 0, got {v}")));
            }
        }
        for (name, v) in [
            ("physics.linear_drag_n_per_mps", self.linear_drag_n_per_mps),
            (
                "physics.yaw_linear_drag_nm_per_radps",
                self.yaw_linear_drag_nm_per_radps,
            ),
            (
                "physics.yaw_quadratic_drag_nm_per_radps2",
                self.yaw_quadratic_drag_nm_per_radps2,
            ),
            ("physics.actuator_delay_s", self.actuator_delay_s),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(InvalidConfig::new(name, format!("must be finite and ≥ 0, got {v}")));
            }
        }
        if self.step_s > 0.01 {
            return Err(InvalidConfig::new("physics.step_s", "must be ≤ 0.01 s"));
        }
        Mixer::new(self.legs.clone()).map_err(|e| {
            let field = match e.field {
                "motion.mixer.leg_azimuths_deg" => "physics.legs.leg_azimuths_deg",
                "motion.mixer.leg_radius_m" => "physics.legs.leg_radius_m",
                "motion.mixer.max_thrust_n" => "physics.legs.max_thrust_n",
                "motion.mixer.hip_yaw_limits_deg" => "physics.legs.hip_yaw_limits_deg",
                "motion.mixer.nozzle_pitch_limits_deg" => "physics.legs.nozzle_pitch_limits_deg",
                _ => "physics.legs",
            };
            InvalidConfig::new(field, e.reason)
        })?;
        Ok(())
    }

    /// Quadratic drag ½ρC_dA, N/(m/s)².
    pub fn quadratic_drag(&self) -> f64 {
        let r = 0.5 * self.diameter_m;
        0.5 * self.water_density_kg_m3 * self.drag_coefficient * std::f64::consts::PI * r * r
    }
}

/// The robot's kinematic state, world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RobotState {
    /// Position of the sphere's centre, metres.
    pub x: f64,
    /// Position, metres.
    pub y: f64,
    /// Heading, radians from +x toward +y (unwrapped: it accumulates turns).
    pub heading_rad: f64,
    /// Velocity, world frame, m/s.
    pub vx: f64,
    /// Velocity, world frame, m/s.
    pub vy: f64,
    /// Yaw rate, rad/s, + turning right.
    pub yaw_rate: f64,
}

impl RobotState {
    /// Velocity in the body frame (surge forward, sway right), m/s.
    pub fn body_velocity(&self) -> (f64, f64) {
        let (s, c) = self.heading_rad.sin_cos();
        (c * self.vx + s * self.vy, -s * self.vx + c * self.vy)
    }
}

/// Axis-aligned walls the sphere stays inside: [x_min, y_min, x_max, y_max].
pub type Walls = [f64; 4];

/// The robot: physics, actuator state and kinematic state.
#[derive(Clone, Debug)]
pub struct Robot {
    phys: RobotPhysics,
    mixer: Mixer,
    state: RobotState,
    time_s: f64,
    /// Commanded setpoints waiting for the dead time: (time they act, setpoints).
    pending: VecDeque<(f64, [LegSetpoint; LEG_COUNT])>,
    /// The setpoints the actuators are following.
    target: [LegSetpoint; LEG_COUNT],
    /// The actuators' actual joint angles and thrusts.
    actual: [LegSetpoint; LEG_COUNT],
    walls: Option<Walls>,
    hip: [f64; 2],
    pitch: [f64; 2],
}

impl Robot {
    /// A robot at rest in `state` (velocities as given), at time 0, jets off
    /// and legs neutral, kept inside `walls` if any.
    ///
    /// Errors: the first invalid constant ([`RobotPhysics::validate`]).
    pub fn new(phys: RobotPhysics, state: RobotState, walls: Option<Walls>) -> Result<Robot, InvalidConfig> {
        phys.validate()?;
        let mixer = Mixer::new(phys.legs.clone()).expect("validated");
        let neutral = mixer.neutral();
        Ok(Robot {
            hip: phys.legs.hip_yaw_limits_deg.map(f64::to_radians),
            pitch: phys.legs.nozzle_pitch_limits_deg.map(f64::to_radians),
            phys,
            mixer,
            state,
            time_s: 0.0,
            pending: VecDeque::with_capacity(16),
            target: neutral,
            actual: neutral,
            walls,
        })
    }

    /// The current state.
    pub fn state(&self) -> &RobotState {
        &self.state
    }

    /// The simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// The physical constants.
    pub fn physics(&self) -> &RobotPhysics {
        &self.phys
    }

    /// The legs' actual joint angles and thrusts.
    pub fn actual_legs(&self) -> &[LegSetpoint; LEG_COUNT] {
        &self.actual
    }

    /// Commands `legs`, issued at simulated time `issued_s`: they take effect
    /// at `issued_s + actuator_delay_s` (immediately if that has passed).
    /// Commands must be issued in time order; a later one supersedes an
    /// earlier one from the moment it takes effect.
    pub fn command(&mut self, legs: [LegSetpoint; LEG_COUNT], issued_s: f64) {
        self.pending.push_back((issued_s + self.phys.actuator_delay_s, legs));
    }

    /// The planar force (body frame, N) and yaw moment (N·m) the legs
    /// produce right now (the mixer's inverse on the actual leg state).
    pub fn jet_wrench(&self) -> (f64, f64, f64) {
        let w = self.mixer.inverse(&self.actual).planar();
        (w.fx_n, w.fy_n, w.mz_nm)
    }

    /// Advances the simulation to time `t_s` (no-op if it is not later) in
    /// equal steps of at most `step_s` under the uniform `current` (world
    /// x, y, m/s); the model is in the module docs.
    pub fn advance_to(&mut self, t_s: f64, current: [f64; 2]) {
        let span = t_s - self.time_s;
        if span <= 0.0 {
            return;
        }
        let n = (span / self.phys.step_s - 1e-9).ceil().max(1.0) as usize;
        let dt = span / n as f64;
        for _ in 0..n {
            self.step(dt, current);
        }
        self.time_s = t_s;
    }

    fn step(&mut self, dt: f64, current: [f64; 2]) {
        let t_end = self.time_s + dt;
        while let Some(&(t, legs)) = self.pending.front() {
            if t > t_end {
                break;
            }
            self.target = legs;
            self.pending.pop_front();
        }
        // Actuators.
        let p = &self.phys;
        let max_move = p.joint_speed_rad_s * dt;
        let k_thrust = 1.0 - (-dt / p.thrust_time_constant_s).exp();
        for (a, t) in self.actual.iter_mut().zip(&self.target) {
            let hip_t = (t.hip_yaw_rad as f64).clamp(self.hip[0], self.hip[1]);
            let pitch_t = (t.nozzle_pitch_rad as f64).clamp(self.pitch[0], self.pitch[1]);
            let thrust_t = (t.thrust_n as f64).clamp(0.0, p.max_thrust_n);
            let hip = a.hip_yaw_rad as f64;
            let pitch = a.nozzle_pitch_rad as f64;
            let thrust = a.thrust_n as f64;
            a.hip_yaw_rad = (hip + (hip_t - hip).clamp(-max_move, max_move)) as f32;
            a.nozzle_pitch_rad = (pitch + (pitch_t - pitch).clamp(-max_move, max_move)) as f32;
            a.thrust_n = (thrust + (thrust_t - thrust) * k_thrust) as f32;
        }
        let (fx, fy, mz) = self.jet_wrench();
        // Dynamics.
        let s = &mut self.state;
        let (sn, cs) = s.heading_rad.sin_cos();
        let (fwx, fwy) = (cs * fx - sn * fy, sn * fx + cs * fy);
        let (rvx, rvy) = (s.vx - current[0], s.vy - current[1]);
        let vr = rvx.hypot(rvy);
        let d = p.linear_drag_n_per_mps + p.quadratic_drag() * vr;
        let m = p.mass_kg + p.added_mass_kg;
        s.vx += dt * (fwx - d * rvx) / m;
        s.vy += dt * (fwy - d * rvy) / m;
        let dn = p.yaw_linear_drag_nm_per_radps + p.yaw_quadratic_drag_nm_per_radps2 * s.yaw_rate.abs();
        s.yaw_rate += dt * (mz - dn * s.yaw_rate) / p.yaw_inertia_kg_m2;
        s.x += dt * s.vx;
        s.y += dt * s.vy;
        s.heading_rad += dt * s.yaw_rate;
        if let Some([x0, y0, x1, y1]) = self.walls {
            let r = 0.5 * p.diameter_m;
            if s.x < x0 + r {
                s.x = x0 + r;
                s.vx = s.vx.max(0.0);
            }
            if s.x > x1 - r {
                s.x = x1 - r;
                s.vx = s.vx.min(0.0);
            }
            if s.y < y0 + r {
                s.y = y0 + r;
                s.vy = s.vy.max(0.0);
            }
            if s.y > y1 - r {
                s.y = y1 - r;
                s.vy = s.vy.min(0.0);
            }
        }
        self.time_s = t_end;
    }
}
