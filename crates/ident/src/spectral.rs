//! Welch-averaged cross spectra and the H1 frequency-response estimate, with coherence.
//!
//! The conventions are those of scipy.signal's `csd`, `welch` and `coherence` with their
//! defaults, so that the numbers can be checked against them: a periodic Hann window of
//! `nperseg` samples, `noverlap = nperseg / 2`, segments `x[k step .. k step + nperseg]`
//! (`step = nperseg - noverlap`, as many as fit, no padding), `detrend = 'constant'` (each
//! segment's mean removed before windowing), one-sided density scaling
//! `2 conj(X) Y / (fs sum w^2)` (the factor 2 off DC and Nyquist), mean over segments. Only the
//! bins in the requested band are computed.
//!
//! With `S_uu[j][k] = csd(u_k, u_j)` (= E[U_j conj(U_k)]) and `S_yu[i][j] = csd(u_j, y_i)`
//! (= E[Y_i conj(U_j)]), `Y = H U` gives the H1 estimate `H = S_yu S_uu^-1` at every bin
//! (Bendat and Piersol, "Random Data", 4th ed., 2010, section 7.2 for the multiple-input case).
//! The ordinary coherence of output i and input j is `|S_yu[i][j]|^2 / (S_uu[j][j] S_yy[i])`
//! (scipy's `coherence(u_j, y_i)`); the multiple coherence of output i is
//! `(H S_uy)[i][i] / S_yy[i]`, the share of its power that the inputs explain linearly.

use crate::{C64, Result, ident_err};
use nalgebra::DMatrix;

/// A complex matrix.
pub type CMat = DMatrix<C64>;

/// The frequency-response estimate at the bins of a band.
#[derive(Debug, Clone)]
pub struct FrfEstimate {
    /// Segment length (samples).
    pub nperseg: usize,
    /// Number of averaged segments.
    pub segments: usize,
    /// Sample time, s.
    pub sample_time: f64,
    /// The bins k (frequency k / (nperseg dt)).
    pub bins: Vec<usize>,
    /// Their frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// Input cross-spectral matrices S_uu (n x n) per bin, units^2/Hz.
    pub suu: Vec<CMat>,
    /// Output-input cross spectra S_yu (p x n) per bin.
    pub syu: Vec<CMat>,
    /// Output auto spectra S_yy[i] per bin.
    pub syy: Vec<Vec<f64>>,
    /// The H1 estimate H (p x n) per bin.
    pub h: Vec<CMat>,
    /// Ordinary coherence (p x n, real) per bin.
    pub coherence: Vec<Vec<Vec<f64>>>,
    /// Multiple coherence per output per bin.
    pub multiple_coherence: Vec<Vec<f64>>,
    /// 2-norm condition number of S_uu per bin.
    pub condition: Vec<f64>,
}

/// The periodic Hann window of `n` samples (scipy's `get_window('hann', n)`).
pub fn hann(n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| 0.5 - 0.5 * (std::f64::consts::TAU * k as f64 / n as f64).cos())
        .collect()
}

/// Number of Welch segments of `nperseg` samples (50 % overlap) in `len` samples.
pub fn segment_count(len: usize, nperseg: usize) -> usize {
    let step = nperseg - nperseg / 2;
    if len < nperseg {
        0
    } else {
        (len - nperseg) / step + 1
    }
}

/// In-place iterative radix-2 FFT (`x.len()` a power of two), `X_k = sum x_n e^{-j 2 pi k n / N}`.
fn fft(x: &mut [C64], twiddle: &[C64]) {
    let n = x.len();
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            x.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let stride = n / len;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let w = twiddle[k * stride];
                let a = x[start + k];
                let b = x[start + k + len / 2] * w;
                x[start + k] = a + b;
                x[start + k + len / 2] = a - b;
            }
        }
        len <<= 1;
    }
}

/// The DFT of one windowed, mean-removed segment at `bins`.
struct SegmentDft {
    nperseg: usize,
    window: Vec<f64>,
    /// e^{-j 2 pi m / N}, m = 0 .. N-1.
    twiddle: Vec<C64>,
}

