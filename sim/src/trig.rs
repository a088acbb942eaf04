//! glibc's sine and cosine of small angles, written out so a vector of lanes gets libm's own bits
//! without a call per lane. Every physics step's quaternion exponential needs sin and cos of half
//! the angle the body turned (|ω|·dt/2: hundredths of a radian at 240 Hz), and in the batched
//! physics those calls, one lane at a time, were a tenth of a training run's samples.
//!
//! The arithmetic is glibc's `__sincos` for |x| < [`SMALL`] (sysdeps/ieee754/dbl-64/s_sincos.c
//! and s_sin.c, unchanged from 2.35 to 2.43): sin by `TAYLOR_SIN`, cos by `do_cos` from the
//! `__sincostab` row of the nearest multiple of 1/128, with the multiply-adds fused where the
//! x86-64 FMA build (`__sincos_fma`, which glibc picks on every CPU with FMA since 2.36) fuses
//! them. Whether the platform's libm is that code is decided once, at run time
//! ([`matches_libm`]); where it is not (musl, macOS; glibc before 2.36, or on a CPU without FMA,
//! where it runs its SSE2 build) callers keep calling libm, so the batched physics stays the
//! scalar physics bit for bit on every platform.

// Lane loops index several arrays in lockstep.
#![allow(clippy::needless_range_loop)]

/// The angles below which [`sin_cos_small`] is glibc's sin and cos (its Taylor branch for sin).
pub const SMALL: f64 = 0.126;

/// `__sincostab` rows 0–16 (sin and cos of i/128 as double-doubles: sn, ssn, cs, ccs), from
/// glibc's sysdeps/ieee754/dbl-64/sincostab.c; row 16 is the last an angle below [`SMALL`] picks.
const TABLE: [[u64; 4]; 17] = [
    [
        0x0000000000000000,
        0x0000000000000000,
        0x3ff0000000000000,
        0x0000000000000000,
    ],
    [
        0x3f7fffeaaaaeeeef,
        0xbc1e45e2ec67b77c,
        0x3fefffc000155552,
        0x3c8f4a01a0196dae,
    ],
    [
        0x3f8fffaaaaeeeed5,
        0xbc02ab639a9f0777,
        0x3fefff000155549f,
        0x3c828a28a03a5ef3,
    ],
    [
        0x3f97ff7001033255,
        0x3bfefe2b51527336,
        0x3feffdc006bff7e6,
        0x3c8ae6dae86977bd,
    ],
    [
        0x3f9ffeaaaeeee86f,
        0xbc3cd406fb224ae2,
        0x3feffc00155527d3,
        0xbc83b54492d89b5b,
    ],
    [
        0x3fa3feb2b12d45d5,
        0x3c34ec54203d1c11,
        0x3feff9c03414a7ba,
        0x3c6991f4be6c59bf,
    ],
    [
        0x3fa7fdc01032fba9,
        0xbc4599bdf46e997a,
        0x3feff7006bfdf99f,
        0xbc78b3b560648d5f,
    ],
    [
        0x3fabfc6d78586dac,
        0x3c18e4fd03dbf236,
        0x3feff3c0c8103a31,
        0x3c74856dbddc0e66,
    ],
    [
        0x3faffaaaeeed4edb,
        0xbc42d16d32684b69,
        0x3feff0015549f4d3,
        0x3c8328387b99426f,
    ],
    [
        0x3fb1fc343d808bef,
        0xbc5f3d32e6f3be4f,
        0x3fefebc222a8ef9f,
        0x3c57934934f54c77,
    ],
    [
        0x3fb3facb12d1755b,
        0xbc5921915299468c,
        0x3fefe7034129ef6f,
        0xbc6cbf4337c96f97,
    ],
    [
        0x3fb5f911fd10b737,
        0xbc50184f02be9102,
        0x3fefe1c4c3c873eb,
        0xbc35a9c9057c4a02,
    ],
    [
        0x3fb7f701032550e4,
        0x3c3afc2d1800501a,
        0x3fefdc06bf7e6b9b,
        0x3c831902b535f8db,
    ],
    [
        0x3fb9f4902d55d1f9,
        0x3c52696d7eac1dc1,
        0x3fefd5c94b43e000,
        0xbc62e768cb4f92f9,
    ],
    [
        0x3fbbf1b78568391d,
        0x3c5e91841dea4cc8,
        0x3fefcf0c800e99b1,
        0x3c6ea3d786d186ac,
    ],
    [
        0x3fbdee6f16c1cce6,
        0xbc450f8e2fb71673,
        0x3fefc7d078d1bc88,
        0x3c8075d2447db685,
    ],
    [
        0x3fbfeaaeee86ee36,
        0xbc4afcb2bcc6f03b,
        0x3fefc015527d5bd3,
        0x3c8b68f35094efb8,
    ],
];

