//! The autopilot's parameters as the MAVLink PARAM protocol exposes them: a fixed table of REAL32
//! values with ranges, and their text form, MAVProxy's `.parm` (`NAME VALUE` a line, `#` comments),
//! which `param_file` keeps on disk. Pure: the GCS endpoint turns requests into calls here and the
//! answers into PARAM_VALUE; the flight loop reads the values each RL step, so a set applies at once.

/// One parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub name: &'static str,
    pub value: f32,
    pub min: f32,
    pub max: f32,
    pub doc: &'static str,
}

/// Why a set was refused (the value stays as it was).
#[derive(Clone, Debug, PartialEq)]
pub enum SetError {
    Unknown(String),
    NotFinite(&'static str),
    OutOfRange {
        name: &'static str,
        min: f32,
        max: f32,
    },
}

impl std::fmt::Display for SetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SetError::Unknown(n) => write!(f, "unknown parameter {n}"),
            SetError::NotFinite(n) => write!(f, "{n} refused: not a number"),
            SetError::OutOfRange { name, min, max } => {
                write!(f, "{name} refused: outside [{min}, {max}]")
            }
        }
    }
}

/// The table, in the order PARAM_REQUEST_LIST streams it.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    params: Vec<Param>,
    /// A ground station changed a value since the parameter file was last written.
    dirty: bool,
}

pub const SER_W: &str = "SER_W";
pub const ARR_TOL: &str = "ARR_TOL";
pub const V_MAX: &str = "V_MAX";
pub const FENCE_RAD: &str = "FENCE_RAD";
pub const FENCE_ALT: &str = "FENCE_ALT";
pub const FS_GCS_TMO: &str = "FS_GCS_TMO";
pub const FS_LAND_TMO: &str = "FS_LAND_TMO";
pub const FS_SIM_TMO: &str = "FS_SIM_TMO";
pub const LAND_SPEED: &str = "LAND_SPEED";
pub const PLN_CARROT: &str = "PLN_CARROT";
pub const PLN_HOLD_RAD: &str = "PLN_HOLD_RAD";
/// ArduCopter's name and unit (cm), so ground stations that read it (QGroundControl's takeoff
/// slider starts at it) find it where they look.
pub const PILOT_TKOFF_ALT: &str = "PILOT_TKOFF_ALT";
/// ArduCopter's name and unit (cm) too.
pub const RTL_ALT: &str = "RTL_ALT";

/// V_MAX's default [m/s]: the flight profile's per-axis limit (the paper's planners ask for at most
/// 0.5 m/s, so it never binds them).
pub const DEFAULT_V_MAX_MPS: f64 = 3.0;

/// PLN_HOLD_RAD's default [m]: the paper's convergence radius.
pub const DEFAULT_HOLD_RAD_M: f64 = 0.1;

impl Default for Params {
    fn default() -> Self {
        let p = |name, value, min, max, doc| Param {
            name,
            value,
            min,
            max,
            doc,
        };
        Params {
            params: vec![
                p(
                    SER_W,
                    0.5,
                    0.0,
                    1.0,
                    "preference weight on the action-error objective",
                ),
                p(
                    ARR_TOL,
                    0.05,
                    0.005,
                    1.0,
                    "goal counts as reached within this distance [m]",
                ),
                p(
                    V_MAX,
                    DEFAULT_V_MAX_MPS as f32,
                    0.05,
                    5.0,
                    "per-axis speed limit of an action [m/s]",
                ),
                p(
                    FENCE_RAD,
                    5.0,
                    0.5,
                    100.0,
                    "geofence: horizontal distance from home [m]",
                ),
                p(
                    FENCE_ALT,
                    3.0,
                    0.2,
                    50.0,
                    "geofence: highest goal above home [m]",
                ),
                p(
                    FS_GCS_TMO,
                    5.0,
                    0.2,
                    600.0,
                    "GCS heartbeat loss while flying a goal: hold after [s]",
                ),
                p(
                    FS_LAND_TMO,
                    10.0,
                    0.0,
                    600.0,
                    "after a failsafe hold (GCS loss, fence), land after [s]",
                ),
                p(
                    FS_SIM_TMO,
                    1.0,
                    0.05,
                    60.0,
                    "sim link declared lost after [s] without a sample",
                ),
                p(LAND_SPEED, 0.3, 0.05, 1.0, "descent speed in LAND [m/s]"),
                p(
                    PLN_CARROT,
                    2.25,
                    0.1,
                    6.0,
                    "farthest goal the policy is shown; beyond, a carrot [m]",
                ),
                p(
                    PLN_HOLD_RAD,
                    DEFAULT_HOLD_RAD_M as f32,
                    0.0,
                    1.0,
                    "within this of the goal the PID holds it; 0: planner only [m]",
                ),
                p(
                    PILOT_TKOFF_ALT,
                    100.0,
                    10.0,
                    5000.0,
                    "takeoff altitude when NAV_TAKEOFF gives none (0 or NaN) [cm]",
                ),
                p(
                    RTL_ALT,
                    100.0,
                    0.0,
                    5000.0,
                    "RTL flies home at least this high; 0: at the altitude flown [cm]",
                ),
            ],
            dirty: false,
        }
    }
}

impl Params {
    pub fn len(&self) -> usize {
        self.params.len()
    }

    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = &Param> {
        self.params.iter()
    }

    pub fn by_index(&self, i: usize) -> Option<(usize, &Param)> {
        self.params.get(i).map(|p| (i, p))
    }

    pub fn by_name(&self, name: &str) -> Option<(usize, &Param)> {
        self.params.iter().enumerate().find(|(_, p)| p.name == name)
    }

