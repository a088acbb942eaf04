//! N CF2X drones stepped together: the physics of [`crate::physics::step`] (rotor thrust and
//! torque, drag, ground effect, Bullet's damping, the floor, motor lag, an external force) on a
//! structure of arrays,
//! [`LANES`] drones per chunk, compiled for AVX-512 and AVX2 as well as the baseline and picked at
//! run time.
//!
//! The scalar `physics::step` stays the reference. Every operation here is the scalar path's, in
//! its order (nalgebra's quaternion, rotation-matrix and dot-product formulas written out), with no
//! FMA contraction, so with [`Trig::Libm`] a batch step is bit-identical to N scalar steps (tested).
//! The one thing a vector cannot do is call libm: the quaternion exponential's sin and cos of half
//! the rotation angle per step. [`Trig::Libm`] computes libm's own bits in the lanes where this
//! platform's libm is glibc's ([`crate::trig`]) and is [`Trig::LibmCalls`], a call per lane,
//! elsewhere.
//! [`Trig::Poly`] (what the batched plant uses by default) evaluates them as Taylor polynomials,
//! accurate to an ulp or so for the angles a step turns through (|ω|·dt/2 ≤ 0.25 rad, |ω| ≤ 120
//! rad/s at 240 Hz; larger angles go to libm lane by lane). Its results differ from the scalar
//! path's by round-off in the attitude, which the closed loop can amplify but not by much within
//! one action (the equivalence tests state the tolerances); it is deterministic and the same on
//! every machine and vector width.

// Lane loops index several arrays in lockstep; iterator chains would hide the arithmetic, which
// must stay in the scalar path's order.
#![allow(clippy::needless_range_loop)]

use crate::params::{Params, ROTOR_LAYOUT};
use crate::physics::State;
use crate::trig;
use nalgebra::{UnitQuaternion, Vector3};

use marq_lanes::{load, rotation, store, width};
pub use marq_lanes::{padded, LANES};

/// How the quaternion exponential's sin and cos are evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trig {
    /// libm's bits: bit-identical to the scalar path. Written out in the lanes where this
    /// platform's libm is glibc's ([`crate::trig`]), [`Trig::LibmCalls`] elsewhere.
    Libm,
    /// libm called lane by lane: the same bits as [`Trig::Libm`], one call per drone and step
    /// (what it falls back to; `sim bench --batch` times the two side by side).
    LibmCalls,
    /// Polynomials, vectorised: within round-off of the scalar path.
    Poly,
}

/// The state of N drones, one array per component (x, y, z; the quaternion as nalgebra stores it,
/// i, j, k, w), padded to a whole number of [`LANES`].
#[derive(Clone, Debug, PartialEq)]
pub struct Batch {
    n: usize,
    pub pos: [Vec<f64>; 3],
    pub quat: [Vec<f64>; 4],
    pub vel: [Vec<f64>; 3],
    pub rates: [Vec<f64>; 3],
    pub rpm: [Vec<f64>; 4],
}

