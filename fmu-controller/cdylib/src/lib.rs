//! The FMI 2.0 Co-Simulation binary of the FMU `marths_controller` (`marths_controller.so`, `.dll`
//! under `binaries/` in the archive): [`marths_fmi2::export_fmi2!`] defines its 34 exported FMI
//! functions for [`marths_controller_model::fmu::ControllerFmu`]. The model and its variable table
//! live in the library `marths-controller-model` (`fmu-controller/`), which the master links
//! directly; this crate only exports them.

marths_fmi2::export_fmi2!(marths_controller_model::fmu::ControllerFmu);
