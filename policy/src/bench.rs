//! `policy bench`: the learner's cost on this machine — µs per MLP PPO minibatch step
//! (15→64→64→4 actor + critic, batch 64: forward, backward, clipping, Adam), ms per recurrent
//! PPO minibatch update (2 × LSTM-256 + [64, 64] heads, 128 steps of BPTT), and short end-to-end
//! runs against a synthetic 15-d env that costs `env_us` per step, projected to 1M steps; and real
//! dist-err and LSTM training through the scalar envs and through the batch engine
//! ([`train_speed`], `policy bench --train`).
//!
//! Why no autodiff crate: the project's notes (docs/sources.md, "Why no autodiff crate") measured one
//! 15→64→64→4 MLP step (forward, backward, Adam) at ≈ 150 µs hand-written on nalgebra against
//! ≈ 280 µs for candle 0.11 (1 thread); the kernels here do actor and critic together in
//! ≈ 70–90 µs on a lightly loaded box, with every gradient checked against finite differences.

use learn::env::{Env, Step};
use learn::learner::Learner;
use learn::ppo::{env_seed, Minibatch, MlpAgent, Ppo, PpoConfig};
use learn::recurrent_ppo::{RecurrentConfig, RecurrentPpo};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::time::{Duration, Instant};

#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// µs per MLP PPO minibatch step (batch 64, actor + critic + clip + Adam), median of 5.
    pub mlp_minibatch_us: f64,
    /// Learner seconds per 1M env steps (MLP, 10 epochs × 2048/64 minibatches per 2048 steps).
    pub mlp_learn_s_per_1m: f64,
    /// ms per recurrent PPO minibatch update (batch 128 from a 128-step rollout), median of 5.
    pub lstm_update_ms: f64,
    /// Learner seconds per 1M env steps (LSTM, 10 epochs × 1 minibatch per 128 steps).
    pub lstm_learn_s_per_1m: f64,
    /// Synthetic env cost per step used for the end-to-end runs.
    pub env_us: f64,
    pub threads: usize,
    /// End-to-end (rollout incl. env + update) wall time projected to 1M steps, default
    /// configs, and its split into rollout and update.
    pub mlp_e2e_s_per_1m: f64,
    pub mlp_e2e_rollout_s_per_1m: f64,
    pub mlp_e2e_update_s_per_1m: f64,
    pub lstm_e2e_s_per_1m: f64,
    pub lstm_e2e_rollout_s_per_1m: f64,
    pub lstm_e2e_update_s_per_1m: f64,
}

impl BenchReport {
    /// The report as one JSON object (`policy bench --json`).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// A short human-readable table.
    pub fn table(&self) -> String {
        format!(
            "MLP PPO minibatch step (actor+critic, batch 64)  {:>9.1} µs   learner {:>6.1} s/1M steps\n\
             LSTM PPO minibatch update (2×LSTM-256, 128 steps) {:>8.2} ms   learner {:>6.1} s/1M steps\n\
             end to end, env {:.0} µs/step, {} threads:  MLP {:.0} s/1M (rollout {:.0}, update {:.0})\n\
             {:>50}LSTM {:.0} s/1M (rollout {:.0}, update {:.0})",
            self.mlp_minibatch_us,
            self.mlp_learn_s_per_1m,
            self.lstm_update_ms,
            self.lstm_learn_s_per_1m,
            self.env_us,
            self.threads,
            self.mlp_e2e_s_per_1m,
            self.mlp_e2e_rollout_s_per_1m,
            self.mlp_e2e_update_s_per_1m,
            "",
            self.lstm_e2e_s_per_1m,
            self.lstm_e2e_rollout_s_per_1m,
            self.lstm_e2e_update_s_per_1m,
        )
    }
}

/// A cheap deterministic 15-d env with 102-step episodes that burns `cost` per step, standing
/// in for the quadrotor env in timing runs.
pub struct SpinEnv {
    state: [f32; 15],
    t: usize,
    cost: Duration,
}

impl SpinEnv {
    pub fn new(seed: u64, cost_us: f64) -> Self {
        let mut state = [0.0; 15];
        for (i, s) in state.iter_mut().enumerate() {
            *s = ((seed as f32 + i as f32) * 0.618).sin();
        }
        SpinEnv {
            state,
            t: 0,
            cost: Duration::from_secs_f64(cost_us * 1e-6),
        }
    }
}

