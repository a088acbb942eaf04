//! The DSL PID and the action executor for N vehicles at once: [`crate::pid::Pid`] and
//! [`crate::executor::Executor`] on a structure of arrays, [`LANES`] vehicles per chunk, compiled
//! for AVX-512 and AVX2 as well as the baseline and picked at run time, flying any
//! [`BatchPlant`] (in-process, `sim::batch` through `learn::batch_plant`).
//!
//! The scalar PID and executor stay the reference: every operation here is theirs, in their order
//! (nalgebra's rotation-matrix, matrix-product, cross and dot formulas written out, no FMA
//! contraction), so each vehicle's motor commands, arrival and outcome are bit-identical to the
//! scalar executor's on the same plant (tested). The batched executor takes the same
//! `ExecutorConfig`, `PidGains` and `Vehicle` and does what they say (control rate, arrival
//! tolerance, open or closed loop); it records no trajectory.

// Lane loops index several arrays in lockstep; iterator chains would hide the arithmetic, which
// must stay in the scalar path's order.
#![allow(clippy::needless_range_loop)]

use crate::config::{ExecutorConfig, PidGains, RateError, Vehicle};
use crate::executor::{Action, Mode};
use crate::plant::PlantError;
use nalgebra::{Quaternion, UnitQuaternion};

use marq_lanes::{load, rotation, store, width};
pub use marq_lanes::{padded, LANES};

/// What the autopilot knows of N vehicles, one array per component (world-frame position and
/// velocity, the body-to-world quaternion as i, j, k, w, body rates), each [`padded`] long, and
/// the time of each estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimates {
    pub pos: [Vec<f64>; 3],
    pub quat: [Vec<f64>; 4],
    pub vel: [Vec<f64>; 3],
    pub rates: [Vec<f64>; 3],
    pub time: Vec<f64>,
}

impl Estimates {
    pub fn new(n: usize) -> Estimates {
        let z = || vec![0.0; padded(n)];
        let mut quat: [Vec<f64>; 4] = std::array::from_fn(|_| z());
        quat[3].fill(1.0);
        Estimates {
            pos: std::array::from_fn(|_| z()),
            quat,
            vel: std::array::from_fn(|_| z()),
            rates: std::array::from_fn(|_| z()),
            time: z(),
        }
    }
}

/// N vehicles the batched executor can fly.
pub trait BatchPlant {
    /// Number of vehicles.
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The latest estimates of every vehicle into `out`.
    fn estimates(&self, out: &mut Estimates);
    /// Hold `rpm[motor][i]` for one control period on every vehicle whose `active[i]` is set; the
    /// others do not advance.
    fn actuate(&mut self, rpm: &[Vec<f64>; 4], active: &[bool]) -> Result<(), PlantError>;
    /// One control period on every vehicle with no applied force at all (`Plant::coast`: the
    /// executor's force-free step).
    fn coast(&mut self) -> Result<(), PlantError>;
}

/// Where each vehicle's PID should take it: position, velocity, and the cosine and sine of the
/// target yaw (computed once per target, as libm gives them, so the vector loop needs none).
#[derive(Clone, Debug, PartialEq)]
pub struct Targets {
    pub pos: [Vec<f64>; 3],
    pub vel: [Vec<f64>; 3],
    pub yaw_cos: Vec<f64>,
    pub yaw_sin: Vec<f64>,
}

impl Targets {
    /// Every vehicle holding the origin, yaw 0.
    pub fn new(n: usize) -> Targets {
        let z = || vec![0.0; padded(n)];
        Targets {
            pos: std::array::from_fn(|_| z()),
            vel: std::array::from_fn(|_| z()),
            yaw_cos: vec![1.0; padded(n)],
            yaw_sin: z(),
        }
    }

    /// Set vehicle `i`'s yaw target.
    pub fn set_yaw(&mut self, i: usize, yaw: f64) {
        self.yaw_cos[i] = yaw.cos();
        self.yaw_sin[i] = yaw.sin();
    }
}

