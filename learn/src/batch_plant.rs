//! The in-process plant for N drones at once: `sim::batch` seen through the autopilot's
//! `BatchPlant` boundary, as [`crate::sim_plant::SimPlant`] is for one. Each drone has its own
//! wind schedule and frame, RL-step index and clock (so drones that arrived early stop while the
//! others fly on); one control period is `physics_hz / control_hz` physics steps with the RPMs
//! held, and a force-free period ([`BatchPlant::coast`]) as many steps with no rotor or wind
//! force.

use flight::batch::{BatchPlant, Estimates};
use flight::PlantError;
use sim::batch::{self, Batch, Trig};
use sim::{Frame, Params, State, Wind};

/// N `sim` worlds flown by the batched executor.
#[derive(Clone, Debug)]
pub struct SimBatchPlant {
    pub params: Params,
    pub batch: Batch,
    pub winds: Vec<Wind>,
    /// The frame each drone's wind force is given in (`World::wind_frame`): a body-frame force
    /// turns with the drone, step by step.
    pub frames: Vec<Frame>,
    /// Each drone's RL-step index, for step-indexed wind schedules (the caller advances it).
    pub rl_steps: Vec<u64>,
    /// Physics steps each drone has taken since its reset.
    pub steps: Vec<u64>,
    pub steps_per_control: u32,
    pub trig: Trig,
    /// External forces: one set per physics step of a control period where a drone's wind
    /// changes within it, else one set.
    force: Vec<[Vec<f64>; 3]>,
    /// Rotor commands of a force-free period.
    stopped: [Vec<f64>; 4],
}

impl SimBatchPlant {
    /// One drone per `(start, wind)`, at rest.
    pub fn new(params: Params, starts: &[State], winds: Vec<Wind>, control_hz: f64) -> Self {
        assert_eq!(starts.len(), winds.len(), "one wind per drone");
        let ratio = params.physics_hz / control_hz;
        assert!(
            (ratio - ratio.round()).abs() < 1e-9 && ratio >= 1.0,
            "physics rate must be a whole multiple of the control rate"
        );
        let n = starts.len();
        let mut b = Batch::new(n);
        for (i, s) in starts.iter().enumerate() {
            b.set(i, s);
        }
        let padded = batch::padded(n);
        let zeros = || vec![0.0; padded];
        SimBatchPlant {
            params,
            batch: b,
            winds,
            frames: vec![Frame::World; n],
            rl_steps: vec![0; n],
            steps: vec![0; n],
            steps_per_control: ratio.round() as u32,
            trig: Trig::Poly,
            force: vec![std::array::from_fn(|_| zeros())],
            stopped: std::array::from_fn(|_| zeros()),
        }
    }

    /// Drone `i` back to `state` with its clock at zero (wind schedule and RL-step index kept,
    /// as `sim::World::reset`).
    pub fn reset(&mut self, i: usize, state: &State) {
        self.batch.set(i, state);
        self.steps[i] = 0;
    }

    fn time(&self, i: usize) -> f64 {
        self.steps[i] as f64 * self.params.dt()
    }

    /// Each drone's wind force `k` physics steps into the control period (a drone sitting out
    /// does not advance its clock) into force set `set`; a body-frame force turned by the
    /// drone's attitude now, as `World::wind_force` turns it.
    #[allow(clippy::needless_range_loop)] // i indexes clocks, winds, frames and force lanes
    fn fill_forces(&mut self, set: usize, k: u64, active: &[bool]) {
        let dt = self.params.dt();
        for i in 0..self.batch.len() {
            let t = (self.steps[i] + if active[i] { k } else { 0 }) as f64 * dt;
            let mut f = self.winds[i].force(t, self.rl_steps[i]);
            if self.frames[i] == Frame::Body {
                f = self.batch.get(i).att * f;
            }
            for a in 0..3 {
                self.force[set][a][i] = f[a];
            }
        }
    }
}

impl BatchPlant for SimBatchPlant {
    fn len(&self) -> usize {
        self.batch.len()
    }

