//! The in-process plant: the `sim` world seen through the autopilot's `Plant` boundary. The state
//! estimate is the true state (as motion capture would report it), or that state some control
//! periods late (`latency`: a slow estimator or link); one control period is
//! `physics_hz / control_hz` physics steps with the RPMs held (zero-order hold). The HIL link in
//! flight presents the same boundary over UDP.

use flight::{Estimate, Plant, PlantError};
use nalgebra::Vector3;
use sim::World;
use std::collections::VecDeque;

/// A `sim::World` flown by the autopilot.
#[derive(Clone, Debug)]
pub struct SimPlant {
    pub world: World,
    /// Physics steps per control period (5 at 240/48 Hz).
    pub steps_per_control: u32,
    /// The estimate is this many control periods old.
    latency: usize,
    /// The true states of the last `latency` periods, oldest first.
    past: VecDeque<Estimate>,
}

impl SimPlant {
    pub fn new(world: World, control_hz: f64) -> Self {
        let ratio = world.params.physics_hz / control_hz;
        assert!(
            (ratio - ratio.round()).abs() < 1e-9 && ratio >= 1.0,
            "physics rate must be a whole multiple of the control rate"
        );
        SimPlant {
            world,
            steps_per_control: ratio.round() as u32,
            latency: 0,
            past: VecDeque::new(),
        }
    }

    /// Report the state `periods` control periods late from now on (0: the true state).
    pub fn set_latency(&mut self, periods: usize) {
        self.latency = periods;
        self.forget();
    }

    /// The vehicle was placed anew (`World::reset`): no earlier states to report.
    pub fn forget(&mut self) {
        self.past.clear();
    }

    /// The true state now.
    pub fn truth(&self) -> Estimate {
        let s = &self.world.state;
        Estimate {
            pos: s.pos,
            att: s.att,
            vel: s.vel,
            body_rates: s.body_rates,
            time: self.world.time(),
        }
    }

    fn remember(&mut self, before: Estimate) {
        if self.latency > 0 {
            self.past.push_back(before);
            while self.past.len() > self.latency {
                self.past.pop_front();
            }
        }
    }
}

impl Plant for SimPlant {
    fn estimate(&self) -> Estimate {
        match self.past.front() {
            // Late by `latency` periods once that many have passed (the first periods report the
            // start). The clock is the vehicle's own: the estimate carries its own time stamp.
            Some(old) if self.past.len() == self.latency => Estimate {
                time: self.world.time(),
                ..*old
            },
            _ if self.latency > 0 => Estimate {
                time: self.world.time(),
                ..self.past.front().copied().unwrap_or_else(|| self.truth())
            },
            _ => self.truth(),
        }
    }

