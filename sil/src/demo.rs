//! `sil --demo`: the paper's evaluation flown as a ground station would fly it (arm, GUIDED,
//! (2,0,0) → (0,0,1) under the wind, SER_W changed mid-flight, land), judged on the trajectory
//! (arrived = within 5 cm and held there), with the figures and the summary written into the run.

use crate::children::pair;
use crate::{planner_line, Cli};
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use station::Station;
use std::path::Path;
use std::time::{Duration, Instant};

pub(crate) const GOAL: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

/// An arrival is HOLD_S of sim time within 5 cm, as `policy arrival` judges it [s]; the demo
/// holds the goal twice that long after the autopilot first reports it reached.
const HOLD_S: f64 = 10.0;

pub(crate) fn demo(cli: &Cli) -> Result<(), String> {
    let wind = cli.wind.clone().unwrap_or_else(|| "0.075,xyz".into());
    let stamp = marq_cli::utc_stamp_now();
    let run = cli.runs.join(format!("demo-{stamp}"));
    std::fs::create_dir_all(&run).map_err(|e| format!("cannot create {}: {e}", run.display()))?;
    println!(
        "sil demo: wind {wind}, start (2,0,0) on the floor, goal (0,0,1), planner {}",
        planner_line(&cli.policy)
    );
    // 5× real time: the planner's part of the flight takes about half a second of wall, so the
    // ground station's telemetry (wall-clock rates) still sees it halfway and its SER_W change
    // lands while the planner flies.
    let mut f = pair(cli, &run, &wind, true, Some(5.0))?;
    f.gcs.ready(Duration::from_secs(20))?;
    let t0 = Instant::now();
    // From the floor: the planner takes off and flies, as the paper's evaluation episode.
    f.gcs.fly_to(GOAL)?;
    let w0 = f.param_set("SER_W", 0.5)?;
    // Change the preference halfway along.
    let halfway = f.gcs.wait_for(
        Duration::from_secs(60),
        |m| matches!(m, MavMessage::LOCAL_POSITION_NED(p) if p.y < 1.0),
    );
    if halfway.is_none() {
        return Err(f.gcs.failure("the flight never got halfway"));
    }
    let w1 = f.param_set("SER_W", 0.9)?;
    println!("  SER_W {w0} → {w1} halfway");
    // Until the autopilot reports arrival (within ARR_TOL), or 150 s of simulated flight.
    let reached = |g: &Station| g.statustexts.iter().any(|t| t.contains("goal reached"));
    let t_goal = f.gcs.sim_ms().unwrap_or(0);
    let end = Instant::now() + Duration::from_secs(60);
    while !reached(&f.gcs)
        && f.gcs.dead.is_none()
        && Instant::now() < end
        && f.gcs.sim_ms().is_none_or(|t| t < t_goal + 150_000)
    {
        f.gcs.idle(Duration::from_millis(20));
    }
    if let Some(why) = f.gcs.dead.clone() {
        return Err(why);
    }
    if reached(&f.gcs) {
        // Hold the goal as the arrival test does, then land.
        let t_hold = f.gcs.sim_ms().unwrap_or(0) + (2.0 * HOLD_S * 1000.0) as u32;
        println!("  holding the goal for {} s", 2.0 * HOLD_S);
        let _ = f.gcs.wait_for(
            Duration::from_secs(30),
            |m| matches!(m, MavMessage::LOCAL_POSITION_NED(p) if p.time_boot_ms >= t_hold),
        );
    } else {
        println!("  not within the arrival tolerance after 150 s of flight: landing anyway");
    }
    let t_land = f.gcs.sim_ms().unwrap_or(0) as f64 / 1000.0;
    f.command(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7])?;
    let disarmed = f
        .gcs
        .wait_heartbeat(Duration::from_secs(60), |h| !station::armed(h));
    if disarmed.is_none() {
        return Err(f.gcs.failure("never landed and disarmed"));
    }
    // A last look at the ground, then stop the autopilot (it flushes its logs on the way out).
    f.gcs.idle(Duration::from_millis(300));
    let wall = t0.elapsed().as_secs_f64();
    f.stop_autopilot();
    let outcome = summary(&run, wall, w0 as f64, w1 as f64, t_land)?;
    write_trajectory_png(&run);
    write_action_error_png(&run, w0 as f64, w1 as f64);
    write_flight_gif(&run, &wind);
    match outcome {
        Arrival::Held { .. } => Ok(()),
        Arrival::NotHeld { error_m } => Err(format!(
            "did not stay within 5 cm for {HOLD_S} s (final error {:.1} cm)",
            error_m * 100.0
        )),
        Arrival::Never { final_m } => Err(format!(
            "did not arrive within 5 cm (final error {:.1} cm)",
            final_m * 100.0
        )),
    }
}

