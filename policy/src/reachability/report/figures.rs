//! The reachability section's figures (3-D tube surfaces, z = 1 slices, eq. `opt_u`'s field) and
//! its data files (summaries, slices, rollouts).

use super::*;

/// Nodes on the tube's surface: inside, with an axis neighbour outside.
fn surface(grid: &Grid, values: &[f64]) -> Vec<(f64, f64, f64)> {
    let n = grid.shape();
    let st = grid.strides();
    let mut out = Vec::new();
    let mut idx = [0usize; MAX_DIM];
    let mut x = [0.0; MAX_DIM];
    for k in 0..grid.len() {
        if values[k] > 0.0 {
            continue;
        }
        grid.unravel(k, &mut idx);
        let edge = (0..3).any(|a| {
            idx[a] == 0 || idx[a] == n[a] - 1 || values[k - st[a]] > 0.0 || values[k + st[a]] > 0.0
        });
        if edge {
            grid.point(k, &mut x);
            out.push((x[0], x[1], x[2]));
        }
    }
    out
}

fn plot_err(e: marq_plot::PlotError) -> String {
    e.0
}

fn slice_mask(grid: &Grid, values: &[f64]) -> Result<(Grid, Vec<bool>), String> {
    let (g, v) = sets::slice(grid, values, 2, TARGET_CENTER[2]).map_err(|e| e.0)?;
    Ok((g, v.iter().map(|v| *v <= 0.0).collect()))
}

/// The cells of a 2-D mask on its edge (inside, with an axis neighbour outside or at the border):
/// outlines, so four overlaid sets stay readable.
fn ring(g: &Grid, m: &[bool]) -> Vec<bool> {
    let (nx, ny) = (g.shape()[0], g.shape()[1]);
    (0..nx * ny)
        .map(|k| {
            let (i, j) = (k / ny, k % ny);
            m[k] && (i == 0
                || j == 0
                || i == nx - 1
                || j == ny - 1
                || !m[k - ny]
                || !m[k + ny]
                || !m[k - 1]
                || !m[k + 1])
        })
        .collect()
}

fn mask_extent(g: &Grid) -> ((f64, f64), (f64, f64)) {
    let h = g.spacing();
    (
        (g.lo()[0] - h[0] / 2.0, g.hi()[0] + h[0] / 2.0),
        (g.lo()[1] - h[1] / 2.0, g.hi()[1] + h[1] / 2.0),
    )
}

