marths_fmi2::export_fmi2!(marths_structure_model::fmu::StructureFmu);