/// The SER_W change as the RL steps saw it: per step (flight time [s], action error [m], largest
/// per-axis change of the commanded Δ from the step before [m], SER_W), from `actions.csv` rows
/// (columns as `runner::Recorder` writes them) of the flight to `GOAL`.
fn switch_trace(rows: &[Vec<f64>]) -> Vec<(f64, f64, f64, f64)> {
    let flight: Vec<&Vec<f64>> = rows
        .iter()
        .filter(|r| r.len() >= 27 && (Vector3::new(r[3], r[4], r[5]) - GOAL).norm() < 1e-6)
        .collect();
    let t0 = flight.first().map_or(0.0, |r| r[1]);
    let delta = |r: &Vec<f64>| Vector3::new(r[13], r[14], r[15]);
    flight
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let jump = if i == 0 {
                0.0
            } else {
                (delta(r) - delta(flight[i - 1])).amax()
            };
            let err = Vector3::new(r[20], r[21], r[22]).norm();
            (r[1] - t0, err, jump, r[26])
        })
        .collect()
}

/// Largest commanded-Δ change per axis at the first step flown with `after` and elsewhere, and
/// the largest |Δ| component anywhere (the action limit bounds it; one step may change a component
/// by at most twice the limit).
fn switch_jumps(trace: &[(f64, f64, f64, f64)], after: f64) -> (f64, f64) {
    let at = trace.iter().position(|s| s.3 == after);
    let at_switch = at.map_or(f64::NAN, |i| trace[i].2);
    let elsewhere = trace
        .iter()
        .enumerate()
        .filter(|(i, _)| Some(*i) != at)
        .map(|(_, s)| s.2)
        .fold(0.0, f64::max);
    (at_switch, elsewhere)
}

/// `action_error.png`: action error against flight time across the SER_W change, with the
/// commanded action's step-to-step change and the moment of the switch.
fn write_action_error_png(run: &Path, before: f64, after: f64) {
    let trace = switch_trace(&read_rows(&run.join("actions.csv")));
    let Some(switch) = trace.iter().find(|s| s.3 == after).map(|s| s.0) else {
        println!("  action-error plot: not written (no step flown with SER_W {after:.2})");
        return;
    };
    let err: Vec<(f64, f64)> = trace.iter().map(|s| (s.0, s.1 * 1e3)).collect();
    let jump: Vec<(f64, f64)> = trace.iter().map(|s| (s.0, s.2 * 1e3)).collect();
    let top = err.iter().chain(&jump).map(|p| p.1).fold(10.0, f64::max) * 1.1;
    let series = [
        marq_plot::Series::line_dots("action error |p_t+1 − (p_t + Δ)| [mm]", err),
        marq_plot::Series::line("largest change of the commanded Δ per axis [mm]", jump),
        marq_plot::Series::line(
            format!("SER_W {before:.2} → {after:.2}"),
            vec![(switch, 0.0), (switch, top)],
        ),
    ];
    let labels = marq_plot::Labels {
        title: "sil demo: action error across the SER_W change",
        x: "flight time [s]",
        y: "[mm]",
    };
    let t_end = trace.last().map_or(1.0, |s| s.0 + 2.0);
    let path = run.join("action_error.png");
    match marq_plot::chart_in(&path, &labels, &series, Some(((0.0, t_end), (0.0, top)))) {
        Ok(()) => println!("  action-error plot: {}", path.display()),
        Err(e) => println!("  action-error plot: not written ({e})"),
    }
}

