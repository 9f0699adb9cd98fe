//! The design plant.

use marths_benchmark::plant::PlantNominal;
use marths_control::{Result, StateSpace};

/// Minimal balanced realisation (8 states) of a 2x2 plant given as zero-pole-gain entries.
pub fn plant_ss(p: &PlantNominal) -> Result<StateSpace> {
    p.state_space()
}

/// The benchmark's nominal plant, command (mm) -> measured displacement (mm).
pub fn benchmark_plant_ss() -> StateSpace {
    plant_ss(&PlantNominal::benchmark())
        .expect("the benchmark's nominal plant is stable and realisable")
}
