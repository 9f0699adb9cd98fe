//! The fixed-order dot and matrix-vector products that the runtimes, the models and the metrics
//! are built on.
//!
//! Contract, for every kernel here: the order of every addition is fixed by the kernel and written
//! in its documentation, and no multiply-add is fused, so the same inputs give the same bits
//! whether or not the compiler vectorises the loop, on every target, and whichever path (say,
//! AVX) a run dispatches to. The tests below check each kernel against its order written out as
//! plain scalar code, bit for bit.

/// `a . b` over a fixed width, in order: `((a0 b0 + a1 b1) + a2 b2) + ...`.
#[inline(always)]
pub fn dot_in_order<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    let mut sum = a[0] * b[0];
    for k in 1..N {
        sum += a[k] * b[k];
    }
    sum
}

/// `a . b` in four interleaved partial sums over the first `4 floor(n / 4)` elements, reduced as
/// `(s0 + s1) + (s2 + s3)`, then the remaining products added one by one (`b` may be longer than
/// `a`; its extra elements are ignored).
pub fn dot_lanes4(a: &[f64], b: &[f64]) -> f64 {
    let mut lanes = [0.0; 4];
    let (a4, a_rest) = a.split_at(a.len() / 4 * 4);
    let (b4, b_rest) = b.split_at(a4.len());
    for (a, b) in a4.chunks_exact(4).zip(b4.chunks_exact(4)) {
        for k in 0..4 {
            lanes[k] += a[k] * b[k];
        }
    }
    let mut sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    for (a, b) in a_rest.iter().zip(b_rest) {
        sum += a * b;
    }
    sum
}

/// `a . b` over the shorter of the two in eight interleaved partial sums, reduced as
/// `((s0 + s4) + (s1 + s5)) + ((s2 + s6) + (s3 + s7))`, plus the sum of the remaining products
/// (`Iterator::sum`, in order); on x86-64 with AVX the same operations compiled for AVX.
pub fn dot_lanes8(a: &[f64], b: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: AVX is present (detected on the line above).
        return unsafe { dot_lanes8_avx(a, b) };
    }
    dot_lanes8_portable(a, b)
}

/// [`dot_lanes8_portable`] compiled for AVX: the same operations in the same order, so the same sum.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn dot_lanes8_avx(a: &[f64], b: &[f64]) -> f64 {
    dot_lanes8_portable(a, b)
}

#[inline(always)]
fn dot_lanes8_portable(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (pa, pb) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += pa[i] * pb[i];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(p, q)| p * q).sum();
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// `a x + y0` (`a x` without `y0`) for a column-major `R x C` matrix `a` (`C >= 1`), in the order
/// of nalgebra's `gemv` with factor 1 (and `beta` 1 with `y0`, 0 without): the first column's
/// products (added to `y0`), then each further column's added to the running sum, element by
/// element. In fixed-size arrays that the compiler unrolls.
///
/// # Panics
/// If `a` does not hold `R * C` elements.
pub fn gemv_columns<const R: usize, const C: usize>(
    a: &[f64],
    x: &[f64; C],
    y0: Option<[f64; R]>,
) -> [f64; R] {
    assert_eq!(a.len(), R * C);
    let column = |j: usize| -> &[f64; R] { a[R * j..R * (j + 1)].try_into().expect("R rows") };
    let add_column = |y: &mut [f64; R], j: usize| {
        for (yi, ci) in y.iter_mut().zip(column(j)) {
            *yi += ci * x[j];
        }
    };
    let mut y = match y0 {
        None => std::array::from_fn(|i| column(0)[i] * x[0]),
        Some(mut y) => {
            add_column(&mut y, 0);
            y
        }
    };
    for j in 1..C {
        add_column(&mut y, j);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform numbers in [-0.5, 0.5) of widely varying scale (xorshift).
    fn numbers(n: usize, mut seed: u64) -> Vec<f64> {
        (0..n)
            .map(|k| {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                let x = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                x * 10f64.powi((k % 7) as i32 - 3)
            })
            .collect()
    }

    #[test]
    fn every_kernel_gives_the_bits_of_its_order_written_out() {
        let a = numbers(1040, 0x2545_F491_4F6C_DD1D);
        let b = numbers(1040, 0x9E37_79B9_7F4A_7C15);
        for len in (0..40).chain([63, 64, 65, 1001, 1033]) {
            let (a, b) = (&a[..len], &b[..len]);
            let p = |k: usize| a[k] * b[k];

            let mut lanes = [0.0; 4];
            let whole = len / 4 * 4;
            for k in 0..whole {
                lanes[k % 4] += p(k);
            }
            let mut four = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
            for k in whole..len {
                four += p(k);
            }
            assert_eq!(dot_lanes4(a, b).to_bits(), four.to_bits(), "4 lanes, {len}");

            let mut lanes = [0.0; 8];
            let whole = len / 8 * 8;
            for k in 0..whole {
                lanes[k % 8] += p(k);
            }
            let tail: f64 = (whole..len).map(p).sum();
            let eight = ((lanes[0] + lanes[4]) + (lanes[1] + lanes[5]))
                + ((lanes[2] + lanes[6]) + (lanes[3] + lanes[7]))
                + tail;
            assert_eq!(
                dot_lanes8(a, b).to_bits(),
                eight.to_bits(),
                "8 lanes, {len}"
            );
            assert_eq!(
                dot_lanes8_portable(a, b).to_bits(),
                eight.to_bits(),
                "8 lanes without AVX, {len}"
            );
        }

        let (a4, b4): ([f64; 4], [f64; 4]) =
            (a[..4].try_into().unwrap(), b[..4].try_into().unwrap());
        let in_order = ((a4[0] * b4[0] + a4[1] * b4[1]) + a4[2] * b4[2]) + a4[3] * b4[3];
        assert_eq!(dot_in_order(&a4, &b4).to_bits(), in_order.to_bits());

        // gemv_columns against nalgebra's gemv, with and without y0.
        gemv_matches_nalgebra::<8, 8>(&a, &b);
        gemv_matches_nalgebra::<8, 2>(&a, &b);
        gemv_matches_nalgebra::<2, 8>(&a, &b);
    }

    /// [`gemv_columns`] for an `R x C` matrix from `a` and a vector from `b` gives the bits of
    /// nalgebra's `gemv`, with and without `y0`.
    fn gemv_matches_nalgebra<const R: usize, const C: usize>(a: &[f64], b: &[f64]) {
        let m = crate::Mat::from_column_slice(R, C, &a[..R * C]);
        let x: [f64; C] = b[..C].try_into().unwrap();
        let y0: [f64; R] = b[100..100 + R].try_into().unwrap();
        let xv = nalgebra::DVector::from_column_slice(&x);
        let mut plain = nalgebra::DVector::zeros(R);
        plain.gemv(1.0, &m, &xv, 0.0);
        let mut added = nalgebra::DVector::from_column_slice(&y0);
        added.gemv(1.0, &m, &xv, 1.0);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let ours = gemv_columns::<R, C>(m.as_slice(), &x, None);
        assert_eq!(bits(&ours), bits(plain.as_slice()), "{R} x {C}");
        let ours = gemv_columns::<R, C>(m.as_slice(), &x, Some(y0));
        assert_eq!(bits(&ours), bits(added.as_slice()), "{R} x {C} + y0");
    }
}
