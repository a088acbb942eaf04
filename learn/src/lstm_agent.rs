//! The recurrent PPO agent: two branches (actor and critic), each an LSTM followed by a tanh MLP
//! head, with its training scratch; the minibatch of sequences re-run from their stored states;
//! one Adam over the five parameter groups; and the rollout-time step of all envs at once.

#![allow(clippy::needless_range_loop)] // index loops follow the equations

use crate::adam::{clip_from_sums, Adam, StepScalars};
use crate::init;
use crate::ppo::{self, PpoConfig};
use crate::ppo_loss::{Minibatch, MinibatchStats};
use crate::recurrent_ppo::RecurrentConfig;
use flight::net::{self, bf16, io, ops, Lstm, LstmSeqWork, LstmStepWork, Mlp, MlpWork, Tensors};
use rand_chacha::ChaCha8Rng;

pub struct Branch {
    /// What the rollouts and the minibatches compute with.
    pub lstm: Lstm,
    /// With bf16 recurrent weights, the f32 parameters Adam updates: `lstm` holds them with
    /// `weight_hh` rounded to bf16 ([`Branch::sync`]), so its recurrent products stream half
    /// the bytes while every update still accumulates in f32.
    master: Option<Vec<f32>>,
    pub head: Mlp,
    seq_ws: LstmSeqWork,
    head_ws: MlpWork,
    /// LSTM outputs of the real (unpadded) steps, minibatch order.
    h_real: Vec<f32>,
    dh_real: Vec<f32>,
    dhs: Vec<f32>,
    dout: Vec<f32>,
    pub g_lstm: Vec<f32>,
    pub g_head: Vec<f32>,
}

impl Branch {
    #[allow(clippy::too_many_arguments)]
    fn new(
        obs_dim: usize,
        lstm_hidden: usize,
        hidden: &[usize],
        out: usize,
        out_gain: f32,
        bf16_recurrent: bool,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let mut lstm = Lstm::new(obs_dim, lstm_hidden);
        init::init_lstm(&mut lstm, rng);
        let mut head = Mlp::new(&[&[lstm_hidden][..], hidden, &[out]].concat());
        init::init_mlp(&mut head, std::f32::consts::SQRT_2, out_gain, rng);
        let master = bf16_recurrent.then(|| lstm.params().to_vec());
        let mut b = Branch {
            g_lstm: vec![0.0; lstm.n_params()],
            g_head: vec![0.0; head.n_params()],
            lstm,
            master,
            head,
            seq_ws: LstmSeqWork::default(),
            head_ws: MlpWork::default(),
            h_real: Vec::new(),
            dh_real: Vec::new(),
            dhs: Vec::new(),
            dout: Vec::new(),
        };
        b.sync();
        b
    }

    /// With bf16 recurrent weights, `lstm` from the master parameters: copied, `weight_hh`
    /// rounded (nothing to do without).
    fn sync(&mut self) {
        let Some(master) = &self.master else {
            return;
        };
        let hh = self.lstm.recurrent_range();
        let p = self.lstm.params_mut();
        p[..hh.start].copy_from_slice(&master[..hh.start]);
        p[hh.end..].copy_from_slice(&master[hh.end..]);
        bf16::round_into(&mut p[hh.clone()], &master[hh]);
    }

    /// This branch's Adam step (the LSTM's moments, the head's) on gradients scaled by `coef`:
    /// the LSTM's master copy with bf16 recurrent weights (then [`Branch::sync`]), else its own
    /// parameters.
    fn adam_step(
        &mut self,
        sc: &StepScalars,
        coef: f32,
        (m_lstm, v_lstm): (&mut [f32], &mut [f32]),
        (m_head, v_head): (&mut [f32], &mut [f32]),
    ) {
        let lstm = match &mut self.master {
            Some(m) => m.as_mut_slice(),
            None => self.lstm.params_mut(),
        };
        sc.update(lstm, &self.g_lstm, coef, m_lstm, v_lstm);
        sc.update(self.head.params_mut(), &self.g_head, coef, m_head, v_head);
        self.sync();
    }