/// figs brt_base, brt_dist_err, brts_cmp, opt_u_xy, opt_u_xz, brt_policy_cmp.
pub fn figures(r: &Results, grids: &Grids, dir: &Path) -> Result<(), String> {
    let g = &grids.paper;
    let range3 = (
        (g.lo()[0], g.hi()[0]),
        (g.lo()[1], g.hi()[1]),
        (g.lo()[2], g.hi()[2]),
    );
    for (agent, file) in [
        ("baseline", "brt_base.png"),
        ("dist-err", "brt_dist_err.png"),
    ] {
        if let Some(t) = find(&r.ours, agent, "ours") {
            let pts = surface(g, &t.values);
            marq_plot::cloud3d(
                &dir.join(file),
                &format!(
                    "BRT {agent}, bang-bang, τ = {} s: {:.4} m³ (x, y, z up; m)",
                    t.tau_s, t.volume_m3
                ),
                range3,
                &[marq_plot::Cloud {
                    label: "tube surface",
                    points: &pts,
                }],
            )
            .map_err(plot_err)?;
        }
    }
    let mut layers: Vec<(String, Vec<bool>)> = Vec::new();
    let mut sg = None;
    for agent in ["baseline", "dist-err"] {
        if let Some(t) = find(&r.ours, agent, "ours") {
            let (gs, m) = slice_mask(g, &t.values)?;
            layers.push((format!("{agent} ({:.4} m²)", t.slice_area_m2), m));
            sg = Some(gs);
        }
    }
    if let Some(gs) = &sg {
        let refs: Vec<(&str, &[bool])> = layers.iter().map(|(n, m)| (n.as_str(), &m[..])).collect();
        marq_plot::masks(
            &dir.join("brts_cmp.png"),
            &marq_plot::Labels {
                title: &format!("BRTs at z = 1, bang-bang, τ = {} s", r.config.tau_paper_s),
                x: "x [m]",
                y: "y [m]",
            },
            mask_extent(gs),
            (gs.shape()[0], gs.shape()[1]),
            &refs,
        )
        .map_err(plot_err)?;
    }
    // eq. opt_u on a lattice of the long grid; arrows normalised so the diagonal ones span 0.8 of
    // the lattice spacing (every bang-bang component has the same size u_max).
    let gl = &grids.long;
    let (lo, hi) = (gl.lo(), gl.hi());
    let m = 13usize;
    let umax = r.config.umax_mps;
    for (file, plane, second) in [
        ("opt_u_xy.png", "XY plane, z = 1", 1usize),
        ("opt_u_xz.png", "XZ plane, y = 0", 2),
    ] {
        let sp = (hi[0] - lo[0]) / (m - 1) as f64;
        let scale = 0.8 * sp / (std::f64::consts::SQRT_2 * umax);
        let mut arrows = Vec::new();
        for i in 0..m {
            for j in 0..m {
                let a = lo[0] + i as f64 * sp;
                let b = lo[second] + j as f64 * (hi[second] - lo[second]) / (m - 1) as f64;
                let mut x = TARGET_CENTER;
                x[0] = a;
                x[second] = b;
                let p: Vec<f64> = (0..3).map(|k| x[k] - TARGET_CENTER[k]).collect();
                let mut u = [0.0; 3];
                optimal_control(&[umax; 3], &p, &mut u);
                arrows.push((a, b, u[0] * scale, u[second] * scale));
            }
        }
        let dest = (TARGET_CENTER[0], TARGET_CENTER[second]);
        marq_plot::quiver(
            &dir.join(file),
            &marq_plot::Labels {
                title: &format!("Optimal (bang-bang) controls, {plane}; |u_i| = {umax:.4} m/s"),
                x: "x [m]",
                y: if second == 1 { "y [m]" } else { "z [m]" },
            },
            ((lo[0] - sp, hi[0] + sp), (lo[second] - sp, hi[second] + sp)),
            &[marq_plot::Arrows {
                label: "u* (eq. opt_u)",
                arrows: &arrows,
            }],
            &[("destination", dest)],
        )
        .map_err(plot_err)?;
    }
    if !r.policies.is_empty() {
        let mut layers: Vec<(String, Vec<bool>)> = Vec::new();
        let mut sg = None;
        for agent in ["baseline", "dist-err"] {
            if let Some(b) = find(&r.ours_long, agent, "ours") {
                let (gs, m) = slice_mask(gl, &b.values)?;
                layers.push((format!("bang-bang {agent}"), ring(&gs, &m)));
                sg = Some(gs);
            }
        }
        for agent in ["baseline", "dist-err"] {
            if let Some(t) = r
                .policies
                .iter()
                .find(|p| p.agent == agent)
                .and_then(|p| p.tubes.iter().find(|t| t.tau_s == r.config.tau_long_s))
            {
                let (gs, m) = slice_mask(gl, &t.values)?;
                layers.push((format!("policy {agent}"), ring(&gs, &m)));
                sg = Some(gs);
            }
        }
        if let Some(gs) = &sg {
            let refs: Vec<(&str, &[bool])> =
                layers.iter().map(|(n, m)| (n.as_str(), &m[..])).collect();
            marq_plot::masks(
                &dir.join("brt_policy_cmp.png"),
                &marq_plot::Labels {
                    title: &format!(
                        "BRT outlines at z = 1, τ = {} s: bang-bang vs the trained policy",
                        r.config.tau_long_s
                    ),
                    x: "x [m]",
                    y: "y [m]",
                },
                mask_extent(gs),
                (gs.shape()[0], gs.shape()[1]),
                &refs,
            )
            .map_err(plot_err)?;
        }
    }
    Ok(())
}

