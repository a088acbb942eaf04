//! Sets as implicit functions (V ≤ 0 inside): the target ball, the measures of a computed tube
//! (volume, slices and their areas), the closed forms the tests and the CLI compare against, and
//! the writers that let other tools load the results (npy v1.0, CSV).

use super::grid::{Grid, MAX_DIM};
use super::Error;
use rayon::prelude::*;
use std::io::{self, Write};

/// Signed distance to the ball of `radius` about `center` (eq. `vf` minus the radius).
pub fn ball(grid: &Grid, center: &[f64], radius: f64) -> Vec<f64> {
    grid.sample(|x| {
        let r2: f64 = x.iter().zip(center).map(|(a, c)| (a - c) * (a - c)).sum();
        r2.sqrt() - radius
    })
}

/// Fraction of node k's cell inside {V ≤ 0}, treating V as linear across the cell: the cell spans
/// Σ|∂V/∂x_i|·h_i of V, so the fraction is 1/2 − V/span, clamped. Exact for faces aligned with an
/// axis, and its error is odd about V = 0, so it cancels along a surface; a plain node count
/// would make an O(h) staircase error on the tube's flat faces.
fn inside_fraction(grid: &Grid, values: &[f64], k: usize, idx: &[usize]) -> f64 {
    let v = values[k];
    let h = grid.spacing();
    let mut span = 0.0;
    for a in 0..grid.dim() {
        let (n, st) = (grid.shape()[a], grid.strides()[a]);
        let i = idx[a];
        let g = if i == 0 {
            (values[k + st] - v) / h[a]
        } else if i == n - 1 {
            (v - values[k - st]) / h[a]
        } else {
            (values[k + st] - values[k - st]) / (2.0 * h[a])
        };
        span += g.abs() * h[a];
    }
    if span > 0.0 {
        (0.5 - v / span).clamp(0.0, 1.0)
    } else if v <= 0.0 {
        1.0
    } else {
        0.0
    }
}

/// Volume (area in 2-D, length in 1-D) of {V ≤ 0}. Summed per pencil in order, then the pencils
/// in order, so the figure does not depend on the thread count.
pub fn volume(grid: &Grid, values: &[f64]) -> f64 {
    let n = grid.pencil_len();
    let partial: Vec<f64> = (0..grid.pencils())
        .into_par_iter()
        .map(|p| {
            let mut idx = [0usize; MAX_DIM];
            grid.unravel(p * n, &mut idx);
            let mut sum = 0.0;
            for j in 0..n {
                idx[grid.dim() - 1] = j;
                sum += inside_fraction(grid, values, p * n + j, &idx[..grid.dim()]);
            }
            sum
        })
        .collect();
    partial.iter().sum::<f64>() * grid.cell_volume()
}

/// Whether {V ≤ 0} reaches the edge of the grid: then the tube is cut off by the domain and its
/// volume is a lower bound (enlarge `--half-width`).
pub fn touches_boundary(grid: &Grid, values: &[f64]) -> bool {
    let d = grid.dim();
    (0..grid.len()).into_par_iter().any(|k| {
        if values[k] > 0.0 {
            return false;
        }
        let mut idx = [0usize; MAX_DIM];
        grid.unravel(k, &mut idx);
        (0..d).any(|a| idx[a] == 0 || idx[a] == grid.shape()[a] - 1)
    })
}

