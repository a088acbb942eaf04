//! What crosses a UDP socket in marq, shared by the `sim` and the `autopilot` so both ends compile
//! one definition: the frames (the paper's ENU inside, MAVLink's NED on the wire), the HIL
//! convention (which MAVLink messages carry the vehicle's truth one way and the motor commands the
//! other), and the MAVLink framing itself (encoding, decoding, signing, counting what is dropped).

pub mod frames;
pub mod hilmsg;
pub mod link;
