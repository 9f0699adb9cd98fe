//! The test signal: random-phase multisines in an orthogonal (Hadamard) multi-input design.
//!
//! Each input i gets its own random-phase multisine `m_i(t) = sum_k cos(2 pi k f0 t + phi_ik)`
//! over the lines k f0 in the band, periodic in `P` samples (`f0 = 1/(P dt)`). One *block* is `M`
//! periods, `M` the smallest power of two >= n; in period p of a block input i plays
//! `T[i][p] m_i(t)`, with `T` the first n rows of the Sylvester-Hadamard matrix of order M
//! (entries +-1, rows orthogonal: `T T^T = M I`). Over a block the inputs' spectra are therefore
//! orthogonal at every line, whatever the phases: the input cross-spectral matrix of a
//! block-averaged estimate is well conditioned, and the contributions of the n actuators to each
//! output are separated (Pintelon and Schoukens, "System Identification: A Frequency Domain
//! Approach", 2nd ed., 2012, section 3.7, "orthogonal multisines"). The signal is scaled so that
//! its peak is the requested amplitude; the crest factor (peak / RMS) is reported per input.

use crate::{Result, ident_err};
use rand_chacha::ChaCha20Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// What to design.
#[derive(Debug, Clone, PartialEq)]
pub struct ExcitationSpec {
    /// Number of inputs (actuators) n, 1 to 8.
    pub inputs: usize,
    /// Lowest excited frequency, Hz.
    pub f_low: f64,
    /// Highest excited frequency, Hz.
    pub f_high: f64,
    /// Peak |u_i| of every input, in the command unit.
    pub amplitude: f64,
    /// Requested duration, s (rounded down to whole blocks; at least one block).
    pub duration: f64,
    /// Sample time, s.
    pub sample_time: f64,
    /// Seed of the ChaCha20 generator of the phases.
    pub seed: u64,
}

/// The designed signal.
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    /// Sample time, s.
    pub sample_time: f64,
    /// Samples per period P (also the Welch segment length that `marths identify fit` picks for
    /// the same band, [`segment_length`]).
    pub period_samples: usize,
    /// Periods per block M (the Hadamard order).
    pub periods_per_block: usize,
    /// Blocks played.
    pub blocks: usize,
    /// The excited lines k (frequency k / (P dt) Hz).
    pub lines: Vec<usize>,
    /// The signals, `u[i][t]`, t = 0 .. blocks M P - 1.
    pub u: Vec<Vec<f64>>,
    /// Crest factor peak / RMS of each input.
    pub crest: Vec<f64>,
    /// The sign matrix T (n x M).
    pub signs: Vec<Vec<f64>>,
}

/// The Welch segment (and excitation period) length for a band starting at `f_low` Hz: the
/// smallest power of two `N` with `N dt >= 2 / f_low` (two periods of the lowest frequency per
/// segment).
pub fn segment_length(f_low: f64, sample_time: f64) -> usize {
    let need = (2.0 / (f_low * sample_time)).ceil().max(8.0) as usize;
    need.next_power_of_two()
}

/// The first `n` rows of the Sylvester-Hadamard matrix of order `m` (a power of two >= n).
pub fn hadamard_rows(n: usize, m: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| {
            (0..m)
                .map(|p| {
                    if (i & p).count_ones() % 2 == 0 {
                        1.0
                    } else {
                        -1.0
                    }
                })
                .collect()
        })
        .collect()
}