/// The values on the hyperplane `x_axis = coord`, linearly interpolated between the two nearest
/// node planes, as a grid one dimension down (the remaining axes keep their order).
pub fn slice(
    grid: &Grid,
    values: &[f64],
    axis: usize,
    coord: f64,
) -> Result<(Grid, Vec<f64>), Error> {
    let d = grid.dim();
    if d < 2 || axis >= d {
        return Err(Error(format!("cannot slice axis {axis} of a {d}-D grid")));
    }
    let (lo, hi, h) = (grid.lo()[axis], grid.hi()[axis], grid.spacing()[axis]);
    if !(coord >= lo - 1e-9 * h && coord <= hi + 1e-9 * h) {
        return Err(Error(format!(
            "slice at {coord} is outside the grid's [{lo}, {hi}] on axis {axis}"
        )));
    }
    let f = ((coord - lo) / h).clamp(0.0, (grid.shape()[axis] - 1) as f64);
    let i0 = (f.floor() as usize).min(grid.shape()[axis] - 2);
    let t = f - i0 as f64;
    let keep: Vec<usize> = (0..d).filter(|&a| a != axis).collect();
    let sub = Grid::new(
        &keep.iter().map(|&a| grid.lo()[a]).collect::<Vec<_>>(),
        &keep.iter().map(|&a| grid.hi()[a]).collect::<Vec<_>>(),
        &keep.iter().map(|&a| grid.shape()[a]).collect::<Vec<_>>(),
    )?;
    let st = grid.strides()[axis];
    let out = (0..sub.len())
        .map(|k| {
            let mut sidx = [0usize; MAX_DIM];
            sub.unravel(k, &mut sidx);
            let mut flat = i0 * st;
            for (m, &a) in keep.iter().enumerate() {
                flat += sidx[m] * grid.strides()[a];
            }
            let (a, b) = (values[flat], values[flat + st]);
            if t == 0.0 {
                a
            } else {
                a * (1.0 - t) + b * t
            }
        })
        .collect();
    Ok((sub, out))
}

/// V at an arbitrary point by multilinear interpolation (clamped to the grid): whether a rollout's
/// initial state lies in the tube is `interpolate(..) <= 0`. `None` outside the grid.
pub fn interpolate(grid: &Grid, values: &[f64], x: &[f64]) -> Option<f64> {
    let d = grid.dim();
    if x.len() != d || values.len() != grid.len() {
        return None;
    }
    let mut base = 0usize;
    let mut t = [0.0; MAX_DIM];
    for a in 0..d {
        let h = grid.spacing()[a];
        let f = (x[a] - grid.lo()[a]) / h;
        let last = (grid.shape()[a] - 1) as f64;
        if !(f >= -1e-9 && f <= last + 1e-9) {
            return None;
        }
        let f = f.clamp(0.0, last);
        let i = (f.floor() as usize).min(grid.shape()[a] - 2);
        t[a] = f - i as f64;
        base += i * grid.strides()[a];
    }
    let mut sum = 0.0;
    for corner in 0..(1usize << d) {
        let mut w = 1.0;
        let mut k = base;
        for a in 0..d {
            if corner >> a & 1 == 1 {
                w *= t[a];
                k += grid.strides()[a];
            } else {
                w *= 1.0 - t[a];
            }
        }
        if w != 0.0 {
            sum += w * values[k];
        }
    }
    Some(sum)
}

/// Area of the tube's cross-section at `x_axis = coord` (3-D grids: the z = 1 slice is
/// `slice_area(g, v, 2, 1.0)`).
pub fn slice_area(grid: &Grid, values: &[f64], axis: usize, coord: f64) -> Result<f64, Error> {
    let (sub, v) = slice(grid, values, axis, coord)?;
    Ok(volume(&sub, &v))
}

/// Volume of a box with sides a, b, c dilated by a ball of radius r (Steiner's formula):
/// abc + 2r(ab + bc + ca) + πr²(a + b + c) + 4/3·πr³.
pub fn box_ball_volume(sides: [f64; 3], r: f64) -> f64 {
    let [a, b, c] = sides;
    let pi = std::f64::consts::PI;
    a * b * c
        + 2.0 * r * (a * b + b * c + c * a)
        + pi * r * r * (a + b + c)
        + 4.0 / 3.0 * pi * r.powi(3)
}

/// Area of a rectangle with sides a, b dilated by a disc of radius r: ab + 2r(a + b) + πr².
pub fn rect_disc_area(sides: [f64; 2], r: f64) -> f64 {
    let [a, b] = sides;
    a * b + 2.0 * r * (a + b) + std::f64::consts::PI * r * r
}

/// The exact tube of ẋ = u + d with box bounds when the control beats the disturbance on every
/// axis: the target ball ⊕ the box of half-widths (u_i − d_i)·τ; when the disturbance wins on every
/// axis no state outside the ball is safe, so the tube is the ball itself. `None` when the axes
/// are mixed: then the tube is smaller than ball ⊕ box (drifting away on one axis while closing
/// on another), and has no such closed form.
pub fn box_tube_sides(umax: &[f64], dmax: &[f64], tau: f64) -> Option<Vec<f64>> {
    let wins = umax.iter().zip(dmax).filter(|(u, d)| u > d).count();
    if wins == umax.len() {
        Some(
            umax.iter()
                .zip(dmax)
                .map(|(u, d)| 2.0 * (u - d) * tau)
                .collect(),
        )
    } else if wins == 0 {
        Some(vec![0.0; umax.len()])
    } else {
        None
    }
}

