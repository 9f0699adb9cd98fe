//! FMI 2.0 Co-Simulation export layer: C ABI, state machine, logging, FMU state and
//! model-description writer. It knows nothing of physics.
//!
//! # Design
//!
//! A physics crate implements [`Model`]: a [`Table`] that lists every variable ([`Variable`])
//! with the code that reads and writes it, one evaluation of its outputs, the life-cycle hooks and
//! `do_step`, and (de)serialization of its dynamic state (the layer saves the table's parameters
//! and inputs itself). A thin `cdylib` crate invokes [`export_fmi2!`] once, which defines the 34 `fmi2*` C
//! functions as one-line calls into [`abi`]; everything else is written once, here, generically:
//!
//! - [`abi`]: pointers to checked slices and strings, `catch_unwind` at every entry point (a panic
//!   returns `fmi2Fatal` and never unwinds into C), error messages through the host's logger;
//! - the state machine below, and the checks the table allows before the model is called (unknown
//!   value reference, wrong type, not settable in this state, NaN or out of `[min, max]`, not an
//!   enumeration item);
//! - FMU states: `fmi2GetFMUstate` clones the model and the layer's session into a heap object the
//!   layer owns; `fmi2SerializeFMUstate` writes it with a checked header ([`StateWriter`]), then
//!   every parameter and input through the table's readers, then the model's dynamic state;
//! - [`model_description`] writes `modelDescription.xml` from the same table, and [`guid`] is a
//!   hash of it, so binary and XML cannot disagree; [`self_test`] checks that the model's code
//!   agrees with its table, in a model crate's own tests.
//!
//! There is no global or static mutable state: every instance owns its copy of the host's
//! callbacks and strings, and instances may be called from different threads.
//!
//! # State machine (FMI 2.0 section 4.2.4)
//!
//! | function                               | Instantiated | InitializationMode | StepComplete | StepFailed | Terminated | Error | Fatal |
//! |----------------------------------------|:---:|:---:|:---:|:---:|:---:|:---:|:---:|
//! | `fmi2SetupExperiment`                  |  x  |     |     |     |     |     |     |
//! | `fmi2EnterInitializationMode`          |  x  |     |     |     |     |     |     |
//! | `fmi2ExitInitializationMode`           |     |  x  |     |     |     |     |     |
//! | `fmi2Get{Real,Integer,Boolean,String}` |     |  x  |  x  |  x  |  x  |     |     |
//! | `fmi2Set{Real,Integer,Boolean,String}` | x ¹ | x ² | x ³ |     |     |     |     |
//! | `fmi2DoStep`                           |     |     |  x  |     |     |     |     |
//! | `fmi2Get{Real,Boolean}Status`          |     |     |  x  |  x  |  x  |     |     |
//! | `fmi2Terminate`                        |     |     |  x  |  x  |     |     |     |
//! | `fmi2Reset`, `fmi2SetDebugLogging`, `fmi2{Get,Set}FMUstate`, (de)serialization | x | x | x | x | x | x |  |
//! | `fmi2FreeInstance`, `fmi2FreeFMUstate` |  x  |  x  |  x  |  x  |  x  |  x  |  x  |
//!
//! ¹ inputs and variables with initial exact or approx; ² inputs and variables with initial exact;
//! ³ inputs and tunable parameters. Outputs, calculated parameters and constants are never set.
//!
//! Transitions: `fmi2EnterInitializationMode` → InitializationMode, `fmi2ExitInitializationMode` →
//! StepComplete, `fmi2DoStep` stays in StepComplete or goes to StepFailed (the model's
//! [`StepError::Discard`] returns `fmi2Discard`, [`StepError::Error`] returns `fmi2Error`),
//! `fmi2Terminate` → Terminated, `fmi2Reset` → Instantiated (the model is instantiated anew and
//! gets its start values), `fmi2SetFMUstate` → the saved state. A model hook other than `do_step`
//! that fails moves to Error; a panic moves to Fatal. A call in a state where it is not allowed,
//! or with bad arguments, returns `fmi2Error`, logs a message naming the function and the state,
//! and changes nothing: the instance stays usable.
//!
//! `fmi2DoStep` accepts a `currentCommunicationPoint` within a relative 1e-9 of the instance's own
//! time (masters that accumulate `t += h` send 0.9999999999999999 for 1) and takes the master's
//! value as the new base, so nothing drifts; it rejects steps beyond `stopTime`. Directional
//! derivatives, input/output derivatives, `fmi2CancelStep`, `fmi2GetStatus`,
//! `fmi2GetIntegerStatus` and `fmi2GetStringStatus` are not supported: they log and return
//! `fmi2Error`.
//!
//! # Example
//!
//! A model crate:
//!
//! ```
//! use std::sync::LazyLock;
//! use marths_fmi2::{
//!     Context, DefaultExperiment, Model, SampleTime, StateReader, StateWriter, StepError,
//!     StepSizes, Table, Type, Variable, model_info,
//! };
//!
//! /// x_{k+1} = x_k + h u_k
//! #[derive(Clone)]
//! pub struct Integrator { x: f64, u: f64 }
//!
//! /// What one evaluation yields.
//! #[derive(Clone, Copy)]
//! pub struct Outputs { x: f64 }
//!
//! static TABLE: LazyLock<Table<Integrator, Outputs>> = LazyLock::new(|| {
//!     // The description and version come from the crate's Cargo.toml.
//!     let info = model_info!("integrator", StepSizes::Any, "<p>x is the integral of u.</p>")
//!         .with_default_experiment(DefaultExperiment::fixed_step(1.0, 0.01));
//!     let mut t = Table::<Integrator, Outputs>::new(info);
//!     t.real(
//!         Variable::input("u", Type::real(0.0).unit("m/s")).description("rate"),
//!         |m| m.u,
//!         |m, u| { m.u = u; Ok(()) },
//!     );
//!     t.output(
//!         Variable::output("x", Type::REAL.unit("m")).description("integral of u"),
//!         |o| o.x,
//!     );
//!     t
//! });
//!
//! impl Model for Integrator {
//!     type Outputs = Outputs;
//!     fn table() -> &'static Table<Self, Outputs> { &TABLE }
//!     fn instantiate(_ctx: &Context) -> Result<Self, String> { Ok(Integrator { x: 0.0, u: 0.0 }) }
//!     fn evaluate(&mut self) -> Result<Outputs, String> { Ok(Outputs { x: self.x }) }
//!     fn sample_time(&self) -> SampleTime { SampleTime { seconds: 0.01, parameter: "none" } }
//!     fn do_step(&mut self, _t: f64, h: f64, _ctx: &Context) -> Result<(), StepError> {
//!         self.x += h * self.u;
//!         Ok(())
//!     }
//!     // The input u is the table's: the layer saves it. The model adds its state x.
//!     fn serialize(&self, w: &mut StateWriter) { w.write_f64(self.x); }
//!     fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
//!         self.x = r.read_f64()?;
//!         Ok(())
//!     }
//! }
//!
//! let xml = marths_fmi2::model_description::<Integrator>().unwrap();
//! assert!(xml.contains(r#"<Unknown index="2" dependencies=""/>"#));
//! // In the model crate's tests: the code agrees with the table.
//! marths_fmi2::self_test::<Integrator>(Context::new("self-test", None)).unwrap();
//! ```
//!
//! and its `cdylib` crate (`crate-type = ["cdylib"]`, library named after the model identifier),
//! whose `lib.rs` is one line:
//!
//! ```ignore
//! marths_fmi2::export_fmi2!(integrator_model::Integrator);
//! ```
//!
//! Do not build such a cdylib with `panic = "abort"`: the entry points catch panics and return
//! `fmi2Fatal` instead of taking the host process down.

