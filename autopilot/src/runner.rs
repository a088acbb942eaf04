//! The autopilot process: sockets and clocks around the one flight loop (`flight::flight_loop`),
//! single-threaded. Per control period it services the ground station (commands, the GCS-loss
//! failsafe on the wall clock, notices, telemetry), runs the flight loop on the HIL link's latest
//! estimate — supervision, what the mode asks, the planner's RL step or the PID, exactly the code
//! `policy arrival` and the flight profile's training env run in-process — and sends the motor
//! command to the sim. With the motors off it follows the wall clock in lockstep, so an idle SIL
//! does not burn two cores; `--speed` caps a lockstep flight at a multiple of real time.
//!
//! Telemetry `time_boot_ms` is the simulation clock (as in PX4 lockstep SITL); telemetry rates and
//! the GCS failsafe run on the wall clock, which is what a person at a GCS lives by.

use crate::gcs::{self, Ctx, GcsLink, Rates, Reply, Snapshot};
use crate::hil::{HilError, HilLink};
use crate::param_file::ParamFile;
use crate::tlog::TlogWriter;
use flight::config::Config;
use flight::flight_loop::{Control, FlightLoop};
use flight::fsm::{Activity, Severity};
use flight::params::{self, Params};
use flight::planner::{self, Brain};
use flight::profile::Profile;
use flight::{Action, Estimate};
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

/// What the GCS side of the loop owns (everything but the HIL link and the flight loop).
struct Io {
    gcs: GcsLink,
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
    fn snapshot(&self, fl: &FlightLoop, est: Option<Estimate>, hil: &HilLink) -> Snapshot {
        let boot_ms = est.map_or(0, |e| (e.time * 1000.0) as u32);
        let mut s = Snapshot::from_fsm(&fl.fsm, est, boot_ms);
        s.gcs = self.gcs.decoder.counters;
        s.hil = hil.counters();
        s
    }