/// npy v1.0 (little-endian f64, C order): a 10-byte preamble, a Python-dict header padded with
/// spaces to a multiple of 64 bytes, then the raw data.
pub fn write_npy<W: Write>(mut w: W, shape: &[usize], data: &[f64]) -> io::Result<()> {
    if shape.iter().product::<usize>() != data.len() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "npy: shape does not match the data length",
        ));
    }
    let dims: Vec<String> = shape.iter().map(|s| s.to_string()).collect();
    let shape_txt = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape_txt}, }}");
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    w.write_all(b"\x93NUMPY\x01\x00")?;
    w.write_all(&(header.len() as u16).to_le_bytes())?;
    w.write_all(header.as_bytes())?;
    let mut buf = Vec::with_capacity(data.len() * 8);
    for v in data {
        buf.extend_from_slice(&v.to_le_bytes());
    }
    w.write_all(&buf)
}

/// Read back what `write_npy` writes (f64, C order, v1.0): the shape and the data.
pub fn read_npy(bytes: &[u8]) -> Result<(Vec<usize>, Vec<f64>), Error> {
    let bad = |m: &str| Error(format!("npy: {m}"));
    if bytes.len() < 10 || &bytes[..8] != b"\x93NUMPY\x01\x00" {
        return Err(bad("not an npy v1.0 file"));
    }
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(
        bytes
            .get(10..10 + hlen)
            .ok_or_else(|| bad("short header"))?,
    )
    .map_err(|_| bad("header is not UTF-8"))?;
    if !header.contains("'descr': '<f8'") || !header.contains("'fortran_order': False") {
        return Err(bad("only little-endian f64 in C order is supported"));
    }
    let open = header.find("'shape': (").ok_or_else(|| bad("no shape"))? + 10;
    let close = open + header[open..].find(')').ok_or_else(|| bad("no shape"))?;
    let shape: Vec<usize> = header[open..close]
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().map_err(|_| bad("bad shape")))
        .collect::<Result<_, _>>()?;
    let body = &bytes[10 + hlen..];
    let count: usize = shape.iter().product();
    if body.len() != count * 8 {
        return Err(bad("data length does not match the shape"));
    }
    let data = body
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8-byte chunk")))
        .collect();
    Ok((shape, data))
}

