//! How a front is judged, as pure functions of its points: the hypervolume against a reference
//! (the fixed one, or the nadir of all fronts moved out by a margin), the expected utility over w,
//! the IGD to a target front, non-domination, Spearman's ρ, and an episode's action error.

use nalgebra::Vector3;

/// The first reference point (E[R_nav], E[R_err]), fixed far below every trained agent: it does
/// not discriminate (the best single point of a front alone held 98.7 % of its hypervolume), so
/// it is kept only as a column for comparison with earlier reports. Fronts are judged against
/// [`nadir_reference`].
pub const FIXED_REFERENCE: (f64, f64) = (-300.0, -3.0);

/// How far below the nadir the judging reference sits, as a share of each objective's range.
pub const REFERENCE_MARGIN: f64 = 0.1;

/// The reference point that discriminates between fronts: the nadir (the worst value of each
/// objective over `points`, every front compared pooled) moved out by [`REFERENCE_MARGIN`] of the
/// objective's range, so every point adds to its front's hypervolume and the spread of the points,
/// not the distance to an arbitrary corner, decides.
pub fn nadir_reference(points: &[(f64, f64)]) -> (f64, f64) {
    let axis = |f: fn(&(f64, f64)) -> f64| {
        let lo = points.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = points.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        let range = hi - lo;
        let margin = if range > 0.0 {
            REFERENCE_MARGIN * range
        } else {
            REFERENCE_MARGIN * lo.abs().max(1e-9)
        };
        lo - margin
    };
    (axis(|p| p.0), axis(|p| p.1))
}

/// Expected utility (EUM, Zintgraf et al. 2015): the mean over the preferences `ws` of the best
/// utility u_w = nav + λ·w·err any point of the front offers — what a user who picks the best
/// member for their w gets, on average over w.
pub fn expected_utility(points: &[(f64, f64)], lambda: f64, ws: &[f64]) -> f64 {
    let best = |w: f64| {
        points
            .iter()
            .map(|p| p.0 + lambda * w * p.1)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    ws.iter().map(|&w| best(w)).sum::<f64>() / ws.len().max(1) as f64
}

/// Inverted generational distance: the mean over the points of `target` (the non-dominated set of
/// every front pooled) of the distance to the nearest point of `points`, each objective divided by
/// `scale` (its range over the pool). 0: the front covers the target.
pub fn igd(points: &[(f64, f64)], target: &[(f64, f64)], scale: (f64, f64)) -> f64 {
    let d = |a: &(f64, f64), b: &(f64, f64)| {
        (((a.0 - b.0) / scale.0).powi(2) + ((a.1 - b.1) / scale.1).powi(2)).sqrt()
    };
    target
        .iter()
        .map(|t| points.iter().map(|p| d(t, p)).fold(f64::INFINITY, f64::min))
        .sum::<f64>()
        / target.len().max(1) as f64
}

/// The conditioned policy's sweep: w = 0, 0.1, …, 1.
pub fn sweep() -> Vec<f64> {
    (0..=10).map(|i| i as f64 / 10.0).collect()
}

// ---------------------------------------------------------------------------------------------
// Pure cores

/// Hypervolume dominated by `points` (both objectives maximised) and bounded by `reference`: the
/// area of the union of the rectangles [ref, p]. Points not strictly better than the reference on
/// both axes add nothing.
pub fn hypervolume(points: &[(f64, f64)], reference: (f64, f64)) -> f64 {
    let mut ps: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|p| p.0 > reference.0 && p.1 > reference.1)
        .collect();
    // Sweep by the first objective descending; each point adds the strip above the best second
    // objective seen so far.
    ps.sort_by(|a, b| b.0.total_cmp(&a.0).then(b.1.total_cmp(&a.1)));
    let (mut hv, mut best_y) = (0.0, reference.1);
    for (x, y) in ps {
        if y > best_y {
            hv += (x - reference.0) * (y - best_y);
            best_y = y;
        }
    }
    hv
}

/// Indices of the points no other point dominates (≥ on both, > on one).
pub fn non_dominated(points: &[(f64, f64)]) -> Vec<usize> {
    (0..points.len())
        .filter(|&i| {
            let p = points[i];
            !points
                .iter()
                .any(|q| q.0 >= p.0 && q.1 >= p.1 && (q.0 > p.0 || q.1 > p.1))
        })
        .collect()
}

/// Ranks 1…n, ties sharing their mean rank.
fn ranks(xs: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..xs.len()).collect();
    idx.sort_by(|&a, &b| xs[a].total_cmp(&xs[b]));
    let mut r = vec![0.0; xs.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && xs[idx[j + 1]] == xs[idx[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for k in i..=j {
            r[idx[k]] = mean;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation (Pearson of the tie-averaged ranks); NaN when either side is constant.
pub fn spearman(xs: &[f64], ys: &[f64]) -> f64 {
    let (rx, ry) = (ranks(xs), ranks(ys));
    let n = rx.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let cov: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = rx.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = ry.iter().map(|b| (b - my).powi(2)).sum();
    cov / (vx * vy).sqrt()
}

/// Σ_t R_err of an episode from its raw action errors: the leaky state e ← e_raw + α·e′ the
/// observer keeps, R_err = −‖e‖² per step. (The observer measures on clipped positions; they only
/// differ from these at the clip bounds, which the evaluation episodes do not reach.)
pub fn episode_err(action_errors: &[[f64; 3]], alpha: f64) -> f64 {
    let mut e = Vector3::zeros();
    action_errors
        .iter()
        .map(|raw| {
            e = Vector3::from(*raw) + alpha * e;
            -e.norm_squared()
        })
        .sum()
}