// s_sin.c's and usncs.h's constants, bit for bit.
const S1: f64 = f64::from_bits(0xBFC5_5555_5555_5555);
const S2: f64 = f64::from_bits(0x3F81_1111_1111_0ECE);
const S3: f64 = f64::from_bits(0xBF2A_01A0_19DB_08B8);
const S4: f64 = f64::from_bits(0x3EC7_1DE2_7B9A_7ED9);
const S5: f64 = f64::from_bits(0xBE5A_DDFF_C2FC_DF59);
#[allow(clippy::excessive_precision)] // glibc's decimal literals, as written there
const SN3: f64 = -1.66666666666664880952546298448555E-01;
#[allow(clippy::excessive_precision)]
const SN5: f64 = 8.33333214285722277379541354343671E-03;
#[allow(clippy::excessive_precision)]
const CS2: f64 = 4.99999999999999999999950396842453E-01;
#[allow(clippy::excessive_precision)]
const CS4: f64 = -4.16666666666664434524222570944589E-02;
#[allow(clippy::excessive_precision)]
const CS6: f64 = 1.38888874007937613028114285595617E-03;
/// 1.5·2⁴⁵: adding it rounds |x| to a multiple of 1/128 and leaves the multiple in the low word.
const BIG: f64 = 52_776_558_133_248.0;
/// 2⁻²⁷: below it glibc returns (x, 1).
const TINY: f64 = f64::from_bits(0x3E40_0000_0000_0000);

/// (sin x, cos x) as glibc computes them, for |x| < [`SMALL`] (larger |x|: a meaningless pair,
/// never a panic).
#[inline(always)]
pub fn sin_cos_small(x: f64) -> (f64, f64) {
    let (s, c) = sin_cos_small_lanes([x]);
    (s[0], c[0])
}

/// [`sin_cos_small`] of W lanes, written as loops over the lanes with the one table read in a
/// loop of its own, so the arithmetic vectorises.
#[inline(always)]
pub fn sin_cos_small_lanes<const W: usize>(x: [f64; W]) -> ([f64; W], [f64; W]) {
    let mut sin = [0.0; W];
    let mut cos = [0.0; W];
    // sin: TAYLOR_SIN(x², x, 0) = x + ((P(x²)·x)·x²), P by Horner with fused steps.
    for l in 0..W {
        let xx = x[l] * x[l];
        let p = S5
            .mul_add(xx, S4)
            .mul_add(xx, S3)
            .mul_add(xx, S2)
            .mul_add(xx, S1);
        sin[l] = x[l] + (p * x[l]) * xx;
    }
    // cos: do_cos(x, 0), the table row of the nearest i/128 corrected by Taylor terms of the rest.
    let mut y = [0.0; W];
    let mut row = [[0.0; 4]; W];
    for l in 0..W {
        let a = x[l].abs();
        let u = BIG + a;
        y[l] = a - (u - BIG);
        let i = ((u.to_bits() & 0xffff_ffff) as usize).min(TABLE.len() - 1);
        row[l] = TABLE[i].map(f64::from_bits);
    }
    for l in 0..W {
        let [sn, ssn, cs, ccs] = row[l];
        let yy = y[l] * y[l];
        let s = (y[l] * yy).mul_add(yy.mul_add(SN5, SN3), y[l]);
        let c = yy * yy.mul_add(yy.mul_add(CS6, CS4), CS2);
        let cor = (-sn).mul_add(s, (-cs).mul_add(c, (-s).mul_add(ssn, ccs)));
        cos[l] = cs + cor;
    }
    for l in 0..W {
        if x[l].abs() < TINY {
            (sin[l], cos[l]) = (x[l], 1.0);
        }
    }
    (sin, cos)
}