    /// Runs the packed sequences from `h0`/`c0` and the head on every step; returns the head
    /// output `[len×out]` in minibatch order.
    pub(crate) fn forward(&mut self, seq: &Sequences, h0: &[f32], c0: &[f32]) -> &[f32] {
        let hd = self.lstm.hidden_dim();
        let hs = self.lstm.forward_seq(
            &seq.xs,
            &seq.batch_sizes,
            h0,
            c0,
            &seq.starts,
            &mut self.seq_ws,
        );
        self.h_real.clear();
        for &r in &seq.rows {
            self.h_real.extend_from_slice(&hs[r * hd..(r + 1) * hd]);
        }
        self.head
            .forward(&self.h_real, seq.rows.len(), &mut self.head_ws)
    }

    /// Back-propagates ∂L/∂output (in `self.dout`) into `g_head` and `g_lstm` (overwritten).
    fn backward(&mut self, seq: &Sequences) {
        let hd = self.lstm.hidden_dim();
        let m = seq.rows.len();
        self.g_lstm.fill(0.0);
        self.g_head.fill(0.0);
        self.dh_real.resize(m * hd, 0.0);
        self.head.backward(
            &self.h_real,
            &mut self.head_ws,
            &self.dout,
            &mut self.g_head,
            Some(&mut self.dh_real),
        );
        self.dhs.resize(m * hd, 0.0);
        for (k, &r) in seq.rows.iter().enumerate() {
            self.dhs[r * hd..(r + 1) * hd].copy_from_slice(&self.dh_real[k * hd..(k + 1) * hd]);
        }
        self.lstm.backward_seq(
            &seq.xs,
            &seq.starts,
            &mut self.seq_ws,
            &self.dhs,
            &mut self.g_lstm,
        );
    }
}

/// A minibatch as sequences in the packed layout of [`Lstm::forward_seq`] (the equivalent of
/// sb3-contrib's zero-padded batch with masks, without computing the padding).
#[derive(Clone, Debug, Default)]
pub struct Sequences {
    pub t_max: usize,
    pub n_seq: usize,
    /// Sequences still running at step t (they are sorted longest first).
    pub batch_sizes: Vec<usize>,
    /// Observations, packed `[len×obs_dim]`.
    pub xs: Vec<f32>,
    /// Episode start entering each packed row.
    pub starts: Vec<bool>,
    /// Stored initial states `[n_seq×H]` of actor and critic.
    pub actor_h0: Vec<f32>,
    pub actor_c0: Vec<f32>,
    pub critic_h0: Vec<f32>,
    pub critic_c0: Vec<f32>,
    /// Packed row of each sample, in minibatch order.
    pub rows: Vec<usize>,
}

// ---------------------------------------------------------------------------------------------
// The agent: two branches, log-std, one Adam over all five parameter groups.

pub struct LstmAgent {
    pub actor: Branch,
    pub critic: Branch,
    pub log_std: Vec<f32>,
    pub adam: Adam,
    g_log_std: Vec<f32>,
}

/// The checkpoint tensor of a branch's f32 master parameters: `{actor,critic}_lstm.master`.
const MASTER: &str = "master";

pub const LSTM_GROUPS: [&str; 5] = [
    net::ACTOR_LSTM,
    net::ACTOR,
    net::LOG_STD,
    net::CRITIC_LSTM,
    net::CRITIC,
];