    fn estimates(&self, out: &mut Estimates) {
        let b = &self.batch;
        for a in 0..3 {
            out.pos[a].copy_from_slice(&b.pos[a]);
            out.vel[a].copy_from_slice(&b.vel[a]);
            out.rates[a].copy_from_slice(&b.rates[a]);
        }
        for a in 0..4 {
            out.quat[a].copy_from_slice(&b.quat[a]);
        }
        for i in 0..b.len() {
            out.time[i] = self.time(i);
        }
    }

    fn actuate(&mut self, rpm: &[Vec<f64>; 4], active: &[bool]) -> Result<(), PlantError> {
        let consts = batch::StepConsts::new(&self.params, self.params.dt(), self.trig);
        let substeps = self.steps_per_control as usize;
        if self.frames.contains(&Frame::Body) {
            // A body-frame force depends on the attitude each step starts from: step by step.
            for k in 0..substeps {
                self.fill_forces(0, k as u64, active);
                batch::step_n(&consts, &mut self.batch, rpm, &self.force[..1], active, 1);
            }
        } else {
            // Only the time-driven schedules change within an RL step: they get a force per
            // physics step (what World::step would read at each), the others one per control
            // period.
            let per_step = self
                .winds
                .iter()
                .any(|w| matches!(w, Wind::Random { .. } | Wind::Piecewise { .. }));
            let sets = if per_step { substeps } else { 1 };
            let padded = self.force[0][0].len();
            self.force
                .resize_with(sets, || std::array::from_fn(|_| vec![0.0; padded]));
            for k in 0..sets {
                self.fill_forces(k, k as u64, active);
            }
            batch::step_n(
                &consts,
                &mut self.batch,
                rpm,
                &self.force[..sets],
                active,
                substeps,
            );
        }
        for (s, &a) in self.steps.iter_mut().zip(active) {
            *s += if a { substeps as u64 } else { 0 };
        }
        Ok(())
    }