    /// Commands, failsafes, notices and telemetry; waits up to `wait` for the GCS when given.
    fn service(&mut self, hil: &HilLink, fl: &mut FlightLoop, wait: Option<Duration>) {
        let now = self.boot.elapsed().as_secs_f64();
        let est = hil.estimate();
        let frames = self.gcs.poll(wait);
        if !frames.is_empty() {
            let snap = self.snapshot(fl, est, hil);
            let mut ctx = Ctx {
                fsm: &mut fl.fsm,
                params: &mut fl.params,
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
            self.save_params(&mut fl.params);
        }
        if let Some(e) = est {
            // The GCS-loss failsafe runs on the wall clock a person at a ground station lives by.
            fl.fsm.check_gcs(now, &e.pos, &fl.params);
        }
        self.send_notices(fl);
        for r in gcs::mission_events(&mut fl.fsm, &fl.params, now) {
            self.gcs.send_reply(&r);
        }
        let due = self.rates.due(now);
        if !due.is_empty() {
            let snap = self.snapshot(fl, est, hil);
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
    fn save_params(&mut self, params: &mut Params) {
        let Some(file) = &self.param_file else { return };
        if params.take_dirty() {
            if let Err(e) = file.save(params) {
                eprintln!("autopilot: {e}");
                self.gcs.send_notice(&flight::fsm::Notice {
                    severity: Severity::Warning,
                    text: e,
                });
            }
        }
    }

    fn send_notices(&mut self, fl: &mut FlightLoop) {
        for n in fl.take_notices() {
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

/// The flight stack around one HIL link and one GCS endpoint: sockets and clocks around the one
/// flight loop (`flight::flight_loop`).
pub struct Autopilot {
    hil: HilLink,
    io: Io,
    /// The mode machine, the parameters and the flight code shared with the training env.
    fl: FlightLoop,
    brain: Box<dyn Brain>,
    dt: f64,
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
        let fl = FlightLoop::new(&cfg, stepper, o.params);
        Ok(Autopilot {
            hil,
            io: Io {
                gcs,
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
            dt: fl.dt(),
            fl,
            brain: choice.brain,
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
            if !self.fl.fsm.sim_ok {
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
            self.io
                .service(&self.hil, &mut self.fl, Some(Duration::from_millis(20)));
            match self.hil.wait_sample(Duration::from_millis(50)) {
                Ok(()) => {
                    if self.hil.samples == 1 {
                        eprintln!("autopilot: sim link up");
                    }
                    self.fl.fsm.sim_back(false);
                    break;
                }
                Err(HilError::Restarted) => {
                    self.fl.fsm.sim_back(true);
                    break;
                }
                Err(HilError::Lost | HilError::Period(_)) => {}
            }
        }
        self.io.send_notices(&mut self.fl);
        self.next_idle = Instant::now();
    }

    fn fail(&mut self, e: HilError) {
        match e {
            HilError::Lost => self.fl.fsm.sim_lost(),
            HilError::Restarted => self.fl.fsm.sim_back(true),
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
                self.fl.fsm.sim_lost();
            }
        }
        self.io.send_notices(&mut self.fl);
    }

    /// One control period: the ground station first (a command applies to this period), the
    /// flight loop, the motor command to the sim, the records and the pacing.
    fn control_period(&mut self) {
        self.io.service(&self.hil, &mut self.fl, None);
        let Some(est) = self.hil.estimate() else {
            self.fl.fsm.sim_lost();
            return;
        };
        let idle = self.fl.fsm.activity() == Activity::Off;
        if idle {
            self.idle_wait();
        }
        let control = self.fl.fly(&est, self.brain.as_mut());
        self.io.send_notices(&mut self.fl);
        if let Some(rec) = self.fl.take_step() {
            let t1 = est.time;
            if let Some(r) = &mut self.io.recorder {
                let ser_w = self.fl.params.get(params::SER_W);
                r.rl_step(
                    t1 - rec.outcome.duration_s,
                    t1,
                    &self.fl.stepper.goal(),
                    &rec.raw,
                    &rec.action,
                    &rec.outcome,
                    &rec.error_state,
                    ser_w,
                );
            }
        }
        self.hil.armed = self.fl.fsm.armed;
        self.hil.custom_mode = self.fl.fsm.mode.custom_mode();
        let timeout = Duration::from_secs_f64(self.fl.params.get(params::FS_SIM_TMO));
        let stepped = match control {
            Control::Coast => self.hil.step_force_free(timeout),
            Control::Motors(rpm) => self.hil.step(&rpm, timeout),
            Control::Decide => unreachable!("FlightLoop::fly decides"),
        };
        if let Err(e) = stepped {
            self.fail(e);
            return;
        }
        if let Some(e) = self.hil.estimate() {
            if self.fl.fsm.armed {
                let (mode, armed) = (self.fl.fsm.mode.custom_mode(), self.fl.fsm.armed);
                if let Some(r) = &mut self.io.recorder {
                    r.period(&e, mode, armed);
                }
            }
            if idle {
                self.io.pace_anchor = None;
            } else {
                self.pace(e.time);
            }
        }
    }

    /// Motors stopped: in lockstep nothing else paces the pair, so follow the wall clock (and
    /// answer the GCS at once while waiting).
    fn idle_wait(&mut self) {
        let period = Duration::from_secs_f64(self.dt);
        let epoch = self.fl.fsm.epoch;
        loop {
            let left = self.next_idle.saturating_duration_since(Instant::now());
            if left.is_zero() || self.fl.fsm.epoch != epoch {
                break;
            }
            self.io.service(&self.hil, &mut self.fl, Some(left));
        }
        // Absolute deadlines: a wait that overslept is made good by the next periods; a backlog
        // over half a second (after a flight, a stall) is dropped instead.
        self.next_idle += period;
        if Instant::now() > self.next_idle + Duration::from_millis(500) {
            self.next_idle = Instant::now();
        }
        self.io.pace_anchor = None;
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
        let epoch = self.fl.fsm.epoch;
        while let Some(left) = due.checked_duration_since(Instant::now()) {
            if left.is_zero() || self.fl.fsm.epoch != epoch {
                break;
            }
            self.io.service(&self.hil, &mut self.fl, Some(left));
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