impl Batch {
    /// `n` drones at rest at the origin.
    pub fn new(n: usize) -> Batch {
        let zeros = || vec![0.0; padded(n)];
        let mut quat: [Vec<f64>; 4] = std::array::from_fn(|_| zeros());
        quat[3].fill(1.0);
        Batch {
            n,
            pos: std::array::from_fn(|_| zeros()),
            quat,
            vel: std::array::from_fn(|_| zeros()),
            rates: std::array::from_fn(|_| zeros()),
            rpm: std::array::from_fn(|_| zeros()),
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Drone `i`'s state.
    pub fn get(&self, i: usize) -> State {
        let c = |a: &[Vec<f64>; 3]| Vector3::new(a[0][i], a[1][i], a[2][i]);
        State {
            pos: c(&self.pos),
            att: UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(
                self.quat[3][i],
                self.quat[0][i],
                self.quat[1][i],
                self.quat[2][i],
            )),
            vel: c(&self.vel),
            body_rates: c(&self.rates),
            rpm: std::array::from_fn(|k| self.rpm[k][i]),
        }
    }

    /// Set drone `i`'s state.
    pub fn set(&mut self, i: usize, s: &State) {
        for a in 0..3 {
            self.pos[a][i] = s.pos[a];
            self.vel[a][i] = s.vel[a];
            self.rates[a][i] = s.body_rates[a];
        }
        for a in 0..4 {
            self.quat[a][i] = s.att.coords[a];
            self.rpm[a][i] = s.rpm[a];
        }
    }
}

/// What every drone of a step shares, computed once per step.
#[derive(Clone, Copy)]
struct Consts {
    kf: f64,
    km: f64,
    d: f64,
    clip: f64,
    prop_radius: f64,
    gec: f64,
    ground_effect: bool,
    drag: bool,
    drag_coeff: [f64; 3],
    mass: f64,
    weight: f64,
    inertia: [f64; 3],
    lag: Option<f64>,
    damping: Option<f64>,
    dt: f64,
    /// As asked, except that [`Trig::Libm`] is [`Trig::LibmCalls`] where this platform's libm is
    /// not what [`trig`] writes out.
    trig: Trig,
}

/// What every drone of a step shares, derived from the [`Params`] once (a square root and a
/// division a step otherwise): build it per control period and give it to [`step_n`].
#[derive(Clone, Copy)]
pub struct StepConsts(Consts);

impl StepConsts {
    pub fn new(p: &Params, dt: f64, trig: Trig) -> StepConsts {
        StepConsts(Consts {
            kf: p.kf,
            km: p.km,
            d: p.rotor_offset(),
            clip: p.ground_effect_clip(),
            prop_radius: p.prop_radius,
            gec: p.gnd_eff_coeff,
            ground_effect: p.ground_effect,
            drag: p.drag,
            drag_coeff: p.drag_coeff,
            mass: p.mass,
            weight: p.weight(),
            inertia: p.inertia,
            lag: p.motor_tau.map(|tau| 1.0 - (-dt / tau).exp()),
            damping: p.bullet_damping,
            dt,
            trig: match trig {
                Trig::Libm if !trig::matches_libm() => Trig::LibmCalls,
                asked => asked,
            },
        })
    }
}

/// Advance every active drone by one step of `dt` under commanded rotor speeds `rpm_cmd[motor][i]`
/// and external world-frame forces `f_ext[axis][i]` (at least the padded length); drones whose
/// `active[i]` is false keep their state (`active` has one flag per drone).
pub fn step(
    p: &Params,
    b: &mut Batch,
    rpm_cmd: &[Vec<f64>; 4],
    f_ext: &[Vec<f64>; 3],
    active: &[bool],
    dt: f64,
    trig: Trig,
) {
    step_n(
        &StepConsts::new(p, dt, trig),
        b,
        rpm_cmd,
        std::slice::from_ref(f_ext),
        active,
        1,
    );
}

/// `steps` consecutive [`step`]s with the rotor commands held, each drone's state kept in
/// registers between them: the same operations, so the same bits, as `steps` calls of [`step`].
/// `f_ext` is one set of forces per step, or a single set for all of them.
pub fn step_n(
    c: &StepConsts,
    b: &mut Batch,
    rpm_cmd: &[Vec<f64>; 4],
    f_ext: &[[Vec<f64>; 3]],
    active: &[bool],
    steps: usize,
) {
    let c = &c.0;
    assert!(active.len() >= b.n, "one active flag per drone");
    assert!(
        f_ext.len() == 1 || f_ext.len() >= steps,
        "one set of forces, or one per step"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            unsafe { step_avx512(c, b, rpm_cmd, f_ext, active, steps) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            unsafe { step_avx2(c, b, rpm_cmd, f_ext, active, steps) };
            return;
        }
    }
    step_any(c, b, rpm_cmd, f_ext, active, steps)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn step_avx512(
    c: &Consts,
    b: &mut Batch,
    rpm_cmd: &[Vec<f64>; 4],
    f_ext: &[[Vec<f64>; 3]],
    active: &[bool],
    steps: usize,
) {
    step_any(c, b, rpm_cmd, f_ext, active, steps)
}

#[cfg(target_arch = "x86_64")]
// FMA for `trig::sin_cos_small`'s fused steps (Rust fuses nothing it is not told to).
#[target_feature(enable = "avx2,fma")]
fn step_avx2(
    c: &Consts,
    b: &mut Batch,
    rpm_cmd: &[Vec<f64>; 4],
    f_ext: &[[Vec<f64>; 3]],
    active: &[bool],
    steps: usize,
) {
    step_any(c, b, rpm_cmd, f_ext, active, steps)
}

/// `step_all` at the chunk width for the batch's size.
#[inline(always)]
fn step_any(
    c: &Consts,
    b: &mut Batch,
    rpm_cmd: &[Vec<f64>; 4],
    f_ext: &[[Vec<f64>; 3]],
    active: &[bool],
    steps: usize,
) {
    match width(b.n) {
        4 => step_all::<4>(c, b, rpm_cmd, f_ext, active, steps),
        8 => step_all::<8>(c, b, rpm_cmd, f_ext, active, steps),
        _ => step_all::<LANES>(c, b, rpm_cmd, f_ext, active, steps),
    }
}

#[inline(always)]
fn step_all<const W: usize>(
    c: &Consts,
    b: &mut Batch,
    rpm_cmd: &[Vec<f64>; 4],
    f_ext: &[[Vec<f64>; 3]],
    active: &[bool],
    steps: usize,
) {
    for at in (0..b.n).step_by(W) {
        let keep: [bool; W] = std::array::from_fn(|l| at + l < b.n && active[at + l]);
        if !keep.iter().any(|&k| k) {
            continue;
        }
        let mut pos = load(&b.pos, at);
        let mut q = load(&b.quat, at);
        let mut vel = load(&b.vel, at);
        let mut w = load(&b.rates, at);
        let mut rpm = load(&b.rpm, at);
        let cmd = load(rpm_cmd, at);
        for s in 0..steps {
            let before = pos;
            chunk(
                c,
                &mut pos,
                &mut q,
                &mut vel,
                &mut w,
                &mut rpm,
                &cmd,
                &load(&f_ext[if f_ext.len() == 1 { 0 } else { s }], at),
                &keep,
            );
            for l in 0..W {
                if keep[l] && pos[2][l] < 0.0 {
                    // Resting on the floor (rare: the scalar path's code, lane by lane).
                    let att = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(
                        q[3][l], q[0][l], q[1][l], q[2][l],
                    ));
                    let (_, _, yaw) = att.euler_angles();
                    let att = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
                    pos[0][l] = before[0][l];
                    pos[1][l] = before[1][l];
                    pos[2][l] = 0.0;
                    for a in 0..3 {
                        vel[a][l] = 0.0;
                        w[a][l] = 0.0;
                    }
                    for a in 0..4 {
                        q[a][l] = att.coords[a];
                    }
                }
            }
        }
        store(&mut b.pos, at, &pos, &keep);
        store(&mut b.quat, at, &q, &keep);
        store(&mut b.vel, at, &vel, &keep);
        store(&mut b.rates, at, &w, &keep);
        store(&mut b.rpm, at, &rpm, &keep);
    }
}

/// sin x and cos x for |x| ≤ 0.25 by their Taylor series to x¹³ and x¹⁴ (truncation below 1e-18
/// there), written as x + x·x²·P(x²) and 1 + x²·Q(x²) so the rounding of the small tail barely
/// touches the result.
#[inline(always)]
fn taylor_sin_cos(x: f64) -> (f64, f64) {
    let x2 = x * x;
    let p = -1.0 / 6.0
        + x2 * (1.0 / 120.0
            + x2 * (-1.0 / 5040.0
                + x2 * (1.0 / 362_880.0
                    + x2 * (-1.0 / 39_916_800.0 + x2 * (1.0 / 6_227_020_800.0)))));
    let q = -0.5
        + x2 * (1.0 / 24.0
            + x2 * (-1.0 / 720.0
                + x2 * (1.0 / 40_320.0
                    + x2 * (-1.0 / 3_628_800.0
                        + x2 * (1.0 / 479_001_600.0 + x2 * (-1.0 / 87_178_291_200.0))))));
    (x + x * (x2 * p), 1.0 + x2 * q)
}

/// Angles above this go to libm even with [`Trig::Poly`].
const POLY_MAX: f64 = 0.25;

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn chunk<const W: usize>(
    c: &Consts,
    pos: &mut [[f64; W]; 3],
    q: &mut [[f64; W]; 4],
    vel: &mut [[f64; W]; 3],
    w: &mut [[f64; W]; 3],
    rpm: &mut [[f64; W]; 4],
    cmd: &[[f64; W]; 4],
    f_ext: &[[f64; W]; 3],
    keep: &[bool; W],
) {
    // Motor lag.
    for m in 0..4 {
        for l in 0..W {
            rpm[m][l] = match c.lag {
                None => cmd[m][l],
                Some(k) => rpm[m][l] + k * (cmd[m][l] - rpm[m][l]),
            };
        }
    }
    let r = rotation(q);
    let mut half = [[0.0; W]; 3];
    let mut nn = [0.0; W];
    for l in 0..W {
        // Rotor thrusts with ground effect.
        let mut f: [f64; 4] = std::array::from_fn(|m| c.kf * rpm[m][l] * rpm[m][l]);
        let on = c.ground_effect && r[2][2][l] > 0.0;
        let (r20, r21) = (r[2][0][l], r[2][1][l]);
        for (m, &(sx, sy, _)) in ROTOR_LAYOUT.iter().enumerate() {
            let h = (pos[2][l] + c.d * (r20 * sx + r21 * sy)).max(c.clip);
            let ratio = c.prop_radius / (4.0 * h);
            let boosted = f[m] * (1.0 + c.gec * ratio * ratio);
            f[m] = if on { boosted } else { f[m] };
        }
        // Torque (body) and force (world).
        let (mut tx, mut ty, mut tz) = (0.0, 0.0, 0.0);
        for (m, &(sx, sy, yaw_sign)) in ROTOR_LAYOUT.iter().enumerate() {
            tx += c.d * sy * f[m];
            ty -= c.d * sx * f[m];
            tz += yaw_sign * c.km * rpm[m][l] * rpm[m][l];
        }
        let thrust = f[0] + f[1] + f[2] + f[3];
        let mut force = [
            r[0][2][l] * thrust + f_ext[0][l],
            r[1][2][l] * thrust + f_ext[1][l],
            r[2][2][l] * thrust + f_ext[2][l],
        ];
        force[2] -= c.weight;
        if c.drag {
            let omega_sum = (rpm[0][l] + rpm[1][l] + rpm[2][l] + rpm[3][l])
                * (2.0 * std::f64::consts::PI / 60.0);
            for a in 0..3 {
                force[a] -= omega_sum * (c.drag_coeff[a] * vel[a][l]);
            }
        }
        let j = c.inertia;
        let (wx, wy, wz) = (w[0][l], w[1][l], w[2][l]);
        let mut torque = [tx, ty, tz];
        if let Some(k) = c.damping {
            // Bullet's base damping as `physics::wrench` applies it, the norms summed as
            // nalgebra sums them: −m·v·(k + k‖v‖), −I·ω·(k + k‖ω‖).
            let (vx, vy, vz) = (vel[0][l], vel[1][l], vel[2][l]);
            let sv = k + k * (vx * vx + vy * vy + vz * vz).sqrt();
            let sw = k + k * (wx * wx + wy * wy + wz * wz).sqrt();
            for a in 0..3 {
                force[a] -= c.mass * vel[a][l] * sv;
                torque[a] -= j[a] * w[a][l] * sw;
            }
        }
        // Euler's equation.
        let (jx, jy, jz) = (j[0] * wx, j[1] * wy, j[2] * wz);
        let cross = [wy * jz - wz * jy, wz * jx - wx * jz, wx * jy - wy * jx];
        // Semi-implicit Euler.
        for a in 0..3 {
            let omega_dot = (torque[a] - cross[a]) / j[a];
            vel[a][l] += c.dt * force[a] / c.mass;
            w[a][l] += c.dt * omega_dot;
            pos[a][l] += c.dt * vel[a][l];
            half[a][l] = w[a][l] * c.dt / 2.0;
        }
        nn[l] = half[0][l] * half[0][l] + half[1][l] * half[1][l] + half[2][l] * half[2][l];
    }

    // exp of the pure quaternion (0, half): (cos n, half·sin(n)/n), identity when n ≤ ε.
    let mut sin = [0.0; W];
    let mut cos = [0.0; W];
    let mut n = [0.0; W];
    for l in 0..W {
        n[l] = nn[l].sqrt();
    }
    // Each lane's angle goes to the vector formula (the Taylor polynomials, or libm's own
    // arithmetic written out) when it is below the formula's limit, else to libm; libm only where
    // the result is kept: padding and drones sitting out are discarded.
    let limit = match c.trig {
        Trig::Poly => POLY_MAX,
        Trig::Libm => trig::SMALL,
        Trig::LibmCalls => 0.0,
    };
    let small: [bool; W] = std::array::from_fn(|l| n[l] < limit);
    let x: [f64; W] = std::array::from_fn(|l| if small[l] { n[l] } else { 0.0 });
    match c.trig {
        Trig::Poly => {
            for l in 0..W {
                (sin[l], cos[l]) = taylor_sin_cos(x[l]);
            }
        }
        Trig::Libm => (sin, cos) = trig::sin_cos_small_lanes(x),
        Trig::LibmCalls => {}
    }
    for l in 0..W {
        if keep[l] && !small[l] {
            (sin[l], cos[l]) = (n[l].sin(), n[l].cos());
        }
    }
    for l in 0..W {
        let tiny = nn[l] <= f64::EPSILON * f64::EPSILON;
        let s = 1.0 * sin[l] / n[l];
        let e = [
            if tiny { 0.0 } else { half[0][l] * s },
            if tiny { 0.0 } else { half[1][l] * s },
            if tiny { 0.0 } else { half[2][l] * s },
            if tiny { 1.0 } else { 1.0 * cos[l] },
        ];
        // att ← att · e (nalgebra's Hamilton product), then renormalize_fast.
        let (i1, j1, k1, w1) = (q[0][l], q[1][l], q[2][l], q[3][l]);
        let (i2, j2, k2, w2) = (e[0], e[1], e[2], e[3]);
        let qw = w1 * w2 - i1 * i2 - j1 * j2 - k1 * k2;
        let qi = w1 * i2 + i1 * w2 + j1 * k2 - k1 * j2;
        let qj = w1 * j2 - i1 * k2 + j1 * w2 + k1 * i2;
        let qk = w1 * k2 + i1 * j2 - j1 * i2 + k1 * w2;
        let sq = (qi * qi + qk * qk) + (qj * qj + qw * qw);
        let factor = 0.5 * (3.0 - sq);
        q[0][l] = qi * factor;
        q[1][l] = qj * factor;
        q[2][l] = qk * factor;
        q[3][l] = qw * factor;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics;

    /// A varied fleet: spread positions (some on or near the floor, one upside down), rates,
    /// velocities, and per-drone RPM and force sequences that lift some off, drop others and spin
    /// a few fast (beyond the polynomial range).
    fn fleet(n: usize) -> Vec<State> {
        (0..n)
            .map(|i| {
                let f = i as f64;
                let mut s = State::at_rest(Vector3::new(
                    (f * 0.37).sin(),
                    (f * 0.91).cos(),
                    if i % 5 == 0 { 0.0 } else { 0.02 * f },
                ));
                s.att = UnitQuaternion::from_euler_angles(
                    if i == 3 { 3.0 } else { 0.2 * (f * 0.3).sin() },
                    0.1 * (f * 0.7).cos(),
                    f * 0.5,
                );
                s.vel = Vector3::new(0.1 * (f * 1.3).sin(), -0.05, 0.2 * (f * 0.2).cos());
                s.body_rates = Vector3::new(
                    if i == 7 { 150.0 } else { (f * 0.4).sin() },
                    (f * 0.8).cos(),
                    0.3,
                );
                s
            })
            .collect()
    }

    fn inputs(p: &Params, i: usize, k: usize) -> ([f64; 4], Vector3<f64>) {
        let h = p.hover_rpm();
        let wobble = |m: usize| 900.0 * ((k * (m + 1) + i * 7) as f64 * 0.13).sin();
        let base = if i % 4 == 1 { 0.6 * h } else { 1.02 * h };
        (
            std::array::from_fn(|m| base + wobble(m)),
            Vector3::new(0.02 * (i as f64).sin(), 0.0, -0.01 * (k % 3) as f64),
        )
    }

    /// Step a fleet with both paths for `steps`; return (scalar states, batch).
    fn run(p: &Params, n: usize, steps: usize, trig: Trig) -> (Vec<State>, Batch) {
        let mut scalar = fleet(n);
        let mut b = Batch::new(n);
        for (i, s) in scalar.iter().enumerate() {
            b.set(i, s);
        }
        let padded = padded(n);
        let mut cmd: [Vec<f64>; 4] = std::array::from_fn(|_| vec![0.0; padded]);
        let mut force: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; padded]);
        // Drone 2 sits out every third step (an arrived drone in the batched executor).
        let active: Vec<Vec<bool>> = (0..3)
            .map(|k| (0..n).map(|i| !(i == 2 && k == 0)).collect())
            .collect();
        for k in 0..steps {
            for (i, s) in scalar.iter_mut().enumerate() {
                let (rpm, f) = inputs(p, i, k);
                for m in 0..4 {
                    cmd[m][i] = rpm[m];
                }
                for a in 0..3 {
                    force[a][i] = f[a];
                }
                if active[k % 3][i] {
                    physics::step(p, s, &rpm, &f, p.dt());
                }
            }
            step(p, &mut b, &cmd, &force, &active[k % 3], p.dt(), trig);
        }
        (scalar, b)
    }

