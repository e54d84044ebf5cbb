//! faer's Cholesky (single-threaded, as every solver here) at the lifted solver's sizes, the
//! peer of `bench/lapack_peer.py` (LAPACK through SciPy) on the same kind of matrix: symmetric,
//! entries uniform in (−1, 1), diagonal N (strictly diagonally dominant, so positive definite;
//! the factorisation's cost does not depend on the values). The lifted norm-optimal design
//! factors one such N×N matrix per channel.
//!
//! `cargo run --release --example cholesky_peer -- 1500 3000 6000 15000` (median of 3 up to
//! N = 3000, one run above; milliseconds).

use faer::{Mat, Side};
use std::time::Instant;

fn main() {
    let sizes: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes = if sizes.is_empty() {
        vec![1500, 3000, 6000, 15000]
    } else {
        sizes
    };
    for n in sizes {
        // A fixed integer hash per entry: the same matrix on every run, no RNG state.
        let u = |i: usize, j: usize| {
            let (a, b) = (i.min(j) as u64, i.max(j) as u64);
            let mut h = a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
            h ^= h >> 33;
            h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
            h ^= h >> 33;
            (h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let m = Mat::from_fn(n, n, |i, j| if i == j { n as f64 } else { u(i, j) });
        let runs = if n <= 3000 { 3 } else { 1 };
        let mut times: Vec<f64> = (0..runs)
            .map(|_| {
                let t = Instant::now();
                let f = m.llt(Side::Lower).expect("positive definite");
                std::hint::black_box(&f);
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        println!("faer_cholesky_{n}_ms {:.1}", times[times.len() / 2]);
    }
}
