//! The environment interface PPO trains against, and the quadrotor navigation environment built from
//! the `sim` world and the autopilot's one RL step (`flight::rl_step::Stepper`): the paper's
//! episodes (a fixed start, goal and wind schedule) or the flight profile's task (`flight_task`:
//! anywhere to anywhere under any flyable wind, ending at the handover to the PID hold).

/// What one environment step returns.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// Observation after the step (on `terminated`/`truncated`: the final observation of the episode).
    pub obs: Vec<f32>,
    /// The scalar training reward.
    pub reward: f32,
    /// The objectives separately, [R_nav, R_err] (vector reward for multi-objective learning).
    pub objectives: [f32; 2],
    /// The episode ended in a terminal state (no bootstrapping).
    pub terminated: bool,
    /// The episode hit its time limit (PPO bootstraps with V(obs)).
    pub truncated: bool,
}

/// An episodic environment with continuous actions in [-1, 1]^act_dim. Deterministic given its seed.
pub trait Env: Send {
    fn obs_dim(&self) -> usize;
    fn act_dim(&self) -> usize;
    /// Start a new episode and return its first observation.
    fn reset(&mut self) -> Vec<f32>;
    /// Apply one action (already clipped to [-1, 1] by the caller).
    fn step(&mut self, action: &[f32]) -> Step;
    /// An engine that steps envs like `envs` all together, with the results of stepping each
    /// (`crate::vec_env`); `None`: they are stepped one by one.
    fn batch_engine(_envs: &[Self]) -> Option<Box<dyn crate::vec_env::BatchEngine<Self>>>
    where
        Self: Sized,
    {
        None
    }
}

use crate::flight_task::{self, FlightTask};
use crate::sim_plant::SimPlant;
use flight::config::Config;
use flight::handover::Phase;
use flight::observe::TRAINED_GOAL;
pub use flight::rl_step::IdealModel;
use flight::rl_step::Prepared;
use flight::{reward, Action, Layout, Mode, Outcome, Plant, Profile, Stepper};
use nalgebra::Vector3;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use sim::{Frame, Params, Wind, World};
use std::str::FromStr;
use std::sync::Arc;

/// The paper's agents (section "Single-objective Reinforcement Learning").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Agent {
    /// Kinematic state, R_nav, no wind in training.
    Baseline,
    /// Kinematic state, R_nav, training wind.
    Dist,
    /// Extended state, R_nav + 0.5·R_err, training wind (the proposed model-assisted agent).
    DistErr,
    /// Extended state, R_nav − 0.5·‖a‖², training wind (the LQR-like ablation).
    DistErrU,
    /// dist-err's setting with an LSTM policy.
    Lstm,
    /// dist-err with the action error measured against a learned model of the ideal dynamics
    /// (section "Connection to Model-based RL"; the model: `policy fit-model`).
    DistErrLearned,
    /// Multi-objective: one policy conditioned on the SER preference w (observation
    /// `Layout::Preference`), w sampled per episode, utility u_w = R_nav + λ·w·R_err ([`SER_LAMBDA`]).
    Ser,
    /// The paper's literal multi-objective form: one PPO policy per fixed weight, w = value/100 ∈
    /// {0, 0.25, 0.5, 0.75, 1} ([`SER_ARRAY`]), same utility, extended observation.
    SerFixed(u8),
}

/// λ of the utility u_w = R_nav + λ·w·R_err. On a training episode Σ R_nav ≈ −1.8 and
/// Σ R_err ≈ −0.8 once the agent flies, so λ = 10 makes the error term weigh about 4× navigation at
/// w = 1 (and dist-err's 0.5 sits at w = 0.05), while w = 0 is navigation alone. λ = 100 and 30
/// were trained too: at 100 the high-w policies stopped converging (docs/paper-map.md,
/// "Multi-objective", and the λ sweep in docs/results.md).
pub const SER_LAMBDA: f64 = 10.0;

/// The weights of the policy array, in hundredths (W = {0, 0.25, 0.5, 0.75, 1}).
pub const SER_ARRAY: [u8; 5] = [0, 25, 50, 75, 100];

/// Share of training episodes with w exactly 0 and (again) exactly 1: the ends of the front get
/// their own samples instead of the vanishing density a uniform draw gives them.
pub const SER_EXTREME_SHARE: f64 = 0.15;

