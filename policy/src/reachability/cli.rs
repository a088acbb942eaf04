//! `policy reach`: the paper's backward reachable tube of ẋ = u + d (bang-bang control against a
//! box disturbance) from flags or from an agent's measured error statistics, with a one-object
//! JSON summary (`--json`) and the value grid and z-slice written for others to load (`--out`).
//! All of the module's file and terminal I/O is here.

use super::model::Model;
use super::policy_tube;
use super::stats::ErrStats;
use super::{TARGET_CENTER, TARGET_RADIUS};
use clap::{Args, ValueEnum};
use reach::default_half_width;
use reach::derivative::Scheme;
use reach::grid::Grid;
use reach::hamiltonian::BoxInputs;
use reach::integrate::{solve, Dissipation, Precision, Settings};
use reach::sets::{self, box_ball_volume, box_tube_sides, rect_disc_area};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SchemeArg {
    Weno5,
    Eno2,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PrecisionArg {
    F32,
    F64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DissipationArg {
    Global,
    Local,
}

/// Backward reachable tube of the paper's model (ẋ = u + d, |u_i| ≤ u_max, |d_i| ≤ d_i) around
/// the target ball. The bar: `policy reach --umax 0.5 --dmax 0.1,0.2,0.3 --tau 3 --grid 101 --json`.
#[derive(Args, Debug, Clone, PartialEq)]
pub struct ReachArgs {
    /// Control bound per axis, m/s [default: 0.5, the executor's top speed; with --agent, 0.05 m
    /// per step over the agent's step duration].
    #[arg(long, value_name = "U", value_parser = parse_nonneg)]
    pub umax: Option<f64>,
    /// Disturbance bound per axis, m/s [default: 0,0,0].
    #[arg(long, value_name = "DX,DY,DZ", value_parser = parse_triple, conflicts_with = "agent")]
    pub dmax: Option<[f64; 3]>,
    /// Take the disturbance (one standard deviation of the action errors per step, over the step
    /// duration) from `<err-dir>/<NAME>.json`, written by `policy eval`.
    #[arg(long, value_name = "NAME")]
    pub agent: Option<String>,
    /// Where --agent looks for error statistics.
    #[arg(long, value_name = "DIR", default_value = "docs/data/err-stats")]
    pub err_dir: PathBuf,
    /// Horizon τ, seconds.
    #[arg(long, value_name = "S", default_value_t = super::PAPER_TAU, value_parser = parse_nonneg)]
    pub tau: f64,
    /// Nodes per axis (at most 401: the solver holds four f64 grids, 2 GB at 401³).
    #[arg(long, value_name = "N", default_value_t = 101, value_parser = clap::value_parser!(u32).range(4..=401))]
    pub grid: u32,
    /// Half-width of the cube domain around the target, m [default: 1.25·(radius + umax·tau)].
    #[arg(long, value_name = "M", value_parser = parse_positive)]
    pub half_width: Option<f64>,
    /// Target ball radius, m.
    #[arg(long, value_name = "M", default_value_t = TARGET_RADIUS, value_parser = parse_positive)]
    pub radius: f64,
    /// Target ball centre, m.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_center)]
    pub center: Option<[f64; 3]>,
    /// Upwind derivative scheme.
    #[arg(long, value_enum, default_value_t = SchemeArg::Weno5)]
    pub scheme: SchemeArg,
    /// TVD Runge–Kutta order.
    #[arg(long, value_name = "ORDER", default_value_t = 3, value_parser = clap::value_parser!(u8).range(1..=3))]
    pub rk: u8,
    /// Courant number.
    #[arg(long, default_value_t = 0.75, value_parser = parse_cfl)]
    pub cfl: f64,
    /// Lax–Friedrichs dissipation: one coefficient per axis (global) or per node (local).
    #[arg(long, value_enum, default_value_t = DissipationArg::Global)]
    pub dissipation: DissipationArg,
    /// Value grid precision: f32 (the fast sweep; the volume differs from f64's by far less than
    /// the discretisation error) or f64 (the reference).
    #[arg(long, value_enum, default_value_t = PrecisionArg::F32)]
    pub precision: PrecisionArg,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Write value.npy (V on the grid, V ≤ 0 inside the tube), slice_z.npy / slice_z.csv (the
    /// slice through the target's centre) and summary.json into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// The tube of this trained policy (a model directory, e.g. models/dist-err) instead of the
    /// bang-bang emulation: its action at each node as the control, hover elsewhere; needs --agent
    /// for the disturbance and the step duration.
    #[arg(long, value_name = "DIR", requires = "agent")]
    pub policy: Option<PathBuf>,
    /// Write the results section instead (all agents, figures into <docs>/figures, data into
    /// <docs>/data/reach, statistics from <docs>/data/err-stats, models from --models) and print
    /// its markdown.
    #[arg(long, conflicts_with_all = ["agent", "policy", "umax", "dmax", "out"])]
    pub section: bool,
    /// With --section: the docs directory.
    #[arg(long, value_name = "DIR", default_value = "docs")]
    pub docs: PathBuf,
    /// With --section: the models directory.
    #[arg(long, value_name = "DIR", default_value = "models")]
    pub models: PathBuf,
}

fn parse_number(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number"))?;
    if !v.is_finite() {
        return Err(format!("'{s}' is not finite"));
    }
    Ok(v)
}

fn parse_nonneg(s: &str) -> Result<f64, String> {
    let v = parse_number(s)?;
    if v < 0.0 {
        return Err(format!("{v} is negative; give a bound ≥ 0"));
    }
    Ok(v)
}

fn parse_positive(s: &str) -> Result<f64, String> {
    let v = parse_number(s)?;
    if v <= 0.0 {
        return Err(format!("{v} must be > 0"));
    }
    Ok(v)
}

fn parse_cfl(s: &str) -> Result<f64, String> {
    let v = parse_number(s)?;
    if !(v > 0.0 && v <= 1.0) {
        return Err(format!("{v} is outside (0, 1]; 0.75 is the usual choice"));
    }
    Ok(v)
}

fn three(s: &str, what: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 3 {
        return Err(format!(
            "expected three comma-separated {what} like 0.1,0.2,0.3, got {} value(s)",
            parts.len()
        ));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = parse_number(p)
            .map_err(|e| format!("{e}; expected three comma-separated {what} like 0.1,0.2,0.3"))?;
    }
    Ok(out)
}

fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    let v = three(s, "bounds in m/s")?;
    if let Some(bad) = v.iter().find(|b| **b < 0.0) {
        return Err(format!(
            "{bad} is negative; disturbance bounds are magnitudes ≥ 0"
        ));
    }
    Ok(v)
}

fn parse_center(s: &str) -> Result<[f64; 3], String> {
    three(s, "coordinates in m")
}

/// A failure `policy reach` reports as one line; `code` is the exit status.
#[derive(Debug, Clone, PartialEq)]
pub struct CliError {
    pub message: String,
    pub code: u8,
}

impl CliError {
    fn usage(message: impl Into<String>) -> CliError {
        CliError {
            message: message.into(),
            code: 2,
        }
    }
    fn io(message: impl Into<String>) -> CliError {
        CliError {
            message: message.into(),
            code: 1,
        }
    }
}

/// Everything a run needs, resolved from the flags (and the agent's file).
#[derive(Debug, Clone, PartialEq)]
struct Plan {
    umax: f64,
    /// Policy tube: the model and the step duration its actions are spread over.
    policy: Option<(PathBuf, f64)>,
    dmax: [f64; 3],
    agent: Option<String>,
    tau: f64,
    n: usize,
    half_width: f64,
    radius: f64,
    center: [f64; 3],
    settings: Settings,
}

fn plan(args: &ReachArgs) -> Result<Plan, CliError> {
    let mut step_seconds = None;
    let (umax, dmax) = match &args.agent {
        Some(name) => {
            if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
                return Err(CliError::usage(format!(
                    "--agent {name:?} is not an agent name (e.g. baseline, dist-err)"
                )));
            }
            let path = args.err_dir.join(format!("{name}.json"));
            let text = std::fs::read_to_string(&path).map_err(|e| {
                CliError::usage(format!(
                    "no error statistics for agent '{name}' at {} ({e}); `policy eval` writes them",
                    path.display()
                ))
            })?;
            let stats = ErrStats::parse(&text)
                .map_err(|e| CliError::usage(format!("{}: {e}", path.display())))?;
            step_seconds = Some(stats.step_seconds);
            (args.umax.unwrap_or(stats.umax_rate()), stats.dmax_rate())
        }
        None => (args.umax.unwrap_or(0.5), args.dmax.unwrap_or([0.0; 3])),
    };
    let half_width = args
        .half_width
        .unwrap_or_else(|| default_half_width(umax, args.radius, args.tau));
    Ok(Plan {
        umax,
        policy: match (&args.policy, step_seconds) {
            (Some(dir), Some(t)) => Some((dir.clone(), t)),
            (Some(_), None) => return Err(CliError::usage("--policy needs --agent")),
            _ => None,
        },
        dmax,
        agent: args.agent.clone(),
        tau: args.tau,
        n: args.grid as usize,
        half_width,
        radius: args.radius,
        center: args.center.unwrap_or(TARGET_CENTER),
        settings: Settings {
            scheme: match args.scheme {
                SchemeArg::Weno5 => Scheme::Weno5,
                SchemeArg::Eno2 => Scheme::Eno2,
            },
            rk_order: args.rk,
            cfl: args.cfl,
            dissipation: match args.dissipation {
                DissipationArg::Global => Dissipation::Global,
                DissipationArg::Local => Dissipation::Local,
            },
            precision: match args.precision {
                PrecisionArg::F32 => Precision::F32,
                PrecisionArg::F64 => Precision::F64,
            },
        },
    })
}

/// The tube and its figures.
struct Outcome {
    grid: Grid,
    values: Vec<f64>,
    slice_grid: Grid,
    slice: Vec<f64>,
    summary: Value,
}

fn rel_err(x: f64, exact: Option<f64>) -> Value {
    match exact {
        Some(e) if e > 0.0 => json!((x / e - 1.0).abs()),
        _ => Value::Null,
    }
}

fn compute(p: &Plan) -> Result<Outcome, CliError> {
    let grid = Grid::cube(&p.center, p.half_width, p.n).map_err(|e| CliError::usage(e.0))?;
    let dynamics = BoxInputs::new(&[p.umax; 3], &p.dmax).map_err(|e| CliError::usage(e.0))?;
    let start = Instant::now();
    let v0 = sets::ball(&grid, &p.center, p.radius);
    let usage = |e: super::Error| CliError::usage(e.0);
    let (sol, policy_facts) = match &p.policy {
        None => (
            solve(&grid, &dynamics, &v0, p.tau, p.settings).map_err(usage)?,
            None,
        ),
        Some((dir, step)) => {
            let model = Model::load(dir).map_err(CliError::usage)?;
            if p.center != TARGET_CENTER {
                return Err(CliError::usage(
                    "--policy flies to the trained goal (0, 0, 1); drop --center",
                ));
            }
            let field =
                policy_tube::control_field(&grid, model.card.obs_dim, *step, || model.policy())
                    .map_err(usage)?;
            let like = policy_tube::likeness(&grid, &field, &p.center, p.umax);
            let fb = policy_tube::feedback(&grid, field, &p.dmax).map_err(usage)?;
            let sol = solve(&grid, &fb, &v0, p.tau, p.settings).map_err(usage)?;
            let bang = solve(&grid, &dynamics, &v0, p.tau, p.settings).map_err(usage)?;
            let facts = json!({
                "policy": dir.display().to_string(),
                "step_seconds": step,
                "likeness": like,
                "bang_bang_volume_m3": sets::volume(&grid, &bang.values),
            });
            (sol, Some(facts))
        }
    };
    let wall = start.elapsed().as_secs_f64();
    let volume = sets::volume(&grid, &sol.values);
    let (slice_grid, slice) =
        sets::slice(&grid, &sol.values, 2, p.center[2]).map_err(|e| CliError::usage(e.0))?;
    let area = sets::volume(&slice_grid, &slice);
    let clipped = sets::touches_boundary(&grid, &sol.values);
    // The closed forms are the bang-bang system's; a policy's tube has none.
    let sides = box_tube_sides(&[p.umax; 3], &p.dmax, p.tau).filter(|_| p.policy.is_none());
    let exact_volume = sides
        .as_ref()
        .map(|s| box_ball_volume([s[0], s[1], s[2]], p.radius));
    let exact_area = sides
        .as_ref()
        .map(|s| rect_disc_area([s[0], s[1]], p.radius));
    // The exact tube must fit the domain for the comparison to mean anything.
    let fits = sides
        .as_ref()
        .is_some_and(|s| s.iter().all(|w| w / 2.0 + p.radius < p.half_width));
    let (exact_volume, exact_area) = if fits {
        (exact_volume, exact_area)
    } else {
        (None, None)
    };
    let summary = json!({
        "grid": grid.shape(),
        "lo": grid.lo(),
        "hi": grid.hi(),
        "spacing_m": grid.spacing(),
        "scheme": p.settings.scheme.name(),
        "rk_order": p.settings.rk_order,
        "cfl": p.settings.cfl,
        "dissipation": p.settings.dissipation.name(),
        "precision": sol.precision.name(),
        "tau_s": p.tau,
        "umax_mps": p.umax,
        "dmax_mps": p.dmax,
        "agent": p.agent,
        "control": if p.policy.is_some() { "policy" } else { "bang-bang" },
        "policy": policy_facts,
        "target": {"center_m": p.center, "radius_m": p.radius},
        "steps": sol.steps,
        "dt_s": if sol.dt.is_finite() { json!(sol.dt) } else { Value::Null },
        "volume_m3": volume,
        "touches_boundary": clipped,
        "slice_z_m": p.center[2],
        "slice_area_m2": area,
        "exact_volume_m3": exact_volume,
        "volume_rel_err": rel_err(volume, exact_volume),
        "exact_slice_area_m2": exact_area,
        "slice_rel_err": rel_err(area, exact_area),
        "wall_s": wall,
        "threads": rayon::current_num_threads(),
    });
    Ok(Outcome {
        grid,
        values: sol.values,
        slice_grid,
        slice,
        summary,
    })
}

fn write_outputs(dir: &Path, o: &Outcome) -> Result<(), CliError> {
    let fail = |what: &Path, e: std::io::Error| {
        CliError::io(format!("cannot write {}: {e}", what.display()))
    };
    std::fs::create_dir_all(dir).map_err(|e| fail(dir, e))?;
    let write =
        |name: &str, f: &dyn Fn(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>| {
            let path = dir.join(name);
            let file = std::fs::File::create(&path).map_err(|e| fail(&path, e))?;
            let mut w = std::io::BufWriter::new(file);
            f(&mut w)
                .and_then(|_| std::io::Write::flush(&mut w))
                .map_err(|e| fail(&path, e))
        };
    write("value.npy", &|w| {
        sets::write_npy(w, o.grid.shape(), &o.values)
    })?;
    write("slice_z.npy", &|w| {
        sets::write_npy(w, o.slice_grid.shape(), &o.slice)
    })?;
    write("slice_z.csv", &|w| {
        sets::write_slice_csv(w, &o.slice_grid, &o.slice, ["x", "y"])
    })?;
    write("summary.json", &|w| {
        serde_json::to_writer_pretty(&mut *w, &o.summary).map_err(std::io::Error::other)?;
        std::io::Write::write_all(w, b"\n")
    })?;
    Ok(())
}

fn exact_txt(v: &Value, policy: bool) -> String {
    match v.as_f64() {
        Some(x) => format!("{x:.5}"),
        None if policy => "none for a policy".into(),
        None => "not known: mixed axes or the tube leaves the grid".into(),
    }
}

/// Run `policy reach`; errors come back as one line for the caller to print.
pub fn run(args: &ReachArgs) -> Result<(), CliError> {
    if args.section {
        let md = super::report::section(&args.models, &args.docs).map_err(CliError::io)?;
        println!("{md}");
        return Ok(());
    }
    let p = plan(args)?;
    let outcome = match args.threads {
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t as usize)
            .build()
            .map_err(|e| CliError::io(format!("cannot start {t} threads: {e}")))?
            .install(|| compute(&p))?,
        None => compute(&p)?,
    };
    let mut summary = outcome.summary.clone();
    if let Some(dir) = &args.out {
        write_outputs(dir, &outcome)?;
        summary["out"] = json!(dir.display().to_string());
    }
    if args.json {
        println!("{summary}");
    } else {
        let s = &summary;
        match &p.policy {
            None => println!(
                "BRT of ẋ = u + d, |u| ≤ {} m/s, |d| ≤ {:?} m/s, τ = {} s, target r = {} m at {:?}",
                p.umax, p.dmax, p.tau, p.radius, p.center
            ),
            Some((dir, _)) => println!(
                "BRT of ẋ = u(x) + d, u the policy in {} (|u| ≤ {} m/s), |d| ≤ {:?} m/s, τ = {} s; bang-bang tube {:.5} m³",
                dir.display(),
                p.umax,
                p.dmax,
                p.tau,
                s["policy"]["bang_bang_volume_m3"].as_f64().unwrap_or(f64::NAN)
            ),
        }
        println!(
            "grid {}³ ({} + RK{}, CFL {}, {} LF, {}): {} steps in {:.2} s on {} threads",
            p.n,
            p.settings.scheme.name(),
            p.settings.rk_order,
            p.settings.cfl,
            p.settings.dissipation.name(),
            s["precision"].as_str().unwrap_or("?"),
            s["steps"],
            s["wall_s"].as_f64().unwrap_or(f64::NAN),
            s["threads"]
        );
        println!(
            "volume {:.5} m³ (exact {}), z = {} slice area {:.5} m² (exact {})",
            s["volume_m3"].as_f64().unwrap_or(f64::NAN),
            exact_txt(&s["exact_volume_m3"], p.policy.is_some()),
            p.center[2],
            s["slice_area_m2"].as_f64().unwrap_or(f64::NAN),
            exact_txt(&s["exact_slice_area_m2"], p.policy.is_some())
        );
        if s["touches_boundary"] == true {
            println!("the tube reaches the edge of the grid: its volume is a lower bound; enlarge --half-width");
        }
        if let Some(dir) = &args.out {
            println!(
                "wrote value.npy, slice_z.npy, slice_z.csv, summary.json to {}",
                dir.display()
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Wrap {
        #[command(flatten)]
        args: ReachArgs,
    }

    fn parse(line: &str) -> Result<ReachArgs, clap::Error> {
        Wrap::try_parse_from(std::iter::once("reach").chain(line.split_whitespace()))
            .map(|w| w.args)
    }

    fn first_line(e: clap::Error) -> String {
        e.to_string().lines().next().unwrap_or("").to_string()
    }

    #[test]
    fn flags_and_defaults() {
        let a = parse("--umax 0.5 --dmax 0.1,0.2,0.3 --tau 3 --grid 101 --json").unwrap();
        assert_eq!(a.dmax, Some([0.1, 0.2, 0.3]));
        assert!(a.json && a.grid == 101 && a.rk == 3 && a.scheme == SchemeArg::Weno5);
        let p = plan(&a).unwrap();
        assert_eq!(p.half_width, 2.0);
        assert_eq!(p.center, TARGET_CENTER);
        assert_eq!(
            p.settings.precision,
            Precision::F32,
            "the fast sweep by default"
        );
        let p = plan(&parse("--precision f64").unwrap()).unwrap();
        assert_eq!(p.settings.precision, Precision::F64);
        assert!(parse("--precision f16").is_err());
        let p = plan(&parse("").unwrap()).unwrap();
        assert_eq!((p.umax, p.dmax, p.tau), (0.5, [0.0; 3], 3.0));
    }

    #[test]
    fn bad_values_say_what_is_wrong_in_one_line() {
        let e = first_line(parse("--dmax 0.1,abc").unwrap_err());
        assert!(
            e.contains("--dmax") && e.contains("three comma-separated"),
            "{e}"
        );
        let e = first_line(parse("--dmax 0.1,abc,0.3").unwrap_err());
        assert!(e.contains("'abc' is not a number"), "{e}");
        let e = first_line(parse("--dmax 0.1,-0.2,0.3").unwrap_err());
        assert!(e.contains("negative"), "{e}");
        assert!(parse("--grid 2").is_err());
        assert!(parse("--rk 4").is_err());
        assert!(parse("--cfl 1.5").is_err());
        assert!(parse("--umax -1").is_err());
        assert!(parse("--agent a --dmax 0,0,0").is_err());
    }

    #[test]
    fn a_missing_agent_file_names_the_command_that_writes_it() {
        let dir = std::env::temp_dir().join(format!("marq-reach-missing-{}", std::process::id()));
        let a = parse(&format!("--agent ghost --err-dir {}", dir.display())).unwrap();
        let e = plan(&a).unwrap_err();
        assert_eq!(e.code, 2);
        assert!(
            e.message.contains("ghost") && e.message.contains("policy eval"),
            "{}",
            e.message
        );
        assert!(!e.message.contains('\n'));
        assert!(plan(&parse("--agent ../x").unwrap()).is_err());
    }

    #[test]
    fn agent_statistics_become_rates_and_outputs_load_back() {
        let dir = std::env::temp_dir().join(format!("marq-reach-agent-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("toy.json"),
            r#"{"agent": "toy", "wind": "0.075,xyz", "n": 10, "mean": [0,0,0],
               "cov": [[0.0001,0,0],[0,0.0004,0],[0,0,0.0009]], "std": [0.01, 0.02, 0.03],
               "step_seconds": 0.1}"#,
        )
        .unwrap();
        let out = dir.join("out");
        let a = parse(&format!(
            "--agent toy --err-dir {} --grid 25 --tau 1 --out {} --threads 2",
            dir.display(),
            out.display()
        ))
        .unwrap();
        let p = plan(&a).unwrap();
        assert!((p.umax - 0.5).abs() < 1e-12);
        assert!((p.dmax[2] - 0.3).abs() < 1e-12);
        run(&a).unwrap();
        let (shape, v) = sets::read_npy(&std::fs::read(out.join("value.npy")).unwrap()).unwrap();
        assert_eq!(shape, vec![25, 25, 25]);
        assert!(v[12 * 625 + 12 * 25 + 12] < 0.0);
        let (shape, _) = sets::read_npy(&std::fs::read(out.join("slice_z.npy")).unwrap()).unwrap();
        assert_eq!(shape, vec![25, 25]);
        let summary: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["agent"], "toy");
        assert!(summary["volume_rel_err"].as_f64().unwrap() < 0.1);
        assert!(summary["wall_s"].as_f64().is_some());
        assert_eq!(summary["touches_boundary"], false);
        let csv = std::fs::read_to_string(out.join("slice_z.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 625);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn policy_and_section_flags() {
        assert!(parse("--policy models/dist-err").is_err(), "needs --agent");
        assert!(parse("--section --agent baseline").is_err());
        let a = parse("--agent dist-err --policy models/dist-err --grid 15").unwrap();
        assert_eq!(a.policy.as_deref(), Some(Path::new("models/dist-err")));
        assert!(parse("--section").unwrap().section);
    }

    /// The shipped dist-err model through the CLI path on a coarse grid.
    #[test]
    fn a_policy_tube_from_the_cli() {
        let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/dist-err");
        assert!(
            model.join("card.json").exists(),
            "models/dist-err ships with the repository: no card in {}",
            model.display()
        );
        let dir = std::env::temp_dir().join(format!("marq-reach-policy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("dist-err.json"),
            r#"{"agent": "dist-err", "wind": "0.075,xyz", "n": 10, "mean": [0,0,0],
               "cov": [[0.0001,0,0],[0,0.0001,0],[0,0,0.0001]], "std": [0.01, 0.01, 0.01],
               "step_seconds": 2.0}"#,
        )
        .unwrap();
        let a = parse(&format!(
            "--agent dist-err --err-dir {} --policy {} --grid 21 --tau 3",
            dir.display(),
            model.display()
        ))
        .unwrap();
        let o = compute(&plan(&a).unwrap()).unwrap();
        let s = &o.summary;
        assert_eq!(s["control"], "policy");
        let (v, vb) = (
            s["volume_m3"].as_f64().unwrap(),
            s["policy"]["bang_bang_volume_m3"].as_f64().unwrap(),
        );
        // The policy's speed is at most the bang-bang one on every axis: its tube cannot be larger.
        assert!(v > 0.0 && v <= vb * 1.02, "{v} vs {vb}");
        assert!(s["exact_volume_m3"].is_null());
        let bad = parse(&format!(
            "--agent dist-err --err-dir {} --policy {} --grid 21",
            dir.display(),
            dir.display()
        ))
        .unwrap();
        let Err(e) = compute(&plan(&bad).unwrap()) else {
            panic!("a directory without a model must be an error");
        };
        assert!(
            e.message.contains("no model") && !e.message.contains('\n'),
            "{}",
            e.message
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
