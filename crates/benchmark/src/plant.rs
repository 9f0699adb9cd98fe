//! The control plant's data: actuators + coupler + specimen, command u (mm) -> measured displacement (mm)
//! (docs/benchmark.md "Control plant"; the package's `fcn_build_uncert_plant.m`,
//! `ID_Control_plant_100Hz.mat` and `S1_Input_Data.m`). Plain data: realising the transfer functions is the
//! numerics crate's job.

use nalgebra::Complex;

use crate::data;

/// A transfer function in zero-pole-gain form, s in rad/s: H(s) = gain prod(s - z) / prod(s - p).
#[derive(Debug, Clone, PartialEq)]
pub struct Zpk {
    /// Gain of the numerator (all gains of the benchmark sit in the numerators).
    pub gain: f64,
    /// Zeros, rad/s.
    pub zeros: Vec<Complex<f64>>,
    /// Poles, rad/s, including the shared frame pole pair.
    pub poles: Vec<Complex<f64>>,
}

impl Zpk {
    /// The static gain H(0) = gain prod(-z) / prod(-p) (real for conjugate-closed zeros and poles).
    pub fn dc_gain(&self) -> f64 {
        let num: Complex<f64> = self.zeros.iter().map(|z| -z).product();
        let den: Complex<f64> = self.poles.iter().map(|p| -p).product();
        self.gain * (num / den).re
    }
}

/// The nominal plant H = [H11 H12; H21 H22] (`plant_nominal_zpk`).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantNominal {
    /// Actuator 1 command -> actuator 1 displacement.
    pub h11: Zpk,
    /// Actuator 1 command -> actuator 2 displacement.
    pub h21: Zpk,
    /// Actuator 2 command -> actuator 1 displacement.
    pub h12: Zpk,
    /// Actuator 2 command -> actuator 2 displacement.
    pub h22: Zpk,
    /// The frame pole pair shared by all four, 2 pi (-50 -+ 63 j) rad/s; `frame_poles[1]` is the one with
    /// positive imaginary part.
    pub frame_poles: [Complex<f64>; 2],
    /// The package's static gains [[H11, H12], [H21, H22]] (0.86381, 0.13107; 0.13961, 0.92579).
    pub dc_gain: [[f64; 2]; 2],
}

impl PlantNominal {
    /// The benchmark's nominal plant.
    pub fn benchmark() -> Self {
        let pair = |p: &str| {
            let v = data::numbers(p);
            Complex::new(v[0], v[1])
        };
        let frame_poles = [
            pair("/plant_nominal_zpk/frame_poles/0"),
            pair("/plant_nominal_zpk/frame_poles/1"),
        ];
        let zpk = |name: &str| {
            let base = format!("/plant_nominal_zpk/{name}");
            let zeros = data::numbers(&format!("{base}/zeros"))
                .into_iter()
                .map(|z| Complex::new(z, 0.0))
                .collect();
            let mut poles = Vec::new();
            for p in data::value(&format!("{base}/poles"))
                .as_array()
                .expect("poles is an array")
            {
                match (p.as_f64(), p.as_str()) {
                    (Some(real), _) => poles.push(Complex::new(real, 0.0)),
                    (None, Some("frame_poles")) => poles.extend(frame_poles),
                    _ => panic!("benchmark_constants.json: {base}/poles: unexpected entry {p}"),
                }
            }
            Zpk {
                gain: data::number(&format!("{base}/gain")),
                zeros,
                poles,
            }
        };
        let dc = |i: usize, j: usize| data::number(&format!("/plant_nominal_zpk/dc_gain/{i}/{j}"));
        Self {
            h11: zpk("H11"),
            h21: zpk("H21"),
            h12: zpk("H12"),
            h22: zpk("H22"),
            frame_poles,
            dc_gain: [[dc(0, 0), dc(0, 1)], [dc(1, 0), dc(1, 1)]],
        }
    }
}

