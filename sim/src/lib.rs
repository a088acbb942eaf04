//! marq's physical world: the Crazyflie 2.x (CF2X) as gym-pybullet-drones models it, integrated at
//! 240 Hz (50 Hz with PyBullet's body for the paper-code profile), with wind disturbances. The core
//! (`params`, `physics`, `wind`, `world`, `batch`, and `pace`, the real-time deadlines) is pure
//! code with no I/O; the shells around it are `hil` (the MAVLink HIL server over UDP), `gcs` (the
//! wind parameters' endpoint) and `bench`, which the `sim` binary runs.

pub mod batch;
pub mod bench;
pub mod gcs;
pub mod pace;
pub mod params;
pub mod physics;
pub mod trig;
pub mod wind;
pub mod world;

pub use params::Params;
pub use physics::State;
pub use wind::{Frame, Wind, WindSpec};
pub use world::World;

pub mod hil;

// The wire is its own crate (shared with the autopilot).
pub use wire::{frames, hilmsg, link};