fn slice_rows(grid: &Grid, cols: &[&[f64]]) -> Result<(Vec<Vec<String>>, usize), String> {
    let mut sliced = Vec::new();
    let mut sub = None;
    for c in cols {
        let (g, v) = sets::slice(grid, c, 2, TARGET_CENTER[2]).map_err(|e| e.0)?;
        sliced.push(v);
        sub = Some(g);
    }
    let Some(g) = sub else {
        return Ok((vec![], 0));
    };
    let mut x = [0.0; MAX_DIM];
    let rows = (0..g.len())
        .map(|k| {
            g.point(k, &mut x);
            // µm and sub-µm values: the CSVs stay small and lose nothing the grid resolves.
            let mut row = vec![format!("{:.6}", x[0]), format!("{:.6}", x[1])];
            row.extend(sliced.iter().map(|v| format!("{:.7}", v[k])));
            row
        })
        .collect();
    Ok((rows, g.len()))
}

/// `data/reach/<agent>/{summary.json, slice_z_tau3.csv, slice_z_tau<L>.csv, rollouts.csv}` and
/// `data/reach/paper/summary.json`.
pub fn write_data(r: &Results, grids: &Grids, dir: &Path) -> Result<(), String> {
    for (st, (short, long)) in r.stats.iter().zip(r.ours.iter().zip(&r.ours_long)) {
        let d = dir.join(&st.agent);
        let pol = r.policies.iter().find(|p| p.agent == st.agent);
        let summary = serde_json::json!({
            "agent": st.agent,
            "err_stats": st,
            "config": r.config,
            "timings_s": r.timings,
            "bang_bang": [short, long],
            "policy": pol.map(|p| serde_json::json!({
                "tubes": p.tubes,
                "likeness": p.likeness,
                "rollouts": p.rollouts.iter().map(|ro| serde_json::json!({
                    "tau_s": ro.tau_s, "wind": ro.wind, "starts": ro.flights.len(),
                    "reached": ro.flights.iter().filter(|f| f.reached).count(),
                    "policy_tube": ro.policy, "bang_bang_tube": ro.bang_bang,
                })).collect::<Vec<_>>(),
            })),
        });
        write_json(&d.join("summary.json"), &summary)?;
        for (grid, bb, tau, file) in [
            (
                &grids.paper,
                short,
                r.config.tau_paper_s,
                "slice_z_tau3.csv".to_string(),
            ),
            (
                &grids.long,
                long,
                r.config.tau_long_s,
                format!("slice_z_tau{}.csv", r.config.tau_long_s),
            ),
        ] {
            let pt = pol.and_then(|p| p.tubes.iter().find(|t| t.tau_s == tau));
            let mut cols: Vec<&[f64]> = vec![&bb.values];
            let mut header = vec!["x", "y", "v_bang_bang"];
            if let Some(t) = pt {
                cols.push(&t.values);
                header.push("v_policy");
            }
            let (rows, _) = slice_rows(grid, &cols)?;
            write_csv(&d.join(file), &header, rows)?;
        }
        if let Some(p) = pol {
            let rows = p.rollouts.iter().flat_map(|ro| {
                ro.flights
                    .iter()
                    .zip(ro.v_policy.iter().zip(&ro.v_bang_bang))
                    .map(|(f, (vp, vb))| {
                        vec![
                            ro.tau_s.to_string(),
                            ro.wind.clone(),
                            format!("{:.6}", f.start[0]),
                            format!("{:.6}", f.start[1]),
                            format!("{:.6}", f.start[2]),
                            f.reached.to_string(),
                            format!("{:.6}", f.min_distance),
                            format!("{:.6}", vp),
                            format!("{:.6}", vb),
                        ]
                    })
                    .collect::<Vec<_>>()
            });
            write_csv(
                &d.join("rollouts.csv"),
                &[
                    "tau_s",
                    "wind",
                    "x",
                    "y",
                    "z",
                    "reached",
                    "min_distance_m",
                    "v_policy",
                    "v_bang_bang",
                ],
                rows,
            )?;
        }
    }
    write_json(
        &dir.join("paper").join("summary.json"),
        &serde_json::json!({
            "tables": {"baseline": stats::PAPER_BASELINE_COV, "dist-err": stats::PAPER_DIST_ERR_COV},
            "tubes": r.paper,
            "config": r.config,
        }),
    )
}
