marths_fmi2::export_fmi2!(marths_plant_model::fmu::PlantFmu);
