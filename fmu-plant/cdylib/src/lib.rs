//! The FMI 2.0 Co-Simulation binary of the FMU `marths_plant` (`marths_plant.so`, `.dll` under
//! `binaries/` in the archive): [`marths_fmi2::export_fmi2!`] defines its 34 exported FMI functions
//! for [`marths_plant_model::fmu::PlantFmu`]. The model and its variable table live in the library
//! `marths-plant-model` (`fmu-plant/`), which the master links directly; this crate only exports
//! them.

marths_fmi2::export_fmi2!(marths_plant_model::fmu::PlantFmu);
