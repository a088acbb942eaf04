//! marq's flight stack as a library with no I/O: configuration, the DSL cascaded PID, the closed-loop
//! action executor, the paper's observation and rewards. The `autopilot` binary flies it over MAVLink;
//! the training environment runs the very same code in-process.

pub mod auto;
pub mod batch;
pub mod config;
pub mod executor;
pub mod fence;
pub mod flight;
pub mod gcs;
pub mod guided;
pub mod handover;
pub mod hil;
pub mod home;
pub mod mission;
pub mod net;
pub mod observe;
pub mod param_file;
pub mod params;
pub mod pid;
pub mod planner;
pub mod plant;
pub mod profile;
pub mod reward;
pub mod rl_step;
pub mod runner;
pub mod tlog;

pub use config::Config;
pub use executor::{Action, Executor, Mode, Outcome};
pub use observe::{Layout, Observer};
pub use pid::{Pid, Target};
pub use plant::{Estimate, Plant, PlantError};
pub use profile::Profile;
pub use rl_step::{IdealModel, StepRecord, Stepper};

// The wire is its own crate (shared with the sim); re-exported where the autopilot's modules use it.
pub use wire::{frames, hilmsg, link};
