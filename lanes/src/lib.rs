//! The chunks the batched physics (`sim::batch`) and the batched flight stack
//! (`flight::batch`) compute on: up to [`LANES`] vehicles' values of one quantity side by side
//! (a chunk [`width`] wide: fewer for small batches, so a batch of 4 does not pay for 16), moved
//! in and out of structure-of-arrays storage with a per-lane mask, and nalgebra's
//! quaternion-to-rotation-matrix formula lane by lane (both need it, bit for bit as the scalar
//! code computes it).

// Lane loops index several arrays in lockstep.
#![allow(clippy::needless_range_loop)]

/// Vehicles per chunk: sixteen f64, two AVX-512 registers (four AVX2 ones) per quantity, so two
/// independent dependency chains interleave; measured on this machine's Xeon (the batched hover
/// bench, 256 drones, one core): 8 lanes 44 M steps/s, 16 lanes 51 M, 32 lanes 43 M (spills).
pub const LANES: usize = 16;

/// One quantity of a full-width chunk.
pub type Lane = [f64; LANES];

/// `n` rounded up to whole chunks: the length of every per-vehicle array.
pub fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// The chunk width for a batch of `n`: 4 or 8 lanes (one AVX2 or AVX-512 register per quantity)
/// when the batch fits, else [`LANES`]. Each divides [`LANES`], so [`padded`] arrays hold whole
/// chunks of any of them. PPO's 8 envs on 2 threads are two batches of 4: in 16-lane chunks
/// (and libm on every lane) its batched rollouts ran at half the scalar envs' speed on this
/// machine's Xeon (`policy bench --train`).
pub fn width(n: usize) -> usize {
    if n <= 4 {
        4
    } else if n <= 8 {
        8
    } else {
        LANES
    }
}

/// The chunk at `at` of K arrays.
#[inline(always)]
pub fn load<const K: usize, const W: usize>(a: &[Vec<f64>; K], at: usize) -> [[f64; W]; K] {
    let mut out = [[0.0; W]; K];
    for k in 0..K {
        out[k].copy_from_slice(&a[k][at..at + W]);
    }
    out
}

/// Write the chunk at `at` back where `keep` is set.
#[inline(always)]
pub fn store<const K: usize, const W: usize>(
    a: &mut [Vec<f64>; K],
    at: usize,
    v: &[[f64; W]; K],
    keep: &[bool; W],
) {
    for k in 0..K {
        let dst = &mut a[k][at..at + W];
        for l in 0..W {
            // A bitwise blend: a conditional store or a select compiles to scalar moves here.
            let mask = 0u64.wrapping_sub(u64::from(keep[l]));
            dst[l] = f64::from_bits((v[k][l].to_bits() & mask) | (dst[l].to_bits() & !mask));
        }
    }
}

/// The rotation matrix (row-major) of unit quaternions stored as nalgebra stores them (i, j, k,
/// w), in the operations and order of nalgebra's `UnitQuaternion::to_rotation_matrix`.
#[inline(always)]
pub fn rotation<const W: usize>(q: &[[f64; W]; 4]) -> [[[f64; W]; 3]; 3] {
    let mut r = [[[0.0; W]; 3]; 3];
    for l in 0..W {
        let (i, j, k, w) = (q[0][l], q[1][l], q[2][l], q[3][l]);
        let (ww, ii, jj, kk) = (w * w, i * i, j * j, k * k);
        let (ij, wk, wj) = (i * j * 2.0, w * k * 2.0, w * j * 2.0);
        let (ik, jk, wi) = (i * k * 2.0, j * k * 2.0, w * i * 2.0);
        r[0][0][l] = ww + ii - jj - kk;
        r[0][1][l] = ij - wk;
        r[0][2][l] = wj + ik;
        r[1][0][l] = wk + ij;
        r[1][1][l] = ww - ii + jj - kk;
        r[1][2][l] = jk - wi;
        r[2][0][l] = ik - wj;
        r[2][1][l] = wi + jk;
        r[2][2][l] = ww - ii - jj + kk;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn store_writes_only_the_kept_lanes() {
        let mut a = [vec![1.0; 2 * LANES]];
        let v = [[7.0; LANES]];
        let keep: [bool; LANES] = std::array::from_fn(|l| l % 3 == 0);
        store(&mut a, LANES, &v, &keep);
        for l in 0..LANES {
            assert_eq!(a[0][l], 1.0);
            assert_eq!(a[0][LANES + l], if l % 3 == 0 { 7.0 } else { 1.0 });
        }
        assert_eq!(load::<1, LANES>(&a, LANES)[0][3], 7.0);
        assert!([1, 4, 8, 9, 100]
            .iter()
            .all(|&n| LANES.is_multiple_of(width(n))));
        assert_eq!(padded(LANES + 1), 2 * LANES);
    }
}