    fn actuate(&mut self, rpm: &[f64; 4], trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError> {
        self.remember(self.truth());
        for _ in 0..self.steps_per_control {
            self.world.step(rpm);
            trace.push(self.world.state.pos);
        }
        Ok(())
    }

    fn coast(&mut self, trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError> {
        self.remember(self.truth());
        for _ in 0..self.steps_per_control {
            self.world.step_force_free();
            trace.push(self.world.state.pos);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    //! The autopilot's PID and executor flown on the real physics.
    use super::*;
    use flight::config::Config;
    use flight::{Action, Executor, Mode, Pid, Target};
    use sim::{Params, Wind};

    fn plant_at(start: Vector3<f64>, wind: Wind) -> SimPlant {
        SimPlant::new(World::new(Params::cf2x(), start, wind), 48.0)
    }

    fn pid() -> Pid {
        let c = Config::default();
        Pid::new(c.vehicle, c.pid, 1.0 / c.executor.control_hz)
    }

    /// Fly toward `target` for `seconds`; return the trajectory of control-rate positions.
    fn fly(
        plant: &mut SimPlant,
        pid: &mut Pid,
        target: &Target,
        seconds: f64,
    ) -> Vec<Vector3<f64>> {
        let mut trace = Vec::new();
        for _ in 0..(seconds * 48.0) as usize {
            let rpm = pid.control(&plant.estimate(), target);
            assert!(rpm.iter().all(|r| r.is_finite()));
            plant.actuate(&rpm, &mut trace).unwrap();
        }
        trace
    }

    #[test]
    fn half_metre_steps_in_z_and_x_settle_within_10_cm_inside_a_3_m_box() {
        for (start, goal) in [
            (Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.0, 0.0, 1.5)),
            (Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.5, 0.0, 1.0)),
            (Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.5)),
        ] {
            let mut plant = plant_at(start, Wind::Calm);
            let mut pid = pid();
            // Hover in place first so the step starts from flight (or take off from the floor).
            let trace = fly(&mut plant, &mut pid, &Target::hold(goal), 8.0);
            for p in &trace {
                assert!((p - start).amax() < 1.5, "left the 3 m box: {p:?}");
            }
            let end = plant.estimate().pos;
            assert!(
                (end - goal).norm() < 0.1,
                "{start:?} → {goal:?} ended at {end:?}"
            );
        }
    }

    #[test]
    fn the_flight_autopilot_takes_off_into_an_updraft_upright_and_holds_every_strong_wind() {
        let c = Config::flight();
        let hz = c.executor.control_hz;
        let winds = [
            Vector3::new(-0.137, 0.0, 0.148),
            Vector3::new(0.1, -0.083, 0.144),
            Vector3::new(0.15, 0.15, 0.15),
            Vector3::new(-0.15, 0.15, -0.15),
            Vector3::new(0.0, 0.12, 0.0),
        ];
        for w in winds {
            for start in [Vector3::zeros(), Vector3::new(0.0, 0.0, 1.0)] {
                let world = World::new(Params::cf2x(), start, Wind::Constant(w));
                let mut plant = SimPlant::new(world, hz);
                let mut pid = Pid::new(c.vehicle.clone(), c.pid.clone(), 1.0 / hz);
                let goal = Vector3::new(0.0, 0.0, 1.0);
                let mut trace = Vec::new();
                for _ in 0..(15.0 * hz) as usize {
                    let rpm = pid.control(&plant.estimate(), &Target::hold(goal));
                    plant.actuate(&rpm, &mut trace).unwrap();
                    let tilt = plant.estimate().att.to_rotation_matrix()[(2, 2)].acos();
                    assert!(
                        tilt < 85f64.to_radians(),
                        "{w:?} from {start:?}: tilted {tilt}"
                    );
                }
                let err = (plant.estimate().pos - goal).norm();
                assert!(err < 0.02, "{w:?} from {start:?}: {err} m off after 15 s");
            }
        }
    }

    #[test]
    fn integral_action_removes_steady_state_error_under_wind() {
        for axis in 0..3 {
            let mut f = Vector3::zeros();
            f[axis] = 0.05;
            let hold = Vector3::new(0.0, 0.0, 1.0);
            let mut plant = plant_at(hold, Wind::Constant(f));
            let mut pid = pid();
            fly(&mut plant, &mut pid, &Target::hold(hold), 60.0);
            let err = (plant.estimate().pos - hold).norm();
            assert!(err < 0.01, "wind on axis {axis}: steady-state error {err}");
        }
    }

    #[test]
    fn no_nan_for_any_target_in_the_geofence() {
        let mut pid = pid();
        for gx in [-3.0, 0.0, 3.0] {
            for gz in [0.0, 1.0, 3.0] {
                let mut plant = plant_at(Vector3::new(0.0, 0.0, 1.0), Wind::Calm);
                pid.reset();
                let trace = fly(
                    &mut plant,
                    &mut pid,
                    &Target::hold(Vector3::new(gx, -gx, gz)),
                    3.0,
                );
                assert!(trace.iter().all(|p| p.iter().all(|x| x.is_finite())));
            }
        }
    }

    #[test]
    fn reset_clears_the_integrators() {
        let mut plant = plant_at(
            Vector3::new(0.0, 0.0, 1.0),
            Wind::Constant(Vector3::x() * 0.05),
        );
        let mut pid = pid();
        fly(
            &mut plant,
            &mut pid,
            &Target::hold(Vector3::new(0.0, 0.0, 1.0)),
            2.0,
        );
        assert!(pid.integrals().0.norm() > 0.0);
        pid.reset();
        assert_eq!(pid.integrals(), (Vector3::zeros(), Vector3::zeros()));
    }

    #[test]
    fn closed_loop_action_arrives_and_open_loop_falls_short() {
        let cfg = Config::default().executor;
        let hover = Vector3::new(0.0, 0.0, 1.0);
        let settled = || {
            let mut plant = plant_at(hover, Wind::Calm);
            let mut pid = pid();
            fly(&mut plant, &mut pid, &Target::hold(hover), 3.0);
            (plant, pid)
        };

        // Speed 0 (a[3] = −1): the PID lands on p_t + Δ.
        let still = Action::from_raw(&[1.0, 0.0, 1.0, -1.0], &cfg);
        let (mut plant, mut pid) = settled();
        let mut closed = Executor::new(cfg.clone(), Mode::ClosedLoop);
        let out = closed.execute(&mut plant, &mut pid, &still).unwrap();
        assert_eq!(out.control_steps, 96);
        assert!((out.duration_s - 2.0).abs() < 1e-9);
        assert_eq!(out.trajectory.len(), 1 + 96 * 5);
        assert!(
            out.error().norm() < 0.015,
            "closed loop error {:?}",
            out.error()
        );

        // Speed 0.25 m/s held for the whole 2 s (the paper's code): the velocity setpoint acts through
        // the D gain, so the vehicle settles past the target by v·Kd/Kp per axis.
        let moving = Action::from_raw(&[1.0, 0.0, 1.0, 0.0], &cfg);
        let (mut plant, mut pid) = settled();
        let out = closed.execute(&mut plant, &mut pid, &moving).unwrap();
        let g = Config::default().pid;
        let expect = Vector3::new(
            0.25 * g.d_for[0] / g.p_for[0],
            0.0,
            0.25 * g.d_for[2] / g.p_for[2],
        );
        assert!(
            (out.error() - expect).norm() < 0.02,
            "{:?} vs {expect:?}",
            out.error()
        );

        let (mut plant, mut pid) = settled();
        let mut open = Executor::new(cfg.clone(), Mode::OpenLoop);
        let out = open.execute(&mut plant, &mut pid, &still).unwrap();
        assert_eq!(out.control_steps, 1);
        assert!(
            out.error().norm() > 0.03,
            "one held PID output cannot cover 7 cm in 21 ms"
        );

        // Early exit: with a 2 cm tolerance the same action ends well before 2 s.
        let (mut plant, mut pid) = settled();
        let tol_cfg = flight::config::ExecutorConfig {
            arrival_tolerance_m: Some(0.02),
            ..cfg
        };
        let out = Executor::new(tol_cfg, Mode::ClosedLoop)
            .execute(&mut plant, &mut pid, &still)
            .unwrap();
        assert!(
            out.duration_s < 1.5 && out.error().norm() <= 0.02,
            "{out:?}"
        );
    }
}
