//! Recurrent PPO — sb3-contrib's `RecurrentPPO("MlpLstmPolicy")`: separate actor and critic
//! LSTMs (one layer, 256 units, PyTorch init), each followed by a [64, 64] tanh MLP head;
//! n_steps 128, batch 128, otherwise PPO's defaults (`n_envs = 1` reproduces sb3-contrib).
//!
//! Rollout: the LSTM states are zeroed where an episode starts, and the state entering every step
//! is stored. Update: each epoch rotates the env-major flattened buffer by a random split point and
//! cuts it into contiguous minibatches; a minibatch splits into sequences at episode starts and
//! env boundaries, each re-run from its stored (rollout-time) state, zero-padded to the longest,
//! and the losses and the advantage normalisation use only the real steps. Actor and critic
//! (separate networks) are run in parallel; the rest follows [`crate::ppo`].

#![allow(clippy::needless_range_loop)] // index loops follow the equations

use crate::env::Env;
use crate::learner::{IterStats, Learner, LearnerState, Progress};
pub use crate::lstm_agent::{Branch, LstmAgent, Sequences, LSTM_GROUPS};
use crate::lstm_agent::{States, StepWork};
use crate::ppo::{self, Buffer, Minibatch, PpoConfig, VecEnv};
use flight::net::{Arch, ModelCard, Tensors};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecurrentConfig {
    /// PPO settings; `hidden` are the head layers after the LSTM.
    pub ppo: PpoConfig,
    pub lstm_hidden: usize,
    /// Keep the recurrent matrices (`weight_hh`) at bf16 values, rounded from f32 master
    /// parameters after every update (the inputs, biases, heads, gradients, Adam and every sum
    /// stay f32): each step of a sequence streams the recurrent matrix, and at 256 units it is
    /// 1 MiB in f32 against 512 KiB of bf16, which a core's L2 can hold. Off (the default),
    /// sb3-contrib's f32 throughout, which the shipped LSTM models were trained with and the
    /// committed scripts retrain byte for byte; on (`--set bf16_recurrent=true`), the update runs
    /// in about three fifths of the time (docs/sim.md) and trains other bits.
    #[serde(default)]
    pub bf16_recurrent: bool,
}

