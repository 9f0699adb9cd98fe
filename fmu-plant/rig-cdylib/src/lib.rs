//! The FMI 2.0 Co-Simulation binary of the FMU `marths_rig_plant` (`marths_rig_plant.so`,
//! `.dll`): [`marths_fmi2::export_fmi2!`] defines its 34 exported FMI functions for
//! [`marths_plant_model::rig_plant::RigPlantFmu`], whose variable table is built at
//! `fmi2Instantiate` from the rig file in the FMU's resources. `marths design --plant RIG.toml
//! --out DIR` packs it with the rig file and the model description of that table.

marths_fmi2::export_fmi2!(marths_plant_model::rig_plant::RigPlantFmu);