/// w for one training episode: 0 or 1 with probability [`SER_EXTREME_SHARE`] each, else uniform.
pub fn sample_preference(rng: &mut impl rand::Rng) -> f64 {
    let u: f64 = rng.random_range(0.0..1.0);
    if u < SER_EXTREME_SHARE {
        0.0
    } else if u < 2.0 * SER_EXTREME_SHARE {
        1.0
    } else {
        rng.random_range(0.0..=1.0)
    }
}

impl Agent {
    pub const ALL: [Agent; 6] = [
        Agent::Baseline,
        Agent::Dist,
        Agent::DistErr,
        Agent::DistErrU,
        Agent::Lstm,
        Agent::DistErrLearned,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Agent::Baseline => "baseline",
            Agent::Dist => "dist",
            Agent::DistErr => "dist-err",
            Agent::DistErrU => "dist-err-u",
            Agent::Lstm => "lstm",
            Agent::DistErrLearned => "dist-err-learned",
            Agent::Ser => "ser",
            Agent::SerFixed(0) => "ser-w0.00",
            Agent::SerFixed(25) => "ser-w0.25",
            Agent::SerFixed(50) => "ser-w0.50",
            Agent::SerFixed(75) => "ser-w0.75",
            Agent::SerFixed(100) => "ser-w1.00",
            Agent::SerFixed(_) => "ser-w?",
        }
    }

    pub fn layout(self) -> Layout {
        match self {
            Agent::Baseline | Agent::Dist => Layout::Kinematic,
            Agent::DistErr
            | Agent::DistErrU
            | Agent::Lstm
            | Agent::DistErrLearned
            | Agent::SerFixed(_) => Layout::Extended,
            Agent::Ser => Layout::Preference,
        }
    }

    /// Reward weights (nav, err, action-L2) of eq. utility_fun and the ablation.
    pub fn weights(self) -> RewardWeights {
        match self {
            Agent::Baseline | Agent::Dist => RewardWeights::NAV,
            Agent::DistErr | Agent::Lstm | Agent::DistErrLearned => RewardWeights {
                nav: 1.0,
                err: 0.5,
                action: 0.0,
            },
            Agent::DistErrU => RewardWeights {
                nav: 1.0,
                err: 0.0,
                action: 0.5,
            },
            // The conditioned agent's err weight is λ, scaled by the episode's w in the env.
            Agent::Ser => RewardWeights {
                nav: 1.0,
                err: SER_LAMBDA,
                action: 0.0,
            },
            Agent::SerFixed(p) => RewardWeights {
                nav: 1.0,
                err: SER_LAMBDA * p as f64 / 100.0,
                action: 0.0,
            },
        }
    }

    /// The fixed preference w of an array member.
    pub fn fixed_preference(self) -> Option<f64> {
        match self {
            Agent::SerFixed(p) => Some(p as f64 / 100.0),
            _ => None,
        }
    }

    /// The wind the agent trains under.
    pub fn training_wind(self) -> Wind {
        match self {
            Agent::Baseline => Wind::Calm,
            _ => Wind::paper_training(),
        }
    }

    pub fn recurrent(self) -> bool {
        self == Agent::Lstm
    }

    /// Whether the agent's error state needs the learned ideal-dynamics model.
    pub fn learned_ideal(self) -> bool {
        self == Agent::DistErrLearned
    }
}

impl FromStr for Agent {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Agent::ALL
            .into_iter()
            .chain([Agent::Ser])
            .chain(SER_ARRAY.map(Agent::SerFixed))
            .find(|a| a.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown agent `{s}`: choose one of baseline, dist, dist-err, dist-err-u, lstm, dist-err-learned, ser, ser-w0.00, ser-w0.25, ser-w0.50, ser-w0.75, ser-w1.00"
                )
            })
    }
}

/// r = nav·R_nav + err·R_err + action·(−‖a‖²).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RewardWeights {
    pub nav: f64,
    pub err: f64,
    pub action: f64,
}

impl RewardWeights {
    /// R_nav only: the training reward of baseline and dist, and the evaluation reward of all.
    pub const NAV: RewardWeights = RewardWeights {
        nav: 1.0,
        err: 0.0,
        action: 0.0,
    };
}

