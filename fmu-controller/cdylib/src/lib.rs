marths_fmi2::export_fmi2!(marths_controller_model::fmu::ControllerFmu);
