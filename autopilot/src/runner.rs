//! The autopilot process loop, single-threaded: the HIL link, the GCS endpoint and the mode machine
//! around the very flight code the training env runs. Per control period it services the GCS
//! (commands, failsafes, telemetry) and then commands the motors for what the mode asks:
//!
//! - off: zero RPM, and in lockstep paced to the wall clock, so an idle SIL does not burn two cores;
//! - hold (LOITER, takeoff): the PID toward a point;
//! - land: the PID toward a point sinking at LAND_SPEED, disarm on touchdown;
//! - GUIDED: the planner flies one RL step through `rl_step::Stepper`, the very function the
//!   training env calls (observe, act, scale, fence, execute, record), with the PID, observer and
//!   planner reset at the start of a flight as `QuadEnv::reset` does; within `PLN_HOLD_RAD` of the
//!   goal (and slow) the PID holds the goal itself until the vehicle is pushed out again
//!   (`handover`). The executor flies through `FlightPlant`, which services the GCS between control
//!   periods and aborts the action when the mode changes, so a flight over UDP reproduces an
//!   in-process episode and still obeys the GCS.
//!
//! Telemetry `time_boot_ms` is the simulation clock (as in PX4 lockstep SITL); telemetry rates and
//! the GCS failsafe run on the wall clock, which is what a person at a GCS lives by.

use crate::gcs::{self, Ctx, GcsLink, Rates, Reply, Snapshot};
use crate::hil::{HilError, HilLink};
use crate::param_file::ParamFile;
use crate::tlog::TlogWriter;
use flight::config::Config;
use flight::fence::Fence;
use flight::fsm::{Activity, Fsm, Severity};
use flight::guided::{Guided, Tick};
use flight::handover::Handover;
use flight::params::DEFAULT_HOLD_RAD_M;
use flight::params::{self, Params};
use flight::planner;
use flight::profile::Profile;
use flight::{Action, Estimate, Plant, PlantError, Target};
use nalgebra::Vector3;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Everything the `autopilot` command line decides.
pub struct Options {
    pub sim: SocketAddr,
    pub gcs_listen: SocketAddr,
    pub gcs: Vec<SocketAddr>,
    pub policy: String,
    pub tlog_dir: Option<PathBuf>,
    /// Directory for `trajectory.csv` (every control period while armed) and `actions.csv` (every
    /// RL step).
    pub record_dir: Option<PathBuf>,
    /// The autopilot to fly with; `None`: the one the model's card records (the profile's for the
    /// p-controller).
    pub config: Option<Config>,
    /// The profile asked for (`--profile`); a model of another profile is refused.
    pub profile: Option<Profile>,
    pub signing_key: Option<[u8; 32]>,
    /// Lockstep only: fly at most this many times real time (None: as fast as the pair goes).
    pub speed: Option<f64>,
    /// The parameters to start with, and the file a ground station's sets are saved to.
    pub params: Params,
    pub param_file: Option<ParamFile>,
}

/// CSV writers for the demo and the equivalence test.
struct Recorder {
    trajectory: BufWriter<File>,
    actions: BufWriter<File>,
    steps: u64,
    last_flush: Instant,
}

impl Recorder {
    fn create(dir: &std::path::Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let mut trajectory = BufWriter::new(File::create(dir.join("trajectory.csv"))?);
        writeln!(trajectory, "t,x,y,z,vx,vy,vz,roll,pitch,yaw,mode,armed")?;
        let mut actions = BufWriter::new(File::create(dir.join("actions.csv"))?);
        writeln!(
            actions,
            "step,t_start,t_end,goal_x,goal_y,goal_z,start_x,start_y,start_z,a0,a1,a2,a3,dx,dy,dz,speed,end_x,end_y,end_z,err_x,err_y,err_z,es_x,es_y,es_z,ser_w"
        )?;
        Ok(Recorder {
            trajectory,
            actions,
            steps: 0,
            last_flush: Instant::now(),
        })
    }