/// How an episode is set up.
#[derive(Clone, Debug)]
pub struct EnvConfig {
    pub layout: Layout,
    pub weights: RewardWeights,
    pub wind: Wind,
    pub start: Vector3<f64>,
    pub goal: Vector3<f64>,
    /// RL steps per episode (the paper's code: 102).
    pub episode_steps: u32,
    pub autopilot: Config,
    pub mode: Mode,
    pub physics: Params,
    /// What the action error is measured against: `None` = the paper's p_t + Δ; a learned model of
    /// the ideal dynamics otherwise (section "Connection to Model-based RL").
    pub ideal: Option<Arc<dyn IdealModel>>,
    /// The named configuration this env reproduces (recorded on the model card).
    pub profile: Profile,
    /// `Some`: every episode draws its start, goal and wind from the flight task (`start`, `goal`
    /// and `wind` above are then overwritten at each reset) and is rewarded by it.
    pub task: Option<FlightTask>,
    /// The policy's outputs are corrections to the p-controller's step (`flight::rl_step`).
    pub residual: bool,
    /// The PID's integrators carry over from one episode to the next (the paper's code).
    pub keep_integrators: bool,
    /// The frame the wind force is given in.
    pub wind_frame: Frame,
    /// How the step-indexed wind schedule advances.
    pub wind_clock: WindClock,
    /// `Some`: every step flies the autopilot's whole flight loop with this parameter table
    /// (the flight task's episodes, `flight_episode`); `None`: the RL step alone (the paper's).
    pub flight_loop: Option<flight::params::Params>,
    /// End an episode whose vehicle leaves the arena or whose state diverges (`bounds`). The
    /// paper's evaluation turns it off: it flies every case its full length, as the paper did,
    /// and a vehicle blown away still counts in its metrics.
    pub arena: bool,
}

/// How the step-indexed wind schedule (`World::rl_step`) advances; it is never reset between
/// episodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WindClock {
    /// One tick per RL step (`Wind::paper_training` then moves on every 20 steps, across episodes).
    RlSteps,
    /// As the paper's code indexed its disturbance list: one tick after every in-episode step
    /// whose counter is a non-zero multiple of `every` (its `step_counter % flip_freq == 0`, read
    /// before the advance), i.e. five per 102-step episode, the first segment of an episode
    /// continuing the last one's. Pair with a `Wind::Cycle` of `every: 1`.
    PaperCode { every: u32 },
}

impl EnvConfig {
    /// The paper's training setting for `agent`: start (0,0,0) on the floor, goal (0,0,1), 102 steps.
    pub fn training(agent: Agent) -> Self {
        EnvConfig {
            layout: agent.layout(),
            weights: agent.weights(),
            wind: agent.training_wind(),
            start: Vector3::zeros(),
            goal: Vector3::new(0.0, 0.0, 1.0),
            episode_steps: 102,
            autopilot: Config::default(),
            mode: Mode::ClosedLoop,
            physics: Params::cf2x(),
            ideal: None,
            profile: Profile::Physical,
            task: None,
            residual: false,
            keep_integrators: false,
            wind_frame: Frame::World,
            wind_clock: WindClock::RlSteps,
            flight_loop: None,
            arena: true,
        }
    }

    /// The paper-code profile's training setting for `agent` (docs/sources.md, "The paper's code": environments, quirks): the
    /// paper's episode (start (0,0,0), goal (0,0,1), 102 RL steps) on PyBullet's rigid body at 50 Hz
    /// (`Params::cf2x_pybullet`), the paper-code autopilot (`Config::paper_code`), the training
    /// disturbances as a body-frame force indexed as the paper's code did, and the integrators
    /// kept across episodes.
    pub fn paper_code(agent: Agent) -> Self {
        let profile = Profile::PaperCode;
        let wind = match agent.training_wind() {
            Wind::Cycle { vectors, .. } => Wind::Cycle { vectors, every: 1 },
            other => other,
        };
        EnvConfig {
            wind,
            autopilot: profile.autopilot(),
            physics: Params::cf2x_pybullet(profile.physics_hz()),
            profile,
            keep_integrators: profile.keeps_integrators(),
            wind_frame: Frame::Body,
            wind_clock: WindClock::PaperCode { every: 20 },
            ..Self::training(agent)
        }
    }