/// `trajectory.png`: the flight seen from the side (z over x) and from above (y over x), with the
/// start and the goal, from `trajectory.csv`.
fn write_trajectory_png(run: &Path) {
    let rows = read_rows(&run.join("trajectory.csv"));
    let side: Vec<(f64, f64)> = rows.iter().map(|r| (r[1], r[3])).collect();
    let top: Vec<(f64, f64)> = rows.iter().map(|r| (r[1], r[2])).collect();
    let series = [
        marq_plot::Series::line("z (side view)", side),
        marq_plot::Series::line("y (top view)", top),
        marq_plot::Series::dots("start (2, 0, 0)", vec![(2.0, 0.0)]),
        marq_plot::Series::dots("goal (0, 0, 1)", vec![(GOAL.x, GOAL.z)]),
    ];
    let labels = marq_plot::Labels {
        title: "sil demo: flight from (2,0,0) to (0,0,1)",
        x: "x [m]",
        y: "z or y [m]",
    };
    let path = run.join("trajectory.png");
    match marq_plot::chart_in(&path, &labels, &series, Some(((-0.5, 2.5), (-0.5, 1.6)))) {
        Ok(()) => println!("  trajectory plot: {}", path.display()),
        Err(e) => println!("  trajectory plot: not written ({e})"),
    }
}

/// `flight.gif`: the flight as the camera of the Python package's `render()` sees it, in real
/// time from takeoff to 3 s after it first comes within 5 cm of the goal (the 20 s hold and the
/// landing left out), from `trajectory.csv` (position and attitude at the control rate while
/// armed). A flight that never arrives is shown whole, sped up to at most 30 s of playback.
fn write_flight_gif(run: &Path, wind: &str) {
    use marq_plot::animation::{self, Film, Sample, Settings};
    let samples: Vec<Sample> = read_rows(&run.join("trajectory.csv"))
        .iter()
        .map(|r| Sample {
            t: r[0],
            pos: Vector3::new(r[1], r[2], r[3]),
            att: nalgebra::UnitQuaternion::from_euler_angles(r[7], r[8], r[9]),
        })
        .filter(|s| {
            s.t.is_finite()
                && s.pos
                    .iter()
                    .chain(s.att.coords.iter())
                    .all(|x| x.is_finite())
        })
        .collect();
    let t0 = samples.first().map_or(0.0, |s| s.t);
    let arrived = samples
        .iter()
        .find(|s| (s.pos - GOAL).norm() < 0.05)
        .copied();
    let (samples, speed) = match arrived {
        Some(a) => {
            let end = a.t + 3.0;
            (
                samples.iter().filter(|s| s.t <= end).copied().collect(),
                1.0,
            )
        }
        None => {
            let span = samples.last().map_or(0.0, |s| s.t) - t0;
            (samples, (span / 30.0).max(1.0))
        }
    };
    let params = flight::params::Params::default();
    let film = Film {
        samples: &samples,
        goal: GOAL,
        // A wind model by name has no one vector to draw.
        wind: wind
            .parse::<sim::wind::WindSpec>()
            .map_or(Vector3::zeros(), |w| w.force()),
        fence: Some((
            params.get(flight::params::FENCE_RAD),
            params.get(flight::params::FENCE_ALT),
        )),
    };
    let set = Settings {
        speed,
        fps: 12.5,
        ..Settings::default()
    };
    let path = run.join("flight.gif");
    match animation::write_gif(&path, &film, &set) {
        Ok(n) => println!(
            "  flight animation: {} ({n} frames, {}, {:.1} s of flight at {}× speed)",
            path.display(),
            if arrived.is_some() {
                "to 3 s after arrival"
            } else {
                "the whole flight"
            },
            film.samples.last().map_or(0.0, |s| s.t) - t0,
            set.speed
        ),
        Err(e) => println!("  flight animation: not written ({e})"),
    }
}

/// Numeric rows of a CSV (only whole lines with the header's width).
fn read_rows(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let width = text.lines().next().map_or(0, |h| h.split(',').count());
    // Only whole lines of the header's width: a line cut mid-number would still parse.
    let whole = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    whole
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|c| c.parse().unwrap_or(f64::NAN))
                .collect::<Vec<f64>>()
        })
        .filter(|r| r.len() == width)
        .collect()
}

/// How the demo's flight ended, judged on the trajectory (every control period).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Arrival {
    /// From `at_s` of flight within 5 cm for `HOLD_S`; `held_m` is the largest error over the
    /// last `HOLD_S` before the land command (the hold as it settled).
    Held {
        at_s: f64,
        held_m: f64,
    },
    /// Within 5 cm at times, never for `HOLD_S` on end; `error_m` is the final error.
    NotHeld {
        error_m: f64,
    },
    Never {
        final_m: f64,
    },
}

