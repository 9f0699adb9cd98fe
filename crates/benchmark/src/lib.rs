//! The maRTHS benchmark's data and geometry: ground motions, frame matrices, plant constants, coupler kinematics
//! and the specimen's restoring-force model, shared by the structure, the plant, the controller and the master.
//!
//! Source: the MATLAB/Simulink package of Condori Uribe et al. (2023), `FermandoisLab/maRTHS-bmk-RoDeAC`,
//! commit eb0f21b, MIT licence; its data files are embedded from `data/` (see `data/SOURCES.md`), and every
//! number is documented in `docs/benchmark.md`. Equation (DOF) numbers are 0-based in code
//! ([`frame::dof`]), 1-based in the documents.

mod data;

pub mod coupler;
pub mod frame;
pub mod ground_motion;
pub mod plant;
pub mod plant_parameters;
pub mod specimen;

pub use coupler::Coupler;
pub use frame::{IdealPs, Rayleigh, dof};
pub use ground_motion::{BUILTIN_RECORDS, LineProblem, Record, RecordError};
pub use plant::{
    COMMAND_VOLTAGE, CommandVoltage, PLANT_UNCERTAINTY, PlantNominal, PlantUncertainty,
    SensorNoise, Zpk,
};
pub use specimen::{InterfaceForce, Specimen, SpecimenMatrices, SpecimenState};

/// Sampling frequency of everything, Hz (docs/benchmark.md "Time base"; `fs_Hz`).
pub const FS_HZ: f64 = 1024.0;

/// Sampling period dt = 1/1024 s.
pub const DT_S: f64 = 1.0 / FS_HZ;

/// The stop time of the default run, El Centro x 0.4 to its last sample: 42,168 dt = 41.18 s
/// (the FMUs' `DefaultExperiment`).
pub const DEFAULT_STOP_TIME_S: f64 = 42_168.0 * DT_S;

/// The benchmark's intensity factor applied to the unscaled records (`EQ_intensity = 0.4`;
/// docs/benchmark.md "Time base": the paper's "PGA 0.4 g" is this factor, not a rescaling to 0.4 g).
pub const DEFAULT_INTENSITY: f64 = 0.4;

#[cfg(test)]
mod tests {
    #[test]
    fn sampling_frequency_matches_the_constants_file() {
        assert_eq!(crate::data::number("/fs_Hz"), super::FS_HZ);
        assert_eq!(crate::data::number("/newmark/gamma"), 0.5);
        assert_eq!(crate::data::number("/newmark/beta"), 0.25);
    }
}
