//! Each of the three models' code agrees with its FMI variable table (start values read back,
//! every variable reachable through the getters it declares, a value other than the start value
//! of every parameter and input kept through a serialized FMU state), as the export layer's self
//! test checks it.

use marths_controller_model::fmu::ControllerFmu;
use marths_fmi2::{Context, Model, self_test};
use marths_plant_model::fmu::PlantFmu;
use marths_structure_model::fmu::StructureFmu;

/// The problems `self_test` finds in model `M`, each prefixed with the model's identifier.
fn problems<M: Model>() -> Vec<String> {
    let Err(found) = self_test::<M>(Context::new("self-test", None)) else {
        return Vec::new();
    };
    let found = if found.is_empty() {
        vec!["the self test failed, naming no problem".to_owned()]
    } else {
        found
    };
    let id = M::table().info().identifier;
    found.into_iter().map(|p| format!("{id}: {p}")).collect()
}

#[test]
fn each_models_code_agrees_with_its_variable_table() {
    let problems = [
        problems::<ControllerFmu>(),
        problems::<PlantFmu>(),
        problems::<StructureFmu>(),
    ]
    .concat();
    assert!(problems.is_empty(), "{problems:#?}");
}
