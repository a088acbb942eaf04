//! COMMAND_LONG and COMMAND_INT: every command addressed to us gets a COMMAND_ACK addressed to its
//! sender, with the reason for a refusal in a STATUSTEXT beside it.

use super::telemetry::{autopilot_version, build, telemetry};
use super::{for_us, say, setpoint, Ctx, Reply};
use flight::fsm::{Severity, Verdict};
use flight::params;
use mavlink::dialects::common::*;
use mavlink::MessageData;

/// A command as either message carries it, and who sent it. COMMAND_INT's x/y stay exact (degrees
/// × 1e7 would lose a third of a metre as the f32 params of COMMAND_LONG).
pub struct Cmd {
    pub command: MavCmd,
    pub p: [f32; 7],
    /// COMMAND_INT only: its frame and x, y as integers.
    pub int: Option<(MavFrame, i32, i32)>,
    /// The sender (system, component): the ack is addressed to it.
    pub from: (u8, u8),
}

impl Cmd {
    pub fn long(command: MavCmd, p: [f32; 7], from: (u8, u8)) -> Cmd {
        Cmd {
            command,
            p,
            int: None,
            from,
        }
    }

    pub fn int(c: &COMMAND_INT_DATA, from: (u8, u8)) -> Cmd {
        Cmd {
            command: c.command,
            p: [
                c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
            ],
            int: Some((c.frame, c.x, c.y)),
            from,
        }
    }

    fn ack(&self, result: MavResult) -> Reply {
        ack(self.command as u16, result, self.from)
    }
}

/// COMMAND_ACK for command id `command` (raw, so ids the dialect cannot name are answered too),
/// addressed to `to` (system, component), so each of several ground stations can tell its own.
pub(crate) fn ack(command: u16, result: MavResult, to: (u8, u8)) -> Reply {
    Reply::Ack {
        command,
        result,
        to,
    }
}

pub(crate) fn verdict_result(v: Verdict) -> MavResult {
    match v {
        Verdict::Accepted => MavResult::MAV_RESULT_ACCEPTED,
        Verdict::TemporarilyRejected => MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        Verdict::Denied => MavResult::MAV_RESULT_DENIED,
        Verdict::Failed => MavResult::MAV_RESULT_FAILED,
    }
}

fn whole(x: f32) -> Option<u32> {
    (x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x < u32::MAX as f32).then_some(x as u32)
}

/// Run a command if it is addressed to us, else say why it was ignored.
pub fn addressed(sys: u8, comp: u8, cmd: &Cmd, ctx: &mut Ctx, out: &mut Vec<Reply>) {
    if for_us(sys, comp) {
        run(cmd, ctx, out);
    } else {
        say(
            out,
            Severity::Notice,
            format!("ignored command for system {sys}"),
        );
    }
}

fn run(c: &Cmd, ctx: &mut Ctx, out: &mut Vec<Reply>) {
    let (cmd, p) = (c.command, &c.p);
    let pos = ctx.pos();
    let result = match cmd {
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
            let force = p[1] == 21196.0;
            if p[0] == 1.0 {
                verdict_result(ctx.fsm.arm())
            } else if p[0] == 0.0 {
                verdict_result(ctx.fsm.disarm(force))
            } else {
                MavResult::MAV_RESULT_DENIED
            }
        }
        MavCmd::MAV_CMD_NAV_TAKEOFF => {
            verdict_result(ctx.fsm.takeoff(p[6] as f64, &pos, ctx.params))
        }
        MavCmd::MAV_CMD_NAV_LAND => verdict_result(ctx.fsm.land()),
        MavCmd::MAV_CMD_DO_SET_MODE => match whole(p[1]) {
            Some(m) => verdict_result(ctx.fsm.set_mode(m, &pos)),
            None => MavResult::MAV_RESULT_DENIED,
        },
        MavCmd::MAV_CMD_MISSION_START => verdict_result(ctx.fsm.set_mode(3, &pos)),
        MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => {
            let seq = whole(p[0]).filter(|&s| s <= u16::MAX as u32);
            match seq.map(|s| ctx.fsm.set_mission_current(s as u16, &pos)) {
                Some(Ok(())) => MavResult::MAV_RESULT_ACCEPTED,
                Some(Err(e)) => {
                    say(out, Severity::Warning, format!("set current refused: {e}"));
                    MavResult::MAV_RESULT_DENIED
                }
                None => MavResult::MAV_RESULT_DENIED,
            }
        }
        MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
            // MAVSDK's set_current_speed: the planner's speed limit, for now (not saved).
            if p[1] == -1.0 {
                MavResult::MAV_RESULT_ACCEPTED
            } else {
                match ctx.params.set(params::V_MAX, p[1]) {
                    Ok(_) => {
                        out.extend(super::param_value_named(ctx.params, params::V_MAX));
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                    Err(e) => {
                        say(out, Severity::Warning, format!("speed refused: {e}"));
                        MavResult::MAV_RESULT_DENIED
                    }
                }
            }
        }
        MavCmd::MAV_CMD_DO_REPOSITION => setpoint::reposition(c, ctx, out),
        MavCmd::MAV_CMD_CONDITION_YAW => setpoint::condition_yaw(c, ctx, out),
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => match whole(p[0]) {
            None => MavResult::MAV_RESULT_DENIED,
            Some(id) => match ctx.rates.set_interval_us(id, p[1]) {
                Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
                Err(e) => {
                    say(out, Severity::Warning, e);
                    MavResult::MAV_RESULT_DENIED
                }
            },
        },
        MavCmd::MAV_CMD_REQUEST_MESSAGE => {
            match whole(p[0]).and_then(|id| telemetry(id, ctx.snapshot)) {
                Some(m) => {
                    out.push(c.ack(MavResult::MAV_RESULT_ACCEPTED));
                    out.push(m);
                    return;
                }
                None => MavResult::MAV_RESULT_DENIED,
            }
        }
        MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
            out.push(c.ack(MavResult::MAV_RESULT_ACCEPTED));
            out.push(Reply::Msg(MavMessage::AUTOPILOT_VERSION(
                autopilot_version(),
            )));
            return;
        }
        MavCmd::MAV_CMD_GET_HOME_POSITION => {
            out.push(c.ack(MavResult::MAV_RESULT_ACCEPTED));
            out.extend(build(HOME_POSITION_DATA::ID, ctx.snapshot).map(Reply::Msg));
            return;
        }
        other => {
            say(
                out,
                Severity::Notice,
                format!("command {} not supported", other as u32),
            );
            MavResult::MAV_RESULT_UNSUPPORTED
        }
    };
    out.push(c.ack(result));
}
