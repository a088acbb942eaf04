//! The nets' kernels timed at the shapes training runs them at (`cargo bench -p marq-flight
//! --bench kernels`): the minibatch products through `net::gemm` beside `matrixmultiply`'s sgemm
//! (whose bits they reproduce), and the recurrent step's row kernels against the 1024 × 256 LSTM
//! weights (f32, and bf16-exact ones held as bf16 row pairs), with the weight bytes streamed per
//! second. Prints µs per call, the best of many rounds of about a millisecond.

use flight::net::bf16;
use flight::net::gemm::{gemm, View};
use flight::net::ops::{matmul_ab, matmul_ab_prepared, matmul_abt, matmul_abt_prepared, Prepared};
use std::hint::black_box;
use std::time::Instant;

/// Best µs per call of `f` over rounds of about a millisecond for as many rounds as `iters`
/// calls make (at least 40): on a shared machine some rounds run without being preempted, and
/// the best of them is the call's own cost.
fn best_us(iters: usize, mut f: impl FnMut()) -> f64 {
    f();
    let t = Instant::now();
    f();
    let once = t.elapsed().as_secs_f64();
    let per_round = ((1e-3 / once) as usize).clamp(1, iters);
    let rounds = (iters / per_round).max(40);
    (0..rounds)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..per_round {
                f();
            }
            t.elapsed().as_secs_f64() * 1e6 / per_round as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn data(len: usize, scale: f32) -> Vec<f32> {
    (0..len).map(|i| (i as f32 * scale).sin()).collect()
}

fn main() {
    println!("minibatch products, out (+)= a·b (layout: a·bᵀ with b as [n×k], a·b, aᵀ·b)");
    let names = ["a·bᵀ", "a·b", "aᵀ·b"];
    for &(m, k, n, l) in &[
        (64usize, 15usize, 64usize, 0usize),
        (64, 64, 64, 0),
        (64, 64, 4, 0),
        (64, 64, 64, 1),
        (64, 64, 64, 2),
        (64, 64, 15, 2),
        (128, 15, 1024, 0),
        (1024, 128, 256, 2),
        (1024, 128, 15, 2),
        (128, 256, 64, 0),
        (128, 64, 256, 1),
    ] {
        let (x, y) = (data(m * k, 0.37), data(k * n, 0.11));
        let (a, b) = match l {
            0 => (View::new(&x, k, 1), View::new(&y, 1, k)),
            1 => (View::new(&x, k, 1), View::new(&y, n, 1)),
            _ => (View::new(&x, 1, m), View::new(&y, n, 1)),
        };
        let mut out = vec![0.0f32; m * n];
        let iters = (20_000_000 / (m * k * n)).max(10);
        let ours = best_us(iters, || gemm(m, k, n, a, b, black_box(&mut out), true));
        let sgemm = best_us(iters, || {
            // SAFETY: the views cover m×k and k×n elements at their strides; out holds m×n.
            unsafe {
                matrixmultiply::sgemm(
                    m,
                    k,
                    n,
                    1.0,
                    a.data.as_ptr(),
                    a.rs as isize,
                    a.cs as isize,
                    b.data.as_ptr(),
                    b.rs as isize,
                    b.cs as isize,
                    1.0,
                    black_box(&mut out).as_mut_ptr(),
                    n as isize,
                    1,
                )
            }
        });
        println!(
            "  {m}×{k}×{n} {:<5} net::gemm {ours:7.2} µs   sgemm {sgemm:7.2} µs",
            names[l]
        );
    }
    println!("recurrent step, rows × the 1024 × 256 weights (1 MiB in f32, 512 KiB as bf16 pairs)");
    let (k, n) = (256, 1024);
    let w = data(k * n, 0.11);
    let w16: Vec<f32> = w.iter().map(|&v| bf16::round(v)).collect();
    let mut panels = Prepared::default();
    let prepare = best_us(20, || panels.prepare(&w, n, k));
    let mut pairs = Prepared::default();
    let prepare16 = best_us(20, || pairs.prepare(&w16, n, k));
    let mut pairs_t = Prepared::default();
    pairs_t.prepare(&w16, n, k);
    println!(
        "  laying the weights out: f32 {prepare:.1} µs, bf16 pairs {prepare16:.1} µs (held as bf16: {})",
        pairs.is_bf16()
    );
    let gbs = |us: f64, bytes: usize| bytes as f64 / us / 1e3;
    // The same one-row pass when the weights do not have to be streamed: 64 of the rows (32 KiB
    // of bf16, which stay in L1), scaled to 1024.
    let (x, mut o) = (data(k, 0.37), vec![0.0f32; 64]);
    let mut small = Prepared::default();
    small.prepare(&w16[..64 * k], 64, k);
    let l1 = best_us(50_000, || {
        matmul_abt_prepared(&x, &w16, &small, black_box(&mut o), 1, k, 64, true, false)
    });
    println!(
        "  1 row against 64 of the rows held in L1, bf16: {:.2} µs per 1024 rows",
        l1 * 16.0
    );
    for m in 1..=3 {
        let x = data(m * k, 0.37);
        let mut out = vec![0.0f32; m * n];
        let dot = best_us(5000, || {
            matmul_abt(&x, &w, black_box(&mut out), m, k, n, true)
        });
        let packed = best_us(5000, || {
            matmul_abt_prepared(&x, &w, &panels, black_box(&mut out), m, k, n, true, false)
        });
        let dot16 = best_us(5000, || {
            matmul_abt_prepared(&x, &w16, &pairs, black_box(&mut out), m, k, n, true, false)
        });
        let xb = data(m * n, 0.37);
        let mut ob = vec![0.0f32; m * k];
        let axpy = best_us(5000, || {
            matmul_ab(&xb, &w, black_box(&mut ob), m, n, k, false)
        });
        let axpy16 = best_us(5000, || {
            matmul_ab_prepared(&xb, &w16, &pairs_t, black_box(&mut ob), m, n, k, false)
        });
        // Alternating the direction of the blocks from pass to pass, as a sequence does.
        let mut down = false;
        let snake = best_us(5000, || {
            down = !down;
            matmul_abt_prepared(&x, &w, &panels, black_box(&mut out), m, k, n, true, down)
        });
        let snake16 = best_us(5000, || {
            down = !down;
            matmul_abt_prepared(&x, &w16, &pairs, black_box(&mut out), m, k, n, true, down)
        });
        let (f, h) = (k * n * 4, k * n * 2);
        println!(
            "  {m} row(s): dot {dot:6.2} µs ({:4.1} GB/s), prepared {packed:6.2} µs, bf16 {dot16:6.2} µs ({:4.1} GB/s); axpy {axpy:6.2} µs ({:4.1} GB/s), bf16 {axpy16:6.2} µs ({:4.1} GB/s)",
            gbs(dot, f),
            gbs(dot16, h),
            gbs(axpy, f),
            gbs(axpy16, h)
        );
        println!(
            "             dot with the direction alternating: prepared {snake:6.2} µs, bf16 {snake16:6.2} µs"
        );
    }
}
