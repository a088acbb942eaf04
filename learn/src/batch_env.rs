//! The quadrotor envs' batch engine: every env's RL step at once, its action flown through the
//! batched PID, executor and physics (`flight::batch`, [`SimBatchPlant`]) between the env's own
//! [`QuadEnv::begin_step`] and [`QuadEnv::finish_step`], so the observation, reward and episode
//! logic stay the scalar env's one function.
//!
//! The envs stay the owners of their state: before each batched action every env's world state,
//! clock, RL-step index, wind and PID integrators are copied into the batch, and after it back (a
//! few dozen numbers per env against the hundreds of physics steps an action runs). The physics
//! runs with libm's trigonometry ([`Trig::Libm`]), where the batched physics, PID and executor are
//! the scalar ones bit for bit, so a run's trajectories and weights are those of the scalar path
//! (tested here and in `ppo`).
//!
//! The envs are split into one group per rayon thread, each group one batch. Every profile flies
//! through it, the paper-code one too (PyBullet's damped rigid body, the Euler-difference rate
//! term, the force-free step after each action, the wind in the body frame, the integrators and
//! remembered angles kept across episodes). What it declines, and the envs then step one by one:
//! envs whose physics, autopilot or executor differ from each other.

use crate::batch_plant::SimBatchPlant;
use crate::env::{Env, QuadEnv, Step};
use crate::vec_env::BatchEngine;
use flight::batch::{BatchExecutor, PidBatch};
use flight::{Action, Outcome};
use nalgebra::Vector3;
use rayon::prelude::*;
use sim::batch::Trig;

/// One batch: the envs `envs[start..start + len]`.
struct Group {
    plant: SimBatchPlant,
    pid: PidBatch,
    exec: BatchExecutor,
    clock: Vec<u64>,
}

/// The batch engine of a set of [`QuadEnv`]s.
pub struct BatchedQuadEnvs {
    groups: Vec<Group>,
    /// Envs per group (the last may have fewer).
    per_group: usize,
}

impl BatchedQuadEnvs {
    /// The engine for `envs`, or `None` where the batched path cannot fly them (module docs).
    pub fn for_envs(envs: &[QuadEnv]) -> Option<Self> {
        let first = envs.first()?;
        let f = &first.cfg;
        let alike = envs.iter().all(|e| {
            let c = &e.cfg;
            // The flight profile's envs fly the autopilot's whole flight loop, one period at a
            // time; the batched physics does not model a weak motor.
            c.flight_loop.is_none()
                && c.physics.motor_gain.is_none()
                && c.physics == f.physics
                && c.mode == f.mode
                && c.autopilot.vehicle == f.autopilot.vehicle
                && c.autopilot.pid == f.autopilot.pid
                && c.autopilot.executor == f.autopilot.executor
                && e.stepper().executor.cfg == f.autopilot.executor
                && e.stepper().executor.mode == f.mode
        });
        if !alike || first.act_dim() != 4 {
            return None;
        }
        let threads = rayon::current_num_threads().clamp(1, envs.len());
        let per_group = envs.len().div_ceil(threads);
        let ap = &f.autopilot;
        let groups = envs
            .chunks(per_group)
            .map(|chunk| {
                let n = chunk.len();
                let starts: Vec<sim::State> = chunk.iter().map(|e| e.world().state).collect();
                let winds = chunk.iter().map(|e| e.world().wind.clone()).collect();
                let mut plant =
                    SimBatchPlant::new(f.physics.clone(), &starts, winds, ap.executor.control_hz);
                plant.trig = Trig::Libm;
                plant.frames = chunk.iter().map(|e| e.world().wind_frame).collect();
                Group {
                    plant,
                    pid: PidBatch::new(
                        ap.vehicle.clone(),
                        ap.pid.clone(),
                        1.0 / ap.executor.control_hz,
                        n,
                    ),
                    exec: BatchExecutor::new(ap.executor.clone(), f.mode, n),
                    clock: vec![0; n],
                }
            })
            .collect();
        Some(BatchedQuadEnvs { groups, per_group })
    }
}