    /// The training setting of `agent` in `profile` (the flight profile has one task for all).
    pub fn training_in(profile: Profile, agent: Agent) -> Self {
        match profile {
            Profile::Physical => Self::training(agent),
            Profile::PaperCode => Self::paper_code(agent),
            Profile::Flight => Self::flight(),
        }
    }

    /// The paper's evaluation episode in `profile`: from `start` under the constant `wind`, R_nav as
    /// the reward (the flight profile flies its own autopilot to the paper's goal).
    pub fn evaluation_in(
        profile: Profile,
        agent: Agent,
        wind: Vector3<f64>,
        start: Vector3<f64>,
    ) -> Self {
        match profile {
            Profile::Flight => Self::flight_fixed(start, TRAINED_GOAL, Wind::Constant(wind)),
            _ => EnvConfig {
                wind: Wind::Constant(wind),
                start,
                weights: RewardWeights::NAV,
                arena: false,
                ..Self::training_in(profile, agent)
            },
        }
    }

    /// The flight profile's training task for a preference-conditioned planner: the product's
    /// autopilot (`Config::flight`) and its whole flight loop with the autopilot's default
    /// parameters (fence, carrot, hold radius, arrival tolerance, speed limit), the flight
    /// observation, the residual on the p-step.
    pub fn flight() -> Self {
        let profile = Profile::Flight;
        let task = FlightTask::default();
        let autopilot = profile.autopilot();
        let episode_steps = (task.episode_s / autopilot.executor.max_duration_s).round() as u32;
        let mut physics = Params::cf2x();
        physics.physics_hz = profile.physics_hz();
        let table = flight::params::Params::default();
        EnvConfig {
            layout: profile.preference_layout(),
            weights: RewardWeights {
                nav: 1.0,
                err: task.lambda,
                action: 0.0,
            },
            wind: Wind::Calm,
            start: Vector3::zeros(),
            goal: Vector3::new(0.0, 0.0, 1.0),
            episode_steps,
            autopilot,
            mode: Mode::ClosedLoop,
            physics,
            ideal: None,
            profile,
            task: Some(task.clone()),
            residual: task.residual,
            keep_integrators: false,
            wind_frame: Frame::World,
            wind_clock: WindClock::RlSteps,
            flight_loop: Some(table),
            arena: true,
        }
    }

    /// A flight-profile episode with a fixed start, goal and wind (evaluation).
    pub fn flight_fixed(start: Vector3<f64>, goal: Vector3<f64>, wind: Wind) -> Self {
        EnvConfig {
            start,
            goal,
            wind,
            task: None,
            ..Self::flight()
        }
    }

    /// The paper's evaluation: start (2,0,0), a constant wind, R_nav as the reward.
    pub fn evaluation(agent: Agent, wind: Vector3<f64>) -> Self {
        EnvConfig {
            wind: Wind::Constant(wind),
            start: Vector3::new(2.0, 0.0, 0.0),
            weights: RewardWeights::NAV,
            arena: false,
            ..Self::training(agent)
        }
    }
}

/// What one RL step did, beyond what PPO needs: the executed action in full.
#[derive(Clone, Debug)]
pub struct StepInfo {
    pub action: Action,
    pub outcome: Outcome,
    /// The leaky action-error state after the step.
    pub error_state: Vector3<f64>,
}

/// The paper's navigation task: the `sim` world, flown one closed-loop action per step by the
/// autopilot's PID and executor, observed through the autopilot's observer; or the flight task
/// (`EnvConfig::task`), flown by the autopilot's whole flight loop (`flight`).
#[derive(Clone, Debug)]
pub struct QuadEnv {
    pub cfg: EnvConfig,
    plant: SimPlant,
    pilot: Pilot,
    t: u32,
    /// Draws w per episode (the conditioned agent's training); `None`: w stays where it is set.
    preference_rng: Option<rand_chacha::ChaCha8Rng>,
    /// Draws the flight task's episodes.
    task_rng: rand_chacha::ChaCha8Rng,
    phase: Phase,
}