    fn bits(s: &State) -> Vec<u64> {
        let mut v: Vec<f64> = s.pos.iter().chain(s.vel.iter()).copied().collect();
        v.extend(s.att.coords.iter());
        v.extend(s.body_rates.iter());
        v.extend(s.rpm);
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// Several steps in one call (the control period of the batched plant) are that many calls
    /// of `step`, bit for bit: with one force per step and with one for all, some drones sitting
    /// out, both trigonometries, 4-lane, 8-lane and full chunks.
    #[test]
    fn step_n_is_repeated_step() {
        let p = Params::cf2x();
        for (n, trig) in [
            (3, Trig::Libm),
            (7, Trig::Poly),
            (37, Trig::Poly),
            (37, Trig::Libm),
        ] {
            let fleet_b = |b: &mut Batch| {
                for (i, s) in fleet(n).iter().enumerate() {
                    b.set(i, s);
                }
            };
            let (mut one, mut many) = (Batch::new(n), Batch::new(n));
            fleet_b(&mut one);
            fleet_b(&mut many);
            let padded = padded(n);
            let active: Vec<bool> = (0..n).map(|i| i % 5 != 1).collect();
            let consts = StepConsts::new(&p, p.dt(), trig);
            for period in 0..40 {
                let mut cmd: [Vec<f64>; 4] = std::array::from_fn(|_| vec![0.0; padded]);
                let forces: Vec<[Vec<f64>; 3]> = (0..5)
                    .map(|k| {
                        let mut f: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; padded]);
                        for i in 0..n {
                            let (rpm, force) = inputs(&p, i, period * 5 + k);
                            for m in 0..4 {
                                cmd[m][i] = rpm[m];
                            }
                            for a in 0..3 {
                                f[a][i] = force[a];
                            }
                        }
                        f
                    })
                    .collect();
                let per_step = period % 2 == 0;
                for k in 0..5 {
                    let f = if per_step { &forces[k] } else { &forces[0] };
                    step(&p, &mut one, &cmd, f, &active, p.dt(), trig);
                }
                let sets = if per_step { &forces[..] } else { &forces[..1] };
                step_n(&consts, &mut many, &cmd, sets, &active, 5);
            }
            for i in 0..n {
                assert_eq!(
                    bits(&one.get(i)),
                    bits(&many.get(i)),
                    "{n} drones, drone {i}"
                );
            }
        }
    }

    /// With libm's sin and cos the batch is the scalar path, bit for bit: every effect on
    /// (drag, ground effect, Bullet's damping, the floor, motor lag, wind), 37 drones (a ragged last vector),
    /// 2000 steps, and batches of 3 and 7 (4- and 8-lane chunks), 300 steps; libm's bits written
    /// out in the lanes and libm called per lane alike.
    #[test]
    fn libm_batch_is_bit_identical_to_the_scalar_step() {
        for trig in [Trig::Libm, Trig::LibmCalls] {
            for p in [
                Params::cf2x(),
                Params::cf2x_ideal(),
                Params {
                    motor_tau: Some(0.03),
                    ..Params::cf2x()
                },
                // The paper's code: PyBullet's rigid body with its damping, at 50 Hz and 240.
                Params::cf2x_pybullet(50.0),
                Params {
                    drag: true,
                    ..Params::cf2x_pybullet(240.0)
                },
            ] {
                // 37 at full width; 3 and 7 at the narrow chunk widths small batches run at.
                for n in [3, 7] {
                    let (scalar, b) = run(&p, n, 300, trig);
                    for (i, s) in scalar.iter().enumerate() {
                        assert_eq!(bits(s), bits(&b.get(i)), "{trig:?}, {n} drones, drone {i}");
                    }
                }
                let (scalar, b) = run(&p, 37, 2000, trig);
                for (i, s) in scalar.iter().enumerate() {
                    assert_eq!(
                        bits(s),
                        bits(&b.get(i)),
                        "{trig:?}, drone {i}: {s:?} vs {:?}",
                        b.get(i)
                    );
                }
                // Some came to rest on the floor, some flew (with ground effect, it lifts them).
                assert!(scalar.iter().any(|s| s.pos.z == 0.0));
                assert!(!p.ground_effect || scalar.iter().any(|s| s.pos.z > 0.5));
            }
        }
    }

    /// The polynomial sin and cos: within 1e-9 m and 1e-9 of the scalar path's position and
    /// attitude after 2000 steps (8 s), and most drones bit-identical.
    #[test]
    fn poly_batch_stays_within_round_off_of_the_scalar_step() {
        let p = Params::cf2x();
        let (scalar, b) = run(&p, 37, 2000, Trig::Poly);
        let mut same = 0;
        for (i, s) in scalar.iter().enumerate() {
            let t = b.get(i);
            let dp = (s.pos - t.pos).amax();
            let dq = (s.att.coords - t.att.coords).amax();
            assert!(dp < 1e-9 && dq < 1e-9, "drone {i}: {dp:e} m, {dq:e}");
            same += usize::from(bits(s) == bits(&t));
        }
        println!("poly trig: {same} of 37 drones bit-identical after 2000 steps");
    }

    #[test]
    fn small_angle_sin_cos_are_within_an_ulp_of_libm() {
        let (mut worst_s, mut worst_c) = (0.0f64, 0.0f64);
        for k in 1..=100_000 {
            let x = POLY_MAX * k as f64 / 100_000.0;
            let (s, c) = taylor_sin_cos(x);
            worst_s = worst_s.max(((s - x.sin()) / x.sin()).abs());
            worst_c = worst_c.max((c - x.cos()).abs());
        }
        assert!(
            worst_s <= 2.3e-16 && worst_c <= 1.2e-16,
            "{worst_s:e} {worst_c:e}"
        );
    }
}
