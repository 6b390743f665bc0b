//! The matrix exponential of a small fixed-size matrix, for exact propagators of linear modes
//! with constant coefficients.
//!
//! Scaling and squaring of a Taylor series (Moler & Van Loan, "Nineteen dubious ways to compute
//! the exponential of a matrix", 1978/2003, method 3) on stack arrays, so an event loop that
//! takes one per segment allocates nothing; `N` is the state size including a constant 1 for
//! the forcing.

/// An `N × N` real matrix, by rows.
pub type Mat<const N: usize> = [[f64; N]; N];

/// The product `A·B`, skipping the zero entries of `A` (the generators are sparse).
pub fn mat_mul<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> Mat<N> {
    let mut c = [[0.0; N]; N];
    for (ci, ai) in c.iter_mut().zip(a) {
        for (k, aik) in ai.iter().enumerate() {
            if *aik != 0.0 {
                for (cij, bkj) in ci.iter_mut().zip(&b[k]) {
                    *cij += aik * bkj;
                }
            }
        }
    }
    c
}

/// The product `A·y`.
pub fn mat_vec<const N: usize>(a: &Mat<N>, y: &[f64; N]) -> [f64; N] {
    let mut out = [0.0; N];
    for (o, row) in out.iter_mut().zip(a) {
        *o = row.iter().zip(y).map(|(r, v)| r * v).sum();
    }
    out
}

/// `exp(A·t)` by scaling and squaring: scale to a 1-norm ≤ 1/2, where the degree-18 Taylor
/// polynomial is exact to below 1e-19 (Moler & Van Loan, "Nineteen dubious ways", method 3).
pub fn expm<const N: usize>(a: &Mat<N>, t: f64) -> Mat<N> {
    let norm = (0..N)
        .map(|j| a.iter().map(|row| (row[j] * t).abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let s = if norm > 0.5 {
        ((norm / 0.5).log2().ceil()).clamp(0.0, 1000.0) as i32
    } else {
        0
    };
    let h = t / 2f64.powi(s);
    let mut x = [[0.0; N]; N];
    for (xi, ai) in x.iter_mut().zip(a) {
        for (xij, aij) in xi.iter_mut().zip(ai) {
            *xij = aij * h;
        }
    }
    let mut sum = [[0.0; N]; N];
    let mut term = [[0.0; N]; N];
    for i in 0..N {
        sum[i][i] = 1.0;
        term[i][i] = 1.0;
    }
    for k in 1..=18 {
        term = mat_mul(&term, &x);
        for (ti, si) in term.iter_mut().zip(sum.iter_mut()) {
            for (tij, sij) in ti.iter_mut().zip(si.iter_mut()) {
                *tij /= k as f64;
                *sij += *tij;
            }
        }
    }
    for _ in 0..s {
        sum = mat_mul(&sum, &sum);
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_exponential_of_a_rotation_and_decay() {
        // A = [[0, 1], [−ω², 0]] ⊕ [−λ] has exp(At) = rotation and e^{−λt}.
        let w = 3.0;
        let mut a = [[0.0; 5]; 5];
        a[0][1] = 1.0;
        a[1][0] = -w * w;
        a[2][2] = -50.0;
        let e = expm(&a, 2.0);
        assert!((e[0][0] - (2.0 * w).cos()).abs() < 1e-13);
        assert!((e[0][1] - (2.0 * w).sin() / w).abs() < 1e-13);
        assert!((e[2][2] - (-100.0f64).exp()).abs() < 1e-50);
        assert!((e[3][3] - 1.0).abs() < 1e-15);
    }
}
