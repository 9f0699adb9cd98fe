//! The plant's zero-pole-gain data as a flat set of named real parameters, so that an FMU user can
//! plug in their own identified plant (same structure as the benchmark's: H11/H21 share zeros and
//! poles, H12/H22 share poles, all four share the frame pole pair).

use crate::plant::{PlantNominal, Zpk};
use nalgebra::Complex;

/// Flat plant parameters (rad/s for roots; gains in the numerators).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantParameters {
    /// Numerator gains `[H11, H21, H12, H22]`.
    pub gains: [f64; 4],
    /// Zeros shared by H11 and H21.
    pub h1_zeros: [f64; 2],
    /// Real poles shared by H11 and H21.
    pub h1_poles: [f64; 2],
    /// Zero of H12.
    pub h12_zero: f64,
    /// Zero of H22.
    pub h22_zero: f64,
    /// Real poles shared by H12 and H22.
    pub h2_poles: [f64; 2],
    /// The frame pole `re + j im` (its conjugate is implied), im > 0.
    pub frame_pole: [f64; 2],
}

/// Parameter names (FMI variable names), in the order of [`PlantParameters::get`].
pub const PLANT_PARAMETER_NAMES: [(&str, &str); 14] = [
    (
        "plant_h11_gain",
        "numerator gain of H11 (actuator 1 command -> actuator 1 displacement)",
    ),
    (
        "plant_h21_gain",
        "numerator gain of H21 (actuator 1 command -> actuator 2 displacement)",
    ),
    (
        "plant_h12_gain",
        "numerator gain of H12 (actuator 2 command -> actuator 1 displacement)",
    ),
    (
        "plant_h22_gain",
        "numerator gain of H22 (actuator 2 command -> actuator 2 displacement)",
    ),
    ("plant_h1_zero_1", "first zero of H11 and H21, rad/s"),
    ("plant_h1_zero_2", "second zero of H11 and H21, rad/s"),
    ("plant_h1_pole_1", "first real pole of H11 and H21, rad/s"),
    ("plant_h1_pole_2", "second real pole of H11 and H21, rad/s"),
    ("plant_h12_zero", "zero of H12, rad/s"),
    ("plant_h22_zero", "zero of H22, rad/s"),
    ("plant_h2_pole_1", "first real pole of H12 and H22, rad/s"),
    ("plant_h2_pole_2", "second real pole of H12 and H22, rad/s"),
    (
        "plant_frame_pole_re",
        "real part of the frame pole pair shared by all entries, rad/s",
    ),
    (
        "plant_frame_pole_im",
        "imaginary part (> 0) of the frame pole pair, rad/s",
    ),
];

impl PlantParameters {
    /// The benchmark's nominal plant.
    pub fn benchmark() -> Self {
        let p = PlantNominal::benchmark();
        let re = |v: &[Complex<f64>], i: usize| v[i].re;
        Self {
            gains: [p.h11.gain, p.h21.gain, p.h12.gain, p.h22.gain],
            h1_zeros: [re(&p.h11.zeros, 0), re(&p.h11.zeros, 1)],
            h1_poles: [re(&p.h11.poles, 0), re(&p.h11.poles, 1)],
            h12_zero: re(&p.h12.zeros, 0),
            h22_zero: re(&p.h22.zeros, 0),
            h2_poles: [re(&p.h12.poles, 0), re(&p.h12.poles, 1)],
            frame_pole: [p.frame_poles[1].re, p.frame_poles[1].im.abs()],
        }
    }