/// A 2-D slice as CSV rows `x,y,value` (x the slower axis, as in the grid's order).
pub fn write_slice_csv<W: Write>(
    mut w: W,
    grid: &Grid,
    values: &[f64],
    names: [&str; 2],
) -> io::Result<()> {
    if grid.dim() != 2 || values.len() != grid.len() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "slice CSV needs a 2-D grid and matching values",
        ));
    }
    writeln!(w, "{},{},value", names[0], names[1])?;
    let mut x = [0.0; 2];
    for (k, v) in values.iter().enumerate() {
        grid.point(k, &mut x);
        writeln!(w, "{},{},{}", x[0], x[1], v)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ball_volume_and_slice_area_of_the_initial_set() {
        let g = Grid::cube(&[0.0, 0.0, 1.0], 0.5, 61).unwrap();
        let v = ball(&g, &[0.0, 0.0, 1.0], 0.3);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.027;
        let vol = volume(&g, &v);
        assert!((vol / exact - 1.0).abs() < 2e-3, "{vol} vs {exact}");
        let area = slice_area(&g, &v, 2, 1.0).unwrap();
        let disc = std::f64::consts::PI * 0.09;
        assert!((area / disc - 1.0).abs() < 3e-3, "{area} vs {disc}");
        // Between node planes the slice interpolates: the disc at z = 1.1 has radius √(0.09 − 0.01).
        let area = slice_area(&g, &v, 2, 1.1).unwrap();
        let disc = std::f64::consts::PI * 0.08;
        assert!((area / disc - 1.0).abs() < 1e-2, "{area} vs {disc}");
        assert!(slice_area(&g, &v, 2, 2.0).is_err());
        assert!(slice_area(&g, &v, 3, 1.0).is_err());
    }

    #[test]
    fn interpolation_is_exact_for_multilinear_functions() {
        let g = Grid::new(&[-1.0, 0.0, 2.0], &[1.0, 3.0, 4.0], &[5, 7, 6]).unwrap();
        let f = |x: &[f64]| 1.0 + 2.0 * x[0] - x[1] + 0.5 * x[2] + x[0] * x[1] * x[2];
        let v = g.sample(f);
        for p in [
            [0.13, 1.7, 2.9],
            [-1.0, 0.0, 2.0],
            [1.0, 3.0, 4.0],
            [0.5, 0.5, 3.3],
        ] {
            let got = interpolate(&g, &v, &p).unwrap();
            assert!((got - f(&p)).abs() < 1e-12, "{p:?}: {got} vs {}", f(&p));
        }
        assert_eq!(interpolate(&g, &v, &[1.5, 1.0, 3.0]), None);
        assert_eq!(interpolate(&g, &v, &[0.0, 1.0]), None);
    }

    #[test]
    fn boundary_contact() {
        let g = Grid::cube(&[0.0, 0.0], 1.0, 21).unwrap();
        assert!(!touches_boundary(&g, &ball(&g, &[0.0, 0.0], 0.5)));
        assert!(touches_boundary(&g, &ball(&g, &[0.0, 0.9], 0.2)));
    }

    #[test]
    fn axis_aligned_boxes_are_measured_exactly() {
        // |x|∞-style box |x| ≤ 0.37, |y| ≤ 0.21 with V = max(|x| − a, |y| − b): faces between nodes.
        let g = Grid::cube(&[0.0, 0.0], 0.5, 41).unwrap();
        let v = g.sample(|x| (x[0].abs() - 0.37).max(x[1].abs() - 0.21));
        let area = volume(&g, &v);
        assert!((area - 4.0 * 0.37 * 0.21).abs() < 2e-3, "{area}");
    }

    #[test]
    fn closed_forms() {
        assert!((box_ball_volume([0.0; 3], 1.0) - 4.0 / 3.0 * std::f64::consts::PI).abs() < 1e-12);
        assert!((box_ball_volume([1.0, 2.0, 3.0], 0.0) - 6.0).abs() < 1e-12);
        assert!((rect_disc_area([2.0, 3.0], 0.0) - 6.0).abs() < 1e-12);
        assert_eq!(
            box_tube_sides(&[0.5; 3], &[0.1, 0.2, 0.3], 3.0).map(|s| s.len()),
            Some(3)
        );
        assert_eq!(
            box_tube_sides(&[0.5; 3], &[0.6, 0.7, 0.5], 3.0),
            Some(vec![0.0; 3])
        );
        assert_eq!(box_tube_sides(&[0.5; 3], &[0.6, 0.1, 0.1], 3.0), None);
    }

    #[test]
    fn npy_roundtrip_and_header_layout() {
        let data: Vec<f64> = (0..24).map(|i| i as f64 * 0.5 - 3.0).collect();
        let mut bytes = Vec::new();
        write_npy(&mut bytes, &[2, 3, 4], &data).unwrap();
        let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(bytes[10 + hlen - 1], b'\n');
        assert_eq!(bytes.len(), 10 + hlen + 24 * 8);
        let (shape, back) = read_npy(&bytes).unwrap();
        assert_eq!(shape, vec![2, 3, 4]);
        assert_eq!(back, data);
        let mut one = Vec::new();
        write_npy(&mut one, &[3], &[1.0, 2.0, 3.0]).unwrap();
        assert!(String::from_utf8_lossy(&one[10..]).contains("'shape': (3,)"));
        assert_eq!(read_npy(&one).unwrap().0, vec![3]);
        assert!(write_npy(Vec::new(), &[2, 2], &[1.0]).is_err());
        assert!(read_npy(b"nope").is_err());
    }

    #[test]
    fn slice_csv_rows() {
        let g = Grid::new(&[0.0, 0.0], &[1.0, 2.0], &[4, 4]).unwrap();
        let v: Vec<f64> = (0..16).map(|k| k as f64).collect();
        let mut out = Vec::new();
        write_slice_csv(&mut out, &g, &v, ["x", "y"]).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 17);
        assert_eq!(lines[0], "x,y,value");
        assert_eq!(lines[2], "0,0.6666666666666666,1");
    }
}
