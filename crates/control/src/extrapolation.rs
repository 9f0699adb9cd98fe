//! Polynomial extrapolation of a uniformly sampled signal: the Lagrange polynomial through the
//! last `order + 1` samples (Horiuchi et al. 1999; paper eq. 17 is the cubic case), or the
//! least-squares polynomial of the same order through a longer window (Savitzky and Golay 1964,
//! evaluated ahead of the window instead of at its centre; Wallace, Wagg and Neild 2005 fit
//! over a window for the same reason: bounded noise gain).
//!
//! Both are FIR predictors `d(t_i + eta dt) = sum_k c_k d_{i-k}` exact for polynomials up to
//! `order`. Of all such FIR predictors over `window` samples, the least-squares one has the
//! smallest white-noise gain `sum_k c_k^2` (it is the minimum-norm solution of the moment
//! conditions `sum_k c_k (-k)^j = eta^j`, j = 0..=order). Lagrange's is the only one with
//! `window = order + 1` and amplifies noise near the Nyquist frequency by `sum_k |c_k|` (274 for
//! the cubic at eta = 4.5); a window of 16 brings that to about 3.

/// Coefficients `c_k` (k = 0..=order) of the order-`order` Lagrange polynomial through the samples
/// `d_i, d_{i-1}, ..., d_{i-order}` evaluated `eta` samples ahead:
/// `d(t_i + eta dt) = sum_k c_k d_{i-k}`, with `c_k = prod_{j != k} (eta + j) / (j - k)`.
/// For order 3: `c_0 = 1 + 11/6 eta + eta^2 + eta^3/6`, `c_1 = -(3 eta + 5/2 eta^2 + eta^3/2)`,
/// `c_2 = 3/2 eta + 2 eta^2 + eta^3/2`, `c_3 = -(eta/3 + eta^2/2 + eta^3/6)` (paper eq. 17).
pub fn lagrange_coefficients(order: usize, eta: f64) -> Vec<f64> {
    (0..=order)
        .map(|k| {
            (0..=order)
                .filter(|&j| j != k)
                .map(|j| (eta + j as f64) / (j as f64 - k as f64))
                .product()
        })
        .collect()
}

/// Coefficients `c_0 ..= c_{window-1}` of the least-squares polynomial of order `order` through
/// the samples `d_i, ..., d_{i-window+1}`, evaluated `eta` samples ahead (the minimum-norm FIR
/// predictor exact for polynomials up to `order`, see the module notes). `window <= order + 1`
/// gives [`lagrange_coefficients`] (the same numbers: the fit then interpolates).
pub fn least_squares_coefficients(order: usize, window: usize, eta: f64) -> Vec<f64> {
    if window <= order + 1 {
        return lagrange_coefficients(order, eta);
    }
    // Times scaled by the window, t_k = -k / window, for a well-conditioned Vandermonde matrix:
    // c = V (V^T V)^-1 e = Q R^-T e with V = Q R and e_j = (eta / window)^j.
    let n = window as f64;
    let v = nalgebra::DMatrix::from_fn(window, order + 1, |k, j| (-(k as f64) / n).powi(j as i32));
    let e = nalgebra::DVector::from_fn(order + 1, |j, _| (eta / n).powi(j as i32));
    let qr = v.qr();
    let r = qr.r();
    let y = r
        .transpose()
        .solve_lower_triangular(&e)
        .expect("a Vandermonde matrix of distinct times has full column rank");
    (qr.q() * y).iter().copied().collect()
}

/// The gain `|sum_k c_k e^{-i w k}|` of a predictor with coefficients `c` (newest first) at the
/// normalised frequency `w` (rad/sample; pi is the Nyquist frequency).
pub fn predictor_gain(c: &[f64], w: f64) -> f64 {
    let (re, im) = c.iter().enumerate().fold((0.0, 0.0), |(re, im), (k, ck)| {
        let (s, co) = (w * k as f64).sin_cos();
        (re + ck * co, im - ck * s)
    });
    re.hypot(im)
}

/// Streaming extrapolator: push one sample per target period, read the prediction.
/// The history starts filled with the first sample pushed (no start-up transient from zeros).
#[derive(Debug, Clone, PartialEq)]
pub struct Extrapolator {
    coeffs: Vec<f64>,
    history: Vec<f64>, // history[0] = newest
    primed: bool,
}

impl Extrapolator {
    /// An extrapolator of polynomial order `order` (3 in RCHP, paper eq. 17) predicting `eta`
    /// samples ahead (eta = delay / target sample time, dimensionless, may be fractional); the
    /// history is empty until the first [`push`](Self::push).
    pub fn new(order: usize, eta: f64) -> Self {
        Self::with_coefficients(lagrange_coefficients(order, eta))
    }

    /// An extrapolator applying `coeffs` (newest sample first, at least one; from
    /// [`lagrange_coefficients`] or [`least_squares_coefficients`]).
    pub fn with_coefficients(coeffs: Vec<f64>) -> Self {
        assert!(!coeffs.is_empty(), "an extrapolator needs a coefficient");
        Self {
            history: vec![0.0; coeffs.len()],
            coeffs,
            primed: false,
        }
    }

