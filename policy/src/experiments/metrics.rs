//! The evaluation metrics of table metrics, as pure functions of a trajectory or an episode: distance
//! travelled, smoothness, average ascent step, converged, and the action-error curve.

use nalgebra::Vector3;

/// Σ‖p_{k+1} − p_k‖ over the samples [m].
pub fn distance_travelled(traj: &[Vector3<f64>]) -> f64 {
    traj.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Mean magnitude of the second derivative over the flight, (1/T)∫‖τ''(t)‖dt [m/s²], from samples
/// `dt` apart (central second differences). A straight line at constant speed scores 0; a circle of
/// radius R at angular rate ω scores R·ω².
pub fn smoothness(traj: &[Vector3<f64>], dt: f64) -> f64 {
    if traj.len() < 3 {
        return 0.0;
    }
    let sum: f64 = traj
        .windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).norm() / (dt * dt))
        .sum();
    sum / (traj.len() - 2) as f64
}

/// RL steps over which the ascent step is averaged: climbing 1 m at the 5 cm limit takes 20.
pub const ASCENT_STEPS: usize = 20;

/// Mean L2 norm of the scaled action [Δx, Δy, Δz, speed] over the first `steps` actions.
pub fn average_ascent_step(scaled_actions: &[[f64; 4]], steps: usize) -> f64 {
    let n = scaled_actions.len().min(steps);
    if n == 0 {
        return 0.0;
    }
    scaled_actions[..n]
        .iter()
        .map(|a| a.iter().map(|x| x * x).sum::<f64>().sqrt())
        .sum::<f64>()
        / n as f64
}

/// The paper's convergence criterion: the final position within 10 cm of the goal.
pub const CONVERGED_M: f64 = 0.10;

pub fn converged(end: &Vector3<f64>, goal: &Vector3<f64>) -> bool {
    (end - goal).norm() <= CONVERGED_M
}

/// RL steps of the rollout the paper's test script logged: `range(0, int(2 s · 50 Hz))`.
pub const CODE_ROLLOUT_STEPS: usize = 100;

/// Steps the paper's notebook averaged the ascent over ("consider 5 steps").
pub const CODE_ASCENT_STEPS: usize = 5;

/// The paper's notebook's convergence radius (its text says 10 cm; its code tested < 0.20 m).
pub const CODE_CONVERGED_M: f64 = 0.20;

/// The paper's notebook's smoothness: the mean squared norm of the second difference of the
/// RL-step positions, mean ‖p_i − 2p_{i+1} + p_{i+2}‖² [m²] (per step, not per second).
pub fn code_smoothness(positions: &[Vector3<f64>]) -> f64 {
    if positions.len() < 3 {
        return 0.0;
    }
    positions
        .windows(3)
        .map(|w| (w[0] - 2.0 * w[1] + w[2]).norm_squared())
        .sum::<f64>()
        / (positions.len() - 2) as f64
}

/// The paper's notebook's ascent step: the mean executed step ‖p_i − p_{i+1}‖ over the first
/// `steps` RL steps [m] (its column header says "L2 norm of action"; its code measured the motion).
pub fn code_ascent_step(positions: &[Vector3<f64>], steps: usize) -> f64 {
    let n = positions.len().saturating_sub(1).min(steps);
    if n == 0 {
        return 0.0;
    }
    positions
        .windows(2)
        .take(n)
        .map(|w| (w[1] - w[0]).norm())
        .sum::<f64>()
        / n as f64
}

/// The paper's notebook's convergence: the last logged position within 0.20 m of the goal.
pub fn code_converged(last: &Vector3<f64>, goal: &Vector3<f64>) -> bool {
    (last - goal).norm() < CODE_CONVERGED_M
}

