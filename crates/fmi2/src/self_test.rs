//! [`self_test`]: a model crate's one-line check that its table and its code agree.

use crate::ffi::{FmiString, Status, TRUE};
use crate::instance::Instance;
use crate::model::{Context, Model};
use crate::model_description::guid;
use crate::variables::{Causality, Type, Variable};

/// Runs `M` through the layer without a C host and reports every disagreement between the table
/// and the model: the table must be valid; after instantiation every parameter and input must
/// read back its start value; every variable must be readable in initialization mode, after
/// `fmi2ExitInitializationMode` and after one step of the default step size (or 1 ms); the
/// serialized state must deserialize and serialize to the same bytes. `Err` lists the problems.
///
/// ```ignore
/// #[test]
/// fn table_and_model_agree() {
///     marths_fmi2::self_test::<Controller>(marths_fmi2::Context::new("self-test", None)).unwrap();
/// }
/// ```
pub fn self_test<M: Model>(ctx: Context) -> Result<(), Vec<String>> {
    let guid = guid::<M>().map_err(|e| e.problems)?;
    let mut instance = Instance::<M>::new(ctx, guid).map_err(|e| vec![e])?;
    let mut problems = Vec::new();
    let mut step = |what: &str, result: Result<Status, String>| match result {
        Ok(Status::Ok | Status::Warning) => true,
        Ok(status) => {
            problems.push(format!("{what} returned {status:?}"));
            false
        }
        Err(e) => {
            problems.push(format!("{what}: {e}"));
            false
        }
    };
    let mut ok = step(
        "fmi2EnterInitializationMode",
        instance.enter_initialization_mode(),
    );
    let mut read_problems = Vec::new();
    if ok {
        read_all(
            &mut instance,
            "in initialization mode",
            true,
            &mut read_problems,
        );
        ok = step(
            "fmi2ExitInitializationMode",
            instance.exit_initialization_mode(),
        );
    }
    if ok {
        read_all(
            &mut instance,
            "after initialization",
            false,
            &mut read_problems,
        );
        let experiment = M::table().info().default_experiment;
        ok = step(
            "fmi2DoStep",
            instance.do_step(experiment.start_time, experiment.step_size.unwrap_or(1e-3)),
        );
    }
    if ok {
        read_all(&mut instance, "after one step", false, &mut read_problems);
        let bytes = instance.serialize(&instance.snapshot());
        match instance.deserialize(&bytes) {
            Ok(copy) if instance.serialize(&copy) == bytes => {}
            Ok(_) => {
                problems.push("serialize -> deserialize -> serialize changes the bytes".into())
            }
            Err(e) => problems.push(format!("the model cannot deserialize its own state: {e}")),
        }
    }
    problems.extend(read_problems);
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems)
    }
}

/// Reads every variable; with `compare_start`, parameters and inputs must equal their start values.
fn read_all<M: Model>(
    instance: &mut Instance<M>,
    when: &str,
    compare_start: bool,
    problems: &mut Vec<String>,
) {
    for v in M::table().variables() {
        let vr = [v.value_reference];
        let read = match v.ty {
            Type::Real { start, .. } => {
                let mut x = [0.0];
                instance
                    .get_real(&vr, &mut x)
                    .map(|_| start.is_none_or(|s| s.to_bits() == x[0].to_bits()))
            }
            Type::Integer { start, .. } | Type::Enumeration { start, .. } => {
                let mut x = [0];
                instance
                    .get_integer(&vr, &mut x)
                    .map(|_| start.is_none_or(|s| s == x[0]))
            }
            Type::Boolean { start } => {
                let mut x = [0];
                instance
                    .get_boolean(&vr, &mut x)
                    .map(|_| start.is_none_or(|s| s == (x[0] == TRUE)))
            }
            Type::String { start } => {
                let mut x: [FmiString; 1] = [std::ptr::null()];
                let result = instance.get_string(&vr, &mut x);
                result.map(|_| {
                    start.is_none_or(|s| {
                        // SAFETY: get_string pointed x[0] at a CString the instance holds until
                        // the next call.
                        unsafe { std::ffi::CStr::from_ptr(x[0]) }.to_bytes() == s.as_bytes()
                    })
                })
            }
        };
        match read {
            Err(e) => problems.push(format!("{when}: reading {} failed: {e}", v.describe())),
            Ok(false) if compare_start && is_set_from_start(v) => {
                problems.push(format!(
                    "{when}: {} does not read back its start value",
                    v.describe()
                ));
            }
            Ok(_) => {}
        }
    }
}

fn is_set_from_start(v: &Variable) -> bool {
    matches!(v.causality, Causality::Parameter | Causality::Input)
}
