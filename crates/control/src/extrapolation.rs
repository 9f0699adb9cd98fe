//! Polynomial (Lagrange) extrapolation of a uniformly sampled signal (Horiuchi et al. 1999; paper
//! eq. 17 is the cubic case).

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
        Self {
            coeffs: lagrange_coefficients(order, eta),
            history: vec![0.0; order + 1],
            primed: false,
        }
    }

    /// The Lagrange coefficients `c_0 ..= c_order` it applies, newest sample first (see
    /// [`lagrange_coefficients`]).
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
}