/// The DSL PID's mixer, as `pid.rs`'s.
const MIXER: [[f64; 3]; 4] = [
    [-0.5, -0.5, -1.0],
    [-0.5, 0.5, 1.0],
    [0.5, 0.5, -1.0],
    [0.5, -0.5, 1.0],
];

/// N cascaded PIDs with their integrators.
#[derive(Clone, Debug)]
pub struct PidBatch {
    n: usize,
    vehicle: Vehicle,
    gains: PidGains,
    dt: f64,
    pub i_pos: [Vec<f64>; 3],
    pub i_att: [Vec<f64>; 3],
    /// Euler angles at each vehicle's previous control step (`RateError::EulerDifference`
    /// only, as `Pid`'s).
    pub last_rpy: [Vec<f64>; 3],
}

impl PidBatch {
    /// `n` PIDs that run every `dt` seconds.
    pub fn new(vehicle: Vehicle, gains: PidGains, dt: f64, n: usize) -> PidBatch {
        let z = || std::array::from_fn(|_| vec![0.0; padded(n)]);
        PidBatch {
            n,
            vehicle,
            gains,
            dt,
            i_pos: z(),
            i_att: z(),
            last_rpy: z(),
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Clear vehicle `i`'s integrators and remembered Euler angles (`Pid::reset`).
    pub fn reset(&mut self, i: usize) {
        for a in 0..3 {
            self.i_pos[a][i] = 0.0;
            self.i_att[a][i] = 0.0;
            self.last_rpy[a][i] = 0.0;
        }
    }

    /// One control step for every vehicle whose `active[i]` is set: motor speeds [RPM] into
    /// `rpm[motor][i]`; the others' integrators and commands are left as they are.
    pub fn control(
        &mut self,
        est: &Estimates,
        target: &Targets,
        active: &[bool],
        rpm: &mut [Vec<f64>; 4],
    ) {
        assert!(active.len() >= self.n, "one active flag per vehicle");
        let (g, v) = (&self.gains, &self.vehicle);
        assert!(
            (0..3)
                .all(|k| -g.i_pos_clip[k] <= g.i_pos_clip[k] && -g.i_att_clip[k] <= g.i_att_clip[k])
                && -g.torque_clip <= g.torque_clip && v.min_pwm <= v.max_pwm,
            "PID clips must not be negative (Pid::control panics on them too)"
        );
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU has AVX-512F, checked just above.
                unsafe { self.control_avx512(est, target, active, rpm) };
                return;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2, checked just above.
                unsafe { self.control_avx2(est, target, active, rpm) };
                return;
            }
        }
        self.control_any(est, target, active, rpm)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn control_avx512(
        &mut self,
        est: &Estimates,
        target: &Targets,
        active: &[bool],
        rpm: &mut [Vec<f64>; 4],
    ) {
        self.control_any(est, target, active, rpm)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn control_avx2(
        &mut self,
        est: &Estimates,
        target: &Targets,
        active: &[bool],
        rpm: &mut [Vec<f64>; 4],
    ) {
        self.control_any(est, target, active, rpm)
    }

    /// `control_all` at the chunk width for the batch's size.
    #[inline(always)]
    fn control_any(
        &mut self,
        est: &Estimates,
        target: &Targets,
        active: &[bool],
        rpm: &mut [Vec<f64>; 4],
    ) {
        match width(self.n) {
            4 => self.control_all::<4>(est, target, active, rpm),
            8 => self.control_all::<8>(est, target, active, rpm),
            _ => self.control_all::<LANES>(est, target, active, rpm),
        }
    }

    #[inline(always)]
    fn control_all<const W: usize>(
        &mut self,
        est: &Estimates,
        target: &Targets,
        active: &[bool],
        rpm: &mut [Vec<f64>; 4],
    ) {
        for at in (0..self.n).step_by(W) {
            let keep: [bool; W] = std::array::from_fn(|l| at + l < self.n && active[at + l]);
            if !keep.iter().any(|&k| k) {
                continue;
            }
            let mut i_pos = load(&self.i_pos, at);
            let mut i_att = load(&self.i_att, at);
            let quat = load(&est.quat, at);
            let e_rate = self.rate_error(&quat, &load(&est.rates, at), at, &keep);
            let out = self.chunk(
                &load(&est.pos, at),
                &quat,
                &load(&est.vel, at),
                &e_rate,
                &load(&target.pos, at),
                &load(&target.vel, at),
                &target.yaw_cos[at..at + W].try_into().expect("padded"),
                &target.yaw_sin[at..at + W].try_into().expect("padded"),
                &mut i_pos,
                &mut i_att,
            );
            store(&mut self.i_pos, at, &i_pos, &keep);
            store(&mut self.i_att, at, &i_att, &keep);
            store(rpm, at, &out, &keep);
        }
    }

    /// The attitude loop's rate error of the chunk at `at`: minus the body rates, or (the
    /// reference's `RateError::EulerDifference`) minus the change of the Euler angles since the
    /// vehicle's last control step over the period, its angles then remembered for the next. The
    /// angles come from nalgebra lane by lane, as `Estimate::rpy` computes them (libm's asin,
    /// cos and atan2, which no lane loop can call).
    #[inline(always)]
    fn rate_error<const W: usize>(
        &mut self,
        quat: &[[f64; W]; 4],
        rates: &[[f64; W]; 3],
        at: usize,
        keep: &[bool; W],
    ) -> [[f64; W]; 3] {
        let mut e = [[0.0; W]; 3];
        match self.gains.rate_error {
            RateError::BodyRates => {
                for a in 0..3 {
                    for l in 0..W {
                        e[a][l] = -rates[a][l];
                    }
                }
            }
            RateError::EulerDifference => {
                let mut last = load(&self.last_rpy, at);
                for l in (0..W).filter(|&l| keep[l]) {
                    let att = UnitQuaternion::new_unchecked(Quaternion::new(
                        quat[3][l], quat[0][l], quat[1][l], quat[2][l],
                    ));
                    let (r, p, y) = att.euler_angles();
                    for (a, v) in [r, p, y].into_iter().enumerate() {
                        e[a][l] = -(v - last[a][l]) / self.dt;
                        last[a][l] = v;
                    }
                }
                store(&mut self.last_rpy, at, &last, keep);
            }
        }
        e
    }

    /// `Pid::control` lane by lane, with the rate error of [`PidBatch::rate_error`].
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn chunk<const W: usize>(
        &self,
        pos: &[[f64; W]; 3],
        quat: &[[f64; W]; 4],
        vel: &[[f64; W]; 3],
        e_rate: &[[f64; W]; 3],
        t_pos: &[[f64; W]; 3],
        t_vel: &[[f64; W]; 3],
        yaw_cos: &[f64; W],
        yaw_sin: &[f64; W],
        i_pos: &mut [[f64; W]; 3],
        i_att: &mut [[f64; W]; 3],
    ) -> [[f64; W]; 4] {
        let g = &self.gains;
        let v = &self.vehicle;
        let dt = self.dt;
        let r = rotation(quat);
        // Three lane loops, each short and branch-free enough to vectorise (one loop over the
        // whole controller compiled to scalar code); the values between them live in chunks.
        let mut pwm_thrust = [0.0; W];
        let mut z_d = [[0.0; W]; 3];
        let weight = v.mass * v.g;
        for l in 0..W {
            let rm = |i: usize, j: usize| r[i][j][l];
            // Position loop → desired force in the world frame.
            let mut f = [0.0; 3];
            for k in 0..3 {
                let e_pos = t_pos[k][l] - pos[k][l];
                let e_vel = t_vel[k][l] - vel[k][l];
                i_pos[k][l] = clamp(i_pos[k][l] + e_pos * dt, -g.i_pos_clip[k], g.i_pos_clip[k]);
                let w = if k == 2 { weight } else { 0.0 };
                f[k] = g.p_for[k] * e_pos + g.i_for[k] * i_pos[k][l] + g.d_for[k] * e_vel + w;
            }
            if let Some(tilt) = g.max_tilt_rad {
                // `pid::limit_tilt`, operation for operation.
                let fz = f[2].max(0.05 * weight);
                let h = (f[0] * f[0] + f[1] * f[1]).sqrt();
                let h_max = fz * tilt.tan();
                let s = if h > h_max { h_max / h } else { 1.0 };
                f = [f[0] * s, f[1] * s, fz];
            }
            let thrust = (f[0] * rm(0, 2) + f[1] * rm(1, 2) + f[2] * rm(2, 2)).max(0.0);
            pwm_thrust[l] = ((thrust / (4.0 * v.kf)).sqrt() - v.pwm2rpm_const) / v.pwm2rpm_scale;
            // Desired attitude: body z along the force.
            let f_norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
            let big = f_norm > 1e-9;
            let zd = [f[0] / f_norm, f[1] / f_norm, f[2] / f_norm];
            z_d[0][l] = if big { zd[0] } else { 0.0 };
            z_d[1][l] = if big { zd[1] } else { 0.0 };
            z_d[2][l] = if big { zd[2] } else { 1.0 };
        }
        let mut torque = [[0.0; W]; 3];
        for l in 0..W {
            let rm = |i: usize, j: usize| r[i][j][l];
            // Body x toward the target yaw.
            let z = [z_d[0][l], z_d[1][l], z_d[2][l]];
            let x_c = [yaw_cos[l], yaw_sin[l], 0.0];
            let y = cross(&z, &x_c);
            let y_norm = (y[0] * y[0] + y[1] * y[1] + y[2] * y[2]).sqrt();
            let big = y_norm > 1e-9;
            let y_d = [
                if big { y[0] / y_norm } else { 0.0 },
                if big { y[1] / y_norm } else { 1.0 },
                if big { y[2] / y_norm } else { 0.0 },
            ];
            let x_d = cross(&y_d, &z);
            // R_d's columns are x_d, y_d, z_d.
            let rd = |i: usize, j: usize| match j {
                0 => x_d[i],
                1 => y_d[i],
                _ => z[i],
            };

            // Attitude loop: M = R_dᵀ·R − Rᵀ·R_d, each product summed as nalgebra's gemv does.
            let m = |i: usize, j: usize| {
                let a = rd(0, i) * rm(0, j) + rd(1, i) * rm(1, j) + rd(2, i) * rm(2, j);
                let b = rm(0, i) * rd(0, j) + rm(1, i) * rd(1, j) + rm(2, i) * rd(2, j);
                a - b
            };
            let e_rot = [m(2, 1), m(0, 2), m(1, 0)];
            for k in 0..3 {
                let e_rate = e_rate[k][l];
                i_att[k][l] = clamp(
                    i_att[k][l] - e_rot[k] * dt,
                    -g.i_att_clip[k],
                    g.i_att_clip[k],
                );
                torque[k][l] = clamp(
                    -(g.p_tor[k] * e_rot[k]) + g.d_tor[k] * e_rate + g.i_tor[k] * i_att[k][l],
                    -g.torque_clip,
                    g.torque_clip,
                );
            }
        }
        let mut out = [[0.0; W]; 4];
        for l in 0..W {
            let mut pwm = [0.0; 4];
            for (p, mix) in pwm.iter_mut().zip(MIXER.iter()) {
                *p = pwm_thrust[l]
                    + mix[0] * torque[0][l]
                    + mix[1] * torque[1][l]
                    + mix[2] * torque[2][l];
            }
            if g.desaturate {
                // `pid::desaturate`, operation for operation.
                let lo = pwm[0].min(pwm[1]).min(pwm[2]).min(pwm[3]);
                let hi = pwm[0].max(pwm[1]).max(pwm[2]).max(pwm[3]);
                let shift = if hi > v.max_pwm {
                    v.max_pwm - hi
                } else if lo < v.min_pwm {
                    (v.min_pwm - lo).min(v.max_pwm - hi)
                } else {
                    0.0
                };
                for p in &mut pwm {
                    *p += shift;
                }
            }
            for (o, p) in out.iter_mut().zip(pwm) {
                o[l] = v.pwm2rpm_scale * clamp(p, v.min_pwm, v.max_pwm) + v.pwm2rpm_const;
            }
        }
        out
    }
}

#[inline(always)]
fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `f64::clamp` without its `min <= max` check (done once per call in [`PidBatch::control`]),
/// whose panic branch would keep the lane loop from vectorising; the same result otherwise.
#[inline(always)]
fn clamp(x: f64, min: f64, max: f64) -> f64 {
    let x = if x < min { min } else { x };
    if x > max {
        max
    } else {
        x
    }
}

/// What one batched action did to one vehicle (the scalar `Outcome` without the trajectory).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BatchOutcome {
    pub start: [f64; 3],
    pub target: [f64; 3],
    pub end: [f64; 3],
    pub duration_s: f64,
    pub control_steps: u32,
}

/// Runs one action on every vehicle of a [`BatchPlant`] at once, as `Executor::execute` does on
/// one.
#[derive(Clone, Debug)]
pub struct BatchExecutor {
    pub cfg: ExecutorConfig,
    pub mode: Mode,
    est: Estimates,
    targets: Targets,
    rpm: [Vec<f64>; 4],
    active: Vec<bool>,
}

impl BatchExecutor {
    pub fn new(cfg: ExecutorConfig, mode: Mode, n: usize) -> BatchExecutor {
        BatchExecutor {
            cfg,
            mode,
            est: Estimates::new(n),
            targets: Targets::new(n),
            rpm: std::array::from_fn(|_| vec![0.0; padded(n)]),
            active: vec![false; n],
        }
    }