impl SegmentDft {
    fn new(nperseg: usize) -> Self {
        let twiddle = (0..nperseg)
            .map(|m| {
                let a = -std::f64::consts::TAU * m as f64 / nperseg as f64;
                C64::new(a.cos(), a.sin())
            })
            .collect();
        Self {
            nperseg,
            window: hann(nperseg),
            twiddle,
        }
    }

    fn at(&self, seg: &[f64], bins: &[usize]) -> Vec<C64> {
        let n = self.nperseg;
        let mean = seg.iter().sum::<f64>() / n as f64;
        let xw: Vec<f64> = seg
            .iter()
            .zip(&self.window)
            .map(|(v, w)| (v - mean) * w)
            .collect();
        if n.is_power_of_two() && bins.len() > 2 * (usize::BITS - n.leading_zeros()) as usize {
            let mut x: Vec<C64> = xw.iter().map(|&v| C64::new(v, 0.0)).collect();
            fft(&mut x, &self.twiddle);
            bins.iter().map(|&k| x[k]).collect()
        } else {
            bins.iter()
                .map(|&k| {
                    xw.iter()
                        .enumerate()
                        .map(|(t, &v)| self.twiddle[(k * t) % n] * v)
                        .sum()
                })
                .collect()
        }
    }
}

/// Estimates H (outputs x inputs) at the bins of `[f_low, f_high]` Hz from the recorded `u[j][t]`
/// and `y[i][t]` with segments of `nperseg` samples. `Err` when fewer than `inputs` segments
/// fit or the band holds no bin.
pub fn estimate(
    u: &[Vec<f64>],
    y: &[Vec<f64>],
    sample_time: f64,
    nperseg: usize,
    f_low: f64,
    f_high: f64,
) -> Result<FrfEstimate> {
    let n = u.len();
    let p = y.len();
    let len = u[0].len();
    let segments = segment_count(len, nperseg);
    if segments < n.max(2) {
        return Err(ident_err!(
            "{segments} Welch segment(s) of {nperseg} samples fit in {len} samples: at least {} needed",
            n.max(2)
        ));
    }
    let df = 1.0 / (nperseg as f64 * sample_time);
    let bins: Vec<usize> = (1..nperseg.div_ceil(2))
        .filter(|&k| {
            let f = k as f64 * df;
            f >= f_low * (1.0 - 1e-12) && f <= f_high * (1.0 + 1e-12)
        })
        .collect();
    if bins.is_empty() {
        return Err(ident_err!(
            "no frequency bin of the {df} Hz grid lies in {f_low}..{f_high} Hz"
        ));
    }
    let dft = SegmentDft::new(nperseg);
    let fs = 1.0 / sample_time;
    let wsum2: f64 = dft.window.iter().map(|w| w * w).sum();
    // One-sided density: every computed bin is off DC and Nyquist.
    let scale = 2.0 / (fs * wsum2) / segments as f64;
    let step = nperseg - nperseg / 2;
    let nb = bins.len();
    let mut suu = vec![CMat::zeros(n, n); nb];
    let mut syu = vec![CMat::zeros(p, n); nb];
    let mut syy = vec![vec![0.0; p]; nb];
    for s in 0..segments {
        let range = s * step..s * step + nperseg;
        let uf: Vec<Vec<C64>> = u.iter().map(|x| dft.at(&x[range.clone()], &bins)).collect();
        let yf: Vec<Vec<C64>> = y.iter().map(|x| dft.at(&x[range.clone()], &bins)).collect();
        for b in 0..nb {
            for j in 0..n {
                for k in 0..n {
                    suu[b][(j, k)] += uf[j][b] * uf[k][b].conj() * scale;
                }
                for i in 0..p {
                    syu[b][(i, j)] += yf[i][b] * uf[j][b].conj() * scale;
                }
            }
            for i in 0..p {
                syy[b][i] += yf[i][b].norm_sqr() * scale;
            }
        }
    }
    let mut h = Vec::with_capacity(nb);
    let mut coherence = Vec::with_capacity(nb);
    let mut multiple = Vec::with_capacity(nb);
    let mut condition = Vec::with_capacity(nb);
    for b in 0..nb {
        let sv = suu[b].clone().svd(false, false).singular_values;
        let smax = sv.iter().copied().fold(0.0, f64::max);
        let smin = sv.iter().copied().fold(f64::INFINITY, f64::min);
        condition.push(if smin > 0.0 {
            smax / smin
        } else {
            f64::INFINITY
        });
        // H = Syu Suu^-1, i.e. Suu^T H^T = Syu^T.
        let ht = suu[b]
            .transpose()
            .lu()
            .solve(&syu[b].transpose())
            .unwrap_or_else(|| CMat::from_element(n, p, C64::new(f64::NAN, f64::NAN)));
        let hb = ht.transpose();
        let coh: Vec<Vec<f64>> = (0..p)
            .map(|i| {
                (0..n)
                    .map(|j| syu[b][(i, j)].norm_sqr() / (suu[b][(j, j)].re * syy[b][i]))
                    .collect()
            })
            .collect();
        let explained = &hb * syu[b].adjoint();
        multiple.push((0..p).map(|i| explained[(i, i)].re / syy[b][i]).collect());
        coherence.push(coh);
        h.push(hb);
    }
    Ok(FrfEstimate {
        nperseg,
        segments,
        sample_time,
        freq_hz: bins.iter().map(|&k| k as f64 * df).collect(),
        bins,
        suu,
        syu,
        syy,
        h,
        coherence,
        multiple_coherence: multiple,
        condition,
    })
}

