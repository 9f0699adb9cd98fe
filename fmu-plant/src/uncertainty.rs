//! The benchmark's uncertain plant and the project's deterministic random numbers.
//!
//! One trial (Condori Uribe et al. 2023, `fcn_build_uncert_plant.m`; docs/benchmark.md
//! "Uncertainty"): every zero and pole `p` becomes `p (1 + c n)` with an independent standard normal
//! `n`; H11/H21 share their perturbed zeros and poles, H12/H22 share poles, one real `n` scales the
//! complex frame pole (its conjugate follows), and each perturbed gain is rescaled so the static
//! gain stays nominal.

use marths_benchmark::plant_parameters::PlantParameters;
use rand_chacha::ChaCha20Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// Relative standard deviations `c` of the perturbation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UncertaintyCoefficients {
    /// H11/H21 zeros (5.5 %).
    pub h1_zeros: f64,
    /// H11/H21 real poles (6 %).
    pub h1_poles: f64,
    /// H12 zero, H22 zero and H12/H22 real poles (3 %).
    pub h2: f64,
    /// Frame pole pair (5 %).
    pub frame: f64,
}

impl UncertaintyCoefficients {
    /// The benchmark's coefficients (`fcn_build_uncert_plant.m`: 5.5 %, 6 %, 3 %, 5 %), taken from
    /// [`marths_benchmark::PLANT_UNCERTAINTY`].
    pub fn benchmark() -> Self {
        let u = marths_benchmark::PLANT_UNCERTAINTY;
        Self {
            h1_zeros: u.h1_zeros,
            h1_poles: u.h1_poles,
            h2: u.h2_zeros_poles,
            frame: u.frame_pole,
        }
    }

    /// `Err` naming the FMU parameter (`unc_h1_zeros`, ...) whose coefficient is not finite or not
    /// in [0, 0.5).
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("unc_h1_zeros", self.h1_zeros),
            ("unc_h1_poles", self.h1_poles),
            ("unc_h2", self.h2),
            ("unc_frame", self.frame),
        ] {
            if !(v.is_finite() && (0.0..0.5).contains(&v)) {
                let v = marths_fmi2::readable(v);
                return Err(format!(
                    "{name} = {v}: relative standard deviation must be in [0, 0.5)"
                ));
            }
        }
        Ok(())
    }
}

/// A uniform number in (0, 1) from 53 random bits.
fn uniform_open(rng: &mut ChaCha20Rng) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// Two independent standard normals (Box-Muller).
pub fn normal_pair(rng: &mut ChaCha20Rng) -> [f64; 2] {
    let (u1, u2) = (uniform_open(rng), uniform_open(rng));
    let r = (-2.0 * u1.ln()).sqrt();
    let a = 2.0 * std::f64::consts::PI * u2;
    [r * a.cos(), r * a.sin()]
}

/// Noise samples per ChaCha20 stream: one refill of the generator's buffer (4 blocks, 64 words) holds
/// 16 samples of 4 words (two 64-bit uniforms).
const SAMPLES_PER_STREAM: u64 = 16;
const WORDS_PER_SAMPLE: u128 = 4;

/// The sensor-noise sample number `index` of a run seeded with `seed`: two standard normals (one per
/// actuator), a pure function of `(seed, index)` (ChaCha20 stream `index / 16`, words from
/// `4 (index mod 16)`), so the noise does not depend on how often or in which order a host reads
/// outputs, and needs no state to serialise. [`NoiseSource`] gives the same numbers faster.
pub fn noise_sample(seed: u64, index: u64) -> [f64; 2] {
    let mut rng = ChaCha20Rng::seed_from_u64(seed);
    rng.set_stream(index / SAMPLES_PER_STREAM);
    rng.set_word_pos(WORDS_PER_SAMPLE * u128::from(index % SAMPLES_PER_STREAM));
    normal_pair(&mut rng)
}

/// [`noise_sample`] for one seed, with the generator kept between calls: consecutive indices draw on
/// (one ChaCha20 refill per 16 samples), any other index repositions. Same numbers, bit for bit.
#[derive(Debug, Clone)]
pub struct NoiseSource {
    seed: u64,
    rng: ChaCha20Rng,
    /// The index the generator is positioned at, if any.
    next: Option<u64>,
    /// The last sample drawn and its index.
    last: Option<(u64, [f64; 2])>,
}

/// Two sources are equal when they give the same numbers (same seed), wherever they are positioned.
impl PartialEq for NoiseSource {
    fn eq(&self, other: &Self) -> bool {
        self.seed == other.seed
    }
}

impl NoiseSource {
    /// A source for `seed`, positioned nowhere yet (the first [`sample`](Self::sample) positions
    /// it).
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            rng: ChaCha20Rng::seed_from_u64(seed),
            next: None,
            last: None,
        }
    }

    /// Sample `index` (repeated requests for the same index cost nothing).
    pub fn sample(&mut self, index: u64) -> [f64; 2] {
        if let Some((i, n)) = self.last
            && i == index
        {
            return n;
        }
        if self.next != Some(index) || index.is_multiple_of(SAMPLES_PER_STREAM) {
            self.rng.set_stream(index / SAMPLES_PER_STREAM);
            self.rng
                .set_word_pos(WORDS_PER_SAMPLE * u128::from(index % SAMPLES_PER_STREAM));
        }
        let n = normal_pair(&mut self.rng);
        self.next = Some(index + 1);
        self.last = Some((index, n));
        n
    }
}