    /// Control steps in the full duration (96 for 2 s at 48 Hz).
    pub fn max_control_steps(&self) -> u32 {
        (self.cfg.max_duration_s * self.cfg.control_hz).round() as u32
    }

    /// Execute `actions[i]` on vehicle `i` from its current state, every vehicle at once.
    pub fn execute<P: BatchPlant>(
        &mut self,
        plant: &mut P,
        pid: &mut PidBatch,
        actions: &[Action],
    ) -> Result<Vec<BatchOutcome>, PlantError> {
        let n = plant.len();
        assert!(
            actions.len() == n && pid.len() == n && self.active.len() == n,
            "one action and one PID per vehicle"
        );
        plant.estimates(&mut self.est);
        let start: Vec<[f64; 3]> = (0..n)
            .map(|i| std::array::from_fn(|a| self.est.pos[a][i]))
            .collect();
        let start_time: Vec<f64> = self.est.time[..n].to_vec();
        for (i, act) in actions.iter().enumerate() {
            for a in 0..3 {
                self.targets.pos[a][i] = start[i][a] + act.delta[a];
                self.targets.vel[a][i] = act.vel[a];
            }
            self.targets.set_yaw(i, 0.0);
        }
        let mut steps = vec![0u32; n];
        self.active.fill(true);
        match self.mode {
            Mode::ClosedLoop => {
                let tol = self.cfg.arrival_tolerance_m;
                for _ in 0..self.max_control_steps() {
                    plant.estimates(&mut self.est);
                    if let Some(t) = tol {
                        for i in 0..n {
                            let d: [f64; 3] = std::array::from_fn(|a| {
                                self.est.pos[a][i] - self.targets.pos[a][i]
                            });
                            let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                            if dist <= t && steps[i] > 0 {
                                self.active[i] = false;
                            }
                        }
                    }
                    if !self.active.iter().any(|&a| a) {
                        break;
                    }
                    pid.control(&self.est, &self.targets, &self.active, &mut self.rpm);
                    plant.actuate(&self.rpm, &self.active)?;
                    for (s, &a) in steps.iter_mut().zip(&self.active) {
                        *s += u32::from(a);
                    }
                }
            }
            Mode::OpenLoop => {
                pid.control(&self.est, &self.targets, &self.active, &mut self.rpm);
                for _ in 0..self.cfg.open_loop_hold.max(1) {
                    plant.actuate(&self.rpm, &self.active)?;
                    for s in steps.iter_mut() {
                        *s += 1;
                    }
                }
            }
        }
        if self.cfg.force_free_step {
            plant.coast()?;
        }
        plant.estimates(&mut self.est);
        Ok((0..n)
            .map(|i| BatchOutcome {
                start: start[i],
                target: std::array::from_fn(|a| self.targets.pos[a][i]),
                end: std::array::from_fn(|a| self.est.pos[a][i]),
                duration_s: self.est.time[i] - start_time[i],
                control_steps: steps[i],
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pid::{Pid, Target};
    use crate::plant::Estimate;
    use nalgebra::{UnitQuaternion, Vector3};

    /// The batched PID against `Pid::control`, bit for bit, over 40 vehicles (a ragged last
    /// chunk; and 3 and 6, the narrow chunks) at varied attitudes, errors and integrator states
    /// (clips reached), 200 steps, with one vehicle sitting out every other step and a non-zero
    /// yaw target; in the DSL, flight and paper-code configurations (the last differentiates
    /// the Euler angles).
    #[test]
    fn batched_pid_is_bit_identical_to_the_scalar_pid() {
        for c in [
            crate::Config::default(),
            crate::Config::flight(),
            crate::Config::paper_code(),
        ] {
            // A ragged full-width batch, and the 4- and 8-lane chunks of small ones.
            for n in [40, 3, 6] {
                pid_matches(&c, n);
            }
        }
    }

    fn pid_matches(c: &crate::Config, n: usize) {
        let dt = 1.0 / c.executor.control_hz;
        let mut scalar: Vec<Pid> = (0..n)
            .map(|_| Pid::new(c.vehicle.clone(), c.pid.clone(), dt))
            .collect();
        let mut batch = PidBatch::new(c.vehicle.clone(), c.pid.clone(), dt, n);
        let mut est = Estimates::new(n);
        let mut targets = Targets::new(n);
        let mut rpm: [Vec<f64>; 4] = std::array::from_fn(|_| vec![0.0; padded(n)]);
        let mut want = vec![[0.0; 4]; n];
        for k in 0..200 {
            let active: Vec<bool> = (0..n).map(|i| !(i == 5 % n && k % 2 == 1)).collect();
            for i in 0..n {
                let f = (i * 31 + k) as f64;
                let e = Estimate {
                    pos: Vector3::new(
                        (f * 0.1).sin(),
                        (f * 0.2).cos(),
                        1.0 + 0.3 * (f * 0.05).sin(),
                    ),
                    att: UnitQuaternion::from_euler_angles(
                        0.3 * (f * 0.7).sin(),
                        0.2 * (f * 0.3).cos(),
                        (f * 0.11).sin() * 3.0,
                    ),
                    vel: Vector3::new(0.2 * (f * 0.9).sin(), 0.1, -0.3 * (f * 0.4).cos()),
                    body_rates: Vector3::new((f * 1.1).sin(), 0.5 * (f * 0.6).cos(), 0.2),
                    time: 0.0,
                };
                let t = Target {
                    pos: Vector3::new(0.0, 0.0, 1.0) + Vector3::new(i as f64 * 0.4, -0.2, 0.0),
                    vel: Vector3::new(0.25, 0.0, -0.25),
                    yaw: if i == 7 % n { 0.8 } else { 0.0 },
                };
                for a in 0..3 {
                    est.pos[a][i] = e.pos[a];
                    est.vel[a][i] = e.vel[a];
                    est.rates[a][i] = e.body_rates[a];
                    targets.pos[a][i] = t.pos[a];
                    targets.vel[a][i] = t.vel[a];
                }
                for a in 0..4 {
                    est.quat[a][i] = e.att.coords[a];
                }
                targets.set_yaw(i, t.yaw);
                if active[i] {
                    want[i] = scalar[i].control(&e, &t);
                }
            }
            batch.control(&est, &targets, &active, &mut rpm);
            for i in 0..n {
                if active[i] {
                    for m in 0..4 {
                        assert_eq!(
                            rpm[m][i].to_bits(),
                            want[i][m].to_bits(),
                            "vehicle {i} step {k}"
                        );
                    }
                }
                let (ip, ia) = scalar[i].integrals();
                let rpy = scalar[i].last_rpy();
                for a in 0..3 {
                    assert_eq!(batch.i_pos[a][i].to_bits(), ip[a].to_bits());
                    assert_eq!(batch.i_att[a][i].to_bits(), ia[a].to_bits());
                    assert_eq!(batch.last_rpy[a][i].to_bits(), rpy[a].to_bits());
                }
            }
        }
    }
}
