//! Effect sizes with seed intervals, and the verdict rule that weighs ours against the paper's.
//!
//! A claim of the paper compares agents through one statistic of their results (a ratio of grid
//! means, the median over cases of a per-case ratio, a difference of converged counts). The
//! paper's value is that statistic on its one run per agent; ours is the statistic on the mean
//! over our training seeds, with a 95 % percentile-bootstrap interval that resamples each agent's
//! seeds with replacement (independently per agent: seed i of one agent has nothing to do with
//! seed i of another), [`DRAWS`] draws from a fixed stream, so the report is reproducible.
//!
//! The verdict ([`Verdict::judge`]): **holds** only if our interval excludes no effect (a ratio of
//! 1, a difference of 0) on the paper's side *and* contains the paper's size; **stronger** or
//! **weaker** when it excludes no effect on the paper's side but lies wholly beyond or short of
//! the paper's size; **weaker** too when it does not exclude no effect (the effect is not
//! established); **opposite** when our estimate lies on the other side of no effect.

use rand::{Rng, SeedableRng};
use serde::Serialize;

/// Bootstrap draws per interval.
pub const DRAWS: usize = 2000;

/// What "no effect" is for a statistic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// A ratio: no effect at 1 (compared on the log scale).
    Ratio,
    /// A difference: no effect at 0.
    Difference,
}

impl Scale {
    fn null(self) -> f64 {
        match self {
            Scale::Ratio => 1.0,
            Scale::Difference => 0.0,
        }
    }

    /// Signed distance from no effect.
    fn offset(self, x: f64) -> f64 {
        match self {
            Scale::Ratio => x.ln(),
            Scale::Difference => x,
        }
    }
}

/// Our estimate of a statistic with its seed interval, beside the paper's value.
#[derive(Clone, Debug, Serialize)]
pub struct Effect {
    pub scale: Scale,
    pub ours: f64,
    pub lo: f64,
    pub hi: f64,
    pub paper: f64,
    /// Seeds behind the estimate (the fewest of the agents compared).
    pub seeds: usize,
}

/// A verdict on one claim.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Holds,
    Stronger,
    Weaker,
    Opposite,
}

impl Verdict {
    /// The rule of the module docs.
    pub fn judge(e: &Effect) -> Verdict {
        let s = e.scale;
        let dir = s.offset(e.paper).signum();
        let (ours, lo, hi, paper) = (
            dir * s.offset(e.ours),
            dir * s.offset(e.lo),
            dir * s.offset(e.hi),
            dir * s.offset(e.paper),
        );
        // On the paper's side of no effect, everything positive; `lo` and `hi` may swap.
        let (lo, hi) = (lo.min(hi), lo.max(hi));
        if !(ours.is_finite() && lo.is_finite() && hi.is_finite()) {
            return Verdict::Weaker;
        }
        if ours < 0.0 {
            Verdict::Opposite
        } else if lo <= 0.0 {
            Verdict::Weaker
        } else if lo > paper {
            Verdict::Stronger
        } else if hi < paper {
            Verdict::Weaker
        } else {
            Verdict::Holds
        }
    }

    pub fn word(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Stronger => "stronger",
            Verdict::Weaker => "weaker",
            Verdict::Opposite => "opposite",
        }
    }
}

impl Effect {
    /// "0.93 [0.88, 0.97] (5 seeds) against the paper's 0.16".
    pub fn describe(&self, digits: usize) -> String {
        let null = self.scale.null();
        let where_ = if self.lo > null || self.hi < null {
            "excludes"
        } else {
            "includes"
        };
        // With one seed in a group the resamples cannot vary it: say so rather than let the
        // interval look tighter than the evidence.
        let seeds = match self.seeds {
            1 => {
                "1 seed in one of the groups compared, whose spread the interval cannot show".into()
            }
            n => format!("{n} seeds"),
        };
        format!(
            "ours {:.d$} [{:.d$}, {:.d$}] ({seeds}; the interval {where_} {}) against the paper's {:.d$}",
            self.ours,
            self.lo.min(self.hi),
            self.lo.max(self.hi),
            match self.scale {
                Scale::Ratio => "1",
                Scale::Difference => "0",
            },
            self.paper,
            d = digits
        )
    }
}

