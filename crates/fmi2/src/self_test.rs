//! [`self_test`]: a model crate's one-line check that its table and its code agree.

use crate::ffi::Status;
use crate::instance::Instance;
use crate::model::{Context, Model};
use crate::model_description::guid_of;
use crate::serialization::StateWriter;
use crate::value::{Binding, Value};
use crate::variables::{BaseType, Causality, Variable};

/// Runs `M` through the layer without a C host and reports every disagreement between the table
/// and the model: the table must be valid; after instantiation every parameter and input must
/// read back its start value; every variable must be readable in initialization mode, after
/// `fmi2ExitInitializationMode` and after one step of the default step size (or 1 ms); the
/// serialized state must deserialize, in a fresh instance, to the same bytes and the same value
/// of every variable. Then, in a second instance in initialization mode, every variable that can
/// be set is set to a value other than its start value, must read that value back, and must read
/// it back again from a fresh instance restored from the serialized state: a value the state
/// forgets fails. `Err` lists the problems. The table is [`Model::table_for`] the resources of
/// `ctx`.
///
/// ```ignore
/// #[test]
/// fn table_and_model_agree() {
///     marths_fmi2::self_test::<Controller>(marths_fmi2::Context::new("self-test", None)).unwrap();
/// }
/// ```
pub fn self_test<M: Model>(ctx: Context) -> Result<(), Vec<String>> {
    let table = M::table_for(ctx.resource_dir()).map_err(|e| vec![e])?;
    let guid = guid_of(table).map_err(|e| e.problems)?;
    let new = || Instance::<M>::new(ctx.clone(), guid.clone(), table).map_err(|e| vec![e]);
    let mut instance = new()?;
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
    let mut found = Vec::new();
    if ok {
        each(
            &mut instance,
            Pass::Read("in initialization mode", true),
            &mut found,
        );
        ok = step(
            "fmi2ExitInitializationMode",
            instance.exit_initialization_mode(),
        );
    }
    if ok {
        each(
            &mut instance,
            Pass::Read("after initialization", false),
            &mut found,
        );
        let experiment = table.info().default_experiment;
        ok = step(
            "fmi2DoStep",
            instance.do_step(experiment.start_time, experiment.step_size.unwrap_or(1e-3)),
        );
    }
    if ok {
        each(
            &mut instance,
            Pass::Read("after one step", false),
            &mut found,
        );
        round_trip(&mut instance, new()?, false, &mut found);
    }
    // Values other than the start values, saved and restored.
    let mut other = new()?;
    if step(
        "fmi2EnterInitializationMode (second instance)",
        other.enter_initialization_mode(),
    ) {
        each(&mut other, Pass::SetOther, &mut found);
        round_trip(&mut other, new()?, true, &mut found);
    }
    problems.extend(found);
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems)
    }
}

/// Serializes the state of `instance`, deserializes it into `fresh`, checks that it serializes
/// to the same bytes, restores it there and compares every variable (only those that can be set
/// with `settable_only`).
fn round_trip<M: Model>(
    instance: &mut Instance<M>,
    mut fresh: Instance<M>,
    settable_only: bool,
    problems: &mut Vec<String>,
) {
    let bytes = instance.serialize(&instance.snapshot());
    match fresh.deserialize(&bytes) {
        Ok(copy) => {
            if fresh.serialize(&copy) != bytes {
                problems.push("serialize -> deserialize -> serialize changes the bytes".into());
            }
            fresh.restore(&copy);
            let pass = Pass::Compare(&mut fresh, settable_only);
            each(instance, pass, problems);
        }
        Err(e) => problems.push(format!("the model cannot deserialize its own state: {e}")),
    }
}

/// What [`each`] does with every variable.
enum Pass<'a, M: Model> {
    /// Reads it (when, and whether a parameter or input must equal its start value).
    Read(&'static str, bool),
    /// Sets one that can be set in the current state to another value, which it must read back.
    SetOther,
    /// Compares it with the same variable of another instance, bit for bit (only those that can
    /// be set, with the flag).
    Compare(&'a mut Instance<M>, bool),
}

/// `pass` for every variable of the table.
fn each<M: Model>(instance: &mut Instance<M>, mut pass: Pass<'_, M>, problems: &mut Vec<String>) {
    for v in instance.table().variables() {
        let check = match v.ty.base_type() {
            BaseType::Real => check::<M, f64>,
            BaseType::Integer => check::<M, i32>,
            BaseType::Boolean => check::<M, bool>,
            BaseType::String => check::<M, String>,
        };
        if let Err(e) = check(instance, v, &mut pass) {
            problems.push(e);
        }
    }
}

fn bits<T: Value>(x: &T) -> Vec<u8> {
    let mut w = StateWriter::new();
    x.write(&mut w);
    w.into_bytes()
}

fn check<M: Model, T: Value>(
    instance: &mut Instance<M>,
    v: &Variable,
    pass: &mut Pass<'_, M>,
) -> Result<(), String> {
    let vr = v.value_reference;
    let settable = matches!(v.causality, Causality::Parameter | Causality::Input);
    match pass {
        Pass::Read(when, compare_start) => {
            let x = instance
                .read::<T>(vr)
                .map_err(|e| format!("{when}: reading {} failed: {e}", v.describe()))?;
            let start = T::start(&v.ty);
            if *compare_start && settable && start.is_some_and(|s| bits(&s) != bits(&x)) {
                return Err(format!(
                    "{when}: {} does not read back its start value",
                    v.describe()
                ));
            }
        }
        Pass::SetOther => {
            let stored = instance
                .table()
                .access(vr)
                .and_then(|a| T::binding(a))
                .is_some_and(|b| matches!(b, Binding::Stored { .. }));
            if !stored || v.check_settable(instance.state()).is_err() {
                return Ok(());
            }
            let x = instance.read::<T>(vr)?;
            let other = T::other_than(v, &x);
            instance
                .set::<T>(&[vr], &[other.as_in()])
                .map_err(|e| format!("setting {} to another value: {e}", v.describe()))?;
            if bits(&instance.read::<T>(vr)?) != bits(&other) {
                return Err(format!(
                    "{} does not read back the value it was set to",
                    v.describe()
                ));
            }
        }
        Pass::Compare(restored, settable_only) => {
            if *settable_only && !settable {
                return Ok(());
            }
            // A variable that cannot be read was reported by the reading passes.
            if let (Ok(x), Ok(y)) = (instance.read::<T>(vr), restored.read::<T>(vr))
                && bits(&x) != bits(&y)
            {
                return Err(format!(
                    "{} reads another value after a round trip through the serialized state",
                    v.describe()
                ));
            }
        }
    }
    Ok(())
}
