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

// The wire modules are the autopilot's files, compiled here too so both ends share one definition.
#[path = "../../autopilot/src/frames.rs"]
pub mod frames;
pub mod hil;
#[path = "../../autopilot/src/hilmsg.rs"]
pub mod hilmsg;
#[path = "../../autopilot/src/link.rs"]
pub mod link;
