//! The MLP PPO agent: a Gaussian actor with a state-independent log-std and a critic with one
//! value head per objective (separate tanh MLPs, SB3's `MlpPolicy` initialisation), one Adam over
//! their parameter groups, and the minibatch update that backpropagates PPO's losses through both.

#![allow(clippy::needless_range_loop)] // index loops follow the equations

use crate::adam::{clip_from_sums, Adam};
use crate::init;
use crate::ppo::PpoConfig;
use crate::ppo_loss::{policy_loss_grad, value_loss_grad, Minibatch, MinibatchStats};
use flight::net::{self, io, ops, Mlp, MlpWork, Tensors};
use rand_chacha::ChaCha8Rng;

pub struct MlpAgent {
    pub actor: Mlp,
    pub critic: Mlp,
    pub log_std: Vec<f32>,
    pub adam: Adam,
    actor_ws: MlpWork,
    critic_ws: MlpWork,
    g_actor: Vec<f32>,
    g_log_std: Vec<f32>,
    g_critic: Vec<f32>,
    dmean: Vec<f32>,
    dvalue: Vec<f32>,
}

/// Names of the optimiser's parameter groups, in update order.
pub const MLP_GROUPS: [&str; 3] = [net::ACTOR, net::LOG_STD, net::CRITIC];

impl MlpAgent {
    /// SB3's `ortho_init`: gains √2 (hidden), 0.01 (action mean), 1 (value), zero biases.
    pub fn new(obs_dim: usize, act_dim: usize, cfg: &PpoConfig, rng: &mut ChaCha8Rng) -> Self {
        let sizes = |out: usize| [&[obs_dim][..], &cfg.hidden, &[out]].concat();
        let mut actor = Mlp::new(&sizes(act_dim));
        let mut critic = Mlp::new(&sizes(cfg.objectives.count()));
        init::init_mlp(&mut actor, std::f32::consts::SQRT_2, 0.01, rng);
        init::init_mlp(&mut critic, std::f32::consts::SQRT_2, 1.0, rng);
        let adam = Adam::new(
            &[actor.n_params(), act_dim, critic.n_params()],
            cfg.learning_rate,
        );
        MlpAgent {
            g_actor: vec![0.0; actor.n_params()],
            g_log_std: vec![0.0; act_dim],
            g_critic: vec![0.0; critic.n_params()],
            actor,
            critic,
            log_std: vec![cfg.log_std_init; act_dim],
            adam,
            actor_ws: MlpWork::default(),
            critic_ws: MlpWork::default(),
            dmean: Vec::new(),
            dvalue: Vec::new(),
        }
    }

    pub fn act_dim(&self) -> usize {
        self.log_std.len()
    }

    /// The model file's tensors (what `flight::net::Policy` loads).
    pub fn tensors(&self) -> Tensors {
        let mut t = Tensors::new();
        io::put_mlp(&mut t, net::ACTOR, &self.actor);
        io::put_mlp(&mut t, net::CRITIC, &self.critic);
        t.insert(net::LOG_STD, vec![self.log_std.len()], self.log_std.clone());
        t
    }

    pub(crate) fn load_tensors(&mut self, t: &Tensors) -> Result<(), String> {
        self.actor = io::get_mlp(t, net::ACTOR, self.actor.sizes()).map_err(|e| e.to_string())?;
        self.critic =
            io::get_mlp(t, net::CRITIC, self.critic.sizes()).map_err(|e| e.to_string())?;
        self.log_std = t
            .expect(net::LOG_STD, &[self.log_std.len()])
            .map_err(|e| e.to_string())?
            .to_vec();
        Ok(())
    }