impl Group {
    /// One RL step of `envs` (this group's) with `actions` `[len×4]`.
    fn step(&mut self, envs: &mut [QuadEnv], actions: &[f32]) -> Vec<Step> {
        let prepared: Vec<_> = envs
            .iter()
            .zip(actions.chunks_exact(4))
            .map(|(e, a)| e.begin_step(a))
            .collect();
        for (i, e) in envs.iter_mut().enumerate() {
            let (plant, stepper) = e.parts();
            let w = &plant.world;
            self.plant.batch.set(i, &w.state);
            self.plant.steps[i] = w.steps();
            self.clock[i] = w.steps();
            self.plant.rl_steps[i] = w.rl_step;
            if self.plant.winds[i] != w.wind {
                self.plant.winds[i] = w.wind.clone();
            }
            self.plant.frames[i] = w.wind_frame;
            let (ip, ia) = stepper.pid.integrals();
            let rpy = stepper.pid.last_rpy();
            for a in 0..3 {
                self.pid.i_pos[a][i] = ip[a];
                self.pid.i_att[a][i] = ia[a];
                self.pid.last_rpy[a][i] = rpy[a];
            }
        }
        let actions: Vec<Action> = prepared.iter().map(|p| p.action).collect();
        let outs = self
            .exec
            .execute(&mut self.plant, &mut self.pid, &actions)
            .expect("the in-process plant cannot fail");
        envs.iter_mut()
            .zip(prepared)
            .zip(outs)
            .enumerate()
            .map(|(i, ((e, p), o))| {
                let (plant, stepper) = e.parts();
                plant.world.state = self.plant.batch.get(i);
                plant
                    .world
                    .advance_clock(self.plant.steps[i] - self.clock[i]);
                let pick = |v: &[Vec<f64>; 3]| Vector3::new(v[0][i], v[1][i], v[2][i]);
                stepper
                    .pid
                    .set_integrals(pick(&self.pid.i_pos), pick(&self.pid.i_att));
                stepper.pid.set_last_rpy(pick(&self.pid.last_rpy));
                let outcome = Outcome {
                    start: o.start.into(),
                    target: o.target.into(),
                    end: o.end.into(),
                    duration_s: o.duration_s,
                    control_steps: o.control_steps,
                    trajectory: Vec::new(),
                };
                e.finish_step(p, outcome).0
            })
            .collect()
    }
}

