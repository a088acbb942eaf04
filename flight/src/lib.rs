//! marq's flight core: everything the vehicle computes, as plain structs and functions with no
//! sockets, clocks or threads — configuration and profiles, the DSL cascaded PID, the closed-loop
//! action executor (one vehicle, and N at once in `batch`), the paper's observation and rewards,
//! the one RL step training and flight both call (`rl_step`), the one flight loop every flight runs
//! (`flight_loop`: supervision, modes, GUIDED with the hand-over to the PID hold), the fence, the mode machine (`fsm`), missions, parameters, and the networks for inference.
//! Its one file access is reading a model directory (`net`), so training and flight read the same
//! bytes. The `autopilot` crate is the process around it (HIL link, ground control, tlog, the
//! loop); the training environment (`policy`) runs the very same code in-process.

pub mod auto;
pub mod batch;
pub mod classical;
pub mod config;
pub mod executor;
pub mod fence;
pub mod flight_loop;
pub mod fsm;
pub mod handover;
pub mod home;
pub mod mission;
pub mod net;
pub mod observe;
pub mod params;
pub mod pid;
pub mod planner;
pub mod plant;
pub mod profile;
pub mod reward;
pub mod rl_step;
pub mod rtl;

pub use config::Config;
pub use executor::{Action, Executor, Mode, Outcome};
pub use flight_loop::FlightLoop;
pub use observe::{Layout, Observer};
pub use pid::{Pid, Target};
pub use plant::{Estimate, Plant, PlantError};
pub use profile::Profile;
pub use rl_step::{IdealModel, StepRecord, Stepper};