    fn period(&mut self, e: &Estimate, mode: u32, armed: bool) {
        let r = e.rpy();
        let _ = writeln!(
            self.trajectory,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            e.time,
            e.pos.x,
            e.pos.y,
            e.pos.z,
            e.vel.x,
            e.vel.y,
            e.vel.z,
            r.x,
            r.y,
            r.z,
            mode,
            armed as u8
        );
        self.tick();
    }

    #[allow(clippy::too_many_arguments)]
    fn rl_step(
        &mut self,
        t0: f64,
        t1: f64,
        goal: &Vector3<f64>,
        a: &[f32; 4],
        action: &Action,
        outcome: &flight::Outcome,
        error_state: &Vector3<f64>,
        ser_w: f64,
    ) {
        let (s, e, err) = (outcome.start, outcome.end, outcome.error());
        let d = action.delta;
        let _ = writeln!(
            self.actions,
            "{},{t0},{t1},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{ser_w}",
            self.steps,
            goal.x, goal.y, goal.z, s.x, s.y, s.z, a[0], a[1], a[2], a[3], d.x, d.y, d.z,
            action.speed, e.x, e.y, e.z, err.x, err.y, err.z, error_state.x, error_state.y,
            error_state.z
        );
        self.steps += 1;
        self.tick();
    }

    fn tick(&mut self) {
        if self.last_flush.elapsed() >= Duration::from_millis(500) {
            self.flush();
        }
    }

    fn flush(&mut self) {
        let _ = self.trajectory.flush();
        let _ = self.actions.flush();
        self.last_flush = Instant::now();
    }
}

/// What the GCS side of the loop owns (everything `FlightPlant` needs besides the HIL link).
struct Io {
    gcs: GcsLink,
    fsm: Fsm,
    params: Params,
    rates: Rates,
    boot: Instant,
    recorder: Option<Recorder>,
    reported_drops: (u64, u64),
    last_report: Instant,
    replies: Vec<Reply>,
    speed: Option<f64>,
    /// (wall, sim time) the speed limit counts from.
    pace_anchor: Option<(Instant, f64)>,
    param_file: Option<ParamFile>,
}

impl Io {
    fn snapshot(&self, est: Option<Estimate>, hil: &HilLink) -> Snapshot {
        let boot_ms = est.map_or(0, |e| (e.time * 1000.0) as u32);
        let mut s = Snapshot::from_fsm(&self.fsm, est, boot_ms);
        s.gcs = self.gcs.decoder.counters;
        s.hil = hil.counters();
        s
    }

    /// Commands, failsafes, notices and telemetry; waits up to `wait` for the GCS when given.
    fn service(&mut self, hil: &HilLink, wait: Option<Duration>) {
        let now = self.boot.elapsed().as_secs_f64();
        let est = hil.estimate();
        let frames = self.gcs.poll(wait);
        if !frames.is_empty() {
            let snap = self.snapshot(est, hil);
            let mut ctx = Ctx {
                fsm: &mut self.fsm,
                params: &mut self.params,
                rates: &mut self.rates,
                snapshot: &snap,
                now,
            };
            for f in &frames {
                gcs::handle(f, &mut ctx, &mut self.replies);
            }
            for r in std::mem::take(&mut self.replies) {
                self.gcs.send_reply(&r);
            }
            self.save_params();
        }
        if let Some(e) = est {
            self.fsm.check_gcs(now, &e.pos, &self.params);
        }
        self.send_notices();
        for r in gcs::mission_events(&mut self.fsm, &self.params, now) {
            self.gcs.send_reply(&r);
        }
        let due = self.rates.due(now);
        if !due.is_empty() {
            let snap = self.snapshot(est, hil);
            for id in due {
                if let Some(r) = gcs::telemetry(id, &snap) {
                    self.gcs.send_reply(&r);
                }
            }
        }
        self.report_drops(hil);
        self.gcs.tick();
    }

