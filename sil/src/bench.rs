//! `sil bench`: the lockstep real-time factor of the sim–autopilot pair, flown as the demo flies.

use crate::children::pair;
use crate::demo::GOAL;
use crate::{control_hz, physics_hz, resolved_policy, Cli};
use mavlink::dialects::common::*;
use std::time::{Duration, Instant};

pub(crate) fn bench(cli: &Cli, json: bool, seconds: f64) -> Result<(), String> {
    if !(seconds.is_finite() && seconds > 0.5 && seconds <= 600.0) {
        return Err("--seconds must be in (0.5, 600]".into());
    }
    let wind = cli.wind.clone().unwrap_or_else(|| "0.075,xyz".into());
    let run = std::env::temp_dir().join(format!("marq-sil-bench-{}", std::process::id()));
    let mut f = pair(cli, &run, &wind, true, None)?;
    f.gcs.echo = false;
    f.gcs.ready(Duration::from_secs(20))?;
    f.gcs.fly_to(GOAL)?;
    let gcs = &mut f.gcs;
    let sim_ms = |m: &MavMessage| match m {
        MavMessage::LOCAL_POSITION_NED(p) => Some(p.time_boot_ms),
        _ => None,
    };
    let first = gcs
        .wait_for(Duration::from_secs(10), |m| {
            sim_ms(m).is_some_and(|t| t > 0)
        })
        .and_then(|m| sim_ms(&m))
        .ok_or("no telemetry")?;
    let mark = gcs.history.len();
    let w0 = Instant::now();
    gcs.idle(Duration::from_secs_f64(seconds));
    let window = &gcs.history[mark..];
    let last = window
        .iter()
        .rev()
        .find_map(|(t, m)| sim_ms(m).map(|s| (*t, s)))
        .ok_or("no telemetry in the window")?;
    let wall = last.0.duration_since(w0).as_secs_f64().max(1e-3);
    let sim_s = (last.1.saturating_sub(first)) as f64 / 1000.0;
    let rtf = sim_s / wall;
    let span = w0.elapsed().as_secs_f64();
    let rate = |id: u32| {
        window
            .iter()
            .filter(|(_, m)| mavlink::Message::message_id(m) == id)
            .count() as f64
            / span
    };
    let names = [
        ("HEARTBEAT", 0u32),
        ("SYS_STATUS", 1),
        ("ATTITUDE", 30),
        ("LOCAL_POSITION_NED", 32),
        ("GLOBAL_POSITION_INT", 33),
        ("POSITION_TARGET_LOCAL_NED", 85),
        ("EXTENDED_SYS_STATE", 245),
        ("HOME_POSITION", 242),
    ];
    let _ = std::fs::remove_dir_all(&run);
    if json {
        let rates: serde_json::Map<String, serde_json::Value> = names
            .iter()
            .map(|(n, id)| {
                (
                    n.to_string(),
                    serde_json::json!((rate(*id) * 10.0).round() / 10.0),
                )
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "real_time_factor": (rtf * 10.0).round() / 10.0,
                "sim_s": sim_s,
                "wall_s": (wall * 1000.0).round() / 1000.0,
                "mode": "lockstep",
                "control_hz": control_hz(cli)?,
                "physics_hz": physics_hz(cli)?,
                "planner": resolved_policy(&cli.policy),
                "wind": wind,
                "telemetry_hz": rates,
            })
        );
    } else {
        println!(
            "lockstep sim + autopilot over loopback UDP: {rtf:.0}× real time ({sim_s:.1} s simulated in {wall:.2} s)"
        );
        for (n, id) in names {
            println!("  {n}: {:.1} Hz", rate(id));
        }
    }
    Ok(())
}