/// The paper's action-error curve: intended minus executed distance, ‖Δ_t‖ − ‖p_{t+1} − p_t‖ [m].
pub fn intended_minus_executed(
    delta: &Vector3<f64>,
    start: &Vector3<f64>,
    end: &Vector3<f64>,
) -> f64 {
    delta.norm() - (end - start).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_line() {
        let dt = 0.01;
        let traj: Vec<_> = (0..=100)
            .map(|k| Vector3::new(0.3 * k as f64 * dt, 0.0, 0.4 * k as f64 * dt))
            .collect();
        assert!((distance_travelled(&traj) - 0.5).abs() < 1e-12);
        assert!(smoothness(&traj, dt) < 1e-9);
    }

    #[test]
    fn circle() {
        let (r, w, dt) = (0.5, 2.0, 1e-3);
        let n = (std::f64::consts::TAU / w / dt).round() as usize;
        let traj: Vec<_> = (0..=n)
            .map(|k| {
                let t = k as f64 * dt;
                Vector3::new(r * (w * t).cos(), r * (w * t).sin(), 1.0)
            })
            .collect();
        assert!((distance_travelled(&traj) - r * w * n as f64 * dt).abs() < 1e-6);
        assert!((smoothness(&traj, dt) - r * w * w).abs() < 1e-4);
    }

    #[test]
    fn zig_zag() {
        // Alternating ±1 cm in y while moving 1 cm in x per sample: each inner corner turns by 2 cm.
        let dt = 0.1;
        let traj: Vec<_> = (0..11)
            .map(|k| Vector3::new(0.01 * k as f64, if k % 2 == 0 { 0.0 } else { 0.01 }, 0.0))
            .collect();
        assert!((distance_travelled(&traj) - 10.0 * 0.01 * 2f64.sqrt()).abs() < 1e-12);
        assert!((smoothness(&traj, dt) - 0.02 / (dt * dt)).abs() < 1e-9);
    }

    #[test]
    fn the_paper_codes_metrics_on_rl_step_positions() {
        // A zig-zag of ±1 cm in y on 1 cm steps in x: each second difference is 2 cm, squared.
        let p: Vec<_> = (0..11)
            .map(|k| Vector3::new(0.01 * k as f64, if k % 2 == 0 { 0.0 } else { 0.01 }, 0.0))
            .collect();
        assert!((code_smoothness(&p) - 4e-4).abs() < 1e-15);
        assert!((code_ascent_step(&p, 5) - 0.01 * 2f64.sqrt()).abs() < 1e-15);
        let line: Vec<_> = (0..10)
            .map(|k| Vector3::new(0.0, 0.0, 0.1 * k as f64))
            .collect();
        assert!(code_smoothness(&line) < 1e-20);
        assert!((code_ascent_step(&line, 5) - 0.1).abs() < 1e-12);
        assert_eq!(code_ascent_step(&line[..1], 5), 0.0);
        let goal = Vector3::new(0.0, 0.0, 1.0);
        assert!(code_converged(&Vector3::new(0.0, 0.19, 1.0), &goal));
        assert!(!code_converged(&Vector3::new(0.0, 0.2, 1.0), &goal));
    }

    #[test]
    fn ascent_step_convergence_and_action_error() {
        let acts = vec![
            [0.03, 0.0, 0.04, 0.0],
            [0.0, 0.0, 0.0, 0.5],
            [9.0, 9.0, 9.0, 9.0],
        ];
        assert!((average_ascent_step(&acts, 2) - 0.275).abs() < 1e-12);
        assert_eq!(average_ascent_step(&[], 20), 0.0);
        let goal = Vector3::new(0.0, 0.0, 1.0);
        assert!(converged(&Vector3::new(0.0, 0.06, 1.079), &goal));
        assert!(!converged(&Vector3::new(0.0, 0.07, 1.08), &goal));
        let d = Vector3::new(0.03, 0.0, 0.04);
        assert!(
            (intended_minus_executed(&d, &Vector3::zeros(), &Vector3::new(0.0, 0.0, 0.02)) - 0.03)
                .abs()
                < 1e-12
        );
    }
}
