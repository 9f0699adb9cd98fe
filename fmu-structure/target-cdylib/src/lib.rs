//! The FMI 2.0 Co-Simulation binary of the FMU `marths_rig_target` (`marths_rig_target.so`,
//! `.dll`): [`marths_fmi2::export_fmi2!`] defines its 34 exported FMI functions for
//! [`marths_structure_model::rig_target::RigTargetFmu`], whose variable table is built at
//! `fmi2Instantiate` from the rig file in the FMU's resources. The FMU ships that rig file
//! (`resources/rig.toml`) and the benchmark's records (`resources/ground_motions/*.csv`).

marths_fmi2::export_fmi2!(marths_structure_model::rig_target::RigTargetFmu);