/// Relative standard deviations of the uncertain plant (docs/benchmark.md "Uncertainty"): each zero and pole p
/// becomes p (1 + c n), n standard normal and independent; H11/H21 share their perturbed zeros and poles,
/// H12/H22 share poles, one n scales the complex frame pole (its conjugate follows); each perturbed gain is
/// then rescaled to keep the nominal low-frequency gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantUncertainty {
    /// c for the H11/H21 zeros (5.5 %).
    pub h1_zeros: f64,
    /// c for the H11/H21 poles (6 %).
    pub h1_poles: f64,
    /// c for the H12 zero, the H22 zero and the H12/H22 poles (3 %).
    pub h2_zeros_poles: f64,
    /// c for the frame pole (5 %).
    pub frame_pole: f64,
}

/// The benchmark's uncertainty coefficients (`fcn_build_uncert_plant.m`).
pub const PLANT_UNCERTAINTY: PlantUncertainty = PlantUncertainty {
    h1_zeros: 0.055,
    h1_poles: 0.06,
    h2_zeros_poles: 0.03,
    frame_pole: 0.05,
};

/// Sensor noise on each measured actuator displacement (`sensor_noise`; the package's band-limited white
/// noise of covariance 1.5e-7 at Ts = dt).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    /// Standard deviation per sample, mm (0.0123935 mm = sqrt(1.5e-7 / Ts)).
    pub std_mm: f64,
    /// The band-limited white noise's covariance (Simulink "noise power"), mm^2 s.
    pub covariance: f64,
    /// Sample time of the noise, s (1/1024 s).
    pub sample_time_s: f64,
}

impl SensorNoise {
    /// The benchmark's sensor noise.
    pub fn benchmark() -> Self {
        Self {
            std_mm: data::number("/sensor_noise/std_mm"),
            covariance: data::number("/sensor_noise/Cov_bandlimited"),
            sample_time_s: data::number("/sensor_noise/Ts"),
        }
    }
}

/// Conversion of the actuator commands to servo-valve voltage, for the realizability check only
/// (`S1_Input_Data.m`): V_i = u_i / (corr_i v2d_i) - const_i / v2d_i, limit +-3.8 V.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandVoltage {
    /// Voltage-to-displacement gains v2d_i, mm/V (7.4921, 7.3907).
    pub v2d_mm_per_v: [f64; 2],
    /// Voltage-to-displacement offsets const_i, mm (0.0092, -0.0059).
    pub offset_mm: [f64; 2],
    /// Correction gains corr_i (1.053, 1.055).
    pub correction: [f64; 2],
    /// Saturation limit, V (3.8).
    pub limit_v: f64,
}

/// The benchmark's command-voltage constants.
pub const COMMAND_VOLTAGE: CommandVoltage = CommandVoltage {
    v2d_mm_per_v: [7.4921, 7.3907],
    offset_mm: [0.0092, -0.0059],
    correction: [1.053, 1.055],
    limit_v: 3.8,
};

impl CommandVoltage {
    /// The command voltages V_i (V) of the commands `u_mm` (mm).
    pub fn volts(&self, u_mm: [f64; 2]) -> [f64; 2] {
        std::array::from_fn(|i| {
            u_mm[i] / (self.correction[i] * self.v2d_mm_per_v[i])
                - self.offset_mm[i] / self.v2d_mm_per_v[i]
        })
    }

    /// The commands (mm) of the voltages `v` (V): the inverse of [`volts`](Self::volts).
    pub fn commands(&self, v: [f64; 2]) -> [f64; 2] {
        std::array::from_fn(|i| {
            self.correction[i] * (self.v2d_mm_per_v[i] * v[i] + self.offset_mm[i])
        })
    }