impl BatchEngine<QuadEnv> for BatchedQuadEnvs {
    fn step(&mut self, envs: &mut [QuadEnv], actions: &[f32]) -> Option<Vec<Step>> {
        let n: usize = self.groups.iter().map(|g| g.pid.len()).sum();
        if envs.len() != n || actions.len() != 4 * n {
            return None;
        }
        let per = self.per_group;
        let steps: Vec<Vec<Step>> = self
            .groups
            .par_iter_mut()
            .zip(envs.par_chunks_mut(per))
            .zip(actions.par_chunks(4 * per))
            .map(|((g, e), a)| g.step(e, a))
            .collect();
        Some(steps.into_iter().flatten().collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Agent, EnvConfig};
    use crate::seeding::envs_from;
    use crate::vec_env::VecEnv;

    /// Seeded pseudo-random actions, some beyond [-1, 1].
    fn actions(n: usize, k: usize) -> Vec<f32> {
        (0..n * 4)
            .map(|j| (((j * 7 + k * 13) as f32) * 0.61).sin() * 1.3)
            .collect()
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// Step the same envs through the batch engine and one by one: every observation, reward,
    /// objective and end is the same bit for bit, across episode ends and resets (the paper's
    /// 102-step episodes with the training wind at seeded phases), with a ragged split of 7 envs
    /// over the threads. The flight task's envs fly the whole flight loop and are declined.
    #[test]
    fn the_batch_engine_steps_exactly_as_the_envs_do_one_by_one() {
        let flight = envs_from(Agent::Ser, &EnvConfig::flight(), None, 3, 4);
        assert!(
            !VecEnv::new(flight).unwrap().batched(),
            "the flight loop is flown one by one"
        );
        let cases = [
            (Agent::DistErr, EnvConfig::training(Agent::DistErr), 7, 230),
            (
                Agent::DistErr,
                EnvConfig::paper_code(Agent::DistErr),
                3,
                230,
            ),
            (Agent::Lstm, EnvConfig::paper_code(Agent::Lstm), 1, 110),
        ];
        for (agent, cfg, n, steps) in cases {
            let make = || envs_from(agent, &cfg, None, 3, n);
            let mut scalar = VecEnv::new(make()).unwrap();
            scalar.set_batched(false);
            let mut batched = VecEnv::new(make()).unwrap();
            // A lone env steps by itself unless asked.
            assert_eq!(batched.batched(), n > 1);
            batched.set_batched(true);
            assert!(batched.batched() && !scalar.batched());
            let mut ends = 0;
            for k in 0..steps {
                let a = actions(n, k);
                let (s, b) = (scalar.step(&a), batched.step(&a));
                assert_eq!(bits(&scalar.obs), bits(&batched.obs), "{agent:?} step {k}");
                for (x, y) in s.iter().zip(&b) {
                    assert_eq!(x.reward.to_bits(), y.reward.to_bits(), "step {k}");
                    assert_eq!(bits(&x.objectives), bits(&y.objectives));
                    assert_eq!(x.done, y.done);
                    assert_eq!(x.timeout_obs, y.timeout_obs);
                    ends += usize::from(x.done);
                }
            }
            for (x, y) in scalar.envs.iter().zip(&batched.envs) {
                assert_eq!(x.world().state, y.world().state);
                assert_eq!(x.world().steps(), y.world().steps());
                assert_eq!(x.stepper().pid.integrals(), y.stepper().pid.integrals());
            }
            assert!(ends > 0, "{agent:?}: some episodes ended and were reset");
        }
    }

    /// Same seed and env count, same weights: two PPO iterations on dist-err's envs (and one of
    /// recurrent PPO; and two on the paper-code profile's one env) through the batch engine and
    /// one by one end with the same parameters, Adam moments and RNG position.
    #[test]
    fn ppo_trains_the_same_weights_through_the_batch_engine() {
        use crate::learner::Learner;
        use crate::ppo::{Ppo, PpoConfig};
        use crate::recurrent_ppo::{RecurrentConfig, RecurrentPpo};
        let cfg = EnvConfig::training(Agent::DistErr);
        let envs = || envs_from(Agent::DistErr, &cfg, None, 1, 3);
        let ppo = PpoConfig {
            seed: 1,
            n_envs: 3,
            n_steps: 48,
            batch_size: 48,
            n_epochs: 2,
            ..PpoConfig::default()
        };
        let mlp = |cfg: &PpoConfig, envs: Vec<QuadEnv>, batched: bool| {
            let mut l = Ppo::new(cfg.clone(), envs).unwrap();
            l.set_batched(batched);
            assert_eq!(l.batched(), batched);
            l.iterate();
            l.iterate();
            l.save_state()
        };
        assert_eq!(mlp(&ppo, envs(), true), mlp(&ppo, envs(), false));
        let lstm = RecurrentConfig {
            ppo: PpoConfig {
                n_steps: 16,
                ..ppo.clone()
            },
            lstm_hidden: 8,
            bf16_recurrent: true,
        };
        let state = |batched: bool| {
            let mut l = RecurrentPpo::new(lstm.clone(), envs()).unwrap();
            l.set_batched(batched);
            l.iterate();
            l.save_state()
        };
        assert_eq!(state(true), state(false));
        // The paper-code profile: its one env, as its learner runs it.
        let paper = EnvConfig::paper_code(Agent::DistErr);
        let one = PpoConfig {
            n_envs: 1,
            n_steps: 128,
            batch_size: 64,
            ..ppo.clone()
        };
        let env = || envs_from(Agent::DistErr, &paper, None, 2, 1);
        assert_eq!(mlp(&one, env(), true), mlp(&one, env(), false));
    }

    /// What the batched path does not fly it declines: envs that differ, a call with the wrong
    /// number of envs or actions. The paper-code profile, and each of its pieces set alone in
    /// the physical one, it flies.
    #[test]
    fn the_engine_declines_only_envs_that_differ() {
        let cfg = EnvConfig::training(Agent::DistErr);
        let mut envs = envs_from(Agent::DistErr, &cfg, None, 0, 3);
        let mut other = cfg.clone();
        other.autopilot.executor.control_hz = 240.0;
        let mut mixed = envs.clone();
        mixed.push(QuadEnv::new(other));
        assert!(BatchedQuadEnvs::for_envs(&mixed).is_none());
        let mut engine = BatchedQuadEnvs::for_envs(&envs).expect("alike envs");
        let mut fewer = envs[..2].to_vec();
        assert!(engine.step(&mut fewer, &actions(2, 0)).is_none());
        assert!(engine.step(&mut envs, &actions(2, 0)).is_none());
        assert_eq!(envs[0].world().steps(), 0, "nothing was stepped");
        assert!(engine.step(&mut envs, &actions(3, 0)).is_some());
        let paper = EnvConfig::paper_code(Agent::DistErr);
        assert!(BatchedQuadEnvs::for_envs(&[QuadEnv::new(paper)]).is_some());
        let pieces: [fn(&mut EnvConfig); 4] = [
            |c| c.autopilot.pid.rate_error = flight::config::RateError::EulerDifference,
            |c| c.autopilot.executor.force_free_step = true,
            |c| c.physics.bullet_damping = Some(0.04),
            |c| c.wind_frame = sim::Frame::Body,
        ];
        for piece in pieces {
            let mut c = cfg.clone();
            piece(&mut c);
            assert!(BatchedQuadEnvs::for_envs(&[QuadEnv::new(c)]).is_some());
        }
    }
}