/// Draws one uncertain plant. The normals are drawn in this order: H1 zeros (2), H1 poles (2),
/// H12 zero, H22 zero, H2 poles (2), frame pole.
pub fn sample_plant(
    nominal: &PlantParameters,
    c: &UncertaintyCoefficients,
    seed: u64,
) -> PlantParameters {
    let mut rng = ChaCha20Rng::seed_from_u64(seed);
    let mut normals = Vec::with_capacity(10);
    while normals.len() < 9 {
        normals.extend(normal_pair(&mut rng));
    }
    let n = |i: usize| normals[i];
    let mut p = *nominal;
    p.h1_zeros = [
        nominal.h1_zeros[0] * (1.0 + c.h1_zeros * n(0)),
        nominal.h1_zeros[1] * (1.0 + c.h1_zeros * n(1)),
    ];
    p.h1_poles = [
        nominal.h1_poles[0] * (1.0 + c.h1_poles * n(2)),
        nominal.h1_poles[1] * (1.0 + c.h1_poles * n(3)),
    ];
    p.h12_zero = nominal.h12_zero * (1.0 + c.h2 * n(4));
    p.h22_zero = nominal.h22_zero * (1.0 + c.h2 * n(5));
    p.h2_poles = [
        nominal.h2_poles[0] * (1.0 + c.h2 * n(6)),
        nominal.h2_poles[1] * (1.0 + c.h2 * n(7)),
    ];
    let s = 1.0 + c.frame * n(8);
    p.frame_pole = [nominal.frame_pole[0] * s, nominal.frame_pole[1] * s];
    // Keep the static gains: gain * prod(-z)/prod(-p) is fixed, so the gain scales with
    // prod(-p)/prod(-z) of the perturbed over the nominal roots.
    let frame_sq = |f: [f64; 2]| f[0] * f[0] + f[1] * f[1];
    let ratio = |z: &[f64], pr: &[f64], f: [f64; 2]| {
        pr.iter().map(|v| -v).product::<f64>() * frame_sq(f) / z.iter().map(|v| -v).product::<f64>()
    };
    let h1 = ratio(&p.h1_zeros, &p.h1_poles, p.frame_pole)
        / ratio(&nominal.h1_zeros, &nominal.h1_poles, nominal.frame_pole);
    let h12 = ratio(&[p.h12_zero], &p.h2_poles, p.frame_pole)
        / ratio(&[nominal.h12_zero], &nominal.h2_poles, nominal.frame_pole);
    let h22 = ratio(&[p.h22_zero], &p.h2_poles, p.frame_pole)
        / ratio(&[nominal.h22_zero], &nominal.h2_poles, nominal.frame_pole);
    p.gains = [
        nominal.gains[0] * h1,
        nominal.gains[1] * h1,
        nominal.gains[2] * h12,
        nominal.gains[3] * h22,
    ];
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_standard_normal_and_reproducible() {
        let n = 40_000u64;
        let (mut s1, mut s2, mut cross) = (0.0, 0.0, 0.0);
        let mut mean = 0.0;
        for j in 0..n {
            let [a, b] = noise_sample(7, j);
            mean += a + b;
            s1 += a * a;
            s2 += b * b;
            cross += a * b;
        }
        let nf = n as f64;
        // Standard errors: mean 1/sqrt(2n) = 0.0035, variance sqrt(2/n) = 0.007: tolerances ~5 sigma.
        assert!((mean / (2.0 * nf)).abs() < 0.02);
        assert!((s1 / nf - 1.0).abs() < 0.035 && (s2 / nf - 1.0).abs() < 0.035);
        assert!((cross / nf).abs() < 0.025);
        assert_eq!(noise_sample(7, 123), noise_sample(7, 123));
        assert_ne!(noise_sample(7, 123), noise_sample(8, 123));
    }

    #[test]
    fn noise_source_equals_the_pure_function_in_any_order() {
        let mut src = NoiseSource::new(123);
        let forward: Vec<u64> = (0..100).collect();
        let jumps = [5, 5, 4, 16, 15, 17, 1000, 0, 33, 32, 31, u64::MAX / 2];
        for &j in forward.iter().chain(&jumps) {
            let (a, b) = (src.sample(j), noise_sample(123, j));
            assert_eq!(
                [a[0].to_bits(), a[1].to_bits()],
                [b[0].to_bits(), b[1].to_bits()],
                "index {j}"
            );
        }
        // Neighbouring samples and the two actuators differ.
        assert_ne!(noise_sample(123, 15), noise_sample(123, 16));
        assert_ne!(noise_sample(123, 16)[0], noise_sample(123, 16)[1]);
    }

    #[test]
    fn sampled_plants_keep_static_gains() {
        let nominal = PlantParameters::benchmark();
        let c = UncertaintyCoefficients::benchmark();
        let dc_nom = nominal.to_nominal().dc_gain;
        for seed in 0..20 {
            let p = sample_plant(&nominal, &c, seed);
            let dc = p.to_nominal().dc_gain;
            for i in 0..2 {
                for j in 0..2 {
                    assert!(
                        (dc[i][j] - dc_nom[i][j]).abs() < 1e-12 * dc_nom[i][j].abs(),
                        "seed {seed}"
                    );
                }
            }
            assert_eq!(p, sample_plant(&nominal, &c, seed), "same seed, same plant");
        }
        assert_ne!(sample_plant(&nominal, &c, 1), sample_plant(&nominal, &c, 2));
    }
}