pub mod abi;
mod documentation;
pub mod ffi;
mod hash;
mod info;
mod instance;
mod logging;
mod model;
mod model_description;
mod readable;
mod self_test;
mod serialization;
mod state;
mod table;
pub mod units;
mod uri;
mod validation;
mod value;
mod variables;

pub use documentation::{documentation, documentation_of};
pub use info::{DefaultExperiment, ModelInfo, STEP_TOLERANCE_S, StepSizes};
pub use model::{Context, Experiment, Model, SampleTime, StepError};
pub use model_description::{
    guid, guid_of, model_description, model_description_of, validate, validate_of,
};
pub use readable::{Readable, readable};
pub use self_test::self_test;
pub use serialization::{StateReader, StateWriter};
pub use table::{Table, TableCache, static_str, store};
pub use uri::resource_dir_from_uri;
pub use validation::{TableError, validate_table};
pub use variables::{
    BaseType, Causality, EnumItem, Enumeration, Initial, Type, Variability, Variable,
};

/// Defines the 34 FMI 2.0 Co-Simulation functions (`fmi2GetTypesPlatform` ... `fmi2GetStringStatus`)
/// for the [`Model`] `$model`, as `#[unsafe(no_mangle)] extern "C"` functions that call
/// [`abi`]. Invoke it exactly once, in the FMU's `cdylib` crate.
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        /// FMI 2.0 `fmi2GetTypesPlatform`.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
            $crate::abi::get_types_platform()
        }

        /// FMI 2.0 `fmi2GetVersion`.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
            $crate::abi::get_version()
        }

        /// The model that the FMI functions below serve.
        type MarthsFmi2Model = $model;

        #[doc(hidden)]
        #[allow(unused_imports)]
        pub use marths_fmi2_exports::*;

        /// The 32 FMI functions that take a component or return one.
        #[doc(hidden)]
        mod marths_fmi2_exports {
            use $crate::ffi::{
                Boolean, Byte, CallbackFunctions, Component, FmiString, FmuStatePointer, Integer,
                Status, ValueReference,
            };

            $crate::export_fmi2_functions! {
            super::MarthsFmi2Model;
            fmi2SetDebugLogging => set_debug_logging(
                c: Component, logging_on: Boolean, n_categories: usize, categories: *const FmiString
            ) -> Status;
            fmi2Instantiate => instantiate(
                instance_name: FmiString, fmu_type: ::std::ffi::c_int, fmu_guid: FmiString,
                fmu_resource_location: FmiString, functions: *const CallbackFunctions,
                visible: Boolean, logging_on: Boolean
            ) -> Component;
            fmi2FreeInstance => free_instance(c: Component) -> ();
            fmi2SetupExperiment => setup_experiment(
                c: Component, tolerance_defined: Boolean, tolerance: f64, start_time: f64,
                stop_time_defined: Boolean, stop_time: f64
            ) -> Status;
            fmi2EnterInitializationMode => enter_initialization_mode(c: Component) -> Status;
            fmi2ExitInitializationMode => exit_initialization_mode(c: Component) -> Status;
            fmi2Terminate => terminate(c: Component) -> Status;
            fmi2Reset => reset(c: Component) -> Status;
            fmi2GetReal => get[f64](
                c: Component, vr: *const ValueReference, nvr: usize, value: *mut f64
            ) -> Status;
            fmi2GetInteger => get[i32](
                c: Component, vr: *const ValueReference, nvr: usize, value: *mut Integer
            ) -> Status;
            fmi2GetBoolean => get[bool](
                c: Component, vr: *const ValueReference, nvr: usize, value: *mut Boolean
            ) -> Status;
            fmi2GetString => get[String](
                c: Component, vr: *const ValueReference, nvr: usize, value: *mut FmiString
            ) -> Status;
            fmi2SetReal => set[f64](
                c: Component, vr: *const ValueReference, nvr: usize, value: *const f64
            ) -> Status;
            fmi2SetInteger => set[i32](
                c: Component, vr: *const ValueReference, nvr: usize, value: *const Integer
            ) -> Status;
            fmi2SetBoolean => set[bool](
                c: Component, vr: *const ValueReference, nvr: usize, value: *const Boolean
            ) -> Status;
            fmi2SetString => set[String](
                c: Component, vr: *const ValueReference, nvr: usize, value: *const FmiString
            ) -> Status;
            fmi2GetFMUstate => get_fmu_state(c: Component, state: *mut FmuStatePointer) -> Status;
            fmi2SetFMUstate => set_fmu_state(c: Component, state: FmuStatePointer) -> Status;
            fmi2FreeFMUstate => free_fmu_state(c: Component, state: *mut FmuStatePointer) -> Status;
            fmi2SerializedFMUstateSize => serialized_fmu_state_size(
                c: Component, state: FmuStatePointer, size: *mut usize
            ) -> Status;
            fmi2SerializeFMUstate => serialize_fmu_state(
                c: Component, state: FmuStatePointer, serialized_state: *mut Byte, size: usize
            ) -> Status;
            fmi2DeSerializeFMUstate => deserialize_fmu_state(
                c: Component, serialized_state: *const Byte, size: usize,
                state: *mut FmuStatePointer
            ) -> Status;
            fmi2GetDirectionalDerivative => get_directional_derivative(
                c: Component, v_unknown_ref: *const ValueReference, n_unknown: usize,
                v_known_ref: *const ValueReference, n_known: usize, dv_known: *const f64,
                dv_unknown: *mut f64
            ) -> Status;
            fmi2SetRealInputDerivatives => set_real_input_derivatives(
                c: Component, vr: *const ValueReference, nvr: usize, order: *const Integer,
                value: *const f64
            ) -> Status;
            fmi2GetRealOutputDerivatives => get_real_output_derivatives(
                c: Component, vr: *const ValueReference, nvr: usize, order: *const Integer,
                value: *mut f64
            ) -> Status;
            fmi2DoStep => do_step(
                c: Component, current_communication_point: f64, communication_step_size: f64,
                no_set_fmu_state_prior_to_current_point: Boolean
            ) -> Status;
            fmi2CancelStep => cancel_step(c: Component) -> Status;
            fmi2GetStatus => get_status[Status](c: Component, kind: ::std::ffi::c_int, value: *mut Status) -> Status;
            fmi2GetRealStatus => get_status[f64](c: Component, kind: ::std::ffi::c_int, value: *mut f64) -> Status;
            fmi2GetIntegerStatus => get_status[i32](
                c: Component, kind: ::std::ffi::c_int, value: *mut Integer
            ) -> Status;
            fmi2GetBooleanStatus => get_status[bool](
                c: Component, kind: ::std::ffi::c_int, value: *mut Boolean
            ) -> Status;
            fmi2GetStringStatus => get_status[String](
                c: Component, kind: ::std::ffi::c_int, value: *mut FmiString
            ) -> Status;
            }
        }
    };
}

/// The `unsafe extern "C"` FMI functions of [`export_fmi2!`], each a call of the [`abi`] function
/// it names (with the value type in brackets, for the generic ones) with the same arguments.
#[doc(hidden)]
#[macro_export]
macro_rules! export_fmi2_functions {
    ($model:ty; $($name:ident => $abi:ident $([$value:ty])? ($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty;)*) => {
        $(
            #[doc = concat!("FMI 2.0 `", stringify!($name), "`.")]
            ///
            /// # Safety
            /// Call as the FMI 2.0 standard prescribes.
            #[unsafe(no_mangle)]
            #[allow(non_snake_case)]
            pub unsafe extern "C" fn $name($($arg: $ty),*) -> $ret {
                // SAFETY: this function's caller keeps the FMI 2.0 contract of `$name` (valid
                // components, arrays of the stated lengths, NUL-terminated strings), which is
                // exactly the contract of the abi function it is passed on to.
                unsafe { $crate::abi::$abi::<$model $(, $value)?>($($arg),*) }
            }
        )*
    };
}
