//! Statistics of sampled signals: standard deviation, normalised errors, the cross-correlation
//! delay, the spectrum and the RMS above a frequency, and reading result columns from a CSV.

use anyhow::{Context, Result, bail};
use marths_control::kernels::dot_lanes8 as dot;
use std::collections::HashMap;
use std::path::Path;

/// Largest lag (samples) searched by the cross-correlation delay (1 s at 1024 Hz).
pub const MAX_LAG_SAMPLES: usize = 1024;

/// Sample standard deviation (N - 1).
pub fn std(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `100 std(a - b) / std(b)`.
pub fn normalised_rms_error(a: &[f64], b: &[f64]) -> f64 {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    100.0 * std(&d) / std(b)
}

/// `100 max|a - b| / max|b|`.
pub fn normalised_peak_error(a: &[f64], b: &[f64]) -> f64 {
    let d = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    100.0 * d / max_abs(b)
}

/// Lag (samples) maximising `c(m) = sum_n y(n + m) x(n)`, |m| <= max_lag: positive when `y` lags `x`
/// (MATLAB's `xcorr(y, x)`, no mean removal, no normalisation). Ties go to the smallest |m|
/// (and -m before m).
///
/// The result is that of evaluating every c(m) exactly (`dot`) and keeping the first maximum in
/// the order 0, -1, 1, -2, 2, ... For long signals the lags are screened first: every c(m) is
/// computed at once by FFT (error about 1e-14 of |x| |y|), and only the lags whose FFT value is
/// within 1e-9 |x| |y| of the largest are evaluated exactly. A lag outside that window has an
/// exact value below the maximum (the window is 1e4 times the FFT's error), so the answer is the
/// same lag, at O(n log n) instead of O(n max_lag).
pub fn xcorr_lag(x: &[f64], y: &[f64], max_lag: usize) -> i64 {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &y[..n]);
    let max_lag = max_lag.min(n.saturating_sub(1));
    let exact = |m: i64| -> f64 {
        if m >= 0 {
            let m = m as usize;
            dot(&x[..n - m], &y[m..n])
        } else {
            let m = (-m) as usize;
            dot(&x[m..n], &y[..n - m])
        }
    };
    let order = |m: i64| -> [i64; 2] { [-m, m] };
    let lags = std::iter::once(0).chain((1..=max_lag as i64).flat_map(order));
    const SCREEN_ABOVE: usize = 1 << 21;
    const MAX_CANDIDATES: usize = 64;
    if n * (2 * max_lag + 1) >= SCREEN_ABOVE {
        let approx = fft_correlation(x, y, max_lag);
        let at = |m: i64| approx[m.rem_euclid(approx.len() as i64) as usize];
        let largest = lags.clone().map(at).fold(f64::NEG_INFINITY, f64::max);
        let window = 1e-9 * (dot(x, x) * dot(y, y)).sqrt();
        let candidates: Vec<i64> = lags
            .clone()
            .filter(|&m| at(m) >= largest - window)
            .collect();
        if largest.is_finite() && candidates.len() <= MAX_CANDIDATES {
            return first_maximum(candidates.into_iter(), exact);
        }
    }
    first_maximum(lags, exact)
}

/// The first lag (in iteration order) with the largest `value`.
fn first_maximum(lags: impl Iterator<Item = i64>, value: impl Fn(i64) -> f64) -> i64 {
    let mut best = (f64::NEG_INFINITY, 0i64);
    for m in lags {
        let c = value(m);
        if c > best.0 {
            best = (c, m);
        }
    }
    best.1
}

