//! Small dense symmetric positive definite systems in place: the contact
//! update's `m × m` capacitance matrix and multigrid's column blocks
//! through the wall. Row-major with a row stride, so a fixed-capacity
//! buffer holds a smaller matrix; nothing allocates.

use crate::Real;

/// Overwrites the leading `n × n` block of `a` (row stride `stride`) with
/// its lower Cholesky factor `L`; false if it is not positive definite.
pub fn cholesky(a: &mut [Real], n: usize, stride: usize) -> bool {
    let s = stride;
    for j in 0..n {
        let mut d = a[j * s + j];
        for k in 0..j {
            d -= a[j * s + k] * a[j * s + k];
        }
        if !(d > 0.0) || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        a[j * s + j] = d;
        for i in j + 1..n {
            let mut v = a[i * s + j];
            for k in 0..j {
                v -= a[i * s + k] * a[j * s + k];
            }
            a[i * s + j] = v / d;
        }
    }
    true
}

/// Solves `L Lᵀ t = t` in place with the factor from [`cholesky`];
/// `t[k · step]` is the k-th entry (a column of a row-major matrix when
/// `step` is its stride).
pub fn solve(l: &[Real], n: usize, stride: usize, t: &mut [Real], step: usize) {
    let s = stride;
    for i in 0..n {
        let mut v = t[i * step];
        for k in 0..i {
            v -= l[i * s + k] * t[k * step];
        }
        t[i * step] = v / l[i * s + i];
    }
    for i in (0..n).rev() {
        let mut v = t[i * step];
        for k in i + 1..n {
            v -= l[k * s + i] * t[k * step];
        }
        t[i * step] = v / l[i * s + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factors_and_solves_a_strided_block_and_refuses_an_indefinite_one() {
        // The leading 3 × 3 of a 4-stride buffer: [[4, 2, 0], [2, 5, 1],
        // [0, 1, 3]] (SPD), the rest garbage that must not be read.
        let mut a = [
            4.0, 2.0, 0.0, 99.0, 2.0, 5.0, 1.0, 99.0, 0.0, 1.0, 3.0, 99.0, 99.0, 99.0, 99.0, 99.0,
        ];
        let m = a;
        assert!(cholesky(&mut a, 3, 4));
        let x = [1.0, -2.0, 0.5];
        let mut t = [0.0; 3];
        for i in 0..3 {
            t[i] = (0..3).map(|k| m[i * 4 + k] * x[k]).sum();
        }
        solve(&a, 3, 4, &mut t, 1);
        // Condition ~4: round-off only.
        for i in 0..3 {
            assert!((t[i] - x[i]).abs() < 1e-14, "{t:?}");
        }
        // A column of a row-major 3 × 2 matrix (step 2).
        let mut cols = [0.0; 6];
        for i in 0..3 {
            cols[i * 2 + 1] = (0..3).map(|k| m[i * 4 + k] * x[k]).sum();
        }
        solve(&a, 3, 4, &mut cols[1..], 2);
        for i in 0..3 {
            assert!((cols[1 + i * 2] - x[i]).abs() < 1e-14 && cols[i * 2] == 0.0);
        }
        let mut bad = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut bad, 2, 2));
    }
}