    /// A ground station set a parameter: rewrite the parameter file.
    fn save_params(&mut self) {
        let Some(file) = &self.param_file else { return };
        if self.params.take_dirty() {
            if let Err(e) = file.save(&self.params) {
                eprintln!("autopilot: {e}");
                self.gcs.send_notice(&flight::fsm::Notice {
                    severity: Severity::Warning,
                    text: e,
                });
            }
        }
    }

    fn send_notices(&mut self) {
        for n in std::mem::take(&mut self.fsm.notices) {
            eprintln!("autopilot: {}", n.text);
            self.gcs.send_notice(&n);
        }
    }

    /// Dropped datagrams are news, but not more than every two seconds.
    fn report_drops(&mut self, hil: &HilLink) {
        let now = (
            self.gcs.decoder.counters.dropped(),
            hil.counters().dropped(),
        );
        if now != self.reported_drops && self.last_report.elapsed() >= Duration::from_secs(2) {
            let text = if now.0 != self.reported_drops.0 {
                format!("GCS {}", self.gcs.decoder.counters.summary())
            } else {
                format!("HIL {}", hil.counters().summary())
            };
            eprintln!("autopilot: {text}");
            self.gcs.send(&gcs::statustext(Severity::Warning, &text));
            self.reported_drops = now;
            self.last_report = Instant::now();
        }
    }
}

/// The HIL link as the executor's `Plant`, servicing the GCS between control periods.
struct FlightPlant<'a> {
    hil: &'a mut HilLink,
    io: &'a mut Io,
    epoch: u64,
    dt: f64,
    /// The motors' floor [RPM] (the land detector watches for it).
    min_rpm: f64,
    fail: Option<HilError>,
}

impl FlightPlant<'_> {
    /// Send `rpm` for one control period (shared by the executor path and the PID-only modes).
    fn period(&mut self, rpm: &[f64; 4]) -> Result<(), PlantError> {
        self.period_with(rpm, false)
    }

    /// One control period with `rpm`, or with no applied force at all when `force_free`.
    fn period_with(&mut self, rpm: &[f64; 4], force_free: bool) -> Result<(), PlantError> {
        self.io.service(self.hil, None);
        if self.io.fsm.epoch != self.epoch || !self.io.fsm.sim_ok {
            return Err(PlantError("interrupted by a mode change".into()));
        }
        self.hil.armed = self.io.fsm.armed;
        self.hil.custom_mode = self.io.fsm.mode.custom_mode();
        let timeout = Duration::from_secs_f64(self.io.params.get(params::FS_SIM_TMO));
        let stepped = if force_free {
            self.hil.step_force_free(timeout)
        } else {
            self.hil.step(rpm, timeout)
        };
        if let Err(e) = stepped {
            self.fail = Some(e);
            return Err(PlantError(format!("HIL link: {e:?}")));
        }
        if let Some(e) = self.hil.estimate() {
            if !force_free {
                self.io.fsm.motors_at_floor = rpm.iter().all(|r| *r <= self.min_rpm + 1.0);
            }
            self.io.fsm.update(&e.pos, &e.vel, self.dt);
            self.io.fsm.check_fence(e.time, &e.pos, &self.io.params);
            self.io.fsm.auto_step(&e.pos, e.time, &mut self.io.params);
            if self.io.fsm.armed {
                let (mode, armed) = (self.io.fsm.mode.custom_mode(), self.io.fsm.armed);
                if let Some(r) = &mut self.io.recorder {
                    r.period(&e, mode, armed);
                }
            }
            self.pace(e.time);
        }
        Ok(())
    }

    /// The `--speed` limit: wait (serving the GCS) until the wall clock has caught up.
    fn pace(&mut self, sim_t: f64) {
        let Some(speed) = self.io.speed else { return };
        let now = Instant::now();
        let (wall0, sim0) = *self.io.pace_anchor.get_or_insert((now, sim_t));
        let due = wall0 + Duration::from_secs_f64(((sim_t - sim0) / speed).max(0.0));
        if sim_t < sim0 || now.saturating_duration_since(due) > Duration::from_secs(1) {
            // Restarted sim or far behind: count from here instead of rushing to catch up.
            self.io.pace_anchor = Some((now, sim_t));
            return;
        }
        while let Some(left) = due.checked_duration_since(Instant::now()) {
            if left.is_zero() || self.io.fsm.epoch != self.epoch {
                break;
            }
            self.io.service(self.hil, Some(left));
        }
    }
}