impl Arrival {
    /// What the summary says of it.
    fn sentence(&self) -> String {
        match *self {
            Arrival::Held { at_s, held_m } => format!(
                "arrived: within 5 cm after {at_s:.1} s of flight and held there (error at most {:.1} cm over the last {HOLD_S} s before landing)",
                held_m * 100.0
            ),
            Arrival::NotHeld { error_m } => format!(
                "within 5 cm at times but never for {HOLD_S} s on end (final error {:.1} cm)",
                error_m * 100.0
            ),
            Arrival::Never { final_m } => format!(
                "did not arrive within 5 cm; final error {:.1} cm",
                final_m * 100.0
            ),
        }
    }
}

/// The arrival on `(t, position)` samples of the flight from `t_start` until `t_end` (the land
/// command), as `policy arrival` judges it: the first moment from which the vehicle stays within
/// 5 cm for `HOLD_S`; and the largest error over the last `HOLD_S` before `t_end`.
fn arrival(traj: &[(f64, Vector3<f64>)], t_start: f64, t_end: f64) -> Arrival {
    let flight: Vec<(f64, f64)> = traj
        .iter()
        .filter(|(t, _)| *t >= t_start && *t <= t_end)
        .map(|(t, p)| (*t, (p - GOAL).norm()))
        .collect();
    let mut since: Option<usize> = None;
    for (i, &(t, e)) in flight.iter().enumerate() {
        if e.is_nan() || e > 0.05 {
            since = None;
            continue;
        }
        let s = *since.get_or_insert(i);
        if t - flight[s].0 >= HOLD_S {
            let from = (t_end - HOLD_S).max(flight[s].0);
            let held_m = flight[s..]
                .iter()
                .filter(|x| x.0 >= from)
                .map(|x| x.1)
                .fold(0.0, f64::max);
            return Arrival::Held {
                at_s: flight[s].0 - t_start,
                held_m,
            };
        }
    }
    let final_m = flight.last().map_or(f64::NAN, |s| s.1);
    if flight.iter().any(|s| s.1 <= 0.05) {
        Arrival::NotHeld { error_m: final_m }
    } else {
        Arrival::Never { final_m }
    }
}

/// How fast a flight went: the path flown between two times, its mean and largest speed.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Speeds {
    path_m: f64,
    mean_mps: f64,
    max_mps: f64,
}

fn speeds(traj: &[(f64, Vector3<f64>)], from: f64, to: f64) -> Speeds {
    let part: Vec<&(f64, Vector3<f64>)> = traj
        .iter()
        .filter(|(t, _)| *t >= from && *t <= to)
        .collect();
    let (mut path, mut top) = (0.0, 0.0f64);
    for w in part.windows(2) {
        let (d, dt) = ((w[1].1 - w[0].1).norm(), w[1].0 - w[0].0);
        path += d;
        if dt > 0.0 {
            top = top.max(d / dt);
        }
    }
    let span = part.last().map_or(0.0, |l| l.0) - part.first().map_or(0.0, |f| f.0);
    Speeds {
        path_m: path,
        mean_mps: if span > 0.0 { path / span } else { 0.0 },
        max_mps: top,
    }
}

fn traj_start(traj: &[(f64, Vector3<f64>)], from: f64) -> Vector3<f64> {
    traj.iter()
        .find(|(t, _)| *t >= from)
        .map_or(GOAL, |(_, p)| *p)
}

/// The tlog a run wrote and how many records it holds.
fn tlog_in(run: &Path) -> Result<(Option<std::path::PathBuf>, usize), String> {
    let tlog = std::fs::read_dir(run)
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "tlog"));
    let records = tlog
        .as_ref()
        .and_then(|p| std::fs::read(p).ok())
        .and_then(|b| autopilot::tlog::read_records(&b).ok())
        .map_or(0, |r| r.len());
    Ok((tlog, records))
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// "mean M mm, max X mm" of the action errors of some steps, or what there was instead.
fn error_figures(v: &[f64]) -> String {
    if v.is_empty() {
        "no RL step flown".into()
    } else {
        format!("mean {:.1} mm, max {:.1} mm", mean(v) * 1e3, max(v) * 1e3)
    }
}

fn max(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::NAN, f64::max)
}