impl LstmAgent {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        cfg: &RecurrentConfig,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let p = &cfg.ppo;
        let bf16 = cfg.bf16_recurrent;
        let actor = Branch::new(
            obs_dim,
            cfg.lstm_hidden,
            &p.hidden,
            act_dim,
            0.01,
            bf16,
            rng,
        );
        let critic = Branch::new(
            obs_dim,
            cfg.lstm_hidden,
            &p.hidden,
            p.objectives.count(),
            1.0,
            bf16,
            rng,
        );
        let adam = Adam::new(
            &[
                actor.lstm.n_params(),
                actor.head.n_params(),
                act_dim,
                critic.lstm.n_params(),
                critic.head.n_params(),
            ],
            p.learning_rate,
        );
        LstmAgent {
            actor,
            critic,
            log_std: vec![p.log_std_init; act_dim],
            adam,
            g_log_std: vec![0.0; act_dim],
        }
    }

    /// The model: the networks as they compute (with bf16 recurrent weights, `weight_hh` holds
    /// the rounded values, so an f32 LSTM loaded from it computes what training computed).
    pub fn tensors(&self) -> Tensors {
        let mut t = Tensors::new();
        io::put_lstm(&mut t, net::ACTOR_LSTM, &self.actor.lstm);
        io::put_mlp(&mut t, net::ACTOR, &self.actor.head);
        io::put_lstm(&mut t, net::CRITIC_LSTM, &self.critic.lstm);
        io::put_mlp(&mut t, net::CRITIC, &self.critic.head);
        t.insert(net::LOG_STD, vec![self.log_std.len()], self.log_std.clone());
        t
    }

    /// [`LstmAgent::tensors`] and, with bf16 recurrent weights, the f32 master parameters
    /// (`{actor,critic}_lstm.master`), so that training resumes with the same bits.
    pub(crate) fn checkpoint_tensors(&self) -> Tensors {
        let mut t = self.tensors();
        for (name, b) in [
            (net::ACTOR_LSTM, &self.actor),
            (net::CRITIC_LSTM, &self.critic),
        ] {
            if let Some(m) = &b.master {
                t.insert(format!("{name}.{MASTER}"), vec![m.len()], m.clone());
            }
        }
        t
    }

    pub(crate) fn load_tensors(&mut self, t: &Tensors) -> Result<(), String> {
        let e = |e: net::NetError| e.to_string();
        let (od, hd) = (self.actor.lstm.input_dim(), self.actor.lstm.hidden_dim());
        for (name, b) in [
            (net::ACTOR_LSTM, &mut self.actor),
            (net::CRITIC_LSTM, &mut self.critic),
        ] {
            b.lstm = io::get_lstm(t, name, od, hd).map_err(e)?;
            if let Some(m) = &mut b.master {
                let n = m.len();
                m.copy_from_slice(t.expect(&format!("{name}.{MASTER}"), &[n]).map_err(e)?);
                b.sync();
            }
        }
        self.actor.head = io::get_mlp(t, net::ACTOR, self.actor.head.sizes()).map_err(e)?;
        self.critic.head = io::get_mlp(t, net::CRITIC, self.critic.head.sizes()).map_err(e)?;
        self.log_std = t
            .expect(net::LOG_STD, &[self.log_std.len()])
            .map_err(e)?
            .to_vec();
        Ok(())
    }

    /// Gradients of the PPO loss of one minibatch into the branches' and `g_log_std` buffers,
    /// and each group's sum of squares ([`LSTM_GROUPS`] order), taken on the thread that
    /// computed the group, where it is in cache.
    fn compute_gradients(
        &mut self,
        seq: &Sequences,
        mb: &Minibatch,
        p: &PpoConfig,
    ) -> (MinibatchStats, [f64; 5]) {
        let LstmAgent {
            actor,
            critic,
            log_std,
            g_log_std,
            ..
        } = self;
        let ((pg, a), (value_loss, c)) = rayon::join(
            || {
                let mean = actor.forward(seq, &seq.actor_h0, &seq.actor_c0).to_vec();
                actor.dout.resize(mean.len(), 0.0);
                g_log_std.fill(0.0);
                let pg = ppo::policy_loss_grad(
                    &mean,
                    log_std,
                    mb,
                    p.clip_range,
                    p.ent_coef,
                    &mut actor.dout,
                    g_log_std,
                );
                actor.backward(seq);
                let sums = [
                    ops::sum_sq(&actor.g_lstm),
                    ops::sum_sq(&actor.g_head),
                    ops::sum_sq(g_log_std),
                ];
                (pg, sums)
            },
            || {
                let values = critic.forward(seq, &seq.critic_h0, &seq.critic_c0).to_vec();
                critic.dout.resize(values.len(), 0.0);
                let vl = ppo::value_loss_grad(&values, &mb.returns, p.vf_coef, &mut critic.dout);
                critic.backward(seq);
                (
                    vl,
                    [ops::sum_sq(&critic.g_lstm), ops::sum_sq(&critic.g_head)],
                )
            },
        );
        (
            MinibatchStats { pg, value_loss },
            [a[0], a[1], a[2], c[0], c[1]],
        )
    }

    /// One minibatch update: the gradients, the global-norm clip, Adam, and with bf16
    /// recurrent weights the rounded copy; each branch's update (and the log-std's, with the
    /// actor) on its own thread, as its gradients were.
    pub fn update_minibatch(
        &mut self,
        seq: &Sequences,
        mb: &Minibatch,
        p: &PpoConfig,
    ) -> MinibatchStats {
        let (st, sums) = self.compute_gradients(seq, mb, p);
        let (_, coef) = clip_from_sums(&sums, p.max_grad_norm);
        let LstmAgent {
            actor,
            critic,
            log_std,
            adam,
            g_log_std,
        } = self;
        let sc = adam.begin();
        let ([m0, m1, m2, m3, m4], [v0, v1, v2, v3, v4]) = (&mut adam.m[..], &mut adam.v[..])
        else {
            unreachable!("the agent's Adam has its five groups (LSTM_GROUPS)")
        };
        rayon::join(
            || {
                actor.adam_step(&sc, coef, (m0, v0), (m1, v1));
                sc.update(log_std, g_log_std, coef, m2, v2);
            },
            || critic.adam_step(&sc, coef, (m3, v3), (m4, v4)),
        );
        st
    }

    /// Total loss at the current parameters (gradient checks).
    pub fn loss(&mut self, seq: &Sequences, mb: &Minibatch, p: &PpoConfig) -> f64 {
        let (st, _) = self.compute_gradients(seq, mb, p);
        st.pg.loss - p.ent_coef as f64 * st.pg.entropy + p.vf_coef as f64 * st.value_loss
    }

    /// Gradients per group, in [`LSTM_GROUPS`] order (gradient checks).
    pub fn gradients(&mut self, seq: &Sequences, mb: &Minibatch, p: &PpoConfig) -> [Vec<f32>; 5] {
        self.compute_gradients(seq, mb, p);
        [
            self.actor.g_lstm.clone(),
            self.actor.g_head.clone(),
            self.g_log_std.clone(),
            self.critic.g_lstm.clone(),
            self.critic.g_head.clone(),
        ]
    }

    /// The parameters the loss is computed with, by group (gradient checks: with bf16
    /// recurrent weights, the next update starts again from the master copy).
    pub fn params_mut(&mut self, group: usize) -> &mut [f32] {
        match group {
            0 => self.actor.lstm.params_mut(),
            1 => self.actor.head.params_mut(),
            2 => &mut self.log_std,
            3 => self.critic.lstm.params_mut(),
            _ => self.critic.head.params_mut(),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Rollout-time inference for all envs at once.

/// Recurrent state of every env, `[n_envs×H]` each.
#[derive(Clone)]
pub(crate) struct States {
    pub(crate) ah: Vec<f32>,
    pub(crate) ac: Vec<f32>,
    pub(crate) ch: Vec<f32>,
    pub(crate) cc: Vec<f32>,
}

#[derive(Default)]
pub(crate) struct StepWork {
    pub(crate) lstm: LstmStepWork,
    pub(crate) mlp: MlpWork,
}

impl Branch {
    /// One step of `n` envs; advances `h`, `c` and returns the head output.
    pub(crate) fn step<'w>(
        &self,
        obs: &[f32],
        n: usize,
        h: &mut [f32],
        c: &mut [f32],
        ws: &'w mut StepWork,
    ) -> &'w [f32] {
        self.lstm.step(obs, n, h, c, &mut ws.lstm);
        self.head.forward(h, n, &mut ws.mlp)
    }
}