impl Env for SpinEnv {
    fn obs_dim(&self) -> usize {
        15
    }
    fn act_dim(&self) -> usize {
        4
    }
    fn reset(&mut self) -> Vec<f32> {
        self.t = 0;
        self.state.to_vec()
    }
    fn step(&mut self, a: &[f32]) -> Step {
        let until = Instant::now() + self.cost;
        while Instant::now() < until {
            std::hint::spin_loop();
        }
        for (i, s) in self.state.iter_mut().enumerate() {
            *s = 0.95 * *s + 0.05 * a[i % 4];
        }
        self.t += 1;
        let r = -self.state[..3].iter().map(|x| x * x).sum::<f32>();
        Step {
            obs: self.state.to_vec(),
            reward: r,
            objectives: [r, 0.0],
            terminated: false,
            truncated: self.t >= 102,
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn synthetic_minibatch(len: usize, obs_dim: usize, act_dim: usize) -> Minibatch {
    let f = |n: usize, k: f32| (0..n).map(|i| (i as f32 * k).sin()).collect::<Vec<f32>>();
    Minibatch {
        len,
        obs: f(len * obs_dim, 0.37),
        actions: f(len * act_dim, 0.91),
        logp_old: f(len, 0.13).iter().map(|v| v - 4.0).collect(),
        advantages: f(len, 1.7),
        returns: f(len, 0.5),
    }
}

/// Median µs per MLP minibatch step over 5 rounds of `iters`.
pub fn mlp_minibatch_us(iters: usize) -> f64 {
    let cfg = PpoConfig::default();
    let mut agent = MlpAgent::new(15, 4, &cfg, &mut ChaCha8Rng::seed_from_u64(0));
    let mb = synthetic_minibatch(64, 15, 4);
    rayon::scope(|_| {
        for _ in 0..50 {
            agent.update_minibatch(&mb, &cfg);
        }
        median(
            (0..5)
                .map(|_| {
                    let t = Instant::now();
                    for _ in 0..iters {
                        agent.update_minibatch(&mb, &cfg);
                    }
                    t.elapsed().as_secs_f64() * 1e6 / iters as f64
                })
                .collect(),
        )
    })
}

/// Median ms per recurrent minibatch update (sb3-contrib sizes) over 5 rounds of `iters`.
pub fn lstm_update_ms(iters: usize) -> f64 {
    let cfg = RecurrentConfig {
        ppo: PpoConfig {
            n_envs: 1,
            ..RecurrentConfig::default().ppo
        },
        ..RecurrentConfig::default()
    };
    let mut r =
        RecurrentPpo::new(cfg.clone(), vec![SpinEnv::new(0, 0.0)]).expect("bench config is valid");
    rayon::scope(|_| {
        r.collect_only();
        // A rotated 128-step chunk: two or three sequences, as in training.
        let ids: Vec<usize> = (40..128).chain(0..40).collect();
        let (seq, mb) = r.sample_minibatch(&ids);
        r.agent.update_minibatch(&seq, &mb, &cfg.ppo);
        median(
            (0..5)
                .map(|_| {
                    let t = Instant::now();
                    for _ in 0..iters {
                        r.agent.update_minibatch(&seq, &mb, &cfg.ppo);
                    }
                    t.elapsed().as_secs_f64() * 1e3 / iters as f64
                })
                .collect(),
        )
    })
}

/// (wall, rollout, update) seconds per 1M steps of `learner` over `iterations` iterations,
/// after one warm-up iteration.
fn e2e<L: Learner + Send>(mut learner: L, iterations: usize) -> (f64, f64, f64) {
    rayon::scope(|_| {
        learner.iterate();
        let start = learner.timesteps();
        let t = Instant::now();
        let (mut roll, mut upd) = (0.0, 0.0);
        for _ in 0..iterations {
            let st = learner.iterate();
            roll += st.rollout_s;
            upd += st.update_s;
        }
        let k = 1e6 / (learner.timesteps() - start) as f64;
        (t.elapsed().as_secs_f64() * k, roll * k, upd * k)
    })
}

/// The learner's update cost alone (no env): the two minibatch figures and what they make per
/// rollout and per 1M env steps with the default configs (`policy bench --learner`).
#[derive(Clone, Debug, Serialize)]
pub struct LearnerCost {
    /// µs per MLP PPO minibatch step (batch 64, actor + critic + clip + Adam), median of 5.
    pub mlp_minibatch_us: f64,
    /// MLP update seconds per 2048-step rollout (10 epochs × 32 minibatches).
    pub mlp_update_s_per_rollout: f64,
    pub mlp_update_s_per_1m: f64,
    /// ms per recurrent PPO minibatch update (128 steps, 2 × LSTM-256), median of 5.
    pub lstm_update_ms: f64,
    pub lstm_update_s_per_1m: f64,
    pub threads: usize,
}

pub fn learner_cost() -> LearnerCost {
    let mlp = mlp_minibatch_us(2000);
    let lstm = lstm_update_ms(10);
    let mlp_rollout = mlp * 1e-6 * 10.0 * (2048.0 / 64.0);
    LearnerCost {
        mlp_minibatch_us: mlp,
        mlp_update_s_per_rollout: mlp_rollout,
        mlp_update_s_per_1m: mlp_rollout * 1e6 / 2048.0,
        lstm_update_ms: lstm,
        lstm_update_s_per_1m: lstm * 1e-3 * 10.0 * (1e6 / 128.0),
        threads: rayon::current_num_threads(),
    }
}

/// All figures; `env_us` is the synthetic env's cost per step (the quadrotor env: ≈ 100 µs).
pub fn bench(env_us: f64) -> BenchReport {
    let mlp_us = mlp_minibatch_us(2000);
    let lstm_ms = lstm_update_ms(10);
    let mlp_cfg = PpoConfig::default();
    let envs = |n: usize, seed: u64| {
        (0..n)
            .map(|i| SpinEnv::new(env_seed(seed, i), env_us))
            .collect::<Vec<_>>()
    };
    let mlp = Ppo::new(mlp_cfg.clone(), envs(mlp_cfg.n_envs, 0)).expect("default config is valid");
    let lstm_cfg = RecurrentConfig::default();
    let lstm = RecurrentPpo::new(lstm_cfg.clone(), envs(lstm_cfg.ppo.n_envs, 0))
        .expect("default config is valid");
    let (mlp_w, mlp_r, mlp_u) = e2e(mlp, 4);
    let (lstm_w, lstm_r, lstm_u) = e2e(lstm, 3);
    BenchReport {
        mlp_minibatch_us: mlp_us,
        mlp_learn_s_per_1m: mlp_us * 1e-6 * 10.0 * (2048.0 / 64.0) * (1e6 / 2048.0),
        lstm_update_ms: lstm_ms,
        lstm_learn_s_per_1m: lstm_ms * 1e-3 * 10.0 * (1e6 / 128.0),
        env_us,
        threads: rayon::current_num_threads(),
        mlp_e2e_s_per_1m: mlp_w,
        mlp_e2e_rollout_s_per_1m: mlp_r,
        mlp_e2e_update_s_per_1m: mlp_u,
        lstm_e2e_s_per_1m: lstm_w,
        lstm_e2e_rollout_s_per_1m: lstm_r,
        lstm_e2e_update_s_per_1m: lstm_u,
    }
}

/// Wall time of real dist-err PPO (its default config, 8 envs, seed 0) through the scalar envs and
/// through the batch engine, back to back in this process, projected to 1M steps (`policy bench
/// --train STEPS`). Both runs train the same weights (tested in `batch_env`).
#[derive(Clone, Debug, Serialize)]
pub struct TrainSpeed {
    /// Steps each run trained (whole rollouts).
    pub steps: u64,
    pub threads: usize,
    pub scalar: TrainRun,
    pub batched: TrainRun,
    /// scalar wall / batched wall.
    pub speedup: f64,
    /// The rollout's env stepping alone (dist-err's 8 envs, no policy), env steps per second,
    /// best of 5 ([`env_steps_per_s`]): scalar envs, batch engine.
    pub env_steps_per_s_scalar: f64,
    pub env_steps_per_s_batched: f64,
}

/// One timed run, its wall time and the learner's rollout/update split, per 1M steps.
#[derive(Clone, Debug, Serialize)]
pub struct TrainRun {
    pub wall_s_per_1m: f64,
    pub rollout_s_per_1m: f64,
    pub update_s_per_1m: f64,
    /// Process CPU seconds per 1M steps (all threads): less sensitive than wall time to what else
    /// the machine runs.
    pub cpu_s_per_1m: f64,
}

/// This process's user + system CPU time [s] (Linux `/proc/self/stat`; 0 elsewhere).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which may hold spaces) start after the last ')'.
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // utime and stime are fields 14 and 15 of the line, 12 and 13 after the name; 100 ticks/s.
    (ticks(11) + ticks(12)) / 100.0
}

/// Train as `train::train` does: on a pool thread (inside a rayon scope), so the learners'
/// fork-joins are cheap; called from outside the pool each one wakes a worker and sleeps.
fn timed<L: Learner + Send>(learner: L, steps: u64) -> TrainRun {
    rayon::scope(|_| timed_here(learner, steps))
}

fn timed_here<L: Learner>(mut learner: L, steps: u64) -> TrainRun {
    let (t, cpu) = (Instant::now(), cpu_seconds());
    let (mut roll, mut upd) = (0.0, 0.0);
    while learner.timesteps() < steps {
        let st = learner.iterate();
        roll += st.rollout_s;
        upd += st.update_s;
    }
    let k = 1e6 / learner.timesteps() as f64;
    TrainRun {
        wall_s_per_1m: t.elapsed().as_secs_f64() * k,
        rollout_s_per_1m: roll * k,
        update_s_per_1m: upd * k,
        cpu_s_per_1m: (cpu_seconds() - cpu) * k,
    }
}

/// Env steps per second of dist-err's 8 training envs stepped as PPO's rollout steps them (the
/// vectorised env, seeded actions, resets), through the scalar envs and through the batch engine,
/// alternating, best of 5 rounds of `steps_per_env` each: the rollout's env cost without the
/// policy and with the least of what else the machine ran.
pub fn env_steps_per_s(steps_per_env: usize) -> (f64, f64) {
    let profile = flight::Profile::Physical;
    env_rates(profile, crate::agents::n_envs(profile), steps_per_env)
}

/// [`env_steps_per_s`] for `n` dist-err envs of `profile`.
pub fn env_rates(profile: flight::Profile, n: usize, steps_per_env: usize) -> (f64, f64) {
    use crate::agents::Run;
    let run = Run::new(learn::env::Agent::DistErr, profile);
    let mk = |batched: bool| {
        let envs = learn::seeding::envs_from(run.agent, &run.env(), None, 0, n);
        let mut v = learn::vec_env::VecEnv::new(envs).expect("dist-err's envs");
        v.set_batched(batched);
        v
    };
    rayon::scope(|_| env_rates_here(mk(false), mk(true), steps_per_env))
}

/// The paper-code profile's env steps per second, scalar and batched, for its learner's one env
/// and for 8 (what a run with `--envs 8`, or several seeds' envs stepped together, would see).
#[derive(Clone, Debug, Serialize)]
pub struct PaperCodeEnvs {
    pub one_env_scalar: f64,
    pub one_env_batched: f64,
    pub eight_envs_scalar: f64,
    pub eight_envs_batched: f64,
}

/// [`PaperCodeEnvs`], `steps_per_env` a round (its actions fly 101 physics steps each).
pub fn paper_code_envs(steps_per_env: usize) -> PaperCodeEnvs {
    let profile = flight::Profile::PaperCode;
    let (one_env_scalar, one_env_batched) = env_rates(profile, 1, steps_per_env);
    let (eight_envs_scalar, eight_envs_batched) = env_rates(profile, 8, steps_per_env);
    PaperCodeEnvs {
        one_env_scalar,
        one_env_batched,
        eight_envs_scalar,
        eight_envs_batched,
    }
}

fn env_rates_here(
    mut scalar: learn::vec_env::VecEnv<learn::env::QuadEnv>,
    mut batched: learn::vec_env::VecEnv<learn::env::QuadEnv>,
    steps_per_env: usize,
) -> (f64, f64) {
    let n = scalar.envs.len();
    let round = |v: &mut learn::vec_env::VecEnv<learn::env::QuadEnv>, k: usize| {
        let t = Instant::now();
        for s in 0..steps_per_env {
            let a: Vec<f32> = (0..n * 4)
                .map(|j| (((j * 7 + (k * steps_per_env + s) * 13) as f32) * 0.61).sin())
                .collect();
            std::hint::black_box(v.step(&a));
        }
        (n * steps_per_env) as f64 / t.elapsed().as_secs_f64()
    };
    let (mut best_s, mut best_b) = (0.0f64, 0.0f64);
    for k in 0..5 {
        best_s = best_s.max(round(&mut scalar, k));
        best_b = best_b.max(round(&mut batched, k));
    }
    (best_s, best_b)
}

/// Train `agent` (dist-err or lstm: the MLP and the recurrent learner) for `steps` both ways.
pub fn train_speed(agent: learn::env::Agent, steps: u64) -> Result<TrainSpeed, String> {
    use crate::agents::{envs, train_config, Run};
    use learn::train::Algo;
    let run = Run::new(agent, flight::Profile::Physical);
    let cfg = train_config(&run, steps, 0, std::env::temp_dir(), false, false);
    let go = |batched: bool| -> Result<TrainRun, String> {
        let envs = envs(&run, 0)?;
        Ok(match &cfg.algo {
            Algo::Mlp(c) => {
                let mut l = Ppo::new(c.clone(), envs)?;
                l.set_batched(batched);
                timed(l, steps)
            }
            Algo::Lstm(c) => {
                let mut l = RecurrentPpo::new(c.clone(), envs)?;
                l.set_batched(batched);
                timed(l, steps)
            }
        })
    };
    let scalar = go(false)?;
    let batched = go(true)?;
    let rollout = match &cfg.algo {
        Algo::Mlp(c) => c.n_envs * c.n_steps,
        Algo::Lstm(c) => c.ppo.n_envs * c.ppo.n_steps,
    } as u64;
    let (env_s, env_b) = env_steps_per_s(300);
    Ok(TrainSpeed {
        env_steps_per_s_scalar: env_s,
        env_steps_per_s_batched: env_b,
        steps: steps.div_ceil(rollout) * rollout,
        threads: rayon::current_num_threads(),
        speedup: scalar.wall_s_per_1m / batched.wall_s_per_1m,
        scalar,
        batched,
    })
}

#[cfg(test)]
mod tests {
    /// `cargo test -p policy --release bench -- --ignored --nocapture` prints the figures.
    #[test]
    #[ignore]
    fn print_bench() {
        let r = super::bench(100.0);
        println!("{}\n{}", r.to_json(), r.table());
    }

    /// A real training run against the 100 µs synthetic env through `train()`:
    /// `MARQ_BENCH_ALGO=mlp|lstm MARQ_BENCH_STEPS=1000000 cargo test -p policy --release
    /// full_run -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn full_run() {
        use flight::net::{Arch, ModelCard};
        use learn::train::{train, Algo, TrainConfig};
        let steps: u64 = std::env::var("MARQ_BENCH_STEPS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(100_000);
        let lstm = std::env::var("MARQ_BENCH_ALGO").is_ok_and(|a| a == "lstm");
        let (algo, n) = if lstm {
            let c = learn::recurrent_ppo::RecurrentConfig::default();
            let n = c.ppo.n_envs;
            (Algo::Lstm(c), n)
        } else {
            let c = learn::ppo::PpoConfig::default();
            let n = c.n_envs;
            (Algo::Mlp(c), n)
        };
        let dir = std::env::temp_dir().join(format!("marq-full-run-{}", std::process::id()));
        let cfg = TrainConfig {
            algo,
            total_steps: steps,
            out_dir: dir.clone(),
            checkpoint_every: 0,
            resume: false,
            overwrite: false,
            progress: true,
            stop: None,
            card: ModelCard::new("bench", Arch::Mlp, 15, 4, &[], None),
        };
        let envs = (0..n)
            .map(|i| super::SpinEnv::new(super::env_seed(0, i), 100.0))
            .collect();
        let r = train(&cfg, envs).unwrap();
        println!(
            "{} {} steps: {:.1} s wall, {:.1} s per 1M",
            if lstm { "lstm" } else { "mlp" },
            r.steps,
            r.wall_s,
            r.wall_s * 1e6 / r.steps as f64
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    #[ignore]
    fn print_env_rates() {
        let (s, b) = super::env_steps_per_s(300);
        println!("env steps/s: scalar {s:.0}, batched {b:.0}");
    }

    /// Just the two learner figures, twice (the box is shared: compare both).
    #[test]
    #[ignore]
    fn print_learner_figures() {
        for _ in 0..2 {
            println!(
                "lstm_update_ms {:.2}  mlp_minibatch_us {:.1}",
                super::lstm_update_ms(20),
                super::mlp_minibatch_us(2000)
            );
        }
    }
}
