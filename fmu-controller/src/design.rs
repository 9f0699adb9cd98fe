//! The design plant and the controller design run at initialisation.

use marths_benchmark::plant::{PlantNominal, Zpk as BenchZpk};
use marths_control::zpk::tf_matrix_to_ss;
use marths_control::{Result, StateSpace, Zpk};

/// Converts the benchmark's zero-pole-gain data to the numerics crate's type.
pub fn to_zpk(h: &BenchZpk) -> Zpk {
    Zpk::new(h.zeros.clone(), h.poles.clone(), h.gain)
}

/// Minimal balanced realisation (8 states) of a 2x2 plant given as zero-pole-gain entries.
pub fn plant_ss(p: &PlantNominal) -> Result<StateSpace> {
    tf_matrix_to_ss(&[vec![to_zpk(&p.h11), to_zpk(&p.h12)], vec![to_zpk(&p.h21), to_zpk(&p.h22)]])
}

/// The benchmark's nominal plant, command (mm) -> measured displacement (mm).
pub fn benchmark_plant_ss() -> StateSpace {
    plant_ss(&PlantNominal::benchmark()).expect("the benchmark's nominal plant is stable and realisable")
}
