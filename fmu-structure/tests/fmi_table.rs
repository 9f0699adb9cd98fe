//! The model's code agrees with its FMI variable table (start values read back, every variable
//! reachable through the getters it declares), as checked by the export layer's self test.

#[test]
fn code_agrees_with_the_variable_table() {
    marths_fmi2::self_test::<marths_structure_model::fmu::StructureFmu>(marths_fmi2::Context::new(
        "self-test",
        None,
    ))
    .unwrap();
}
