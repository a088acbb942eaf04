//! The autopilot process around the flight core (`flight`): the HIL link to the sim (`hil`), the
//! ground-control MAVLink endpoint (`gcs`), the tlog, the parameter file, and the single-threaded
//! loop that ties them to the mode machine and the RL step (`runner`). Sockets, files and clocks
//! live here and nowhere in the core.

pub mod gcs;
pub mod hil;
pub mod param_file;
pub mod runner;
pub mod tlog;

// The wire is its own crate (shared with the sim); re-exported where the process's modules use it.
pub use wire::{frames, hilmsg, link};
