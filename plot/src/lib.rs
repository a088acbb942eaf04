//! marq's figures as PNG files: line/scatter charts, histograms, 2-D set masks, 3-D point clouds
//! and quivers, drawn with plotters and a bundled DejaVu Sans (so nothing depends on the machine's
//! fonts). Data in, file out; callers decide what to plot. `render` draws one frame of a flight in
//! software and `animation` makes a flight an animated GIF.

pub mod animation;
pub mod render;

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// Why a figure could not be written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlotError(pub String);

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PlotError {}

fn err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError(format!("cannot draw {}: {e}", path.display()))
}

static FONT: Once = Once::new();

/// Make sure the figure's directory exists.
fn ensure_dir(path: &Path) -> Result<(), PlotError> {
    match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) => std::fs::create_dir_all(d)
            .map_err(|e| PlotError(format!("cannot create {}: {e}", d.display()))),
        None => Ok(()),
    }
}

fn register_font() {
    FONT.call_once(|| {
        // The font is compiled in; registration only fails on a corrupt font, which the tests catch.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../assets/DejaVuSans.ttf"),
        );
    });
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    Line,
    Dots,
    LineDots,
}

/// One named data series.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub mark: Mark,
}

impl Series {
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            points,
            mark: Mark::Line,
        }
    }

    pub fn dots(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            points,
            mark: Mark::Dots,
        }
    }

    pub fn line_dots(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            points,
            mark: Mark::LineDots,
        }
    }
}

/// Axis titles and the figure title.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Labels<'a> {
    pub title: &'a str,
    pub x: &'a str,
    pub y: &'a str,
}

/// The palette, one colour per series in order (colour-blind friendly Okabe–Ito).
pub fn colour(i: usize) -> RGBColor {
    const C: [(u8, u8, u8); 8] = [
        (0, 114, 178),
        (213, 94, 0),
        (0, 158, 115),
        (204, 121, 167),
        (230, 159, 0),
        (86, 180, 233),
        (0, 0, 0),
        (240, 228, 66),
    ];
    let (r, g, b) = C[i % C.len()];
    RGBColor(r, g, b)
}

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(x, y)| x.is_finite() && y.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = |a: f64, b: f64| {
        let d = if b > a {
            (b - a) * 0.05
        } else {
            a.abs().max(1.0) * 0.05
        };
        (a - d, b + d)
    };
    (pad(x0, x1), pad(y0, y1))
}

/// A line/scatter chart of several series with a legend, 800×560 px.
pub fn chart(path: &Path, labels: &Labels, series: &[Series]) -> Result<(), PlotError> {
    chart_in(path, labels, series, None)
}

