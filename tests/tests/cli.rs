//! The command lines as a shell user meets them: output into a pipe that is already closed (`|
//! head -1` once head has its line) ends a binary quietly, as it ends `cat`, not with a panic; a
//! setting that cannot work exits 2 with one line.

use marq_e2e::bin;
use std::process::{Command, Stdio};

#[test]
fn a_closed_pipe_ends_every_binary_quietly() {
    for exe in ["sim", "autopilot", "sil", "policy"] {
        let (reader, writer) = std::io::pipe().expect("a pipe");
        drop(reader);
        let out = Command::new(bin(exe))
            .arg("--help")
            .stdout(Stdio::from(writer))
            .stderr(Stdio::piped())
            .output()
            .expect("run");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{exe}: {err}");
        assert_ne!(out.status.code(), Some(101), "{exe}: {err}");
    }
}

#[test]
fn a_control_rate_that_does_not_divide_the_chosen_physics_is_refused_in_one_line() {
    let out = Command::new(bin("sim"))
        .args(["--physics", "paper-code", "--control-hz", "48"])
        .stdin(Stdio::null())
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("the 50 Hz physics"), "{err}");
}

#[test]
fn the_physics_bench_reports_every_batch_width_and_which_trig_it_ran() {
    let out = Command::new(bin("sim"))
        .args(["bench", "--batch", "--json", "--steps", "20000"])
        .output()
        .expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let rows = v["batched"].as_array().expect("a batched table");
    let cases: Vec<(u64, &str)> = rows
        .iter()
        .map(|r| (r["drones"].as_u64().unwrap(), r["trig"].as_str().unwrap()))
        .collect();
    for drones in [4, 8, 16, 256] {
        for trig in ["libm", "libm-calls", "poly"] {
            assert!(cases.contains(&(drones, trig)), "{drones} {trig}: {v}");
        }
    }
    assert!(rows
        .iter()
        .all(|r| r["drone_steps_per_s"].as_f64().unwrap() > 0.0));
    assert!(v["libm_written_out"].is_boolean(), "{v}");
}