    /// The value of a parameter that exists by construction.
    pub fn get(&self, name: &str) -> f64 {
        self.by_name(name)
            .map(|(_, p)| p.value as f64)
            .unwrap_or(f64::NAN)
    }

    /// [min, max] of a parameter that exists by construction.
    pub fn range(&self, name: &str) -> (f32, f32) {
        self.by_name(name)
            .map_or((f32::NAN, f32::NAN), |(_, p)| (p.min, p.max))
    }

    /// A ground station's set: like `set`, and the change is due to be saved.
    pub fn set_saved(&mut self, name: &str, value: f32) -> Result<(usize, &Param), SetError> {
        let i = self.set(name, value)?.0;
        self.dirty = true;
        Ok((i, &self.params[i]))
    }

    /// Whether a ground station's set is waiting to be saved; clears the mark.
    pub fn take_dirty(&mut self) -> bool {
        std::mem::take(&mut self.dirty)
    }

    /// The table as a MAVProxy `.parm` file.
    pub fn to_parm(&self) -> String {
        let mut out = String::from("# marq autopilot parameters (MAVProxy .parm: NAME VALUE)\n");
        for p in &self.params {
            out.push_str(&format!("{:<16} {}\n", p.name, p.value));
        }
        out
    }

    /// Apply a `.parm` file's values. All or nothing: a malformed line, an unknown name or a value
    /// out of range is an error naming the line, and the table is left as it was.
    pub fn load_parm(&mut self, text: &str) -> Result<usize, String> {
        let mut next = self.clone();
        let mut n = 0;
        for (i, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            // MAVProxy writes `NAME VALUE`; Mission Planner's files use `NAME,VALUE`.
            let mut parts = line
                .split(|c: char| c.is_whitespace() || c == ',')
                .filter(|s| !s.is_empty());
            let (Some(name), Some(value), None) = (parts.next(), parts.next(), parts.next()) else {
                return Err(format!("line {}: want `NAME VALUE`, got `{line}`", i + 1));
            };
            let value: f32 = value
                .parse()
                .map_err(|_| format!("line {}: `{value}` is not a number", i + 1))?;
            next.set(name, value)
                .map_err(|e| format!("line {}: {e}", i + 1))?;
            n += 1;
        }
        next.dirty = self.dirty;
        *self = next;
        Ok(n)
    }

    /// Set a value if it is known, finite and in range; otherwise leave everything unchanged.
    pub fn set(&mut self, name: &str, value: f32) -> Result<(usize, &Param), SetError> {
        let Some(i) = self.params.iter().position(|p| p.name == name) else {
            return Err(SetError::Unknown(name.chars().take(16).collect()));
        };
        let p = &mut self.params[i];
        if !value.is_finite() {
            return Err(SetError::NotFinite(p.name));
        }
        if value < p.min || value > p.max {
            return Err(SetError::OutOfRange {
                name: p.name,
                min: p.min,
                max: p.max,
            });
        }
        p.value = value;
        Ok((i, &self.params[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_in_range_applies_and_refusals_leave_the_table_alone() {
        let mut p = Params::default();
        assert_eq!(p.get(SER_W), 0.5);
        let (i, v) = p.set(SER_W, 0.8).unwrap();
        assert_eq!((i, v.value), (0, 0.8));
        let before = p.clone();
        assert_eq!(
            p.set(SER_W, 1.5).unwrap_err(),
            SetError::OutOfRange {
                name: SER_W,
                min: 0.0,
                max: 1.0
            }
        );
        assert_eq!(
            p.set(SER_W, f32::NAN).unwrap_err(),
            SetError::NotFinite(SER_W)
        );
        assert!(matches!(p.set("NOPE", 1.0), Err(SetError::Unknown(_))));
        assert_eq!(p, before);
    }

    #[test]
    fn names_fit_the_16_char_param_id_and_defaults_are_in_range() {
        let p = Params::default();
        for q in p.iter() {
            assert!(q.name.len() <= 16);
            assert!(q.min <= q.value && q.value <= q.max, "{}", q.name);
        }
        assert_eq!(p.by_index(p.len()), None);
        assert_eq!(p.by_name(V_MAX).unwrap().0, 2);
    }

    #[test]
    fn parm_text_round_trips_and_a_bad_file_changes_nothing() {
        let mut p = Params::default();
        p.set(SER_W, 0.8).unwrap();
        p.set(ARR_TOL, 0.1).unwrap();
        let text = p.to_parm();
        let mut q = Params::default();
        assert_eq!(q.load_parm(&text), Ok(p.len()));
        assert_eq!(q.get(SER_W), p.get(SER_W));
        // MAVProxy's own `param save` output: padded names, comments, blank lines.
        let mut r = Params::default();
        r.load_parm("# saved by MAVProxy\nSER_W            0.25\n\nV_MAX,0.4  # comma form\n")
            .unwrap();
        assert_eq!((r.get(SER_W), r.get(V_MAX)), (0.25, 0.4f32 as f64));
        for (bad, word) in [
            (
                "SER_W 0.3\nNO_SUCH 1\n",
                "line 2: unknown parameter NO_SUCH",
            ),
            ("SER_W 7\n", "line 1: SER_W refused: outside [0, 1]"),
            ("SER_W\n", "line 1: want `NAME VALUE`, got `SER_W`"),
            ("SER_W abc\n", "line 1: `abc` is not a number"),
        ] {
            let before = r.clone();
            assert_eq!(r.load_parm(bad).unwrap_err(), word);
            assert_eq!(r, before);
        }
        assert!(!r.take_dirty(), "loading is not a change to save");
        r.set_saved(SER_W, 0.6).unwrap();
        assert!(r.take_dirty() && !r.take_dirty());
    }
}
