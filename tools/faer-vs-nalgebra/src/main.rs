//! Cholesky factor and solve of an SPD system, nalgebra against faer, at the sizes THAUS
//! meets: 6 (a stage block of the Riccati recursion), 60 (the condensed Hessian at
//! m = 20), 120 and 240 (m = 40 and 80). Medians of 31 batches; the result is quoted in
//! docs/ARCHITECTURE.md ("Where the numerics live").
use faer::linalg::solvers::Solve;
use std::time::Instant;

fn spd(n: usize) -> (Vec<f64>, Vec<f64>) {
    // A deterministic SPD matrix: B·Bᵀ + n·I from a fixed recurrence.
    let mut s = 1u64;
    let mut b = vec![0.0; n * n];
    for v in b.iter_mut() {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        *v = ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5;
    }
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let mut x = 0.0;
            for k in 0..n {
                x += b[i * n + k] * b[j * n + k];
            }
            a[i * n + j] = x + if i == j { n as f64 } else { 0.0 };
        }
    }
    let rhs = (0..n).map(|i| (i as f64).sin()).collect();
    (a, rhs)
}

fn median_ns(mut f: impl FnMut() -> f64, reps: usize) -> (f64, f64) {
    let mut t = Vec::new();
    let mut acc = 0.0;
    for _ in 0..31 {
        let t0 = Instant::now();
        for _ in 0..reps {
            acc += f();
        }
        t.push(t0.elapsed().as_nanos() as f64 / reps as f64);
    }
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (t[15], acc)
}

fn main() {
    for &n in &[6usize, 60, 120, 240] {
        let (a, rhs) = spd(n);
        let reps = (2_000_000 / (n * n * n / 6 + 50)).max(10);
        // nalgebra, heap (DMatrix) and for n = 6 the stack type
        let na = nalgebra::DMatrix::from_row_slice(n, n, &a);
        let nb = nalgebra::DVector::from_vec(rhs.clone());
        let (t_na, _) = median_ns(
            || {
                let c = na.clone().cholesky().unwrap();
                c.solve(&nb)[0]
            },
            reps,
        );
        let fa = faer::Mat::<f64>::from_fn(n, n, |i, j| a[i * n + j]);
        let fb = faer::Mat::<f64>::from_fn(n, 1, |i, _| rhs[i]);
        let (t_fa, _) = median_ns(
            || {
                let c = fa.llt(faer::Side::Lower).unwrap();
                c.solve(&fb)[(0, 0)]
            },
            reps,
        );
        let extra = if n == 6 {
            let sa = nalgebra::Matrix6::from_row_slice(&a);
            let sb = nalgebra::Vector6::from_row_slice(&rhs);
            let (t_s, _) = median_ns(
                || {
                    let c = sa.cholesky().unwrap();
                    c.solve(&sb)[0]
                },
                reps,
            );
            format!(", nalgebra Matrix6 (stack) {t_s:.0} ns")
        } else {
            String::new()
        };
        println!(
            "n = {n:3}: nalgebra DMatrix {t_na:.0} ns, faer Mat {t_fa:.0} ns (faer/nalgebra {:.2}){extra}",
            t_fa / t_na
        );
    }
}