/// c(m) = sum_n y(n + m) x(n) for |m| <= max_lag by FFT (index m, or len + m for m < 0), with
/// zero padding so that no lag wraps around.
fn fft_correlation(x: &[f64], y: &[f64], max_lag: usize) -> Vec<f64> {
    let size = (x.len() + max_lag + 1).next_power_of_two();
    // Both real signals in one complex transform: z = x + i y, so Z(k) = X(k) + i Y(k) with
    // X(k) = (Z(k) + conj Z(-k)) / 2 and Y(k) = (Z(k) - conj Z(-k)) / 2i.
    let mut z = vec![(0.0, 0.0); size];
    for (zk, &xk) in z.iter_mut().zip(x) {
        zk.0 = xk;
    }
    for (zk, &yk) in z.iter_mut().zip(y) {
        zk.1 = yk;
    }
    let twiddles = twiddles(size);
    fft(&mut z, &twiddles, false);
    // C = conj(X) Y  <->  c(m) = sum_n x(n) y(n + m)
    let mut c: Vec<(f64, f64)> = (0..size)
        .map(|k| {
            let (a, b) = z[k];
            let (p, q) = z[(size - k) % size];
            let (xr, xi) = (0.5 * (a + p), 0.5 * (b - q));
            let (yr, yi) = (0.5 * (b + q), 0.5 * (p - a));
            (xr * yr + xi * yi, xr * yi - xi * yr)
        })
        .collect();
    fft(&mut c, &twiddles, true);
    c.iter().map(|c| c.0 / size as f64).collect()
}

/// exp(-2 pi i k / n) for k < n / 2, as (cos, sin): the forward transform's twiddle factors.
fn twiddles(n: usize) -> Vec<(f64, f64)> {
    (0..n / 2)
        .map(|k| {
            let (s, c) = (-2.0 * std::f64::consts::PI * k as f64 / n as f64).sin_cos();
            (c, s)
        })
        .collect()
}

/// In-place radix-2 FFT of a power-of-two length with the [`twiddles`] of that length
/// (`inverse`: the unscaled inverse transform, with the conjugate twiddles).
fn fft(a: &mut [(f64, f64)], twiddles: &[(f64, f64)], inverse: bool) {
    let n = a.len();
    debug_assert!(n.is_power_of_two() && twiddles.len() == n / 2);
    let bits = n.trailing_zeros();
    for i in 0..n {
        let j = i.reverse_bits() >> (usize::BITS - bits);
        if i < j {
            a.swap(i, j);
        }
    }
    let sign = if inverse { -1.0 } else { 1.0 };
    let mut len = 2;
    while len <= n {
        let stride = n / len;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (wr, wi) = twiddles[k * stride];
                let w = (wr, sign * wi);
                let (u, v) = (a[start + k], a[start + k + len / 2]);
                let t = (v.0 * w.0 - v.1 * w.1, v.0 * w.1 + v.1 * w.0);
                a[start + k] = (u.0 + t.0, u.1 + t.1);
                a[start + k + len / 2] = (u.0 - t.0, u.1 - t.1);
            }
        }
        len *= 2;
    }
}

/// The delay criterion J1 (ms) of `measured` against `target`.
pub fn delay_ms(target: &[f64], measured: &[f64], fs_hz: f64) -> f64 {
    xcorr_lag(target, measured, MAX_LAG_SAMPLES) as f64 * 1000.0 / fs_hz
}

/// Reads a results CSV (header `time,instance.variable,...`) into columns by name.
pub fn read_csv_columns(path: &Path) -> Result<HashMap<String, Vec<f64>>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header = lines
        .next()
        .with_context(|| format!("{}: empty file", path.display()))?;
    let names: Vec<String> = header
        .split(',')
        .map(|s| s.trim().trim_matches('"').to_string())
        .collect();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for (i, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != names.len() {
            bail!(
                "{}:{}: {} fields, the header has {}",
                path.display(),
                i + 2,
                fields.len(),
                names.len()
            );
        }
        for (j, f) in fields.iter().enumerate() {
            let v: f64 = f.trim().parse().with_context(|| {
                format!(
                    "{}:{}: column '{}': '{}' is not a number",
                    path.display(),
                    i + 2,
                    names[j],
                    f.trim()
                )
            })?;
            cols[j].push(v);
        }
    }
    Ok(names.into_iter().zip(cols).collect())
}

/// The discrete Fourier transform `X_k = sum_n x_n e^{-2 pi i k n / N}` of `x` (length a power
/// of two), as (re, im) pairs.
pub fn spectrum(x: &[f64]) -> Vec<(f64, f64)> {
    assert!(
        x.len().is_power_of_two(),
        "spectrum: length {} is not a power of two",
        x.len()
    );
    let mut a: Vec<(f64, f64)> = x.iter().map(|&v| (v, 0.0)).collect();
    fft(&mut a, &twiddles(x.len()), false);
    a
}