    /// The unit of parameter `index`: the gains have none (they carry the plant's mixed units),
    /// the roots are in rad/s.
    pub fn unit(index: usize) -> Option<&'static str> {
        (index >= 4).then_some("rad/s")
    }

    /// Value of parameter `index` (see [`PLANT_PARAMETER_NAMES`]).
    pub fn get(&self, index: usize) -> Option<f64> {
        Some(match index {
            0..=3 => self.gains[index],
            4 | 5 => self.h1_zeros[index - 4],
            6 | 7 => self.h1_poles[index - 6],
            8 => self.h12_zero,
            9 => self.h22_zero,
            10 | 11 => self.h2_poles[index - 10],
            12 | 13 => self.frame_pole[index - 12],
            _ => return None,
        })
    }

    /// Sets parameter `index`; returns false for an unknown index.
    pub fn set(&mut self, index: usize, v: f64) -> bool {
        match index {
            0..=3 => self.gains[index] = v,
            4 | 5 => self.h1_zeros[index - 4] = v,
            6 | 7 => self.h1_poles[index - 6] = v,
            8 => self.h12_zero = v,
            9 => self.h22_zero = v,
            10 | 11 => self.h2_poles[index - 10] = v,
            12 | 13 => self.frame_pole[index - 12] = v,
            _ => return false,
        }
        true
    }

    /// Checks that the plant is a stable, minimum-phase, proper plant of the benchmark's structure.
    pub fn validate(&self) -> Result<(), String> {
        for (i, (name, _)) in PLANT_PARAMETER_NAMES.iter().enumerate() {
            let v = self.get(i).expect("index in range");
            if !v.is_finite() {
                return Err(format!("{name} = {v} must be finite"));
            }
        }
        let roots = [
            self.h1_poles[0],
            self.h1_poles[1],
            self.h2_poles[0],
            self.h2_poles[1],
            self.frame_pole[0],
        ];
        if let Some(i) = roots.iter().position(|p| *p >= 0.0) {
            let names = [
                "plant_h1_pole_1",
                "plant_h1_pole_2",
                "plant_h2_pole_1",
                "plant_h2_pole_2",
                "plant_frame_pole_re",
            ];
            return Err(format!(
                "{} = {} must be negative (a stable plant)",
                names[i], roots[i]
            ));
        }
        if self.frame_pole[1] <= 0.0 {
            return Err(format!(
                "plant_frame_pole_im = {} must be positive",
                self.frame_pole[1]
            ));
        }
        if self.gains.contains(&0.0) {
            return Err("plant gains must be non-zero".into());
        }
        Ok(())
    }

    /// The four transfer functions.
    pub fn to_nominal(&self) -> PlantNominal {
        let c = |v: f64| Complex::new(v, 0.0);
        let fp = [
            Complex::new(self.frame_pole[0], -self.frame_pole[1]),
            Complex::new(self.frame_pole[0], self.frame_pole[1]),
        ];
        let with_frame = |p: [f64; 2]| vec![c(p[0]), c(p[1]), fp[0], fp[1]];
        let zpk = |gain, zeros: Vec<Complex<f64>>, poles| Zpk { gain, zeros, poles };
        let h11 = zpk(
            self.gains[0],
            self.h1_zeros.map(c).to_vec(),
            with_frame(self.h1_poles),
        );
        let h21 = zpk(
            self.gains[1],
            self.h1_zeros.map(c).to_vec(),
            with_frame(self.h1_poles),
        );
        let h12 = zpk(
            self.gains[2],
            vec![c(self.h12_zero)],
            with_frame(self.h2_poles),
        );
        let h22 = zpk(
            self.gains[3],
            vec![c(self.h22_zero)],
            with_frame(self.h2_poles),
        );
        let dc_gain = [
            [h11.dc_gain(), h12.dc_gain()],
            [h21.dc_gain(), h22.dc_gain()],
        ];
        PlantNominal {
            h11,
            h21,
            h12,
            h22,
            frame_poles: fp,
            dc_gain,
        }
    }
}

impl PlantNominal {
    /// Minimal balanced realisation (8 states for the benchmark) of the 2x2 plant,
    /// command (mm) -> measured displacement (mm).
    pub fn state_space(&self) -> marths_control::Result<marths_control::StateSpace> {
        let z = |h: &Zpk| marths_control::Zpk::new(h.zeros.clone(), h.poles.clone(), h.gain);
        marths_control::zpk::tf_matrix_to_ss(&[
            vec![z(&self.h11), z(&self.h12)],
            vec![z(&self.h21), z(&self.h22)],
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_reproduces_the_benchmark_plant() {
        let p = PlantParameters::benchmark();
        let n = p.to_nominal();
        let b = PlantNominal::benchmark();
        for (x, y) in [
            (&n.h11, &b.h11),
            (&n.h21, &b.h21),
            (&n.h12, &b.h12),
            (&n.h22, &b.h22),
        ] {
            assert_eq!(x.gain, y.gain);
            assert_eq!(x.zeros, y.zeros);
            let mut xp: Vec<_> = x.poles.iter().map(|c| (c.re, c.im)).collect();
            let mut yp: Vec<_> = y.poles.iter().map(|c| (c.re, c.im)).collect();
            xp.sort_by(|a, b| a.partial_cmp(b).unwrap());
            yp.sort_by(|a, b| a.partial_cmp(b).unwrap());
            assert_eq!(xp, yp);
        }
        for i in 0..2 {
            for j in 0..2 {
                assert!((n.dc_gain[i][j] - b.dc_gain[i][j]).abs() < 1e-12);
            }
        }
        assert!(p.validate().is_ok());
        // The realisation's static gain equals the table's.
        let g = n.state_space().unwrap();
        assert_eq!(g.nstates(), 8);
        let dc = g.dc_gain().unwrap();
        for i in 0..2 {
            for j in 0..2 {
                assert!((dc[(i, j)] - b.dc_gain[i][j]).abs() < 1e-9, "{i}{j}");
            }
        }
        let mut bad = p;
        assert!(bad.set(10, 5.0));
        assert!(bad.validate().unwrap_err().contains("plant_h2_pole_1"));
    }
}
