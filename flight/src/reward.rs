//! The paper's reward objectives, as pure functions: R_nav (eq. rew1), R_err (eq. rew2), and the
//! action-L2 penalty of the dist-err-u ablation ("similar to LQR cost").

use nalgebra::Vector3;

/// R_nav = −‖p_{t+1} − p_d‖².
pub fn nav(pos_next: &Vector3<f64>, goal: &Vector3<f64>) -> f64 {
    -(pos_next - goal).norm_squared()
}

/// R_e = −(x_e² + y_e² + z_e²).
pub fn err(error: &Vector3<f64>) -> f64 {
    -error.norm_squared()
}

/// −‖a‖² of the scaled 4-d action [Δx, Δy, Δz, speed] (the paper's code penalised the scaled action).
pub fn action_l2(scaled: &[f64; 4]) -> f64 {
    -scaled.iter().map(|x| x * x).sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_values() {
        let goal = Vector3::new(0.0, 0.0, 1.0);
        assert_eq!(nav(&Vector3::new(2.0, 0.0, 0.0), &goal), -5.0);
        assert_eq!(nav(&goal, &goal), 0.0);
        assert!((err(&Vector3::new(0.1, -0.2, 0.0)) + 0.05).abs() < 1e-15);
        assert!((action_l2(&[0.05, 0.05, -0.05, 0.5]) + 0.2575).abs() < 1e-15);
    }
}