impl Plant for FlightPlant<'_> {
    fn estimate(&self) -> Estimate {
        self.hil.estimate().unwrap_or(Estimate {
            pos: Vector3::zeros(),
            att: Default::default(),
            vel: Vector3::zeros(),
            body_rates: Vector3::zeros(),
            time: 0.0,
        })
    }

    fn actuate(&mut self, rpm: &[f64; 4], trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError> {
        self.period(rpm)?;
        trace.push(self.estimate().pos);
        Ok(())
    }

    fn coast(&mut self, trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError> {
        self.period_with(&[0.0; 4], true)?;
        trace.push(self.estimate().pos);
        Ok(())
    }
}

/// The flight stack around one HIL link and one GCS endpoint.
pub struct Autopilot {
    hil: HilLink,
    io: Io,
    /// The planner, the RL step shared with the training env (PID, executor, observer), and the
    /// hold near the goal.
    guided: Guided,
    min_rpm: f64,
    dt: f64,
    /// The epoch whose activity is running (to notice a new one).
    seen_epoch: Option<u64>,
    land_target: Vector3<f64>,
    next_idle: Instant,
    /// Why the autopilot must stop flying (a sim at another control rate).
    fatal: Option<String>,
}

impl Autopilot {
    pub fn new(o: Options) -> Result<Autopilot, String> {
        let choice = planner::choose(&o.policy, o.profile, o.config)?;
        let cfg = choice.config.clone();
        let hz = cfg.executor.control_hz;
        if !(hz.is_finite() && hz > 0.0 && hz <= 1000.0) {
            return Err(format!(
                "control_hz {hz} is not a control rate (the sim runs 48 Hz or 240 Hz)"
            ));
        }
        let brain_name = choice.brain.name();
        let full_scale = crate::hilmsg::full_scale_rpm(
            crate::hilmsg::CF2X_THRUST2WEIGHT,
            cfg.vehicle.mass,
            cfg.vehicle.g,
            cfg.vehicle.kf,
        );
        let mut hil = HilLink::connect(o.sim, full_scale)
            .map_err(|e| format!("cannot open the HIL link to {}: {e}", o.sim))?;
        hil.expect_period(1.0 / hz);
        let tlog = match &o.tlog_dir {
            Some(d) => Some(
                TlogWriter::create_in(d)
                    .map_err(|e| format!("cannot create a tlog in {}: {e}", d.display()))?,
            ),
            None => None,
        };
        let recorder = match &o.record_dir {
            Some(d) => Some(
                Recorder::create(d)
                    .map_err(|e| format!("cannot write records in {}: {e}", d.display()))?,
            ),
            None => None,
        };
        let gcs = GcsLink::bind(o.gcs_listen, o.gcs.clone(), o.signing_key, tlog)
            .map_err(|e| {
                format!(
                    "cannot bind the GCS port {}: {e} (another autopilot on it? pick another with --gcs-listen 127.0.0.1:PORT, or 127.0.0.1:0 for any free port)",
                    o.gcs_listen
                )
            })?;
        let dt = 1.0 / cfg.executor.control_hz;
        eprintln!(
            "autopilot: sim {}, GCS port {} → {}, policy {} ({} profile, control {hz} Hz){}{}",
            o.sim,
            gcs.local_addr().map(|a| a.to_string()).unwrap_or_default(),
            o.gcs
                .iter()
                .map(|a| a.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            brain_name,
            choice.profile.name(),
            if o.signing_key.is_some() {
                ", signing on"
            } else {
                ""
            },
            gcs.tlog
                .as_ref()
                .map(|t| format!(", tlog {}", t.path().display()))
                .unwrap_or_default(),
        );
        let stepper = choice.stepper(Vector3::zeros());
        let guided = Guided::new(stepper, choice.brain, Handover::within(DEFAULT_HOLD_RAD_M));
        let v = &cfg.vehicle;
        let min_rpm = v.pwm2rpm_scale * v.min_pwm + v.pwm2rpm_const;
        Ok(Autopilot {
            hil,
            io: Io {
                gcs,
                fsm: Fsm::default(),
                params: o.params,
                rates: Rates::default(),
                boot: Instant::now(),
                recorder,
                reported_drops: (0, 0),
                last_report: Instant::now(),
                replies: Vec::new(),
                speed: o.speed,
                pace_anchor: None,
                param_file: o.param_file,
            },
            guided,
            min_rpm,
            dt,
            seen_epoch: None,
            land_target: Vector3::zeros(),
            next_idle: Instant::now(),
            fatal: None,
        })
    }

    /// The GCS socket's address (tests and `sil` learn the port from it).
    pub fn gcs_addr(&self) -> Option<SocketAddr> {
        self.io.gcs.local_addr().ok()
    }

    /// Fly until `stop` is set, or until the link shows a sim this autopilot must not fly (the
    /// error says why and how to fix it).
    pub fn run(&mut self, stop: &AtomicBool) -> Result<(), String> {
        while !stop.load(Ordering::Relaxed) && self.fatal.is_none() {
            if !self.io.fsm.sim_ok {
                self.reconnect(stop);
                continue;
            }
            self.control_period();
        }
        if let Some(r) = &mut self.io.recorder {
            r.flush();
        }
        if let Some(t) = &mut self.io.gcs.tlog {
            t.flush();
        }
        self.fatal.take().map_or(Ok(()), Err)
    }

    fn reconnect(&mut self, stop: &AtomicBool) {
        while !stop.load(Ordering::Relaxed) {
            self.io.service(&self.hil, Some(Duration::from_millis(20)));
            match self.hil.wait_sample(Duration::from_millis(50)) {
                Ok(()) => {
                    if self.hil.samples == 1 {
                        eprintln!("autopilot: sim link up");
                    }
                    self.io.fsm.sim_back(false);
                    break;
                }
                Err(HilError::Restarted) => {
                    self.io.fsm.sim_back(true);
                    break;
                }
                Err(HilError::Lost | HilError::Period(_)) => {}
            }
        }
        self.io.send_notices();
        self.next_idle = Instant::now();
    }

    fn fail(&mut self, e: HilError) {
        match e {
            HilError::Lost => self.io.fsm.sim_lost(),
            HilError::Restarted => self.io.fsm.sim_back(true),
            HilError::Period(us) => {
                let hz = 1.0 / self.dt;
                let text = format!(
                    "the sim steps {:.2} ms per control period, this autopilot runs at {hz} Hz ({:.2} ms): start sim with --control-hz {hz}",
                    us as f64 / 1000.0,
                    self.dt * 1000.0
                );
                self.io.gcs.send(&gcs::statustext(
                    Severity::Critical,
                    "sim control rate mismatch: not flying",
                ));
                self.fatal = Some(text);
                self.io.fsm.sim_lost();
            }
        }
        self.io.send_notices();
    }

    fn control_period(&mut self) {
        let Some(est) = self.hil.estimate() else {
            self.io.fsm.sim_lost();
            return;
        };
        let activity = self.io.fsm.activity();
        if self.seen_epoch != Some(self.io.fsm.epoch) {
            self.seen_epoch = Some(self.io.fsm.epoch);
            self.land_target = est.pos;
        }
        if activity != Activity::Off && self.io.fsm.take_flight_start() {
            self.guided.start_flight();
        }
        let epoch = self.io.fsm.epoch;
        let mut plant = FlightPlant {
            hil: &mut self.hil,
            io: &mut self.io,
            epoch,
            dt: self.dt,
            min_rpm: self.min_rpm,
            fail: None,
        };
        match activity {
            Activity::Off => {
                // Motors stopped. In lockstep nothing else paces the pair, so follow the wall clock
                // (and answer the GCS at once while waiting).
                let period = Duration::from_secs_f64(self.dt);
                loop {
                    let left = self.next_idle.saturating_duration_since(Instant::now());
                    if left.is_zero() || plant.io.fsm.epoch != epoch {
                        break;
                    }
                    plant.io.service(plant.hil, Some(left));
                }
                // Absolute deadlines: a wait that overslept is made good by the next periods; a
                // backlog over half a second (after a flight, a stall) is dropped instead.
                self.next_idle += period;
                if Instant::now() > self.next_idle + Duration::from_millis(500) {
                    self.next_idle = Instant::now();
                }
                plant.io.pace_anchor = None;
                let _ = plant.period(&[0.0; 4]);
                plant.io.pace_anchor = None;
            }
            Activity::Hold(p) => {
                let target = Target {
                    yaw: plant.io.fsm.yaw,
                    ..Target::hold(p)
                };
                let rpm = self.guided.stepper.pid.control(&est, &target);
                let _ = plant.period(&rpm);
            }
            Activity::Land => {
                let speed = plant.io.params.get(params::LAND_SPEED);
                self.land_target.z = (self.land_target.z - speed * self.dt).max(-0.2);
                let target = Target {
                    pos: self.land_target,
                    vel: Vector3::new(0.0, 0.0, -speed),
                    yaw: plant.io.fsm.yaw,
                };
                let rpm = self.guided.stepper.pid.control(&est, &target);
                let _ = plant.period(&rpm);
            }
            Activity::Guided(goal) => {
                let io = &mut *plant.io;
                let g = &mut self.guided;
                if io.fsm.take_new_goal() {
                    g.new_goal(goal);
                }
                // Parameters apply at once, as the training env's settings do.
                let p = &io.params;
                let ser_w = p.get(params::SER_W);
                let arrival = p.get(params::ARR_TOL);
                g.handover.radius_m = p.get(params::PLN_HOLD_RAD);
                g.stepper.set_goal(goal);
                g.stepper.carrot_m = Some(p.get(params::PLN_CARROT));
                g.stepper.fence = Some(Fence {
                    radius_m: p.get(params::FENCE_RAD),
                    alt_m: p.get(params::FENCE_ALT),
                });
                g.stepper.observer.preference = ser_w;
                g.stepper.executor.cfg.v_max = p.get(params::V_MAX);
                // An interrupted or failed tick records nothing; `plant.fail` says why.
                match g.tick(&mut plant) {
                    Ok(Tick::Held) => {
                        if let Some(e) = plant.hil.estimate() {
                            let err = (e.pos - goal).norm();
                            if err <= arrival {
                                plant.io.fsm.arrived(err);
                            }
                        }
                    }
                    Ok(Tick::Stepped(rec)) => {
                        let io = &mut *plant.io;
                        let t1 = plant.hil.estimate().map_or(0.0, |e| e.time);
                        if let Some(r) = &mut io.recorder {
                            r.rl_step(
                                est.time,
                                t1,
                                &goal,
                                &rec.raw,
                                &rec.action,
                                &rec.outcome,
                                &rec.error_state,
                                ser_w,
                            );
                        }
                        let err = (rec.outcome.end - goal).norm();
                        if err <= arrival {
                            io.fsm.arrived(err);
                        }
                    }
                    Err(_) => {}
                }
            }
        }
        if let Some(e) = plant.fail {
            self.fail(e);
        }
    }
}

#[cfg(test)]
mod tests {
    //! The process loop in process: the sim's HIL server and the autopilot each on a thread, over
    //! loopback UDP, flown by the project's ground station.

    use super::*;
    use mavlink::dialects::common::MavResult;
    use sim::hil::{HilConfig, HilServer};
    use station::Station;
    use std::sync::Arc;
    use std::thread::JoinHandle;

    struct Pair {
        stop: Arc<AtomicBool>,
        sim: JoinHandle<sim::hil::HilStats>,
        autopilot: JoinHandle<Result<(), String>>,
        gcs: Station,
    }

    impl Pair {
        /// The sim at `sim_hz`, the autopilot with the p-controller in the flight profile, the
        /// station its only ground station; `record` receives the trajectory and action CSVs.
        fn start(sim_hz: f64, record: Option<PathBuf>) -> Pair {
            let mut cfg = HilConfig::new("127.0.0.1:0".parse().unwrap());
            cfg.control_hz = sim_hz;
            let world = sim::World::new(
                sim::Params::cf2x(),
                Vector3::new(2.0, 0.0, 0.0),
                sim::Wind::Calm,
            );
            let mut server = HilServer::bind(cfg, world).unwrap();
            let sim_addr = server.local_addr().unwrap();
            let stop = Arc::new(AtomicBool::new(false));
            let flag = Arc::clone(&stop);
            let sim = std::thread::spawn(move || server.run(&flag));
            let gcs = Station::bind_loopback(None).unwrap();
            let options = Options {
                sim: sim_addr,
                gcs_listen: "127.0.0.1:0".parse().unwrap(),
                gcs: vec![gcs.addr()],
                policy: "p-controller".into(),
                tlog_dir: None,
                record_dir: record,
                config: None,
                profile: Some(Profile::Flight),
                signing_key: None,
                speed: None,
                params: Params::default(),
                param_file: None,
            };
            let flag = Arc::clone(&stop);
            // Built on its thread: a planner need not be `Send`.
            let autopilot = std::thread::spawn(move || Autopilot::new(options)?.run(&flag));
            Pair {
                stop,
                sim,
                autopilot,
                gcs,
            }
        }

        fn stop(self) -> Result<(), String> {
            self.stop.store(true, Ordering::Relaxed);
            let flown = self.autopilot.join().unwrap();
            self.sim.join().unwrap();
            flown
        }
    }

    /// From the floor at (2, 0, 0) to (0, 0, 1) in GUIDED; LOITER then holds where it is, the
    /// running action aborted at the mode change; the stop flag ends the loop with the records
    /// flushed.
    #[test]
    fn a_guided_flight_arrives_then_loiter_holds_and_the_records_are_written() {
        let dir = std::env::temp_dir().join(format!("marq-runner-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut pair = Pair::start(240.0, Some(dir.clone()));
        pair.gcs.connect(Duration::from_secs(10));
        let goal = Vector3::new(0.0, 0.0, 1.0);
        pair.gcs.fly_to(goal).unwrap();
        let near = pair
            .gcs
            .wait_position(Duration::from_secs(60), |p| (p - goal).norm() < 0.05);
        assert!(near.is_some(), "never within 5 cm of the goal");
        assert!(pair
            .gcs
            .wait_text(Duration::from_secs(30), "goal reached")
            .is_some());
        assert_eq!(pair.gcs.set_mode(5), Some(MavResult::MAV_RESULT_ACCEPTED));
        let held = pair
            .gcs
            .wait_position(Duration::from_secs(5), |_| true)
            .unwrap();
        pair.gcs.idle(Duration::from_millis(500));
        let later = pair
            .gcs
            .wait_position(Duration::from_secs(5), |_| true)
            .unwrap();
        assert!((later - held).norm() < 0.05, "{held:?} → {later:?}");
        pair.stop().unwrap();
        let actions = std::fs::read_to_string(dir.join("actions.csv")).unwrap();
        let trajectory = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
        assert!(actions.lines().count() > 10, "{actions}");
        assert!(trajectory.lines().count() > 1000);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A sim at another control rate is refused with a STATUSTEXT, and the loop ends with an
    /// error that says how to start the sim.
    #[test]
    fn a_sim_at_another_control_rate_is_refused() {
        let mut pair = Pair::start(48.0, None);
        let said = pair
            .gcs
            .wait_text(Duration::from_secs(10), "control rate mismatch");
        assert!(said.is_some());
        pair.stop.store(true, Ordering::Relaxed);
        let err = pair.autopilot.join().unwrap().unwrap_err();
        assert!(err.contains("--control-hz 240"), "{err}");
        pair.sim.join().unwrap();
    }
}
