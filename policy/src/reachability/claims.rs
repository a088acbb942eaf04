//! The paper's qualitative reachability claims turned into verdicts (holds / partly / does not
//! hold) by fixed rules on our numbers, so every sentence of the report follows from the data and
//! the thresholds are written down once, here.

use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Holds,
    Partly,
    DoesNotHold,
    /// The numbers needed are missing (e.g. a zero-volume reference).
    Undecided,
}

impl Verdict {
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Partly => "partly",
            Verdict::DoesNotHold => "does not hold",
            Verdict::Undecided => "undecided",
        }
    }
}

/// "much larger" for a ratio new/old: ≥ 1.5 holds, > 1.05 partly (larger, not much), otherwise
/// it does not hold (equal within the grid's accuracy, or smaller).
pub const MUCH_LARGER: f64 = 1.5;
pub const LARGER: f64 = 1.05;

pub fn much_larger(ratio: f64) -> Verdict {
    if !ratio.is_finite() {
        Verdict::Undecided
    } else if ratio >= MUCH_LARGER {
        Verdict::Holds
    } else if ratio > LARGER {
        Verdict::Partly
    } else {
        Verdict::DoesNotHold
    }
}

/// "significantly lower" per axis (ratios new/old of a spread): every axis at or below 0.8 holds;
/// some axis below 0.95 partly; none does not hold.
pub fn lower_on_axes(ratios: &[f64]) -> Verdict {
    if ratios.is_empty() || ratios.iter().any(|r| !r.is_finite()) {
        Verdict::Undecided
    } else if ratios.iter().all(|&r| r <= 0.8) {
        Verdict::Holds
    } else if ratios.iter().any(|&r| r < 0.95) {
        Verdict::Partly
    } else {
        Verdict::DoesNotHold
    }
}

/// "similar" for a ratio of two sizes: within [0.8, 1.25] holds, within [0.5, 2] partly.
pub fn similar(ratio: f64) -> Verdict {
    if !(ratio.is_finite() && ratio > 0.0) {
        Verdict::Undecided
    } else if (0.8..=1.25).contains(&ratio) {
        Verdict::Holds
    } else if (0.5..=2.0).contains(&ratio) {
        Verdict::Partly
    } else {
        Verdict::DoesNotHold
    }
}

/// A claim about a fraction of cases: ≥ `holds` holds, ≥ `partly` partly.
pub fn fraction(f: f64, holds: f64, partly: f64) -> Verdict {
    if !f.is_finite() {
        Verdict::Undecided
    } else if f >= holds {
        Verdict::Holds
    } else if f >= partly {
        Verdict::Partly
    } else {
        Verdict::DoesNotHold
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds() {
        assert_eq!(much_larger(3.0), Verdict::Holds);
        assert_eq!(much_larger(1.2), Verdict::Partly);
        assert_eq!(much_larger(1.0), Verdict::DoesNotHold);
        assert_eq!(much_larger(f64::NAN), Verdict::Undecided);
        assert_eq!(lower_on_axes(&[0.5, 0.7, 0.8]), Verdict::Holds);
        assert_eq!(lower_on_axes(&[0.5, 1.2, 1.0]), Verdict::Partly);
        assert_eq!(lower_on_axes(&[1.0, 1.2, 0.96]), Verdict::DoesNotHold);
        assert_eq!(similar(0.9), Verdict::Holds);
        assert_eq!(similar(0.3), Verdict::DoesNotHold);
        assert_eq!(fraction(1.0, 0.99, 0.8), Verdict::Holds);
        assert_eq!(Verdict::DoesNotHold.text(), "does not hold");
    }
}
