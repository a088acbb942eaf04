//! The paper's reachability analysis (§ "Reachability Analysis of Single-objective Reinforcement
//! Learning") on top of the solver crate `reach`: each agent's measured action errors become the
//! disturbance of ẋ = u + d, the tubes are compared with the paper's qualitative claims, the real
//! closed loop is flown from grid points against a tube's verdict, and a trained policy's own tube
//! is computed with its actions as the control field.
//!
//! - [`stats`]: an agent's action-error statistics → disturbance rates;
//! - [`policy_tube`]: the tube of a trained policy (its actions as the control field);
//! - [`model`]: loading a trained policy once, one instance per worker;
//! - [`rollout`]: the real closed loop flown from grid points, against a tube's verdict;
//! - [`claims`]: the paper's qualitative claims → holds / partly / does not hold;
//! - [`report`]: the results section (tubes, figures, data, markdown);
//! - [`cli`]: `policy reach`.

pub mod claims;
pub mod cli;
pub mod model;
pub mod policy_tube;
pub mod report;
pub mod rollout;
pub mod stats;

pub use reach::Error;

/// The paper's target: the ball of radius 0.1 m about the hover point (0, 0, 1).
pub const TARGET_CENTER: [f64; 3] = [0.0, 0.0, 1.0];
pub const TARGET_RADIUS: f64 = 0.1;
/// The paper's horizon τ, seconds.
pub const PAPER_TAU: f64 = 3.0;