/// A uniform number in [0, 1) from 53 random bits.
fn uniform(rng: &mut ChaCha20Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Designs the excitation; `Err` names the argument at fault.
pub fn design(spec: &ExcitationSpec) -> Result<Excitation> {
    let n = spec.inputs;
    if !(1..=8).contains(&n) {
        return Err(ident_err!("--actuators {n}: must be 1 to 8"));
    }
    let dt = spec.sample_time;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(ident_err!("--sample-time {dt}: must be > 0"));
    }
    let nyquist = 0.5 / dt;
    if !(spec.f_low > 0.0 && spec.f_low < spec.f_high && spec.f_high < nyquist) {
        return Err(ident_err!(
            "--band {}:{}: need 0 < F1 < F2 < the Nyquist frequency {nyquist} Hz",
            spec.f_low,
            spec.f_high
        ));
    }
    if !(spec.amplitude.is_finite() && spec.amplitude > 0.0) {
        return Err(ident_err!("--amplitude {}: must be > 0", spec.amplitude));
    }
    let p = segment_length(spec.f_low, dt);
    let m = n.next_power_of_two();
    let block_s = (m * p) as f64 * dt;
    let blocks = (spec.duration / block_s + 1e-9).floor() as usize;
    if blocks == 0 {
        return Err(ident_err!(
            "--duration {} s: one block of the orthogonal design is {m} periods of {} s (two periods of {} Hz each) = {block_s} s; give at least that",
            spec.duration,
            p as f64 * dt,
            spec.f_low
        ));
    }
    let f0 = 1.0 / (p as f64 * dt);
    let lines: Vec<usize> = ((spec.f_low / f0 - 1e-9).ceil() as usize
        ..=(spec.f_high / f0 + 1e-9).floor() as usize)
        .filter(|&k| k >= 2 && k % 2 == 0 && 2 * k < p)
        .collect();
    if lines.is_empty() {
        return Err(ident_err!(
            "--band {}:{}: no line of the {f0} Hz grid falls in it",
            spec.f_low,
            spec.f_high
        ));
    }
    let mut rng = ChaCha20Rng::seed_from_u64(spec.seed);
    let signs = hadamard_rows(n, m);
    // Cosine table over one period: cos(2 pi j / P).
    let table: Vec<f64> = (0..p)
        .map(|j| (std::f64::consts::TAU * j as f64 / p as f64).cos())
        .collect();
    let mut u = Vec::with_capacity(n);
    let mut crest = Vec::with_capacity(n);
    for row in &signs {
        let phases: Vec<f64> = lines
            .iter()
            .map(|_| std::f64::consts::TAU * uniform(&mut rng))
            .collect();
        let mut period = vec![0.0; p];
        for (&k, &phi) in lines.iter().zip(&phases) {
            // cos(2 pi k t / P + phi) = Re(e^{j phi} e^{j 2 pi k t / P})
            let (s, c) = phi.sin_cos();
            for (t, v) in period.iter_mut().enumerate() {
                let idx = (k * t) % p;
                let cos_kt = table[idx];
                let sin_kt = table[(idx + 3 * p / 4) % p];
                *v += c * cos_kt - s * sin_kt;
            }
        }
        let peak = period.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let rms = (period.iter().map(|v| v * v).sum::<f64>() / p as f64).sqrt();
        let scale = spec.amplitude / peak;
        let mut signal = Vec::with_capacity(blocks * m * p);
        for _ in 0..blocks {
            for &sign in row {
                signal.extend(period.iter().map(|v| sign * scale * v));
            }
        }
        u.push(signal);
        crest.push(peak / rms);
    }
    Ok(Excitation {
        sample_time: dt,
        period_samples: p,
        periods_per_block: m,
        blocks,
        lines,
        u,
        crest,
        signs,
    })
}

impl Excitation {
    /// Number of samples of each input.
    pub fn len(&self) -> usize {
        self.u.first().map_or(0, Vec::len)
    }

    /// Whether the signal has no samples (never, for a designed one).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The excited frequencies, Hz.
    pub fn line_frequencies(&self) -> Vec<f64> {
        let f0 = 1.0 / (self.period_samples as f64 * self.sample_time);
        self.lines.iter().map(|&k| k as f64 * f0).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(n: usize) -> ExcitationSpec {
        ExcitationSpec {
            inputs: n,
            f_low: 2.0,
            f_high: 100.0,
            amplitude: 3.0,
            duration: 8.0,
            sample_time: 1.0 / 1024.0,
            seed: 7,
        }
    }

    #[test]
    fn hadamard_rows_are_orthogonal() {
        for n in 1..=8_usize {
            let m = n.next_power_of_two();
            let t = hadamard_rows(n, m);
            for i in 0..n {
                for j in 0..n {
                    let dot: f64 = (0..m).map(|p| t[i][p] * t[j][p]).sum();
                    assert_eq!(dot, if i == j { m as f64 } else { 0.0 });
                }
            }
        }
    }

    #[test]
    fn design_is_deterministic_and_scaled() {
        let a = design(&spec(3)).unwrap();
        let b = design(&spec(3)).unwrap();
        assert_eq!(a, b);
        let c = design(&ExcitationSpec { seed: 8, ..spec(3) }).unwrap();
        assert_ne!(a.u, c.u);
        assert_eq!(a.period_samples, 1024);
        assert_eq!(a.periods_per_block, 4);
        assert_eq!(a.blocks, 2);
        for (u, crest) in a.u.iter().zip(&a.crest) {
            let peak = u.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            assert!((peak - 3.0).abs() < 1e-12);
            assert!(*crest > 1.0 && *crest < 6.0, "crest {crest}");
        }
    }

    #[test]
    fn too_short_or_bad_band_is_refused() {
        assert!(
            design(&ExcitationSpec {
                duration: 1.0,
                ..spec(2)
            })
            .is_err()
        );
        assert!(
            design(&ExcitationSpec {
                f_high: 600.0,
                ..spec(2)
            })
            .is_err()
        );
    }
}