    /// The commands `u_mm` with their voltages clipped to +-`limit_v` (what a valve driven at its
    /// limit executes); commands within the limit are returned unchanged, bit for bit.
    pub fn saturate(&self, u_mm: [f64; 2]) -> [f64; 2] {
        let v = self.volts(u_mm);
        std::array::from_fn(|i| {
            if v[i].abs() <= self.limit_v {
                u_mm[i]
            } else {
                self.commands([self.limit_v.copysign(v[i]); 2])[i]
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn nominal_plant_matches_the_documented_table() {
        let p = PlantNominal::benchmark();
        let w = 2.0 * PI;
        assert!((p.frame_poles[1] - Complex::new(-50.0 * w, 63.0 * w)).norm() < 1e-9);
        assert_eq!(p.frame_poles[0], p.frame_poles[1].conj());
        // docs/benchmark.md "Control plant" table: gains, zeros, other poles.
        let real = |v: &[Complex<f64>]| {
            v.iter()
                .filter(|c| c.im == 0.0)
                .map(|c| c.re)
                .collect::<Vec<_>>()
        };
        assert_eq!(p.h11.gain, 2165.2);
        assert_eq!(p.h21.gain, 349.95);
        assert_eq!(p.h12.gain, 4.5394e6);
        assert_eq!(p.h22.gain, 1.9238e7);
        assert_eq!(p.h11.zeros, p.h21.zeros);
        assert_eq!(p.h11.poles, p.h21.poles);
        assert_eq!(p.h12.poles, p.h22.poles);
        let close = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-3)
        };
        assert!(close(&real(&p.h11.zeros), &[-753.982, -565.487]));
        assert!(close(&real(&p.h11.poles), &[-16.6504, -251.327]));
        assert!(close(&real(&p.h12.zeros), &[-18.8496]));
        assert!(close(&real(&p.h22.zeros), &[-31.4159]));
        assert!(close(&real(&p.h12.poles), &[-21.9911, -116.239]));
        for h in [&p.h11, &p.h21, &p.h12, &p.h22] {
            assert_eq!(
                h.poles.len(),
                real(&h.poles).len() + 2,
                "the frame pair is included once"
            );
        }
        // Static gains from the zpk data agree with the package's and with the 5 digits of docs/benchmark.md.
        let computed = [
            [p.h11.dc_gain(), p.h12.dc_gain()],
            [p.h21.dc_gain(), p.h22.dc_gain()],
        ];
        let documented = [[0.86381, 0.13107], [0.13961, 0.92579]];
        for i in 0..2 {
            for j in 0..2 {
                assert!((computed[i][j] - p.dc_gain[i][j]).abs() < 1e-12, "{i}{j}");
                assert!((computed[i][j] - documented[i][j]).abs() < 1e-5, "{i}{j}");
            }
        }
    }

    #[test]
    fn sensor_noise_std_is_sqrt_of_covariance_over_ts() {
        let n = SensorNoise::benchmark();
        assert!((n.std_mm - (n.covariance / n.sample_time_s).sqrt()).abs() < 1e-15);
        assert!((n.std_mm - 0.0123935).abs() < 1e-7);
        assert_eq!(n.sample_time_s, crate::DT_S);
    }

    #[test]
    fn command_voltage_formula() {
        let back = COMMAND_VOLTAGE.commands(COMMAND_VOLTAGE.volts([10.0, -10.0]));
        assert!((back[0] - 10.0).abs() < 1e-12 && (back[1] + 10.0).abs() < 1e-12);
        let s = COMMAND_VOLTAGE.saturate([40.0, -1.0]);
        assert_eq!(s[1], -1.0);
        assert!((COMMAND_VOLTAGE.volts(s)[0] - 3.8).abs() < 1e-12, "{s:?}");
        let v = COMMAND_VOLTAGE.volts([10.0, -10.0]);
        assert!((v[0] - (10.0 / (1.053 * 7.4921) - 0.0092 / 7.4921)).abs() < 1e-15);
        assert!((v[1] - (-10.0 / (1.055 * 7.3907) + 0.0059 / 7.3907)).abs() < 1e-15);
    }
}
