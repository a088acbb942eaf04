//! AUTO: the mode machine's side of the mission. Entering AUTO starts (or resumes) the mission at
//! its current item; each control period `auto_step` asks the mission whether the leg has arrived
//! and applies what comes next: a new leg becomes the goal the GUIDED flight path flies, NAV_LAND
//! hands over to LAND, the end of the mission holds in LOITER, and DO items set parameters.

use crate::fsm::{FlightMode, Fsm, Severity, Verdict};
use crate::mission::Effect;
use crate::params::{self, Params};
use nalgebra::Vector3;

impl Fsm {
    /// AUTO: fly the mission from its current item (refused, with the reason, when it cannot).
    pub(crate) fn enter_auto(&mut self, pos: &Vector3<f64>) -> Verdict {
        match self.mission.begin(pos, !self.flying()) {
            Err(e) => {
                self.say(Severity::Warning, e);
                Verdict::Denied
            }
            Ok(effects) => {
                self.mode = FlightMode::Auto;
                self.goal = None;
                self.interrupt();
                self.say(Severity::Info, "mode AUTO");
                self.apply_mission(effects, pos);
                Verdict::Accepted
            }
        }
    }

    /// Jump to mission item `seq` (MISSION_SET_CURRENT); in AUTO the new leg starts at once.
    pub fn set_mission_current(&mut self, seq: u16, pos: &Vector3<f64>) -> Result<(), String> {
        self.mission.set_current(seq)?;
        if self.mode == FlightMode::Auto {
            let effects = self.mission.begin(pos, !self.flying())?;
            self.apply_mission(effects, pos);
        }
        Ok(())
    }

    fn apply_mission(&mut self, effects: Vec<Effect>, pos: &Vector3<f64>) {
        for e in effects {
            match e {
                Effect::Fly(p) => {
                    self.goal = Some(p);
                    self.new_goal = true;
                    self.goal_reached = false;
                }
                Effect::Param(name, v) => self.mission_params.push((name, v)),
                Effect::Heading(yaw) => self.yaw = yaw,
                Effect::Land => {
                    self.say(Severity::Info, "mission: NAV_LAND");
                    self.land();
                }
                Effect::Complete => {
                    self.mode = FlightMode::Loiter;
                    self.hold = Some(*pos);
                    self.interrupt();
                    self.say(Severity::Info, "mission complete: holding (LOITER)");
                }
            }
        }
    }