/// Our statistic and its interval: `stat` applied to every group's full set of seeds, and to
/// [`DRAWS`] resamples (each group's seeds drawn with replacement, independently).
pub fn bootstrap<T>(
    groups: &[&[T]],
    stat: impl Fn(&[Vec<&T>]) -> f64,
    seed: u64,
) -> (f64, f64, f64) {
    let full: Vec<Vec<&T>> = groups.iter().map(|g| g.iter().collect()).collect();
    let point = stat(&full);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut draws: Vec<f64> = (0..DRAWS)
        .map(|_| {
            let sample: Vec<Vec<&T>> = groups
                .iter()
                .map(|g| {
                    (0..g.len())
                        .map(|_| &g[rng.random_range(0..g.len())])
                        .collect()
                })
                .collect();
            stat(&sample)
        })
        .filter(|x| x.is_finite())
        .collect();
    if draws.is_empty() {
        return (point, f64::NAN, f64::NAN);
    }
    draws.sort_by(f64::total_cmp);
    let q = |p: f64| draws[((p * (draws.len() - 1) as f64).round() as usize).min(draws.len() - 1)];
    (point, q(0.025), q(0.975))
}

/// Our [`Effect`]: the statistic `stat` of `groups` (one slice of per-seed results per agent)
/// with its bootstrap interval, beside the paper's value.
pub fn estimate<T>(
    groups: &[&[T]],
    stat: impl Fn(&[Vec<&T>]) -> f64,
    seed: u64,
    scale: Scale,
    paper: f64,
) -> Effect {
    let (ours, lo, hi) = bootstrap(groups, stat, seed);
    Effect {
        scale,
        ours,
        lo,
        hi,
        paper,
        seeds: groups.iter().map(|g| g.len()).min().unwrap_or(0),
    }
}

/// The mean of `xs`.
pub fn mean(xs: impl IntoIterator<Item = f64>) -> f64 {
    let (s, n) = xs
        .into_iter()
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// The median of `xs` (the mean of the middle two for an even count).
pub fn median(mut xs: Vec<f64>) -> f64 {
    xs.retain(|x| x.is_finite());
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_verdict_weighs_the_interval_against_no_effect_and_the_papers_size() {
        use Verdict::*;
        let ratio = |ours, lo, hi, paper| Effect {
            scale: Scale::Ratio,
            ours,
            lo,
            hi,
            paper,
            seeds: 5,
        };
        let diff = |ours, lo, hi| Effect {
            scale: Scale::Difference,
            paper: 2.0,
            ..ratio(ours, lo, hi, 1.0)
        };
        let cases = [
            // The paper: 0.16 (dist-err 6× smoother).
            (ratio(0.2, 0.12, 0.3, 0.16), Holds),
            (ratio(0.93, 0.88, 0.97, 0.16), Weaker),
            (ratio(0.9, 0.7, 1.1, 0.16), Weaker),
            (ratio(0.05, 0.03, 0.08, 0.16), Stronger),
            (ratio(1.2, 1.1, 1.3, 0.16), Opposite),
            (ratio(1.05, 0.9, 1.2, 0.16), Opposite),
            // A paper ratio above 1 mirrors the rule.
            (ratio(2.0, 1.6, 2.5, 1.8), Holds),
            (ratio(0.8, 0.7, 0.9, 1.8), Opposite),
            // A difference: the paper's +2 converged cases.
            (diff(1.8, 0.4, 3.0), Holds),
            (diff(0.6, -0.4, 1.6), Weaker),
            (diff(-1.0, -2.0, -0.2), Opposite),
            (diff(0.5, 0.2, 0.8), Weaker),
        ];
        for (e, v) in cases {
            assert_eq!(Verdict::judge(&e), v, "{e:?}");
        }
        let one = Effect {
            seeds: 1,
            ..ratio(0.2, 0.2, 0.2, 0.16)
        };
        assert!(one
            .describe(2)
            .contains("(1 seed in one of the groups compared, whose spread"));
        assert!(ratio(0.2, 0.1, 0.3, 0.16)
            .describe(2)
            .contains("(5 seeds; the interval excludes 1)"));
    }

    #[test]
    fn the_bootstrap_interval_covers_the_spread_of_the_seeds_and_is_reproducible() {
        let a = [1.0, 1.2, 0.8, 1.1, 0.9];
        let b = [2.0, 2.0, 2.0, 2.0, 2.0];
        let stat =
            |g: &[Vec<&f64>]| mean(g[0].iter().map(|x| **x)) / mean(g[1].iter().map(|x| **x));
        let (p, lo, hi) = bootstrap(&[&a, &b], stat, 7);
        assert!((p - 0.5).abs() < 1e-12);
        assert!(lo < p && p < hi && lo > 0.4 && hi < 0.6, "{lo} {hi}");
        assert_eq!(bootstrap(&[&a, &b], stat, 7), (p, lo, hi));
        // One seed each: no spread to resample, the interval is the point.
        let (p1, lo1, hi1) = bootstrap(&[&a[..1], &b[..1]], stat, 7);
        assert_eq!((p1, lo1, hi1), (0.5, 0.5, 0.5));
    }

    #[test]
    fn medians_and_means() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(vec![]).is_nan());
        assert_eq!(mean([1.0, 2.0, 6.0]), 3.0);
    }
}
