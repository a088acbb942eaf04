//! marq's physical world: the Crazyflie 2.x (CF2X) as gym-pybullet-drones models it, integrated at
//! 240 Hz, with wind disturbances. Pure code, no I/O; the `sim` binary puts it behind MAVLink HIL.

pub mod batch;
pub mod bench;
pub mod gcs;
pub mod params;
pub mod physics;
pub mod wind;
pub mod world;

pub use params::Params;
pub use physics::State;
pub use wind::{Frame, Wind, WindSpec};
pub use world::World;

pub mod hil;

// The wire is its own crate (shared with the autopilot).
pub use wire::{frames, hilmsg, link};