    fn coast(&mut self) -> Result<(), PlantError> {
        let consts = batch::StepConsts::new(&self.params, self.params.dt(), self.trig);
        let substeps = self.steps_per_control as usize;
        let all = vec![true; self.batch.len()];
        for set in &mut self.force[..1] {
            set.iter_mut().for_each(|v| v.fill(0.0));
        }
        batch::step_n(
            &consts,
            &mut self.batch,
            &self.stopped,
            &self.force[..1],
            &all,
            substeps,
        );
        for s in &mut self.steps {
            *s += substeps as u64;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    //! The batched closed loop against the scalar one, drone by drone.
    use super::*;
    use crate::sim_plant::SimPlant;
    use flight::batch::{BatchExecutor, PidBatch};
    use flight::config::Config;
    use flight::{Action, Executor, Mode, Pid, Plant};
    use nalgebra::Vector3;
    use sim::World;

    fn starts_and_winds(n: usize) -> (Vec<State>, Vec<Wind>) {
        let starts = (0..n)
            .map(|i| {
                let f = i as f64;
                State::at_rest(Vector3::new(
                    (f * 0.7).sin(),
                    (f * 0.3).cos(),
                    if i % 4 == 0 { 0.0 } else { 1.0 },
                ))
            })
            .collect();
        let winds = (0..n)
            .map(|i| match i % 4 {
                0 => Wind::Calm,
                1 => Wind::Constant(Vector3::new(0.075, 0.075, 0.075)),
                2 => Wind::paper_training(),
                _ => Wind::random_steps(i as u64, 0.7),
            })
            .collect();
        (starts, winds)
    }

    fn action(i: usize, k: usize, cfg: &flight::config::ExecutorConfig) -> Action {
        let f = |m: usize| (((i * 7 + k * 13 + m * 5) as f64) * 0.61).sin();
        Action::from_raw(&[f(0), f(1), f(2), f(3)], cfg)
    }

    /// 21 drones (a ragged chunk), five actions each, under every kind of wind, for the paper's
    /// executor (48 Hz, the full 2 s), one with a 1 cm early exit, one with the PID at every
    /// physics step (240 Hz), the open loop, and the paper's code (PyBullet's damped rigid body
    /// at 50 Hz, the Euler-difference rate term, the force-free step, the wind in the body
    /// frame): with libm trig every outcome is the scalar executor's bit for bit; with the
    /// polynomial trig (the default) within 1e-9 m.
    #[test]
    fn batched_executor_flies_what_the_scalar_executor_flies() {
        let n = 21;
        let base = Config::default();
        let paper = Config::paper_code();
        let physical = (Params::cf2x(), base.pid.clone(), sim::Frame::World);
        let variants = [
            (base.executor.clone(), Mode::ClosedLoop, physical.clone()),
            (
                flight::config::ExecutorConfig {
                    arrival_tolerance_m: Some(0.01),
                    ..base.executor.clone()
                },
                Mode::ClosedLoop,
                physical.clone(),
            ),
            (
                flight::config::ExecutorConfig {
                    control_hz: 240.0,
                    ..base.executor.clone()
                },
                Mode::ClosedLoop,
                physical.clone(),
            ),
            (base.executor.clone(), Mode::OpenLoop, physical),
            (
                paper.executor.clone(),
                Mode::ClosedLoop,
                (
                    Params::cf2x_pybullet(50.0),
                    paper.pid.clone(),
                    sim::Frame::Body,
                ),
            ),
        ];
        for (cfg, mode, (params, gains, frame)) in variants {
            for trig in [Trig::Libm, Trig::Poly] {
                let (starts, winds) = starts_and_winds(n);
                let dt = 1.0 / cfg.control_hz;
                let mut plants: Vec<SimPlant> = (0..n)
                    .map(|i| {
                        let mut w = World::new(params.clone(), starts[i].pos, winds[i].clone());
                        w.state = starts[i];
                        w.wind_frame = frame;
                        SimPlant::new(w, cfg.control_hz)
                    })
                    .collect();
                let mut pids: Vec<Pid> = (0..n)
                    .map(|_| Pid::new(base.vehicle.clone(), gains.clone(), dt))
                    .collect();
                let mut exec = Executor::new(cfg.clone(), mode);
                let mut bplant = SimBatchPlant::new(params.clone(), &starts, winds, cfg.control_hz);
                bplant.trig = trig;
                bplant.frames = vec![frame; n];
                let mut bpid = PidBatch::new(base.vehicle.clone(), gains.clone(), dt, n);
                let mut bexec = BatchExecutor::new(cfg.clone(), mode, n);
                let mut worst = 0.0f64;
                for k in 0..5 {
                    let actions: Vec<Action> = (0..n).map(|i| action(i, k, &cfg)).collect();
                    let outs = bexec.execute(&mut bplant, &mut bpid, &actions).unwrap();
                    for i in 0..n {
                        let o = exec
                            .execute(&mut plants[i], &mut pids[i], &actions[i])
                            .unwrap();
                        plants[i].world.rl_step += 1;
                        bplant.rl_steps[i] += 1;
                        let b = &outs[i];
                        assert_eq!(
                            b.control_steps, o.control_steps,
                            "{mode:?} drone {i} action {k}"
                        );
                        assert_eq!(b.duration_s, o.duration_s);
                        let end = Vector3::from(b.end);
                        let e = (end - o.end).amax();
                        worst = worst.max(e);
                        if trig == Trig::Libm {
                            assert_eq!(
                                end, o.end,
                                "{mode:?} {} Hz drone {i} action {k}",
                                cfg.control_hz
                            );
                            assert_eq!(bplant.batch.get(i), plants[i].world.state);
                        } else {
                            assert!(e < 1e-9, "drone {i} action {k}: {e:e} m");
                        }
                        assert_eq!(Vector3::from(b.target), o.target);
                        assert_eq!(Vector3::from(b.start), o.start);
                        let est = plants[i].estimate();
                        assert_eq!(bplant.time(i), est.time);
                    }
                }
                println!(
                    "{mode:?} {} Hz tol {:?} {trig:?}: worst end difference {worst:e} m",
                    cfg.control_hz, cfg.arrival_tolerance_m
                );
            }
        }
    }
}