    /// One PPO gradient step on a minibatch: actor and critic passes in parallel, global-norm
    /// clipping over all parameters, Adam.
    pub fn update_minibatch(&mut self, mb: &Minibatch, cfg: &PpoConfig) -> MinibatchStats {
        let MlpAgent {
            actor,
            critic,
            log_std,
            adam,
            actor_ws,
            critic_ws,
            g_actor,
            g_log_std,
            g_critic,
            dmean,
            dvalue,
        } = self;
        // Each network's gradient, its sum of squares and, once the global norm is known, its
        // Adam update on one thread, so its parameters and moments stay in that core's cache.
        let ((pg, sum_actor, sum_log_std), (value_loss, sum_critic)) = rayon::join(
            || {
                g_actor.fill(0.0);
                g_log_std.fill(0.0);
                let mean = actor.forward(&mb.obs, mb.len, actor_ws);
                dmean.resize(mean.len(), 0.0);
                let pg = policy_loss_grad(
                    mean,
                    log_std,
                    mb,
                    cfg.clip_range,
                    cfg.ent_coef,
                    dmean,
                    g_log_std,
                );
                actor.backward(&mb.obs, actor_ws, dmean, g_actor, None);
                (pg, ops::sum_sq(g_actor), ops::sum_sq(g_log_std))
            },
            || {
                g_critic.fill(0.0);
                let values = critic.forward(&mb.obs, mb.len, critic_ws);
                dvalue.resize(values.len(), 0.0);
                let vl = value_loss_grad(values, &mb.returns, cfg.vf_coef, dvalue);
                critic.backward(&mb.obs, critic_ws, dvalue, g_critic, None);
                (vl, ops::sum_sq(g_critic))
            },
        );
        let (_, coef) = clip_from_sums(&[sum_actor, sum_log_std, sum_critic], cfg.max_grad_norm);
        let sc = adam.begin();
        let ([m_actor, m_log_std, m_critic], [v_actor, v_log_std, v_critic]) =
            (&mut adam.m[..], &mut adam.v[..])
        else {
            unreachable!("the agent's Adam has its three groups (MLP_GROUPS)")
        };
        rayon::join(
            || {
                sc.update(actor.params_mut(), g_actor, coef, m_actor, v_actor);
                sc.update(log_std, g_log_std, coef, m_log_std, v_log_std);
            },
            || sc.update(critic.params_mut(), g_critic, coef, m_critic, v_critic),
        );
        MinibatchStats { pg, value_loss }
    }

    /// Total PPO loss of a minibatch at the current parameters (for gradient checks).
    pub fn loss(&mut self, mb: &Minibatch, cfg: &PpoConfig) -> f64 {
        let mean = self
            .actor
            .forward(&mb.obs, mb.len, &mut self.actor_ws)
            .to_vec();
        let mut dm = vec![0.0; mean.len()];
        let mut dl = vec![0.0; self.log_std.len()];
        let pg = policy_loss_grad(
            &mean,
            &self.log_std,
            mb,
            cfg.clip_range,
            cfg.ent_coef,
            &mut dm,
            &mut dl,
        );
        let values = self
            .critic
            .forward(&mb.obs, mb.len, &mut self.critic_ws)
            .to_vec();
        let mut dv = vec![0.0; values.len()];
        let vl = value_loss_grad(&values, &mb.returns, cfg.vf_coef, &mut dv);
        pg.loss - cfg.ent_coef as f64 * pg.entropy + cfg.vf_coef as f64 * vl
    }

    /// ∂loss/∂(actor, log_std, critic) of a minibatch without updating (for gradient checks).
    pub fn gradients(&mut self, mb: &Minibatch, cfg: &PpoConfig) -> [Vec<f32>; 3] {
        let mean = self
            .actor
            .forward(&mb.obs, mb.len, &mut self.actor_ws)
            .to_vec();
        let mut dm = vec![0.0; mean.len()];
        let mut gl = vec![0.0; self.log_std.len()];
        policy_loss_grad(
            &mean,
            &self.log_std,
            mb,
            cfg.clip_range,
            cfg.ent_coef,
            &mut dm,
            &mut gl,
        );
        let mut ga = vec![0.0; self.actor.n_params()];
        self.actor
            .backward(&mb.obs, &mut self.actor_ws, &dm, &mut ga, None);
        let values = self
            .critic
            .forward(&mb.obs, mb.len, &mut self.critic_ws)
            .to_vec();
        let mut dv = vec![0.0; values.len()];
        value_loss_grad(&values, &mb.returns, cfg.vf_coef, &mut dv);
        let mut gc = vec![0.0; self.critic.n_params()];
        self.critic
            .backward(&mb.obs, &mut self.critic_ws, &dv, &mut gc, None);
        [ga, gl, gc]
    }
}
