//! Evaluation flights as animated GIFs (`policy eval --gif`): each agent's seed-0 model flown on
//! the evaluation episode under the 0.075 N xyz wind (the case the error statistics come from),
//! one frame per action showing the vehicle's true position and attitude after it and the path
//! through the positions the actions reached.

use crate::experiments::eval::{Actor, Direction, PAPER_START};
use crate::reproduce::{model_dirs, profile_root, REPORTED};
use flight::net::Policy;
use learn::env::{Agent, Env, EnvConfig, IdealModel, QuadEnv};
use marq_plot::animation::{self, Film, Sample, Settings};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Actions shown per second of playback.
pub const ACTIONS_PER_S: f64 = 10.0;

/// One episode: the state after reset and after every action (`t` counts actions), and the goal
/// and wind.
pub struct Flown {
    pub samples: Vec<Sample>,
    pub goal: Vector3<f64>,
    pub wind: Vector3<f64>,
}

/// Fly `actor` deterministically on `cfg`'s episode, recording a sample per action.
pub fn fly(cfg: EnvConfig, actor: &mut dyn Actor) -> Flown {
    let mut env = QuadEnv::new(cfg);
    let mut obs = env.reset();
    actor.reset();
    let at = |env: &QuadEnv, k: usize| Sample {
        t: k as f64,
        pos: env.world().state.pos,
        att: env.world().state.att,
    };
    let mut samples = vec![at(&env, 0)];
    loop {
        let a = actor.act(&obs);
        let (step, _) = env.step_full(&a);
        samples.push(at(&env, samples.len()));
        obs = step.obs;
        if step.terminated || step.truncated {
            break;
        }
    }
    Flown {
        samples,
        goal: env.goal(),
        wind: env.world().wind_force(),
    }
}

/// Write `<dir>/<profile>-<agent>.gif` for every agent with a model in `models` (seed 0 of each);
/// returns the files written with their frame counts.
pub fn write_agent_gifs(models: &Path, dir: &Path) -> Result<Vec<(PathBuf, usize)>, String> {
    let mut written = Vec::new();
    for profile in REPORTED {
        let root = profile_root(models, profile);
        for agent in Agent::ALL {
            let Some(d) = model_dirs(&root, agent).into_iter().next() else {
                continue;
            };
            let mut p = Policy::load(&d).map_err(|e| format!("{}: {e}", d.display()))?;
            let ideal: Option<Arc<dyn IdealModel>> = crate::agents::ideal_for(agent, models)?;
            let mut cfg =
                EnvConfig::evaluation_in(profile, agent, Direction::Xyz.force(0.075), PAPER_START);
            cfg.ideal = ideal;
            let f = fly(cfg, &mut p);
            let path = dir.join(format!("{}-{}.gif", profile.name(), agent.name()));
            let film = Film {
                samples: &f.samples,
                goal: f.goal,
                wind: f.wind,
                fence: None,
            };
            let set = Settings {
                fps: ACTIONS_PER_S,
                speed: ACTIONS_PER_S,
                ..Settings::default()
            };
            let n = animation::write_gif(&path, &film, &set).map_err(|e| e.to_string())?;
            written.push((path, n));
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flight_records_the_reset_and_every_action_in_order() {
        let mut pc = flight::planner::PController::new(0.05);
        let cfg = EnvConfig::evaluation_in(
            flight::Profile::Physical,
            Agent::Baseline,
            Direction::Xyz.force(0.075),
            PAPER_START,
        );
        let steps = cfg.episode_steps as usize;
        let f = fly(cfg, &mut pc);
        assert!(f.samples.len() >= 2 && f.samples.len() <= steps + 1);
        assert_eq!(f.samples[0].pos, PAPER_START);
        assert!(f.samples.windows(2).all(|w| w[1].t == w[0].t + 1.0));
        // The reference planner converges in the paper's episode (as in the evaluation's test).
        let end = f.samples.last().unwrap().pos;
        assert!((end - f.goal).norm() < 0.1, "ends at {end:?}");
        assert!((f.wind - Vector3::repeat(0.075)).norm() < 1e-12);
    }
}