/// What flies the env's steps.
// One per env, never moved in a hot loop: the paper's stepper stays inline (its every step reads
// it), the flight loop is boxed.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
enum Pilot {
    /// The paper's episodes: the RL step alone, one action per env step.
    Step(Stepper),
    /// The flight task: the autopilot's flight loop (supervision, GUIDED, the hold), an env step
    /// from one of the planner's decisions to the next.
    Loop(Box<flight::FlightLoop>, flight_episode::Episode),
}

impl Pilot {
    fn stepper(&self) -> &Stepper {
        match self {
            Pilot::Step(s) => s,
            Pilot::Loop(l, _) => &l.stepper,
        }
    }

    fn stepper_mut(&mut self) -> &mut Stepper {
        match self {
            Pilot::Step(s) => s,
            Pilot::Loop(l, _) => &mut l.stepper,
        }
    }
}

impl QuadEnv {
    pub fn new(cfg: EnvConfig) -> Self {
        let ap = &cfg.autopilot;
        let mut world = World::new(cfg.physics.clone(), cfg.start, cfg.wind.clone());
        world.wind_frame = cfg.wind_frame;
        let plant = SimPlant::new(world, ap.executor.control_hz);
        let mut stepper = Stepper::new(ap, cfg.layout, cfg.mode, cfg.goal);
        stepper.ideal = cfg.ideal.clone();
        stepper.residual = cfg.residual;
        stepper.base = cfg
            .task
            .as_ref()
            .and_then(|t| t.residual_base.as_ref())
            .and_then(|b| b.parse().ok());
        let pilot = match &cfg.flight_loop {
            Some(params) => Pilot::Loop(
                Box::new(flight::FlightLoop::new(ap, stepper, params.clone())),
                flight_episode::Episode::default(),
            ),
            None => Pilot::Step(stepper),
        };
        QuadEnv {
            cfg,
            plant,
            pilot,
            t: 0,
            preference_rng: None,
            task_rng: rand_chacha::ChaCha8Rng::seed_from_u64(0),
            phase: Phase::Plan,
        }
    }

    /// Seed the stream the flight task draws its episodes from.
    pub fn seed_task(&mut self, seed: u64) {
        self.task_rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    }

    /// The goal of the current episode.
    pub fn goal(&self) -> Vector3<f64> {
        self.pilot.stepper().goal()
    }

    /// Sample the preference w anew at every reset ([`sample_preference`]), from a stream seeded
    /// `seed`, so a run's sequence of preferences is fixed by its seed.
    pub fn sample_preferences(&mut self, seed: u64) {
        use rand::SeedableRng;
        self.preference_rng = Some(rand_chacha::ChaCha8Rng::seed_from_u64(seed));
    }

    pub fn world(&self) -> &World {
        &self.plant.world
    }

    /// Start the step-indexed wind schedule at `rl_step` (the training cycle has 7 × 20 = 140).
    pub fn set_wind_phase(&mut self, rl_step: u64) {
        self.plant.world.rl_step = rl_step;
    }

    pub fn observer_mut(&mut self) -> &mut flight::Observer {
        &mut self.pilot.stepper_mut().observer
    }

    /// The flight code the env runs (PID, executor, observer).
    pub fn stepper(&self) -> &Stepper {
        self.pilot.stepper()
    }

    /// The autopilot's flight loop, when the env flies the flight task through it.
    pub fn flight_loop(&self) -> Option<&flight::FlightLoop> {
        match &self.pilot {
            Pilot::Loop(l, _) => Some(l),
            Pilot::Step(_) => None,
        }
    }

    /// One RL step with everything that happened: [`QuadEnv::begin_step`], the executor on this
    /// env's plant, [`QuadEnv::finish_step`] (the flight task: from one decision of the flight
    /// loop to the next, `flight_episode`).
    pub fn step_full(&mut self, a: &[f32]) -> (Step, StepInfo) {
        if matches!(self.pilot, Pilot::Loop(..)) {
            return self.flight_step(a);
        }
        let p = self.begin_step(a);
        let Pilot::Step(s) = &mut self.pilot else {
            unreachable!("checked above")
        };
        let outcome = s
            .executor
            .execute(&mut self.plant, &mut s.pid, &p.action)
            .expect("the in-process plant cannot fail");
        self.finish_step(p, outcome)
    }