/// The zero-order-hold factor `(1 - e^{-j w T}) / (j w T)` at `w` rad/s: the response of a
/// ZOH-discretised continuous system at the sampled frequency is the continuous response times
/// it, up to aliased terms of the order of |H(j(w_s - w))| (Franklin, Powell and Workman,
/// "Digital Control of Dynamic Systems", 3rd ed., 1998, section 6.3.2).
pub fn zoh_factor(w: f64, sample_time: f64) -> C64 {
    let x = w * sample_time;
    if x == 0.0 {
        return C64::new(1.0, 0.0);
    }
    (C64::new(1.0, 0.0) - C64::new(0.0, -x).exp()) / C64::new(0.0, x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y_k = C x_k, x_{k+1} = a x_k + b u_k for a first-order ZOH system.
    fn first_order(u: &[f64], pole: f64, gain: f64, dt: f64) -> Vec<f64> {
        let ad = (pole * dt).exp();
        let bd = gain * (ad - 1.0) / pole;
        let mut x = 0.0;
        u.iter()
            .map(|&v| {
                let y = x;
                x = ad * x + bd * v;
                y
            })
            .collect()
    }

    #[test]
    fn fft_matches_direct_dft() {
        let seg: Vec<f64> = (0..64).map(|t| ((t * 7919) % 97) as f64 / 97.0).collect();
        let dft = SegmentDft::new(64);
        let bins: Vec<usize> = (1..32).collect();
        let fast = dft.at(&seg, &bins);
        let slow: Vec<C64> = bins.iter().map(|&k| dft.at(&seg, &[k])[0]).collect();
        for (a, b) in fast.iter().zip(&slow) {
            assert!((a - b).norm() < 1e-12 * (1.0 + b.norm()));
        }
    }

    #[test]
    fn h1_recovers_a_first_order_system() {
        let dt = 1.0 / 1024.0;
        let ex = crate::excite::design(&crate::excite::ExcitationSpec {
            inputs: 1,
            f_low: 1.0,
            f_high: 100.0,
            amplitude: 1.0,
            duration: 32.0,
            sample_time: dt,
            seed: 1,
        })
        .unwrap();
        let (pole, gain) = (
            -2.0 * std::f64::consts::PI * 10.0,
            2.0 * std::f64::consts::PI * 10.0,
        );
        let y = first_order(&ex.u[0], pole, gain, dt);
        let est = estimate(&ex.u, &[y], dt, ex.period_samples, 1.0, 100.0).unwrap();
        // The exact discrete response: bd / (z - ad) at z = e^{j w dt}.
        let ad = (pole * dt).exp();
        let bd = gain * (ad - 1.0) / pole;
        let mut worst: f64 = 0.0;
        for ((f, h), k) in est.freq_hz.iter().zip(&est.h).zip(&est.bins) {
            if !ex.lines.contains(k) {
                continue;
            }
            let z = C64::new(0.0, std::f64::consts::TAU * f * dt).exp();
            let exact = C64::new(bd, 0.0) / (z - ad);
            let e = (h[(0, 0)] - exact).norm() / exact.norm();
            worst = worst.max(e);
        }
        // One input plays the same multisine throughout: every segment holds a periodic signal
        // whose lines are two bins apart, so Hann's leakage never mixes two lines and the estimate
        // at the lines is exact up to the start-up transient of the first segment.
        assert!(worst < 1e-4, "worst relative error {worst}");
        for c in &est.coherence {
            assert!(c[0][0] > 0.999);
        }
    }

    #[test]
    fn orthogonal_design_separates_three_inputs() {
        let dt = 1.0 / 1024.0;
        let ex = crate::excite::design(&crate::excite::ExcitationSpec {
            inputs: 3,
            f_low: 2.0,
            f_high: 60.0,
            amplitude: 1.0,
            duration: 16.0,
            sample_time: dt,
            seed: 3,
        })
        .unwrap();
        let tau = std::f64::consts::TAU;
        let poles = [-tau * 5.0, -tau * 12.0, -tau * 30.0];
        let gains = [[1.0, 0.3, -0.2], [0.1, 0.8, 0.4], [-0.5, 0.2, 1.2]];
        let y: Vec<Vec<f64>> = (0..3)
            .map(|i| {
                let mut acc = vec![0.0; ex.len()];
                for j in 0..3 {
                    let yj = first_order(&ex.u[j], poles[j], -poles[j] * gains[i][j], dt);
                    acc.iter_mut().zip(yj).for_each(|(a, b)| *a += b);
                }
                acc
            })
            .collect();
        let est = estimate(&ex.u, &y, dt, ex.period_samples, 2.0, 60.0).unwrap();
        let mut worst: f64 = 0.0;
        for ((f, h), k) in est.freq_hz.iter().zip(&est.h).zip(&est.bins) {
            if !ex.lines.contains(k) {
                continue;
            }
            let z = C64::new(0.0, tau * f * dt).exp();
            for i in 0..3 {
                for j in 0..3 {
                    let ad = (poles[j] * dt).exp();
                    let bd = gains[i][j] * (1.0 - ad);
                    let exact = C64::new(bd, 0.0) / (z - ad);
                    let e = (h[(i, j)] - exact).norm() / (0.05 + exact.norm());
                    worst = worst.max(e);
                }
            }
        }
        // The segments that straddle a sign change of the design are not periodic: their leakage
        // leaves errors of up to 2 % (at the lowest line) against the exact response.
        assert!(worst < 3e-2, "worst error {worst}");
        let cmax = est
            .condition
            .iter()
            .zip(&est.bins)
            .filter(|(_, k)| ex.lines.contains(k))
            .map(|(c, _)| *c)
            .fold(0.0, f64::max);
        assert!(cmax < 10.0, "cond(Suu) up to {cmax} at the lines");
    }

    #[test]
    fn zoh_factor_is_half_sample_delay_times_sinc() {
        let (w, dt) = (100.0, 1e-3);
        let f = zoh_factor(w, dt);
        let x = w * dt / 2.0;
        let expect = C64::new(0.0, -x).exp() * (x.sin() / x);
        assert!((f - expect).norm() < 1e-14);
    }
}