    /// Once per control period with the latest position and sim time [s]: step the mission in AUTO
    /// and apply what its DO items set.
    pub fn auto_step(&mut self, pos: &Vector3<f64>, t: f64, p: &mut Params) {
        if self.mode == FlightMode::Auto && self.flying() {
            if let Some(goal) = self.goal {
                let effects = self.mission.step(pos, &goal, t, p.get(params::ARR_TOL));
                self.apply_mission(effects, pos);
            }
        }
        for (name, v) in std::mem::take(&mut self.mission_params) {
            match p.set(name, v as f32) {
                Ok(_) => {
                    self.mission.params_changed.push(name);
                    self.say(Severity::Info, format!("mission: {name} {v:.2}"));
                }
                Err(e) => self.say(Severity::Warning, format!("mission: {e}")),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::fsm::{Activity, FlightMode, Fsm, Verdict};
    use crate::home;
    use crate::mission::{Item, Step, WireItem};
    use crate::params::{self, Params};
    use mavlink::dialects::common::{MavCmd, MavFrame};
    use nalgebra::Vector3;

    fn wire(command: MavCmd, p1: f32, enu: [f64; 3]) -> WireItem {
        let (lat, lon) = home::local_to_global(&Vector3::new(enu[0], enu[1], 0.0));
        WireItem {
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            command,
            autocontinue: 1,
            params: [p1, 0.0, 0.0, 0.0],
            x: (lat * 1e7).round() as i32,
            y: (lon * 1e7).round() as i32,
            z: enu[2] as f32,
        }
    }

    fn loaded(p: &Params) -> Fsm {
        let wires = [
            wire(MavCmd::MAV_CMD_NAV_WAYPOINT, 0.0, [0.0; 3]),
            wire(MavCmd::MAV_CMD_NAV_TAKEOFF, 0.0, [0.0, 0.0, 1.0]),
            wire(MavCmd::MAV_CMD_USER_1, 0.9, [0.0; 3]),
            wire(MavCmd::MAV_CMD_NAV_WAYPOINT, 0.0, [1.0, 0.0, 1.0]),
            WireItem {
                x: 0,
                y: 0,
                ..wire(MavCmd::MAV_CMD_NAV_LAND, 0.0, [0.0; 3])
            },
        ];
        let items = wires
            .iter()
            .enumerate()
            .map(|(i, w)| Item {
                wire: *w,
                step: Step::parse(i as u16, w, p).unwrap(),
            })
            .collect();
        let mut f = Fsm::default();
        f.sim_back(false);
        f.mission.replace(items);
        f
    }

    #[test]
    fn auto_takes_off_flies_the_legs_as_guided_goals_applies_do_items_and_lands() {
        let mut p = Params::default();
        let mut f = Fsm::default();
        f.sim_back(false);
        let ground = Vector3::zeros();
        assert_eq!(
            f.set_mode(3, &ground),
            Verdict::Denied,
            "no mission, no AUTO"
        );
        let mut f = loaded(&p);
        // Chosen on the ground while disarmed (MAVProxy's `mode AUTO`, then `arm throttle`).
        assert_eq!(f.set_mode(3, &ground), Verdict::Accepted);
        assert_eq!(f.activity(), Activity::Off);
        f.arm();
        let up = Vector3::new(0.0, 0.0, 1.0);
        assert_eq!(f.activity(), Activity::Guided(up));
        f.update(&Vector3::new(0.0, 0.0, 0.5), &Vector3::zeros(), 0.02);
        f.auto_step(&Vector3::new(0.0, 0.0, 0.5), 1.0, &mut p);
        assert_eq!(f.mission.current, 1);
        f.auto_step(&Vector3::new(0.0, 0.0, 0.99), 2.0, &mut p);
        assert_eq!(
            p.get(params::SER_W),
            0.9f32 as f64,
            "the USER_1 item set SER_W"
        );
        let Activity::Guided(wp) = f.activity() else {
            panic!()
        };
        assert!((wp - Vector3::new(1.0, 0.0, 1.0)).norm() < 0.02);
        assert!(f.new_goal, "each leg is a new episode for the planner");
        f.auto_step(&wp, 3.0, &mut p);
        assert_eq!((f.mode, f.activity()), (FlightMode::Land, Activity::Land));
        assert_eq!(f.mission.reached, [1, 2, 3, 4]);
        assert!(
            !p.take_dirty(),
            "mission changes are not saved to the parameter file"
        );
    }

    #[test]
    fn a_mission_interrupted_by_the_gcs_failsafe_resumes_when_the_gcs_comes_back() {
        let mut p = Params::default();
        p.set(params::FS_GCS_TMO, 1.0).unwrap();
        let mut f = loaded(&p);
        f.arm();
        f.set_mode(3, &Vector3::zeros());
        let air = Vector3::new(0.0, 0.0, 0.5);
        f.update(&air, &Vector3::zeros(), 0.02);
        f.gcs_heartbeat(0.0);
        f.check_gcs(1.5, &air, &p);
        assert_eq!(f.mode, FlightMode::Loiter);
        f.gcs_heartbeat(2.0);
        assert_eq!(f.mode, FlightMode::Auto);
        assert_eq!(f.activity(), Activity::Guided(Vector3::new(0.0, 0.0, 1.0)));
    }

    #[test]
    fn from_the_ground_a_mission_without_takeoff_is_refused_and_set_current_jumps() {
        let p = Params::default();
        let mut f = loaded(&p);
        f.mission.set_current(3).unwrap();
        assert_eq!(f.set_mode(3, &Vector3::zeros()), Verdict::Denied);
        assert!(f.notices.iter().any(|n| n.text.contains("NAV_TAKEOFF")));
        assert_eq!(f.mode, FlightMode::Stabilize);
        let air = Vector3::new(0.0, 0.0, 1.0);
        let mut g = loaded(&p);
        g.arm();
        g.takeoff(1.0, &Vector3::zeros(), &p);
        g.update(&air, &Vector3::zeros(), 0.02);
        assert_eq!(
            g.set_mode(3, &air),
            Verdict::Accepted,
            "in the air the takeoff is done"
        );
        g.set_mission_current(4, &air).unwrap();
        assert_eq!(g.mode, FlightMode::Land);
    }
}
