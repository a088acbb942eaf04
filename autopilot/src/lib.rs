//! marq flight stack (filled in by the autopilot-core issue).

pub mod net;