/// RMS of the part of `x` above `fc_hz` (sampled at `fs_hz`): the mean-free signal zero-padded
/// to a power of two, its spectrum's energy above `fc_hz` by Parseval, per sample of `x`.
pub fn rms_above(x: &[f64], fs_hz: f64, fc_hz: f64) -> f64 {
    let n = x.len();
    if n < 2 {
        return 0.0;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let m = n.next_power_of_two();
    let mut a: Vec<(f64, f64)> = x.iter().map(|v| (v - mean, 0.0)).collect();
    a.resize(m, (0.0, 0.0));
    fft(&mut a, &twiddles(m), false);
    let energy: f64 = (1..=m / 2)
        .filter(|&k| k as f64 * fs_hz / m as f64 > fc_hz)
        .map(|k| {
            let e = a[k].0 * a[k].0 + a[k].1 * a[k].1;
            if k == m / 2 { e } else { 2.0 * e }
        })
        .sum();
    (energy / m as f64 / n as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic pseudo-random numbers in [-0.5, 0.5) (xorshift64).
    fn xorshift() -> impl FnMut() -> f64 {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    #[test]
    fn the_packed_fft_correlation_equals_the_direct_sums() {
        let mut next = xorshift();
        let x: Vec<f64> = (0..777).map(|_| next()).collect();
        let y: Vec<f64> = (0..777).map(|_| next() + 3.0).collect();
        let max_lag = 40;
        let c = fft_correlation(&x, &y, max_lag);
        let scale = (dot(&x, &x) * dot(&y, &y)).sqrt();
        for m in -(max_lag as i64)..=max_lag as i64 {
            let direct: f64 = (0..x.len() as i64)
                .filter(|k| (0..y.len() as i64).contains(&(k + m)))
                .map(|k| x[k as usize] * y[(k + m) as usize])
                .sum();
            let fast = c[m.rem_euclid(c.len() as i64) as usize];
            assert!(
                (fast - direct).abs() <= 1e-12 * scale,
                "lag {m}: {fast} vs {direct}"
            );
        }
    }

    #[test]
    fn the_vectorised_correlation_picks_the_naive_lag_and_both_kernels_agree() {
        // Deterministic pseudo-random signals (xorshift), y = x delayed by d plus a small disturbance.
        let mut next = xorshift();
        let n = 3001;
        let x: Vec<f64> = (0..n).map(|_| next()).collect();
        for d in [-37i64, 0, 5, 250] {
            let y: Vec<f64> = (0..n as i64)
                .map(|k| x[(k - d).rem_euclid(n as i64) as usize] + 0.01 * next())
                .collect();
            let naive = (-300i64..=300)
                .map(|m| {
                    let c: f64 = (0..n as i64)
                        .filter(|k| (0..n as i64).contains(&(k + m)))
                        .map(|k| y[(k + m) as usize] * x[k as usize])
                        .sum();
                    (c, m)
                })
                .fold((f64::NEG_INFINITY, 0i64), |b, c| {
                    if c.0 > b.0 || (c.0 == b.0 && c.1.abs() < b.1.abs()) {
                        c
                    } else {
                        b
                    }
                });
            assert_eq!(xcorr_lag(&x, &y, 300), naive.1, "delay {d}");
            assert_eq!(naive.1, d);
        }
        for len in [0, 1, 7, 8, 9, 100, 1001] {
            let (a, b) = (&x[..len], &x[1..len + 1]);
            let plain: f64 = a.iter().zip(b).map(|(p, q)| p * q).sum();
            assert!(
                (dot(a, b) - plain).abs() <= 1e-12 * (1.0 + plain.abs()),
                "length {len}"
            );
        }
    }

    #[test]
    fn the_fft_screen_finds_the_lag_of_the_exact_search() {
        // Long signals (screened by FFT) against the exact search over every lag: broadband
        // noise with delays both ways, a pure tone (a flat, periodic correlation), a constant
        // (every lag nearly equal), zeros, and an El Centro-like chirp.
        let mut noise = xorshift();
        let n = 5000;
        let base: Vec<f64> = (0..n).map(|_| noise()).collect();
        let mut shifted = |d: i64| -> Vec<f64> {
            (0..n as i64)
                .map(|k| base.get((k - d) as usize).copied().unwrap_or(0.0) + 0.01 * noise())
                .collect()
        };
        let mut cases: Vec<(Vec<f64>, Vec<f64>)> = [-37i64, -1, 0, 2, 500]
            .iter()
            .map(|&d| (base.clone(), shifted(d)))
            .collect();
        let tone: Vec<f64> = (0..n).map(|k| (k as f64 * 0.05).sin()).collect();
        cases.push((tone.clone(), tone.iter().map(|v| 0.9 * v).collect()));
        cases.push((vec![1.0; n], vec![2.0; n]));
        cases.push((vec![0.0; n], vec![0.0; n]));
        let chirp: Vec<f64> = (0..n)
            .map(|k| (1e-5 * (k * k) as f64).sin() * (-(k as f64) / 3000.0).exp())
            .collect();
        cases.push((
            chirp.clone(),
            chirp[3..].iter().chain([0.0; 3].iter()).copied().collect(),
        ));
        for (i, (x, y)) in cases.iter().enumerate() {
            let exact = first_maximum(
                std::iter::once(0).chain((1..=1024i64).flat_map(|m| [-m, m])),
                |m| {
                    if m >= 0 {
                        dot(&x[..n - m as usize], &y[m as usize..])
                    } else {
                        dot(&x[(-m) as usize..], &y[..n - (-m) as usize])
                    }
                },
            );
            assert!(n * 2049 >= 1 << 21, "the case must be screened");
            assert_eq!(xcorr_lag(x, y, 1024), exact, "case {i}");
        }
    }

    #[test]
    fn delay_of_a_shifted_signal() {
        // A broadband test signal (xorshift noise): a clear correlation peak at the true lag.
        let mut state = 0x2545F4914F6CDD1Du64;
        let x: Vec<f64> = (0..4000)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        for d in [-7i64, 0, 3, 40] {
            let y: Vec<f64> = (0..4000i64)
                .map(|k| {
                    if k - d >= 0 && k - d < 4000 {
                        x[(k - d) as usize]
                    } else {
                        0.0
                    }
                })
                .collect();
            assert_eq!(xcorr_lag(&x, &y, 100), d);
            assert!((delay_ms(&x, &y, 1024.0) - d as f64 * 1000.0 / 1024.0).abs() < 1e-12);
        }
    }

    #[test]
    fn error_norms_by_hand() {
        let b = [1.0, -1.0, 2.0, -2.0];
        let a = [1.1, -0.9, 2.1, -1.9];
        // a - b is constant 0.1: zero standard deviation; peak error 0.1 / 2.
        assert!(normalised_rms_error(&a, &b).abs() < 1e-12);
        assert!((normalised_peak_error(&a, &b) - 5.0).abs() < 1e-12);
        // std with N - 1: [1, 2, 3, 4] -> sqrt(5/3)
        assert!((std(&[1.0, 2.0, 3.0, 4.0]) - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
    }
}

#[cfg(test)]
mod spectrum_tests {
    use super::*;

    #[test]
    fn rms_above_splits_two_tones() {
        // 5 Hz of amplitude 2 plus 300 Hz of amplitude 0.5 at 1024 Hz: RMS above 100 Hz is
        // 0.5 / sqrt(2) (up to the leakage of zero padding, well under 1 %).
        let fs = 1024.0;
        let x: Vec<f64> = (0..20000)
            .map(|k| {
                let t = k as f64 / fs;
                1.0 + 2.0 * (2.0 * std::f64::consts::PI * 5.0 * t).sin()
                    + 0.5 * (2.0 * std::f64::consts::PI * 300.0 * t).sin()
            })
            .collect();
        let hf = rms_above(&x, fs, 100.0);
        assert!((hf - 0.5 / 2f64.sqrt()).abs() < 0.01 * 0.5, "{hf}");
        let all = rms_above(&x, fs, 0.0);
        let want = (2.0f64 * 2.0 / 2.0 + 0.25 / 2.0).sqrt();
        assert!((all - want).abs() < 0.01 * want, "{all} vs {want}");
    }
}
