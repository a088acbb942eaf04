//! The committed report is what the code makes of the shipped models: `policy report` run again on
//! `models/` writes `results.md`, every file of `data/` and every figure as committed in `docs/`,
//! to the digit, except what measures the machine (wall times). A hand edit of a table, a model
//! retrained without regenerating the report, or a change to the evaluation that moves a figure
//! fails here.
//!
//! The report also reads two inputs filed by other commands into its output directory: the λ
//! sweep's other points (`data/ser-lambda/`, `policy pareto --record`) and the back-to-back
//! training cost (`data/train-cost.json`, `policy bench --train-ratio --record`). They are
//! copied in first, as they sit in `docs/`.

use marq_e2e::{bin, scratch};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// JSON keys whose values are wall-clock measurements.
const TIMING_KEYS: [&str; 3] = ["wall_s", "eval_wall_s", "timings_s"];

/// Markdown table columns holding wall-clock measurements (the training walls come from the
/// model cards and are kept).
const TIMING_COLUMNS: [&str; 1] = ["eval wall [s]"];

fn docs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs")
}

fn files_under(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![root.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let p = e.expect("a directory entry").path();
            if p.is_dir() {
                todo.push(p);
            } else {
                out.push(p.strip_prefix(root).expect("under root").to_path_buf());
            }
        }
    }
    out.sort();
    out
}

fn without_timings(v: &mut Value) {
    match v {
        Value::Object(m) => {
            for k in TIMING_KEYS {
                if m.remove(k).is_some() {
                    m.insert(k.into(), Value::String("<wall time>".into()));
                }
            }
            m.values_mut().for_each(without_timings);
        }
        Value::Array(a) => a.iter_mut().for_each(without_timings),
        _ => {}
    }
}

/// The markdown with its wall-time sentences and columns blanked.
fn masked_markdown(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut masked_cols: Vec<usize> = Vec::new();
    for line in text.lines() {
        if line.starts_with("Computed in ") {
            out.push("Computed in <wall time>".into());
            continue;
        }
        if !line.starts_with('|') {
            masked_cols.clear();
            out.push(line.into());
            continue;
        }
        let mut cells: Vec<String> = line.split('|').map(str::to_string).collect();
        if masked_cols.is_empty() {
            masked_cols = cells
                .iter()
                .enumerate()
                .filter(|(_, c)| TIMING_COLUMNS.contains(&c.trim()))
                .map(|(i, _)| i)
                .collect();
        } else if !cells.iter().all(|c| c.trim().chars().all(|ch| ch == '-')) {
            for &i in &masked_cols {
                if let Some(c) = cells.get_mut(i) {
                    *c = " <wall time> ".into();
                }
            }
        }
        out.push(cells.join("|"));
    }
    out
}

fn compare(committed: &Path, made: &Path, rel: &Path) {
    let read = |p: &Path| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let (a, b) = (read(committed), read(made));
    let name = rel.display();
    match rel.extension().and_then(|e| e.to_str()) {
        Some("json") => {
            let parse = |bytes: &[u8]| -> Value {
                let mut v = serde_json::from_slice(bytes)
                    .unwrap_or_else(|e| panic!("docs/{name} is not JSON: {e}"));
                without_timings(&mut v);
                v
            };
            assert!(
                parse(&a) == parse(&b),
                "docs/{name} is not what `policy report` makes of models/ (run it and commit)"
            );
        }
        Some("md") => {
            let text = |bytes: Vec<u8>| String::from_utf8(bytes).expect("UTF-8 markdown");
            let (a, b) = (masked_markdown(&text(a)), masked_markdown(&text(b)));
            for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                assert_eq!(
                    x,
                    y,
                    "docs/{name} line {} is not what `policy report` writes (run it and commit)",
                    i + 1
                );
            }
            assert_eq!(a.len(), b.len(), "docs/{name}: line count differs");
        }
        _ => assert!(
            a == b,
            "docs/{name} is not what `policy report` makes of models/ (run it and commit)"
        ),
    }
}

#[test]
fn the_committed_report_is_what_the_shipped_models_give() {
    let out = scratch("report");
    let recorded = docs().join("data");
    std::fs::create_dir_all(out.join("data/ser-lambda")).expect("scratch data dir");
    for rel in files_under(&recorded.join("ser-lambda")) {
        let to = out.join("data/ser-lambda").join(&rel);
        std::fs::copy(recorded.join("ser-lambda").join(&rel), to).expect("copy a λ point");
    }
    std::fs::copy(
        recorded.join("train-cost.json"),
        out.join("data/train-cost.json"),
    )
    .expect("copy the training cost");

    // From the repository root, as the report names the models it read by the path it was given.
    let st = Command::new(bin("policy"))
        .current_dir(docs().join(".."))
        .args(["report", "--models", "models", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .status()
        .expect("policy runs");
    assert!(st.success(), "policy report failed");

    compare(
        &docs().join("results.md"),
        &out.join("results.md"),
        Path::new("results.md"),
    );
    for dir in ["data", "figures"] {
        let (committed, made) = (files_under(&docs().join(dir)), files_under(&out.join(dir)));
        assert_eq!(
            committed, made,
            "docs/{dir}/ and what `policy report` writes hold different files"
        );
        for rel in committed {
            compare(
                &docs().join(dir).join(&rel),
                &out.join(dir).join(&rel),
                &Path::new(dir).join(&rel),
            );
        }
    }
}

#[test]
fn the_masks_hide_only_wall_times() {
    let md = "| front | eval wall [s] | hypervolume |\n|---|---|---|\n| a | 0.7 | 4.042 |\n\nComputed in 13.0 s.\n";
    let other = md.replace("0.7", "0.8").replace("13.0", "12.4");
    assert_eq!(masked_markdown(md), masked_markdown(&other));
    let moved = md.replace("4.042", "4.043");
    assert_ne!(masked_markdown(md), masked_markdown(&moved));

    let mut a: Value = serde_json::json!({"x": 1.0, "wall_s": 2.0, "k": [{"timings_s": [1]}]});
    let mut b: Value = serde_json::json!({"x": 1.0, "wall_s": 3.0, "k": [{"timings_s": [2]}]});
    without_timings(&mut a);
    without_timings(&mut b);
    assert_eq!(a, b);
    let mut c: Value = serde_json::json!({"x": 1.5, "wall_s": 2.0, "k": [{"timings_s": [1]}]});
    without_timings(&mut c);
    assert_ne!(a, c);
}
