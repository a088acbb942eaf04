//! Real-time pacing by absolute deadlines, pure: control period n is due at `n · period` after the
//! anchor, so a late wake-up (an OS sleep that overshoots, a busy machine) is made good by the
//! periods it missed, all at once, instead of being lost. The vehicle clock then follows the wall
//! clock however the sleeps land; only a backlog longer than `max_behind` (a suspended process, a
//! machine that cannot give the sim its share) is given up, and said to be.
//!
//! `Window` measures what the pacing achieved over a stretch of wall time (the real-time factor,
//! the late wake-ups and the largest catch-up), for the sim's periodic report.

/// What to do at one wake-up.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Due {
    /// Control periods to advance now (0: not yet; more than 1: catching up).
    pub advance: u64,
    /// Periods given up because the backlog exceeded `max_behind`.
    pub skipped: u64,
    /// How late the first of them is [s] (0 when none is due).
    pub late_s: f64,
}

/// The deadlines of a fixed-period clock counted from an anchor.
#[derive(Clone, Debug)]
pub struct Pacer {
    period_s: f64,
    max_behind: u64,
    /// Periods advanced or given up since the anchor.
    consumed: u64,
}

impl Pacer {
    /// A clock of `period_s` [s] that catches up at most `max_behind_s` [s] of backlog.
    pub fn new(period_s: f64, max_behind_s: f64) -> Pacer {
        Pacer {
            period_s,
            max_behind: ((max_behind_s / period_s).ceil() as u64).max(1),
            consumed: 0,
        }
    }

    /// The periods due `elapsed_s` [s] after the anchor and not yet advanced.
    pub fn due(&mut self, elapsed_s: f64) -> Due {
        let due = (elapsed_s / self.period_s).floor().max(0.0) as u64;
        if due <= self.consumed {
            return Due::default();
        }
        let late_s = elapsed_s - (self.consumed + 1) as f64 * self.period_s;
        let backlog = due - self.consumed;
        let (advance, skipped) = if backlog > self.max_behind {
            // Give up all but the newest period: the vehicle clock resumes from now.
            (1, backlog - 1)
        } else {
            (backlog, 0)
        };
        self.consumed = due;
        Due {
            advance,
            skipped,
            late_s,
        }
    }

    /// When the next period is due [s after the anchor].
    pub fn next_deadline_s(&self) -> f64 {
        (self.consumed + 1) as f64 * self.period_s
    }
}

/// What the pacing achieved over a stretch of wall time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Window {
    /// Vehicle time advanced [s].
    pub vehicle_s: f64,
    /// Wake-ups that found more than one period due.
    pub late_wakes: u64,
    /// The most periods advanced at one wake-up.
    pub most_at_once: u64,
    /// Vehicle time given up [s].
    pub skipped_s: f64,
}

impl Window {
    /// Count one wake-up's `due` of a clock with periods of `period_s` [s].
    pub fn record(&mut self, due: &Due, period_s: f64) {
        self.vehicle_s += due.advance as f64 * period_s;
        self.skipped_s += due.skipped as f64 * period_s;
        if due.advance + due.skipped > 1 {
            self.late_wakes += 1;
        }
        self.most_at_once = self.most_at_once.max(due.advance);
    }

    /// One line for stderr, over `wall_s` [s] of wall time.
    pub fn summary(&self, wall_s: f64) -> String {
        let factor = if wall_s > 0.0 {
            self.vehicle_s / wall_s
        } else {
            0.0
        };
        let mut s = format!(
            "real-time factor {factor:.3} ({:.3} s of vehicle time in {wall_s:.3} s of wall time",
            self.vehicle_s
        );
        if self.late_wakes > 0 {
            s += &format!(
                "; {} late wake-ups caught up, at most {} periods at once",
                self.late_wakes, self.most_at_once
            );
        }
        if self.skipped_s > 0.0 {
            s += &format!("; {:.3} s given up", self.skipped_s);
        }
        s + ")"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: f64 = 1.0 / 240.0;

    #[test]
    fn late_wake_ups_are_made_good_so_the_clock_keeps_the_wall_s() {
        let mut p = Pacer::new(P, 1.0);
        assert_eq!(p.due(0.5 * P).advance, 0, "not due yet");
        assert_eq!(p.due(1.0 * P + 1e-9).advance, 1);
        // A sleep that overshoots by two periods: three are due at once, none is lost.
        let d = p.due(4.2 * P);
        assert_eq!((d.advance, d.skipped), (3, 0));
        assert!((d.late_s - 2.2 * P).abs() < 1e-12, "{}", d.late_s);
        assert!((p.next_deadline_s() - 5.0 * P).abs() < 1e-15);
        // Every sleep 2.3 periods long for a minute: the vehicle clock is the wall clock's.
        let mut p = Pacer::new(P, 1.0);
        let mut w = Window::default();
        let mut t = 0.0;
        while t < 60.0 {
            t += 2.3 * P;
            let d = p.due(t);
            w.record(&d, P);
        }
        assert!((w.vehicle_s - t).abs() <= P, "{} vs {t}", w.vehicle_s);
        assert!(w.late_wakes > 0 && w.most_at_once == 3 && w.skipped_s == 0.0);
        assert!(
            w.summary(t).starts_with("real-time factor 1.000"),
            "{}",
            w.summary(t)
        );
    }

    #[test]
    fn a_backlog_beyond_the_limit_is_given_up_and_said() {
        let mut p = Pacer::new(P, 0.5);
        p.due(P);
        // Suspended for two seconds: the newest period is flown, the rest given up.
        let d = p.due(2.0 + 0.5 * P);
        assert_eq!(d.advance, 1);
        assert_eq!(d.skipped, 480 - 2);
        let mut w = Window::default();
        w.record(&d, P);
        assert!(w.summary(2.0).contains("given up"), "{}", w.summary(2.0));
        // And the deadlines go on from there.
        assert_eq!(p.due(2.0 + 0.9 * P).advance, 0);
        assert_eq!(p.due(2.0 + 1.5 * P).advance, 1);
    }
}