/// Like `chart`, with fixed axis ranges ((x0, x1), (y0, y1)), e.g. equal aspect for trajectories.
pub fn chart_in(
    path: &Path,
    labels: &Labels,
    series: &[Series],
    range: Option<((f64, f64), (f64, f64))>,
) -> Result<(), PlotError> {
    register_font();
    ensure_dir(path)?;
    let e = err(path);
    let ((x0, x1), (y0, y1)) = range.unwrap_or_else(|| bounds(series));
    let root = BitMapBackend::new(path, (800, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let mut c = ChartBuilder::on(&root)
        .caption(labels.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    c.configure_mesh()
        .x_desc(labels.x)
        .y_desc(labels.y)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(&e)?;
    for (i, s) in series.iter().enumerate() {
        let col = colour(i);
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let legend = move |(x, y): (i32, i32)| {
            PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(3))
        };
        match s.mark {
            Mark::Line => {
                c.draw_series(LineSeries::new(pts, col.stroke_width(2)))
                    .map_err(&e)?
                    .label(s.label.as_str())
                    .legend(legend);
            }
            Mark::Dots => {
                c.draw_series(pts.iter().map(|&p| Circle::new(p, 2, col.filled())))
                    .map_err(&e)?
                    .label(s.label.as_str())
                    .legend(legend);
            }
            Mark::LineDots => {
                c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                    .map_err(&e)?
                    .label(s.label.as_str())
                    .legend(legend);
                c.draw_series(pts.iter().map(|&p| Circle::new(p, 3, col.filled())))
                    .map_err(&e)?;
            }
        }
    }
    if series.iter().any(|s| !s.label.is_empty()) {
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(&e)?;
    }
    root.present().map_err(&e)?;
    Ok(())
}

/// Histograms of several samples on shared bins over [lo, hi], drawn as outlines, 800×560 px.
pub fn histogram(
    path: &Path,
    labels: &Labels,
    samples: &[(&str, &[f64])],
    bins: usize,
    lo: f64,
    hi: f64,
) -> Result<(), PlotError> {
    let bins = bins.max(1);
    let w = (hi - lo) / bins as f64;
    let series: Vec<Series> = samples
        .iter()
        .map(|(name, data)| {
            let mut counts = vec![0usize; bins];
            for &x in data.iter().filter(|x| x.is_finite()) {
                let k = ((x - lo) / w).floor();
                if k >= 0.0 && (k as usize) < bins {
                    counts[k as usize] += 1;
                }
            }
            let n = data.len().max(1) as f64;
            // A step outline: density so samples of different sizes compare.
            let mut pts = vec![(lo, 0.0)];
            for (k, &cnt) in counts.iter().enumerate() {
                let d = cnt as f64 / (n * w);
                pts.push((lo + k as f64 * w, d));
                pts.push((lo + (k + 1) as f64 * w, d));
            }
            pts.push((hi, 0.0));
            Series::line(*name, pts)
        })
        .collect();
    chart(path, labels, &series)
}

/// A 2-D boolean field (row-major, `nx` × `ny`, cell (i, j) at x = x0 + i·dx) drawn as filled cells,
/// one colour per mask, later masks on top and translucent so overlaps show.
pub fn masks(
    path: &Path,
    labels: &Labels,
    extent: ((f64, f64), (f64, f64)),
    shape: (usize, usize),
    layers: &[(&str, &[bool])],
) -> Result<(), PlotError> {
    register_font();
    ensure_dir(path)?;
    let e = err(path);
    let ((x0, x1), (y0, y1)) = extent;
    let (nx, ny) = shape;
    let (dx, dy) = ((x1 - x0) / nx as f64, (y1 - y0) / ny as f64);
    let root = BitMapBackend::new(path, (720, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let mut c = ChartBuilder::on(&root)
        .caption(labels.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    c.configure_mesh()
        .x_desc(labels.x)
        .y_desc(labels.y)
        .draw()
        .map_err(&e)?;
    for (layer, (name, mask)) in layers.iter().enumerate() {
        let col = colour(layer);
        let cells = (0..nx)
            .flat_map(|i| (0..ny).map(move |j| (i, j)))
            .filter(|&(i, j)| mask.get(i * ny + j).copied().unwrap_or(false));
        c.draw_series(cells.map(|(i, j)| {
            let (ax, ay) = (x0 + i as f64 * dx, y0 + j as f64 * dy);
            Rectangle::new([(ax, ay), (ax + dx, ay + dy)], col.mix(0.45).filled())
        }))
        .map_err(&e)?
        .label(*name)
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], col.mix(0.6).filled()));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

/// One layer of a 3-D point cloud: world-frame points (x, y, z), z drawn upward.
pub struct Cloud<'a> {
    pub label: &'a str,
    pub points: &'a [(f64, f64, f64)],
}

/// A 3-D scatter (e.g. the surface nodes of a reachable tube), one colour per layer, on a box with
/// the given world ranges ((x0, x1), (y0, y1), (z0, z1)), 720×640 px. plotters' y axis is the
/// vertical one, so world z is drawn as its y; the title should name the axes.
pub fn cloud3d(
    path: &Path,
    title: &str,
    range: ((f64, f64), (f64, f64), (f64, f64)),
    layers: &[Cloud],
) -> Result<(), PlotError> {
    register_font();
    ensure_dir(path)?;
    let e = err(path);
    let ((x0, x1), (y0, y1), (z0, z1)) = range;
    let root = BitMapBackend::new(path, (720, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let mut c = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(16)
        .build_cartesian_3d(x0..x1, z0..z1, y0..y1)
        .map_err(&e)?;
    c.with_projection(|mut pb| {
        pb.yaw = 0.6;
        pb.pitch = 0.35;
        pb.scale = 0.85;
        pb.into_matrix()
    });
    c.configure_axes()
        .light_grid_style(RGBColor(230, 230, 230))
        .max_light_lines(3)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(&e)?;
    for (i, layer) in layers.iter().enumerate() {
        let col = colour(i);
        c.draw_series(
            layer
                .points
                .iter()
                .filter(|(x, y, z)| x.is_finite() && y.is_finite() && z.is_finite())
                .map(|&(x, y, z)| Circle::new((x, z, y), 1, col.mix(0.55).filled())),
        )
        .map_err(&e)?
        .label(layer.label)
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], col.filled()));
    }
    if layers.iter().any(|l| !l.label.is_empty()) {
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(&e)?;
    }
    root.present().map_err(&e)?;
    Ok(())
}

/// One layer of a quiver plot: arrows from (x, y) along (dx, dy), in data units.
pub struct Arrows<'a> {
    pub label: &'a str,
    pub arrows: &'a [(f64, f64, f64, f64)],
}

/// Arrows (a vector field) on fixed axis ranges, one colour per layer, with labelled marker points
/// (e.g. the destination), 720×640 px. Arrow heads are a quarter of the shaft long.
pub fn quiver(
    path: &Path,
    labels: &Labels,
    range: ((f64, f64), (f64, f64)),
    layers: &[Arrows],
    markers: &[(&str, (f64, f64))],
) -> Result<(), PlotError> {
    register_font();
    ensure_dir(path)?;
    let e = err(path);
    let ((x0, x1), (y0, y1)) = range;
    let root = BitMapBackend::new(path, (720, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let mut c = ChartBuilder::on(&root)
        .caption(labels.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    c.configure_mesh()
        .x_desc(labels.x)
        .y_desc(labels.y)
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(&e)?;
    let head = |(x, y, dx, dy): (f64, f64, f64, f64)| {
        let (tx, ty) = (x + dx, y + dy);
        // The head's barbs at ±25° from the shaft, a quarter of its length.
        let (c25, s25) = (0.906_f64, 0.423_f64);
        let (bx, by) = (-0.25 * dx, -0.25 * dy);
        vec![
            vec![(x, y), (tx, ty)],
            vec![
                (tx, ty),
                (tx + c25 * bx - s25 * by, ty + s25 * bx + c25 * by),
            ],
            vec![
                (tx, ty),
                (tx + c25 * bx + s25 * by, ty - s25 * bx + c25 * by),
            ],
        ]
    };
    for (i, layer) in layers.iter().enumerate() {
        let col = colour(i);
        let lines: Vec<Vec<(f64, f64)>> = layer
            .arrows
            .iter()
            .filter(|a| a.0.is_finite() && a.1.is_finite() && a.2.is_finite() && a.3.is_finite())
            .flat_map(|&a| head(a))
            .collect();
        c.draw_series(
            lines
                .into_iter()
                .map(|l| PathElement::new(l, col.stroke_width(1))),
        )
        .map_err(&e)?
        .label(layer.label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(3)));
    }
    for (k, (name, p)) in markers.iter().enumerate() {
        let col = colour(layers.len() + k);
        c.draw_series(std::iter::once(Circle::new(*p, 6, col.filled())))
            .map_err(&e)?
            .label(*name)
            .legend(move |(x, y)| Circle::new((x + 7, y), 5, col.filled()));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("marq-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    fn is_png(path: &Path) -> bool {
        let bytes = std::fs::read(path).unwrap();
        bytes.len() > 1000 && bytes.starts_with(&[0x89, b'P', b'N', b'G'])
    }

    #[test]
    fn draws_charts_histograms_and_masks() {
        let l = Labels {
            title: "t",
            x: "x [m]",
            y: "y",
        };
        let p = tmp("chart.png");
        let s = vec![
            Series::line("a", (0..50).map(|i| (i as f64, (i as f64).sin())).collect()),
            Series::dots("b", vec![(1.0, 0.5), (f64::NAN, 2.0)]),
            Series::line_dots("c", vec![]),
        ];
        chart(&p, &l, &s).unwrap();
        assert!(is_png(&p));
        let h = tmp("hist.png");
        histogram(
            &h,
            &l,
            &[("n", &[0.1, 0.2, 0.2, 5.0]), ("m", &[])],
            10,
            0.0,
            1.0,
        )
        .unwrap();
        assert!(is_png(&h));
        let m = tmp("mask.png");
        let mask: Vec<bool> = (0..100).map(|k| k % 3 == 0).collect();
        masks(
            &m,
            &l,
            ((0.0, 1.0), (0.0, 1.0)),
            (10, 10),
            &[("set", &mask)],
        )
        .unwrap();
        assert!(is_png(&m));
    }

    #[test]
    fn draws_clouds_and_quivers() {
        let pts: Vec<(f64, f64, f64)> = (0..200)
            .map(|k| {
                let t = k as f64 * 0.1;
                (t.cos(), t.sin(), 1.0 + 0.01 * k as f64)
            })
            .collect();
        let p = tmp("cloud.png");
        cloud3d(
            &p,
            "cloud: x, y, z up",
            ((-1.0, 1.0), (-1.0, 1.0), (0.0, 3.0)),
            &[Cloud {
                label: "helix",
                points: &pts,
            }],
        )
        .unwrap();
        assert!(is_png(&p));
        let q = tmp("quiver.png");
        let arrows = [
            (0.0, 0.0, 0.1, 0.1),
            (0.5, 0.5, -0.1, 0.0),
            (f64::NAN, 0.0, 1.0, 1.0),
        ];
        quiver(
            &q,
            &Labels::default(),
            ((-1.0, 1.0), (-1.0, 1.0)),
            &[Arrows {
                label: "u",
                arrows: &arrows,
            }],
            &[("goal", (0.0, 0.0))],
        )
        .unwrap();
        assert!(is_png(&q));
    }

    #[test]
    fn unwritable_path_is_an_error_not_a_panic() {
        let l = Labels::default();
        let e = chart(Path::new("/proc/marq-no-such/x.png"), &l, &[]).unwrap_err();
        assert!(e.0.contains("/proc/marq-no-such"), "{e}");
    }
}