    /// The coefficients it applies, newest sample first.
    pub fn coefficients(&self) -> &[f64] {
        &self.coeffs
    }

    /// The prediction if `sample` were the newest sample (does not change the state).
    pub fn predict(&self, sample: f64) -> f64 {
        if !self.primed {
            return sample; // constant history: the polynomial is the constant itself
        }
        let mut y = self.coeffs[0] * sample;
        for k in 1..self.coeffs.len() {
            y += self.coeffs[k] * self.history[k - 1];
        }
        y
    }

    /// Commits `sample` as the newest sample.
    pub fn push(&mut self, sample: f64) {
        if !self.primed {
            self.history.iter_mut().for_each(|h| *h = sample);
            self.primed = true;
        } else {
            self.history.rotate_right(1);
            self.history[0] = sample;
        }
    }

    /// Stored samples, newest first (for state serialisation).
    pub fn history(&self) -> (&[f64], bool) {
        (&self.history, self.primed)
    }

    /// Restores the stored samples.
    pub fn set_history(&mut self, history: &[f64], primed: bool) {
        self.history.copy_from_slice(history);
        self.primed = primed;
    }

    /// Forgets the history (back to the state of [`new`](Self::new): the next push fills it again).
    pub fn reset(&mut self) {
        self.history.iter_mut().for_each(|h| *h = 0.0);
        self.primed = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_matches_paper_eq_17() {
        for eta in [0.0, 1.0, 4.506, 5.581] {
            let c = lagrange_coefficients(3, eta);
            let e2 = eta * eta;
            let e3 = e2 * eta;
            let expected = [
                1.0 + 11.0 / 6.0 * eta + e2 + e3 / 6.0,
                -(3.0 * eta + 2.5 * e2 + 0.5 * e3),
                1.5 * eta + 2.0 * e2 + 0.5 * e3,
                -(eta / 3.0 + 0.5 * e2 + e3 / 6.0),
            ];
            for (a, b) in c.iter().zip(expected) {
                assert!(
                    (a - b).abs() < 1e-12 * b.abs().max(1.0),
                    "eta {eta}: {a} vs {b}"
                );
            }
            assert!(
                (c.iter().sum::<f64>() - 1.0).abs() < 1e-12,
                "coefficients sum to one"
            );
        }
    }

    #[test]
    fn reproduces_polynomials_of_its_order_exactly() {
        let p = |t: f64| 0.3 - 1.2 * t + 0.7 * t * t + 0.05 * t * t * t;
        for order in 1..=5 {
            let eta = 4.506;
            let mut ex = Extrapolator::new(order, eta);
            let q = |t: f64| {
                if order >= 3 {
                    p(t)
                } else {
                    0.3 - 1.2 * t + if order == 2 { 0.7 * t * t } else { 0.0 }
                }
            };
            for i in 0..10 {
                let t = i as f64;
                if i >= order {
                    let pred = ex.predict(q(t));
                    assert!(
                        (pred - q(t + eta)).abs() < 1e-9 * q(t + eta).abs().max(1.0),
                        "order {order}"
                    );
                }
                ex.push(q(t));
            }
        }
    }

    #[test]
    fn least_squares_is_exact_for_its_order_and_matches_lagrange_at_the_minimum_window() {
        for eta in [0.0, 1.0, 4.506, 5.581] {
            assert_eq!(
                least_squares_coefficients(3, 4, eta),
                lagrange_coefficients(3, eta)
            );
            for (order, window) in [(1, 8), (2, 12), (3, 16), (3, 33), (5, 24)] {
                let c = least_squares_coefficients(order, window, eta);
                assert_eq!(c.len(), window);
                // sum_k c_k (-k)^j = eta^j for j = 0..=order
                for j in 0..=order {
                    let m: f64 = c
                        .iter()
                        .enumerate()
                        .map(|(k, ck)| ck * (-(k as f64)).powi(j as i32))
                        .sum();
                    let want = eta.powi(j as i32);
                    assert!(
                        (m - want).abs() < 1e-9 * (window as f64).powi(j as i32),
                        "order {order} window {window} eta {eta} moment {j}: {m} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_longer_window_lowers_the_noise_gain_and_the_gain_at_nyquist() {
        let eta = 4.5;
        let norm = |c: &[f64]| c.iter().map(|x| x * x).sum::<f64>().sqrt();
        let lagrange = lagrange_coefficients(3, eta);
        let mut last = (
            norm(&lagrange),
            predictor_gain(&lagrange, std::f64::consts::PI),
        );
        // The cubic at eta = 4.5: Nyquist gain sum |c_k| = 274.
        assert!((last.1 - 274.0).abs() < 0.01, "{}", last.1);
        for window in [6, 8, 12, 16, 24, 32] {
            let c = least_squares_coefficients(3, window, eta);
            let now = (norm(&c), predictor_gain(&c, std::f64::consts::PI));
            assert!(
                now.0 < last.0,
                "window {window}: noise gain {now:?} vs {last:?}"
            );
            last = now;
        }
        assert!(last.1 < 1.0, "window 32: Nyquist gain {}", last.1);
    }
}
