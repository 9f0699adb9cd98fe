//! The FMI 2.0 Co-Simulation binary of the FMU `marths_structure` (`marths_structure.so`, `.dll`
//! under `binaries/` in the archive): [`marths_fmi2::export_fmi2!`] defines its 34 exported FMI
//! functions for [`marths_structure_model::fmu::StructureFmu`]. The model and its variable table
//! live in the library `marths-structure-model` (`fmu-structure/`), which the master links
//! directly; this crate only exports them.

marths_fmi2::export_fmi2!(marths_structure_model::fmu::StructureFmu);