/// Probe points: both ends and the table's row boundaries, then log- and evenly spread angles.
fn probes(n: usize) -> impl Iterator<Item = f64> {
    let edges = (0..=16).flat_map(|i| {
        let m = (i as f64 + 0.5) / 128.0;
        [m.next_down(), m, m.next_up(), i as f64 / 128.0]
    });
    let fixed = [
        0.0,
        TINY.next_down(),
        TINY,
        TINY.next_up(),
        SMALL.next_down(),
    ];
    let mut state = 0x9E37_79B9_7F4A_7C15_u64;
    let spread = (0..n).map(move |k| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let r = (state >> 11) as f64 / (1u64 << 53) as f64;
        let x = if k % 2 == 0 {
            SMALL * r
        } else {
            SMALL * (-40.0 * r).exp2()
        };
        if k % 4 < 2 {
            x
        } else {
            -x
        }
    });
    fixed
        .into_iter()
        .chain(edges.filter(|x| *x < SMALL))
        .chain(spread)
}

/// How many of `n` probe angles (and the fixed edge cases) [`sin_cos_small`] and this
/// platform's libm disagree on, sin and cos counted apart.
pub fn disagreements(n: usize) -> (usize, usize) {
    probes(n).fold((0, 0), |(ds, dc), x| {
        let x = std::hint::black_box(x);
        let (s, c) = sin_cos_small(x);
        (
            ds + usize::from(s.to_bits() != x.sin().to_bits()),
            dc + usize::from(c.to_bits() != x.cos().to_bits()),
        )
    })
}

/// Spread angles [`matches_libm`] tries besides the edge cases.
const PROBES: usize = 4096;

/// Whether this platform's libm is glibc's small-angle sin and cos, decided once per process on
/// [`PROBES`] spread angles and the edge cases (about 0.1 ms).
pub fn matches_libm() -> bool {
    static MATCHES: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *MATCHES.get_or_init(|| disagreements(PROBES) == (0, 0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_glibc_on_two_million_angles() {
        if !cfg!(all(
            target_os = "linux",
            target_env = "gnu",
            target_arch = "x86_64"
        )) {
            return; // another libm: the callers keep calling it (matches_libm says so)
        }
        assert_eq!(disagreements(2_000_000), (0, 0));
        assert!(matches_libm());
    }

    #[test]
    fn a_different_sine_is_caught() {
        // The run-time probe must be able to fail: with the last step of sin fused (a plausible
        // slip when writing glibc's formula out) some of its angles come out different.
        let differing = probes(PROBES).filter(|&x| {
            let xx = x * x;
            let p = S5
                .mul_add(xx, S4)
                .mul_add(xx, S3)
                .mul_add(xx, S2)
                .mul_add(xx, S1);
            let fused = (p * x).mul_add(xx, x);
            x.abs() >= TINY && fused.to_bits() != sin_cos_small(x).0.to_bits()
        });
        assert!(differing.count() > 0);
    }

    #[test]
    fn tiny_angles_are_exact_and_large_ones_do_not_panic() {
        assert_eq!(sin_cos_small(0.0), (0.0, 1.0));
        assert_eq!(sin_cos_small(-1e-9), (-1e-9, 1.0));
        for x in [0.5, 3.0, 1e300, f64::INFINITY, f64::NAN] {
            let _ = sin_cos_small(x);
        }
    }
}
