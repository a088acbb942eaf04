//! `sil --demo` end to end: the one-command demo flies, lands, writes its run directory and prints
//! the summary; `sil bench --json` prints a real-time factor; bad input is one line and exit 2.

use marq_e2e::*;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn run_with_timeout(mut cmd: Command, limit: Duration) -> (bool, String, String) {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn sil");
    let end = Instant::now() + limit;
    loop {
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
        if Instant::now() > end {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().expect("sil output");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_demo_flies_lands_and_writes_its_run_directory() {
    let dir = scratch("sil-demo");
    let mut cmd = Command::new(bin("sil"));
    cmd.args([
        "--wind",
        "0.075,xyz",
        "--demo",
        "--policy",
        "p-controller",
        "--runs",
    ])
    .arg(&dir);
    let (ok, out, err) = run_with_timeout(cmd, Duration::from_secs(90));
    assert!(ok, "sil --demo failed\n{out}\n{err}");
    assert!(out.contains("goal reached"), "{out}");
    assert!(out.contains("landed, disarmed"), "{out}");
    assert!(out.contains("arrived: within 5 cm"), "{out}");
    assert!(out.contains("p-controller"), "{out}");
    let run = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("demo-"))
        })
        .expect("a demo-<time> run directory");
    let names: Vec<String> = std::fs::read_dir(&run)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect();
    assert!(names.iter().any(|n| n.ends_with(".tlog")), "{names:?}");
    for png in ["trajectory.png", "action_error.png"] {
        assert!(names.iter().any(|n| n == png), "{png} in {names:?}");
    }
    assert!(
        out.contains("commanded Δ: largest per-axis change"),
        "{out}"
    );
    assert!(read_csv(&run.join("trajectory.csv")).len() > 100);
    let actions = read_csv(&run.join("actions.csv"));
    assert!(
        actions.iter().any(|r| (r[26] - 0.9).abs() < 1e-6),
        "SER_W changed mid-flight"
    );
    assert!(actions.iter().any(|r| (r[26] - 0.5).abs() < 1e-6));
}

/// The README's first command as a user runs it: the shipped default (the flight profile's
/// planner) flies the demo over MAVLink, the SER_W change reaches it mid-flight, it arrives within
/// 5 cm, holds there and lands.
#[test]
fn the_demo_flies_the_shipped_default_policy() {
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/default");
    let dir = scratch("sil-demo-default");
    let mut cmd = Command::new(bin("sil"));
    cmd.args(["--wind", "0.075,xyz", "--demo", "--policy"])
        .arg(&models)
        .arg("--runs")
        .arg(&dir);
    let (ok, out, err) = run_with_timeout(cmd, Duration::from_secs(120));
    assert!(ok, "sil --demo failed\n{out}\n{err}");
    assert!(out.contains("landed, disarmed"), "{out}");
    assert!(out.contains("arrived: within 5 cm"), "{out}");
    assert!(!out.contains("p-controller"), "{out}");
    let run = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.is_dir())
        .expect("a demo run directory");
    assert!(run.join("action_error.png").exists(), "{out}");
    // The animation: a GIF (its signature) of the flight up to 3 s after arrival.
    let gif = std::fs::read(run.join("flight.gif")).expect("flight.gif");
    assert!(gif.starts_with(b"GIF89a"), "{out}");
    assert!(
        out.contains("flight animation:") && out.contains("to 3 s after arrival"),
        "{out}"
    );
    let actions = read_csv(&run.join("actions.csv"));
    let first_new = actions
        .iter()
        .position(|r| (r[26] - 0.9).abs() < 1e-6)
        .expect("SER_W 0.9 reached the policy");
    assert!(first_new > 0, "flown with 0.5 first");
    assert!(actions[first_new..]
        .iter()
        .all(|r| (r[26] - 0.9).abs() < 1e-6));
    // Every commanded Δ within the flight profile's per-axis bound (the shipped default's).
    let bound = flight::Profile::Flight.autopilot().executor.delta_m;
    assert!(actions
        .iter()
        .all(|r| r[13..16].iter().all(|d| d.abs() <= bound + 1e-9)));
}

/// The shipped default over MAVLink under a handful of the evaluation grid's winds and the
/// issue's hard ones: it arrives, holds and lands in each.
#[test]
fn the_default_arrives_holds_and_lands_under_a_handful_of_winds() {
    for wind in ["-0.075,xyz", "0.1,x", "0.12,y", "0.15,z", "-0.1,z"] {
        let dir = scratch("sil-demo-winds");
        let mut cmd = Command::new(bin("sil"));
        cmd.args(["--wind", wind, "--demo", "--runs"]).arg(&dir);
        let (ok, out, err) = run_with_timeout(cmd, Duration::from_secs(120));
        assert!(ok, "{wind}: sil --demo failed\n{out}\n{err}");
        assert!(out.contains("arrived: within 5 cm"), "{wind}: {out}");
        assert!(out.contains("landed"), "{wind}: {out}");
    }
}

/// A child that cannot start says why, at once, through `sil` (not "no heartbeat" 20 s later).
#[test]
fn a_child_that_exits_early_is_reported_with_its_own_reason() {
    let dir = scratch("sil-bad-policy");
    let mut cmd = Command::new(bin("sil"));
    cmd.args(["--demo", "--policy", "/nonexistent/model", "--runs"])
        .arg(&dir);
    let t0 = std::time::Instant::now();
    let (ok, out, err) = run_with_timeout(cmd, Duration::from_secs(60));
    assert!(!ok, "{out}");
    assert!(
        t0.elapsed() < Duration::from_secs(10),
        "took {:?}",
        t0.elapsed()
    );
    assert!(
        err.contains("/nonexistent/model") && !err.contains("no heartbeat"),
        "{err}"
    );
}

#[test]
fn bench_prints_a_real_time_factor_and_bad_input_is_one_line() {
    let mut cmd = Command::new(bin("sil"));
    cmd.args(["bench", "--json", "--seconds", "1.5"]);
    let (ok, out, err) = run_with_timeout(cmd, Duration::from_secs(60));
    assert!(ok, "{out}\n{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
    assert!(v["real_time_factor"].as_f64().unwrap() > 1.0, "{v}");
    assert_eq!(
        v["telemetry_hz"]["HEARTBEAT"].as_f64().map(|h| h > 0.0),
        Some(true)
    );

    for (exe, args) in [
        ("sil", vec!["--wind", "fast"]),
        ("sim", vec!["--start", "1,2"]),
        ("sim", vec!["--loss", "0.1"]),
        ("autopilot", vec!["--signing-key", "nothex"]),
        ("autopilot", vec!["--policy", "models/none"]),
    ] {
        let out = Command::new(bin(exe)).args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{exe} {args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{exe} {args:?}: {err}");
    }
}
