//! Time- and frequency-domain analysis: step responses, settling time, delay versus frequency.

use crate::discretize::{Method, c2d};
use crate::ss::FrequencyEvaluator;
use crate::{C64, ControlError, Result, StateSpace};

/// Step response of a continuous system to a unit step on input `input`, sampled every `h`
/// seconds up to `t_end` (exact: zero-order-hold discretisation of a step is exact).
/// Returns `(t, y)` with `y[i][k]` the output i at `t[k]`.
pub fn step_response(
    sys: &StateSpace,
    input: usize,
    t_end: f64,
    h: f64,
) -> Result<(Vec<f64>, Vec<Vec<f64>>)> {
    if input >= sys.ninputs() {
        return Err(ControlError::Dimension(format!(
            "step input {input} of {}",
            sys.ninputs()
        )));
    }
    let d = match sys.dt {
        None => c2d(sys, h, Method::Zoh)?,
        Some(dt) if (dt - h).abs() <= 1e-12 * dt => sys.clone(),
        Some(_) => {
            return Err(ControlError::InvalidParameter(
                "discrete step response at another sample time".into(),
            ));
        }
    };
    let steps = (t_end / h).round() as usize + 1;
    let (n, p) = (d.nstates(), d.noutputs());
    let b = d.b.column(input).into_owned();
    let dcol = d.d.column(input).into_owned();
    let mut x = nalgebra::DVector::zeros(n);
    let mut y = vec![Vec::with_capacity(steps); p];
    let mut t = Vec::with_capacity(steps);
    for k in 0..steps {
        t.push(k as f64 * h);
        let yk = &d.c * &x + &dcol;
        for i in 0..p {
            y[i].push(yk[i]);
        }
        x = &d.a * &x + &b;
    }
    Ok((t, y))
}

/// Settling time: the time after which `|y - y_final| <= band * |y_final|` holds for good, with
/// linear interpolation of the last crossing. `None` if the response never settles in the window.
pub fn settling_time(t: &[f64], y: &[f64], y_final: f64, band: f64) -> Option<f64> {
    let tol = band * y_final.abs();
    let outside = |v: f64| (v - y_final).abs() > tol;
    let last = y.iter().rposition(|&v| outside(v));
    match last {
        None => Some(t[0]),
        Some(k) if k + 1 >= y.len() => None,
        Some(k) => {
            // |y - y_f| crosses tol between k and k+1
            let (e0, e1) = ((y[k] - y_final).abs(), (y[k + 1] - y_final).abs());
            let frac = if e0 != e1 {
                ((e0 - tol) / (e0 - e1)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            Some(t[k] + frac * (t[k + 1] - t[k]))
        }
    }
}

/// Phase delay `-phase(H_ij(jw)) / w` (seconds) on a frequency grid (rad/s, increasing, > 0),
/// with the phase unwrapped along the grid from its low-frequency end.
pub fn phase_delay(sys: &StateSpace, i: usize, j: usize, grid: &[f64]) -> Vec<f64> {
    let fe = FrequencyEvaluator::new(sys);
    let h: Vec<C64> = grid.iter().map(|&w| fe.freqresp(w)[(i, j)]).collect();
    unwrapped_delay(&h, grid)
}

/// Phase delays of every diagonal channel `H_ii`, one frequency response per grid point.
pub fn diagonal_phase_delays(sys: &StateSpace, grid: &[f64]) -> Vec<Vec<f64>> {
    let fe = FrequencyEvaluator::new(sys);
    let n = sys.ninputs().min(sys.noutputs());
    let mut h = vec![Vec::with_capacity(grid.len()); n];
    for &w in grid {
        let g = fe.freqresp(w);
        for (i, hi) in h.iter_mut().enumerate() {
            hi.push(g[(i, i)]);
        }
    }
    h.iter().map(|hi| unwrapped_delay(hi, grid)).collect()
}

fn unwrapped_delay(h: &[C64], grid: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(grid.len());
    let mut prev = 0.0;
    let mut offset = 0.0;
    for (k, (&w, hk)) in grid.iter().zip(h).enumerate() {
        let mut ph = hk.arg() + offset;
        if k > 0 {
            while ph - prev > std::f64::consts::PI {
                ph -= 2.0 * std::f64::consts::PI;
                offset -= 2.0 * std::f64::consts::PI;
            }
            while ph - prev < -std::f64::consts::PI {
                ph += 2.0 * std::f64::consts::PI;
                offset += 2.0 * std::f64::consts::PI;
            }
        }
        prev = ph;
        out.push(-ph / w);
    }
    out
}

/// The uniform grid `w_k = band * k / n`, k = 1..=n.
pub fn linear_grid(band: f64, n: usize) -> Vec<f64> {
    (1..=n).map(|k| band * k as f64 / n as f64).collect()
}

/// Mean, minimum and maximum of a slice.
pub fn mean_min_max(v: &[f64]) -> (f64, f64, f64) {
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let min = v.iter().copied().fold(f64::INFINITY, f64::min);
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (mean, min, max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Zpk;

    #[test]
    fn first_order_settling_and_delay() {
        // 1/(tau s + 1): 2 % settling at tau ln 50; phase delay atan(w tau)/w -> tau at low frequency.
        let tau = 0.05;
        let sys = Zpk::real(&[], &[-1.0 / tau], 1.0 / tau).to_ss().unwrap();
        let (t, y) = step_response(&sys, 0, 1.0, 1e-5).unwrap();
        let ts = settling_time(&t, &y[0], 1.0, 0.02).unwrap();
        assert!((ts - tau * 50f64.ln()).abs() < 1e-6, "{ts}");
        let grid = linear_grid(100.0, 100);
        let d = phase_delay(&sys, 0, 0, &grid);
        for (w, dk) in grid.iter().zip(&d) {
            assert!((dk - (w * tau).atan() / w).abs() < 1e-12);
        }
    }

    #[test]
    fn unwrapping_keeps_pure_delay_linear() {
        // A sixth-order lag accumulates more than pi of phase: the unwrapped delay stays continuous.
        let sys = Zpk::real(&[], &[-10.0; 6], 1e6).to_ss().unwrap();
        let grid = linear_grid(200.0, 400);
        let d = phase_delay(&sys, 0, 0, &grid);
        for (w, dk) in grid.iter().zip(&d) {
            assert!((dk - 6.0 * (w / 10.0).atan() / w).abs() < 1e-10);
        }
    }
}