    /// What action `a` flies from here (a batched executor flies many envs' at once between this
    /// and [`QuadEnv::finish_step`], `crate::batch_env`).
    pub(crate) fn begin_step(&self, a: &[f32]) -> Prepared {
        self.pilot.stepper().prepare(&self.plant.estimate(), a)
    }

    /// The plant and the flight code, for a batched executor to fly this env's action.
    pub(crate) fn parts(&mut self) -> (&mut SimPlant, &mut Stepper) {
        (&mut self.plant, self.pilot.stepper_mut())
    }

    /// The step's reward, ends and observation once `p` was flown with `outcome`.
    pub(crate) fn finish_step(&mut self, p: Prepared, outcome: Outcome) -> (Step, StepInfo) {
        let stepper = self.pilot.stepper_mut();
        let goal = stepper.goal();
        let rec = stepper.record(p, outcome);
        match self.cfg.wind_clock {
            WindClock::RlSteps => self.plant.world.rl_step += 1,
            WindClock::PaperCode { every } => {
                if self.t != 0 && self.t.is_multiple_of(every.max(1)) {
                    self.plant.world.rl_step += 1;
                }
            }
        }
        self.t += 1;

        let est = self.plant.estimate();
        // Every profile's arena (`bounds`): the vehicle blown or flown far away, or diverged.
        let escaped = self.cfg.arena && bounds::escape(&self.plant.world.state).is_some();
        let err = reward::err(&rec.error_state);
        let nav = reward::nav(&rec.outcome.end, &goal);
        let act = reward::action_l2(&rec.action.scaled());
        let w = self.cfg.weights;
        // A preference-conditioned policy's scalar reward is its episode's utility u_w.
        let stepper = self.pilot.stepper_mut();
        let pref = if self.cfg.layout.preference_index().is_some() {
            stepper.observer.preference
        } else {
            1.0
        };
        let r = w.nav * nav + w.err * pref * err + w.action * act;
        let obs = stepper.observe(&est);
        let step = Step {
            obs,
            reward: r as f32,
            objectives: [nav as f32, err as f32],
            terminated: escaped,
            truncated: !escaped && self.t >= self.cfg.episode_steps,
        };
        if step.terminated || step.truncated {
            stepper.observer.end_episode();
        }
        let info = StepInfo {
            action: rec.action,
            outcome: rec.outcome,
            error_state: rec.error_state,
        };
        (step, info)
    }
}

impl Env for QuadEnv {
    fn obs_dim(&self) -> usize {
        self.cfg.layout.dim()
    }

    fn act_dim(&self) -> usize {
        4
    }

    fn reset(&mut self) -> Vec<f32> {
        if matches!(self.pilot, Pilot::Loop(..)) {
            return self.flight_reset();
        }
        if let Some(task) = &self.cfg.task {
            let horizon =
                self.cfg.episode_steps as f64 * self.cfg.autopilot.executor.max_duration_s;
            let d = task.draw(&mut self.task_rng, horizon);
            self.cfg.start = d.start;
            self.cfg.goal = d.goal;
            self.plant.world.wind = d.wind;
            self.plant.world.wind_frame = d.frame;
        }
        self.plant.world.reset(self.cfg.start);
        let stepper = self.pilot.stepper_mut();
        stepper.set_goal(self.cfg.goal);
        stepper.reset(self.cfg.keep_integrators);
        self.phase = Phase::Plan;
        if let Some(rng) = &mut self.preference_rng {
            stepper.observer.preference = sample_preference(rng);
        }
        self.t = 0;
        let est = self.plant.estimate();
        stepper.observe(&est)
    }

    fn step(&mut self, action: &[f32]) -> Step {
        self.step_full(action).0
    }

    fn batch_engine(envs: &[Self]) -> Option<Box<dyn crate::vec_env::BatchEngine<Self>>> {
        crate::batch_env::BatchedQuadEnvs::for_envs(envs)
            .map(|e| Box::new(e) as Box<dyn crate::vec_env::BatchEngine<Self>>)
    }
}

pub mod bounds;
pub mod facts;
mod flight_episode;

#[cfg(test)]
mod tests;