fn summary(
    run: &Path,
    wall_s: f64,
    ser_w_before: f64,
    ser_w_after: f64,
    t_land: f64,
) -> Result<Arrival, String> {
    let rows = read_rows(&run.join("actions.csv"));
    if rows.is_empty() || rows[0].len() < 27 {
        return Err("no RL steps were recorded".into());
    }
    let end = |r: &Vec<f64>| Vector3::new(r[17], r[18], r[19]);
    let err = |r: &Vec<f64>| Vector3::new(r[20], r[21], r[22]).norm();
    let flight: Vec<&Vec<f64>> = rows
        .iter()
        .filter(|r| (Vector3::new(r[3], r[4], r[5]) - GOAL).norm() < 1e-6)
        .collect();
    let t_start = flight.first().map_or(0.0, |r| r[1]);
    let last_step = flight.last().copied().unwrap_or(&rows[rows.len() - 1]);
    let traj: Vec<(f64, Vector3<f64>)> = read_rows(&run.join("trajectory.csv"))
        .iter()
        .map(|r| (r[0], Vector3::new(r[1], r[2], r[3])))
        .collect();
    let outcome = arrival(&traj, t_start, t_land);
    let speed = match outcome {
        Arrival::Held { at_s, .. } => speeds(&traj, t_start, t_start + at_s),
        _ => speeds(&traj, t_start, t_land),
    };
    let before: Vec<f64> = flight
        .iter()
        .filter(|r| r[26] != ser_w_after)
        .map(|r| err(r))
        .collect();
    let after: Vec<f64> = flight
        .iter()
        .filter(|r| r[26] == ser_w_after)
        .map(|r| err(r))
        .collect();
    let (tlog, records) = tlog_in(run)?;
    println!("sil demo summary ({})", run.display());
    let handover = (end(last_step) - GOAL).norm();
    println!("  {}", outcome.sentence());
    println!(
        "  speed until then: {:.2} m/s on average over {:.2} m flown ({:.2} m straight), {:.2} m/s at most",
        speed.mean_mps, speed.path_m, (traj_start(&traj, t_start) - GOAL).norm(), speed.max_mps
    );
    println!(
        "  the planner flew {} RL steps, to {:.1} cm from the goal at {:.1} s; the PID hold did the rest",
        flight.len(),
        handover * 100.0,
        last_step[2] - t_start,
    );
    println!(
        "  action errors |p_t+1 − (p_t + Δ)|: {} with SER_W {ser_w_before:.2}; {} with SER_W {ser_w_after:.2}",
        error_figures(&before),
        error_figures(&after),
    );
    let (at_switch, elsewhere) = switch_jumps(&switch_trace(&rows), ser_w_after);
    let largest = flight
        .iter()
        .map(|r| Vector3::new(r[13], r[14], r[15]).amax())
        .fold(0.0, f64::max);
    let at_switch = if at_switch.is_nan() {
        "none (no step after it)".to_string()
    } else {
        format!("{:.1} mm", at_switch * 1e3)
    };
    println!(
        "  commanded Δ: largest per-axis change {at_switch} at the SER_W change, {:.1} mm at any other step (the largest step {:.0} mm per axis)",
        elsewhere * 1e3,
        largest * 1e3,
    );
    println!(
        "  {:.0} s simulated in {:.1} s wall",
        t_land - t_start,
        wall_s,
    );
    println!(
        "  tlog: {} ({records} frames), trajectory: {}, actions: {}",
        tlog.map_or("none".into(), |p| p.display().to_string()),
        run.join("trajectory.csv").display(),
        run.join("actions.csv").display()
    );
    Ok(outcome)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An `actions.csv` row: step, t_start, goal, commanded Δ, action error, SER_W.
    fn row(step: f64, t: f64, goal_z: f64, d: [f64; 3], err: [f64; 3], w: f64) -> Vec<f64> {
        let mut r = vec![0.0; 27];
        r[0] = step;
        r[1] = t;
        r[5] = goal_z;
        r[13..16].copy_from_slice(&d);
        r[20..23].copy_from_slice(&err);
        r[26] = w;
        r
    }

    #[test]
    fn switch_trace_measures_the_flight_to_the_goal_and_the_jump_at_the_change() {
        let rows = vec![
            // A step towards another goal (before the demo's goal was set) is not part of the flight.
            row(0.0, 1.0, 0.5, [0.05, 0.0, 0.0], [0.0; 3], 0.5),
            row(1.0, 3.0, 1.0, [0.01, 0.0, 0.02], [0.003, 0.004, 0.0], 0.5),
            row(2.0, 5.0, 1.0, [0.03, -0.01, 0.02], [0.0; 3], 0.5),
            row(3.0, 7.0, 1.0, [-0.01, -0.01, 0.0], [0.0, 0.0, 0.01], 0.9),
            row(4.0, 9.0, 1.0, [0.0, -0.01, 0.0], [0.0; 3], 0.9),
        ];
        let trace = switch_trace(&rows);
        assert_eq!(trace.len(), 4);
        assert_eq!(trace[0].0, 0.0);
        assert!((trace[0].1 - 0.005).abs() < 1e-12);
        assert_eq!(trace[0].2, 0.0);
        assert!((trace[1].2 - 0.02).abs() < 1e-12);
        assert!((trace[2].2 - 0.04).abs() < 1e-12);
        assert_eq!(trace[2].0, 4.0);
        let (at, elsewhere) = switch_jumps(&trace, 0.9);
        assert!((at - 0.04).abs() < 1e-12);
        assert!((elsewhere - 0.02).abs() < 1e-12);
        // A preference never flown gives no switch figure rather than a made-up one.
        assert!(switch_jumps(&trace, 0.7).0.is_nan());
    }

    #[test]
    fn speeds_are_the_path_over_the_time_and_the_fastest_period() {
        let traj: Vec<(f64, Vector3<f64>)> = (0..=10)
            .map(|i| {
                let t = i as f64 * 0.1;
                (t, Vector3::new(2.0 - t * t, 0.0, 0.0))
            })
            .collect();
        let s = speeds(&traj, 0.0, 1.0);
        assert!((s.path_m - 1.0).abs() < 1e-12 && (s.mean_mps - 1.0).abs() < 1e-12);
        assert!((s.max_mps - 1.9).abs() < 1e-9, "{s:?}");
        assert_eq!(speeds(&traj, 5.0, 6.0).path_m, 0.0);
    }

    #[test]
    fn arrival_needs_five_centimetres_held_for_the_hold_time() {
        let at = |t: f64, d: f64| (t, GOAL + Vector3::new(d, 0.0, 0.0));
        // 2 m away, closing in, then within 3 cm from t = 5 s for 11 s.
        let mut traj: Vec<_> = (0..50)
            .map(|k| at(k as f64 * 0.1, 2.0 - k as f64 * 0.039))
            .collect();
        traj.extend((0..=110).map(|k| at(5.0 + k as f64 * 0.1, 0.03)));
        let Arrival::Held { at_s, held_m } = arrival(&traj, 0.0, 16.0) else {
            panic!("{:?}", arrival(&traj, 0.0, 16.0))
        };
        assert!((at_s - 5.0).abs() < 1e-9, "{at_s}");
        assert!((held_m - 0.03).abs() < 1e-12, "{held_m}");
        // A 4.5 cm wobble early in the window is not what the settled hold holds.
        let mut settling = traj.clone();
        settling[55] = at(5.5, 0.045);
        let Arrival::Held { held_m, .. } = arrival(&settling, 0.0, 16.0) else {
            panic!("held")
        };
        assert!((held_m - 0.03).abs() < 1e-12, "{held_m}");
        // Landing 3 s after arriving is not a hold.
        assert!(matches!(arrival(&traj, 0.0, 8.0), Arrival::NotHeld { .. }));
        // Pushed out to 8 cm at 10 s: the 10 s on end start again after it.
        let mut bumped = traj.clone();
        bumped[100] = at(10.0, 0.08);
        assert!(matches!(
            arrival(&bumped, 0.0, 16.0),
            Arrival::NotHeld { .. }
        ));
        bumped.extend((1..=60).map(|k| at(16.0 + k as f64 * 0.1, 0.02)));
        let Arrival::Held { at_s, held_m } = arrival(&bumped, 0.0, 22.0) else {
            panic!("held after the bump")
        };
        assert!((at_s - 10.1).abs() < 1e-9, "{at_s}");
        assert!((held_m - 0.03).abs() < 1e-12, "{held_m}");
        // Never closer than 10 cm.
        let far: Vec<_> = (0..100).map(|k| at(k as f64 * 0.1, 0.1)).collect();
        assert!(
            matches!(arrival(&far, 0.0, 10.0), Arrival::Never { final_m } if (final_m - 0.1).abs() < 1e-12)
        );
    }
}