impl Default for RecurrentConfig {
    fn default() -> Self {
        RecurrentConfig {
            ppo: PpoConfig {
                n_steps: 128,
                batch_size: 128,
                ..PpoConfig::default()
            },
            lstm_hidden: 256,
            bf16_recurrent: false,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The learner.

pub struct RecurrentPpo<E: Env> {
    pub cfg: RecurrentConfig,
    pub agent: LstmAgent,
    rng: ChaCha8Rng,
    venv: VecEnv<E>,
    buf: Buffer,
    states: States,
    /// State entering each step, `[n_steps×n_envs×H]` per tensor.
    stored: States,
    seq: Sequences,
    mb: Minibatch,
    progress: Progress,
}

/// The algorithm's name in checkpoints.
const ALGO: &str = "recurrent_ppo";

impl<E: Env> RecurrentPpo<E> {
    pub fn new(cfg: RecurrentConfig, envs: Vec<E>) -> Result<Self, String> {
        let p = &cfg.ppo;
        if cfg.lstm_hidden == 0 {
            return Err("lstm_hidden must be positive".into());
        }
        let n_given = envs.len();
        let venv = VecEnv::new(envs)?;
        p.check(n_given, venv.obs_dim)?;
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
        let agent = LstmAgent::new(venv.obs_dim, venv.act_dim, &cfg, &mut rng);
        let buf = Buffer::new(
            p.n_steps,
            p.n_envs,
            venv.obs_dim,
            venv.act_dim,
            p.objectives.count(),
        );
        let z = |k: usize| vec![0.0; k * p.n_envs * cfg.lstm_hidden];
        let states = States {
            ah: z(1),
            ac: z(1),
            ch: z(1),
            cc: z(1),
        };
        let stored = States {
            ah: z(p.n_steps),
            ac: z(p.n_steps),
            ch: z(p.n_steps),
            cc: z(p.n_steps),
        };
        Ok(RecurrentPpo {
            cfg,
            agent,
            rng,
            venv,
            buf,
            states,
            stored,
            seq: Sequences::default(),
            mb: Minibatch::default(),
            progress: Progress::default(),
        })
    }

    /// Step the envs through their batch engine (the default where they have one; same results)
    /// or one by one (the reference path).
    pub fn set_batched(&mut self, on: bool) {
        self.venv.set_batched(on);
    }

    /// Whether the envs step through a batch engine.
    pub fn batched(&self) -> bool {
        self.venv.batched()
    }

    fn collect_rollout(&mut self) {
        let p = &self.cfg.ppo;
        let (n, od, ad, k, hd) = (
            p.n_envs,
            self.venv.obs_dim,
            self.venv.act_dim,
            self.buf.n_obj,
            self.cfg.lstm_hidden,
        );
        let mut actions = vec![0.0; n * ad];
        let mut logp = vec![0.0; n];
        let mut ws = StepWork::default();
        let mut ws_actor = StepWork::default();
        for t in 0..p.n_steps {
            let rows = t * n..(t + 1) * n;
            // A new episode starts from the zero state.
            for (e, &start) in self.venv.episode_start.iter().enumerate() {
                if start {
                    for v in [
                        &mut self.states.ah,
                        &mut self.states.ac,
                        &mut self.states.ch,
                        &mut self.states.cc,
                    ] {
                        v[e * hd..(e + 1) * hd].fill(0.0);
                    }
                }
            }
            let sr = rows.start * hd..rows.end * hd;
            self.stored.ah[sr.clone()].copy_from_slice(&self.states.ah);
            self.stored.ac[sr.clone()].copy_from_slice(&self.states.ac);
            self.stored.ch[sr.clone()].copy_from_slice(&self.states.ch);
            self.stored.cc[sr].copy_from_slice(&self.states.cc);
            self.buf.obs[rows.start * od..rows.end * od].copy_from_slice(&self.venv.obs);
            self.buf.episode_start[rows.clone()].copy_from_slice(&self.venv.episode_start);
            for (e, o) in self.venv.obs.chunks_exact(od).enumerate() {
                self.buf.weights[rows.start + e] = p.objectives.weights(o);
            }

            // The two LSTMs are independent: step them in parallel.
            let (agent, states, obs) = (&self.agent, &mut self.states, &self.venv.obs);
            let (values, mean) = rayon::join(
                || {
                    agent
                        .critic
                        .step(obs, n, &mut states.ch, &mut states.cc, &mut ws)
                },
                || {
                    agent
                        .actor
                        .step(obs, n, &mut states.ah, &mut states.ac, &mut ws_actor)
                },
            );
            self.buf.values[rows.start * k..rows.end * k].copy_from_slice(values);
            ppo::sample_actions(
                mean,
                &self.agent.log_std,
                &mut self.rng,
                &mut actions,
                &mut logp,
            );
            self.buf.actions[rows.start * ad..rows.end * ad].copy_from_slice(&actions);
            self.buf.logp[rows.clone()].copy_from_slice(&logp);

            let outcomes = self.venv.step(&actions);
            for (e, out) in outcomes.iter().enumerate() {
                let r = &mut self.buf.rewards[(rows.start + e) * k..(rows.start + e + 1) * k];
                p.objectives.rewards(out.reward, out.objectives, r);
                if let (Some(final_obs), true) = (&out.timeout_obs, p.bootstrap_timeouts) {
                    // V(s_T) continues the critic's state of this episode.
                    let (mut h, mut c) = (
                        self.states.ch[e * hd..(e + 1) * hd].to_vec(),
                        self.states.cc[e * hd..(e + 1) * hd].to_vec(),
                    );
                    let v = self
                        .agent
                        .critic
                        .step(final_obs, 1, &mut h, &mut c, &mut ws);
                    r.iter_mut().zip(v).for_each(|(r, v)| *r += p.gamma * v);
                }
                debug_assert_eq!(out.done, self.venv.episode_start[e]);
            }
        }
        // Values after the rollout, without advancing the carried state.
        let mut s = self.states.clone();
        for (e, &start) in self.venv.episode_start.iter().enumerate() {
            if start {
                s.ch[e * hd..(e + 1) * hd].fill(0.0);
                s.cc[e * hd..(e + 1) * hd].fill(0.0);
            }
        }
        let last_values = self
            .agent
            .critic
            .step(&self.venv.obs, n, &mut s.ch, &mut s.cc, &mut ws)
            .to_vec();
        self.buf.compute_gae(
            &last_values,
            &self.venv.episode_start,
            p.gamma,
            p.gae_lambda,
        );
        self.progress.timesteps += (n * p.n_steps) as u64;
    }

    /// Builds padded sequences and per-sample data for the samples `ids` (env-major flat
    /// indices, consecutive except at the buffer's wrap-around).
    fn gather(&mut self, ids: &[usize]) {
        let p = &self.cfg.ppo;
        let (n, t_len, od, ad, k, hd) = (
            p.n_envs,
            p.n_steps,
            self.venv.obs_dim,
            self.venv.act_dim,
            self.buf.n_obj,
            self.cfg.lstm_hidden,
        );
        let pos = |id: usize| (id % t_len) * n + id / t_len;
        // Sequence boundaries: chunk start, episode start, env change.
        let mut seqs: Vec<(usize, usize)> = Vec::new(); // (first index into ids, length)
        for (j, &id) in ids.iter().enumerate() {
            let new = j == 0
                || self.buf.episode_start[pos(id)]
                || id % t_len == 0
                || id != ids[j - 1] + 1;
            if new {
                seqs.push((j, 1));
            } else {
                seqs.last_mut().unwrap().1 += 1;
            }
        }
        // Longest first, so the sequences still running at any step are a prefix (packing).
        seqs.sort_by_key(|&(first, len)| (std::cmp::Reverse(len), first));
        let (n_seq, t_max) = (seqs.len(), seqs.first().map_or(0, |s| s.1));
        let sq = &mut self.seq;
        sq.t_max = t_max;
        sq.n_seq = n_seq;
        sq.xs.clear();
        sq.xs.resize(ids.len() * od, 0.0);
        sq.starts.clear();
        sq.starts.resize(ids.len(), false);
        sq.rows.clear();
        sq.rows.resize(ids.len(), 0);
        sq.batch_sizes.clear();
        sq.batch_sizes
            .extend((0..t_max).map(|t| seqs.iter().take_while(|s| s.1 > t).count()));
        // First packed row of each step.
        let mut offsets = Vec::with_capacity(t_max);
        let mut acc = 0;
        for &b in &sq.batch_sizes {
            offsets.push(acc);
            acc += b;
        }
        for v in [
            &mut sq.actor_h0,
            &mut sq.actor_c0,
            &mut sq.critic_h0,
            &mut sq.critic_c0,
        ] {
            v.clear();
        }
        for (s, &(first, len)) in seqs.iter().enumerate() {
            let p0 = pos(ids[first]);
            sq.actor_h0
                .extend_from_slice(&self.stored.ah[p0 * hd..(p0 + 1) * hd]);
            sq.actor_c0
                .extend_from_slice(&self.stored.ac[p0 * hd..(p0 + 1) * hd]);
            sq.critic_h0
                .extend_from_slice(&self.stored.ch[p0 * hd..(p0 + 1) * hd]);
            sq.critic_c0
                .extend_from_slice(&self.stored.cc[p0 * hd..(p0 + 1) * hd]);
            sq.starts[offsets[0] + s] = self.buf.episode_start[p0];
            for t in 0..len {
                let pp = pos(ids[first + t]);
                let r = offsets[t] + s;
                sq.xs[r * od..(r + 1) * od].copy_from_slice(&self.buf.obs[pp * od..(pp + 1) * od]);
                sq.rows[first + t] = r;
            }
        }
        let mb = &mut self.mb;
        mb.len = ids.len();
        for v in [
            &mut mb.obs,
            &mut mb.actions,
            &mut mb.logp_old,
            &mut mb.advantages,
            &mut mb.returns,
        ] {
            v.clear();
        }
        for &id in ids {
            let pp = pos(id);
            mb.actions
                .extend_from_slice(&self.buf.actions[pp * ad..(pp + 1) * ad]);
            mb.logp_old.push(self.buf.logp[pp]);
            mb.advantages.push(self.buf.combined_adv[pp]);
            mb.returns
                .extend_from_slice(&self.buf.returns[pp * k..(pp + 1) * k]);
        }
        if p.normalize_advantage {
            ppo::normalize(&mut mb.advantages);
        }
    }

    fn update(&mut self) -> IterStats {
        let p = self.cfg.ppo.clone();
        let total = p.n_envs * p.n_steps;
        let mut st = IterStats::default();
        let mut count = 0.0;
        self.agent.adam.lr = p.learning_rate_at(self.progress.timesteps);
        'epochs: for _ in 0..p.n_epochs {
            let split = self.rng.random_range(0..total);
            let ids: Vec<usize> = (split..total).chain(0..split).collect();
            for chunk in ids.chunks(p.batch_size) {
                self.gather(chunk);
                let m = self.agent.update_minibatch(&self.seq, &self.mb, &p);
                let stop = p.kl_exceeded(m.pg.approx_kl);
                st.add(&m);
                count += 1.0;
                if stop {
                    break 'epochs;
                }
            }
        }
        st.average(count);
        st.explained_variance = self.buf.explained_variance();
        st
    }

    /// The minibatch of `ids` as the learner would see it (tests, benchmarks).
    pub fn sample_minibatch(&mut self, ids: &[usize]) -> (Sequences, Minibatch) {
        self.gather(ids);
        (self.seq.clone(), self.mb.clone())
    }

    /// Collects one rollout without updating (tests, benchmarks).
    pub fn collect_only(&mut self) {
        self.collect_rollout();
    }
}

impl<E: Env> Learner for RecurrentPpo<E> {
    fn iterate(&mut self) -> IterStats {
        let t0 = Instant::now();
        self.collect_rollout();
        let t1 = Instant::now();
        let st = self.update();
        self.progress
            .finish(st, t0, t1, &self.venv, &self.agent.log_std)
    }

    fn timesteps(&self) -> u64 {
        self.progress.timesteps
    }

    fn model(&self) -> (ModelCard, Tensors) {
        let mut card = ModelCard::new(
            "",
            Arch::Lstm,
            self.venv.obs_dim,
            self.venv.act_dim,
            &self.cfg.ppo.hidden,
            Some(self.cfg.lstm_hidden),
        );
        self.progress.sign(&mut card, &self.cfg.ppo, self.buf.n_obj);
        (card, self.agent.tensors())
    }

    fn save_state(&self) -> (Tensors, LearnerState) {
        let mut t = self.agent.checkpoint_tensors();
        ppo::save_adam(&mut t, &self.agent.adam, &LSTM_GROUPS);
        let state = self.progress.state(
            ALGO,
            &self.cfg.ppo,
            self.agent.adam.t,
            &self.rng,
            &self.venv,
        );
        (t, state)
    }

    fn load_state(&mut self, t: &Tensors, s: &LearnerState) -> Result<(), String> {
        let rng = self
            .progress
            .restore(s, ALGO, &self.cfg.ppo, &mut self.venv)?;
        self.agent.load_tensors(t)?;
        ppo::load_adam(t, &mut self.agent.adam, &LSTM_GROUPS, s.adam_t)?;
        self.rng = rng;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_envs::Cue;
    use crate::train::evaluate;
    use flight::net::{self as net, bf16, Policy};

    fn cue_envs(seed: u64, n: usize, len: usize) -> Vec<Cue> {
        (0..n)
            .map(|i| Cue::new(ppo::env_seed(seed, i), len))
            .collect()
    }

    fn tiny() -> RecurrentConfig {
        RecurrentConfig {
            ppo: PpoConfig {
                seed: 4,
                n_envs: 2,
                n_steps: 8,
                batch_size: 12,
                hidden: vec![3],
                ent_coef: 0.01,
                log_std_init: -0.5,
                ..PpoConfig::default()
            },
            lstm_hidden: 4,
            bf16_recurrent: true,
        }
    }

    #[test]
    fn rerunning_stored_sequences_reproduces_rollout_log_probs() {
        let cfg = RecurrentConfig {
            ppo: PpoConfig {
                n_steps: 16,
                ..tiny().ppo
            },
            ..tiny()
        };
        let mut r = RecurrentPpo::new(cfg, cue_envs(1, 2, 3)).unwrap();
        r.collect_only();
        // A rotated chunk that crosses an env boundary and several episode starts.
        let ids: Vec<usize> = (11..32).chain(0..5).collect();
        let (seq, mb) = r.sample_minibatch(&ids);
        assert!(seq.n_seq >= 8, "{} sequences", seq.n_seq);
        assert_eq!(seq.rows.len(), ids.len());
        let mean = r
            .agent
            .actor
            .forward(&seq, &seq.actor_h0, &seq.actor_c0)
            .to_vec();
        for (i, lp_old) in mb.logp_old.iter().enumerate() {
            let lp =
                crate::ppo_loss::log_prob(&mean[i..i + 1], &r.agent.log_std, &mb.actions[i..i + 1]);
            assert!((lp - lp_old).abs() < 1e-5, "sample {i}: {lp} vs {lp_old}");
        }
    }

    #[test]
    fn recurrent_loss_gradient_matches_central_differences() {
        let vector = ppo::Objectives::Vector {
            weights: [0.6, 0.4],
            pref_obs_index: None,
            normalized: false,
        };
        for objectives in [ppo::Objectives::Scalar, vector] {
            let mut cfg = tiny();
            cfg.ppo.objectives = objectives;
            check_recurrent_gradients(cfg);
        }
    }

    fn check_recurrent_gradients(cfg: RecurrentConfig) {
        let mut r = RecurrentPpo::new(cfg.clone(), cue_envs(2, 2, 5)).unwrap();
        r.collect_only();
        let ids: Vec<usize> = (5..16).chain(0..1).collect();
        let (seq, mut mb) = r.sample_minibatch(&ids);
        // Ratios clearly inside and clearly outside the clip range.
        for (i, lp) in mb.logp_old.iter_mut().enumerate() {
            *lp += [0.05, -0.05, 0.4, -0.4][i % 4];
        }
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for p in r.agent.params_mut(1) {
            *p += 0.3 * crate::init::normal(&mut rng);
        }
        let agent = &mut r.agent;
        let grads = agent.gradients(&seq, &mb, &cfg.ppo);
        let h = 5e-3f32;
        for (g, grad) in grads.iter().enumerate() {
            for k in 0..grad.len() {
                agent.params_mut(g)[k] += h;
                let lp = agent.loss(&seq, &mb, &cfg.ppo);
                agent.params_mut(g)[k] -= 2.0 * h;
                let lm = agent.loss(&seq, &mb, &cfg.ppo);
                agent.params_mut(g)[k] += h;
                let fd = (lp - lm) / (2.0 * h as f64);
                let an = grad[k] as f64;
                assert!(
                    (fd - an).abs() < 1e-3 + 2e-2 * fd.abs(),
                    "{} param {k}: fd {fd} vs analytic {an}",
                    LSTM_GROUPS[g]
                );
            }
        }
    }

    #[test]
    fn lstm_solves_the_memory_task_an_mlp_cannot() {
        let len = 6;
        let cfg = RecurrentConfig {
            ppo: PpoConfig {
                seed: 1,
                n_envs: 8,
                n_steps: 32,
                batch_size: 64,
                learning_rate: 1e-3,
                hidden: vec![32],
                ..PpoConfig::default()
            },
            lstm_hidden: 32,
            bf16_recurrent: true,
        };
        let eval = |card: ModelCard, t: Tensors| {
            let mut p = Policy::from_parts(card, &t).unwrap();
            evaluate(&mut p, &mut Cue::new(77, len), 100, len)
                .iter()
                .sum::<f64>()
                / 100.0
        };
        let mut lstm = RecurrentPpo::new(cfg.clone(), cue_envs(1, 8, len)).unwrap();
        let mut mlp = ppo::Ppo::new(cfg.ppo.clone(), cue_envs(1, 8, len)).unwrap();
        for _ in 0..20 {
            lstm.iterate();
            mlp.iterate();
        }
        let (l, m) = (lstm.model(), mlp.model());
        let (rl, rm) = (eval(l.0, l.1), eval(m.0, m.1));
        // Memoryless optimum is −(len − 1) = −5; recalling the cue gives 0.
        assert!(
            rl > -0.5,
            "LSTM return {rl} after {} steps",
            lstm.timesteps()
        );
        assert!(rm < -4.0, "MLP return {rm}: it cannot see the cue");
    }

    fn weights_after(threads: usize, seed: u64) -> Tensors {
        let cfg = RecurrentConfig {
            ppo: PpoConfig {
                seed,
                n_envs: 3,
                n_steps: 16,
                batch_size: 20,
                hidden: vec![8],
                ..PpoConfig::default()
            },
            lstm_hidden: 12,
            bf16_recurrent: true,
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut r = RecurrentPpo::new(cfg, cue_envs(seed, 3, 7)).unwrap();
            r.iterate();
            r.iterate();
            r.agent.tensors()
        })
    }

    /// With bf16 recurrent weights the model's `weight_hh` are bf16 numbers (what the learner
    /// computed with) and the checkpoint keeps the f32 master parameters, from which a restored
    /// learner saves the same state again; without, the model is the f32 parameters.
    #[test]
    fn bf16_recurrent_weights_are_rounded_in_the_model_and_exact_in_the_checkpoint() {
        for bf16 in [true, false] {
            let mut cfg = tiny();
            cfg.lstm_hidden = 32;
            cfg.bf16_recurrent = bf16;
            let mut r = RecurrentPpo::new(cfg.clone(), cue_envs(2, 2, 5)).unwrap();
            r.iterate();
            r.iterate();
            let (_, model) = r.model();
            let (t, s) = r.save_state();
            for name in [net::ACTOR_LSTM, net::CRITIC_LSTM] {
                let (_, w) = model.get(&format!("{name}.weight_hh")).unwrap();
                let (_, ih) = model.get(&format!("{name}.weight_ih")).unwrap();
                assert_eq!(w.iter().all(|&v| bf16::is_exact(v)), bf16, "{name}");
                assert!(
                    !ih.iter().all(|&v| bf16::is_exact(v)),
                    "{name}: inputs stay f32"
                );
                let master = t.get(&format!("{name}.master"));
                assert_eq!(master.is_some(), bf16);
                if let Some((_, m)) = master {
                    let hh = r.agent.actor.lstm.recurrent_range();
                    assert!(m[hh.clone()].iter().zip(w).any(|(a, b)| a != b));
                    assert!(m[hh].iter().zip(w).all(|(a, b)| bf16::round(*a) == *b));
                }
            }
            let mut b = RecurrentPpo::new(cfg, cue_envs(2, 2, 5)).unwrap();
            b.load_state(&t, &s).unwrap();
            assert_eq!(b.save_state(), (t, s));
            assert_eq!(b.model().1, model);
        }
    }

    #[test]
    fn same_seed_gives_bit_identical_weights_for_any_thread_count() {
        let a = weights_after(1, 3);
        assert_eq!(a, weights_after(1, 3));
        assert_eq!(a, weights_after(2, 3));
        assert_eq!(a, weights_after(4, 3));
        assert_ne!(a, weights_after(2, 4));
    }
}
