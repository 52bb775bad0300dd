//! Robot dynamics: thrust accelerates the mass plus added mass, drag sets
//! the terminal velocity, a current drifts an idle robot, the actuators
//! respect their delay.

use pipetrack_common::LEG_COUNT;
use pipetrack_motion::{Mixer, PlanarWrench};
use pipetrack_sim::{Robot, RobotPhysics, RobotState};

/// Physics with instantaneous actuators (no delay, 1 ms thrust lag, fast joints).
fn quick() -> RobotPhysics {
    RobotPhysics {
        actuator_delay_s: 0.0,
        thrust_time_constant_s: 1e-3,
        joint_speed_rad_s: 1e4,
        ..RobotPhysics::default()
    }
}

/// Leg setpoints producing body force (fx, fy) and moment mz.
fn legs(p: &RobotPhysics, fx: f64, fy: f64, mz: f64) -> [pipetrack_common::LegSetpoint; LEG_COUNT] {
    let m = Mixer::new(p.legs.clone()).unwrap();
    let out = m.allocate(&PlanarWrench {
        fx_n: fx,
        fy_n: fy,
        mz_nm: mz,
    });
    assert_eq!(out.scale, 1.0);
    out.legs
}

fn at(x: f64, y: f64, heading_deg: f64) -> RobotState {
    RobotState {
        x,
        y,
        heading_rad: heading_deg.to_radians(),
        ..RobotState::default()
    }
}

#[test]
fn thrust_accelerates_mass_plus_added_mass_along_the_heading() {
    let p = quick();
    let mut r = Robot::new(p.clone(), at(0.0, 0.0, 30.0), None).unwrap();
    r.command(legs(&p, 1.0, 0.0, 0.0), 0.0);
    r.advance_to(0.2, [0.0, 0.0]);
    let s = *r.state();
    let v = s.vx.hypot(s.vy);
    // a = F/(m + m_a) = 1/33.6; drag at ≤ 6 mm/s is < 2 % of the thrust.
    let want = 0.2 / (p.mass_kg + p.added_mass_kg);
    assert!((v - want).abs() / want < 0.03, "v {v} want {want}");
    assert!((s.vy.atan2(s.vx).to_degrees() - 30.0).abs() < 0.1);
    let (surge, sway) = s.body_velocity();
    assert!(surge > 0.0 && sway.abs() < 1e-6);
    // Sway to the right moves the robot toward its +y.
    let mut r = Robot::new(p.clone(), at(0.0, 0.0, 0.0), None).unwrap();
    r.command(legs(&p, 0.0, 1.0, 0.0), 0.0);
    r.advance_to(0.5, [0.0, 0.0]);
    assert!(r.state().vy > 0.0 && r.state().vx.abs() < 1e-6);
}

#[test]
fn yaw_moment_accelerates_the_inertia() {
    let p = quick();
    let mut r = Robot::new(p.clone(), at(0.0, 0.0, 0.0), None).unwrap();
    r.command(legs(&p, 0.0, 0.0, 0.1), 0.0);
    r.advance_to(0.1, [0.0, 0.0]);
    let want = 0.1 * 0.1 / p.yaw_inertia_kg_m2;
    let got = r.state().yaw_rate;
    assert!((got - want).abs() / want < 0.05, "{got} vs {want}");
    // No translation from a pure moment.
    assert!(r.state().vx.abs() < 1e-9 && r.state().vy.abs() < 1e-9);
}

#[test]
fn drag_sets_the_terminal_velocity() {
    let p = quick();
    let mut r = Robot::new(p.clone(), at(0.0, 0.0, 0.0), None).unwrap();
    r.command(legs(&p, 1.0, 0.0, 0.0), 0.0);
    r.advance_to(120.0, [0.0, 0.0]);
    // D_l v + D_q v² = F.
    let (dl, dq) = (p.linear_drag_n_per_mps, p.quadratic_drag());
    let want = (-dl + (dl * dl + 4.0 * dq).sqrt()) / (2.0 * dq);
    let v = r.state().vx;
    assert!((v - want).abs() / want < 0.005, "v {v} want {want}");
    // ½ρC_dA for the 350 mm sphere.
    assert!((dq - 22.6).abs() < 0.1, "{dq}");
}

#[test]
fn a_current_drifts_an_idle_robot_with_the_water() {
    let p = quick();
    let mut r = Robot::new(p, at(1.0, 1.0, 0.0), None).unwrap();
    r.advance_to(300.0, [0.0, 0.05]);
    let s = *r.state();
    assert!((s.vy - 0.05).abs() < 0.002, "vy {}", s.vy);
    assert!(s.vx.abs() < 1e-9 && s.yaw_rate.abs() < 1e-9);
    assert!(s.y > 1.0 + 0.8 * 0.05 * 300.0 - 2.0, "y {}", s.y);
    // Pool walls stop it.
    let mut r = Robot::new(RobotPhysics::default(), at(1.0, 1.0, 0.0), Some([0.0, 0.0, 2.87, 2.01])).unwrap();
    r.advance_to(300.0, [0.0, 0.05]);
    assert!((r.state().y - (2.01 - 0.175)).abs() < 1e-9 && r.state().vy == 0.0);
}

#[test]
fn actuators_wait_for_the_delay_then_lag() {
    // Joints that move at once isolate the dead time and the thrust lag.
    let p = RobotPhysics {
        joint_speed_rad_s: 1e4,
        ..RobotPhysics::default()
    };
    let mut r = Robot::new(p.clone(), at(0.0, 0.0, 0.0), None).unwrap();
    r.command(legs(&p, 1.0, 0.0, 0.0), 0.0);
    r.advance_to(p.actuator_delay_s - 0.005, [0.0, 0.0]);
    assert_eq!(r.jet_wrench(), (0.0, 0.0, 0.0));
    // One thrust time constant after the delay: 1 − 1/e of the force.
    r.advance_to(p.actuator_delay_s + p.thrust_time_constant_s, [0.0, 0.0]);
    let (fx, _, _) = r.jet_wrench();
    assert!((fx - (1.0 - (-1f64).exp())).abs() < 0.02, "{fx}");
    // With the default servos the nozzles first have to swing round (surge
    // needs the front jets pitched back over their legs, 180° from neutral,
    // 0.6 s at 5.2 rad/s), so the force builds up later.
    let d = RobotPhysics::default();
    let mut r = Robot::new(d.clone(), at(0.0, 0.0, 0.0), None).unwrap();
    r.command(legs(&d, 1.0, 0.0, 0.0), 0.0);
    r.advance_to(d.actuator_delay_s + d.thrust_time_constant_s, [0.0, 0.0]);
    assert!(r.jet_wrench().0 < 0.3, "{:?}", r.jet_wrench());
    r.advance_to(3.0, [0.0, 0.0]);
    let (fx, fy, mz) = r.jet_wrench();
    assert!(
        (fx - 1.0).abs() < 1e-3 && fy.abs() < 1e-3 && mz.abs() < 1e-3,
        "{fx} {fy} {mz}"
    );
}
