//! FMI 2.0 Co-Simulation export layer: C ABI, state machine, logging, FMU state and
//! model-description writer. It knows nothing of physics.
//!
//! # Design
//!
//! A physics crate implements [`Model`]: a [`Table`] that lists every variable ([`Variable`])
//! with the code that reads and writes it, one evaluation of its outputs, the life-cycle hooks and
//! `do_step`, and (de)serialization of its state. A thin `cdylib` crate invokes [`export_fmi2!`] once, which defines the 34 `fmi2*` C
//! functions as one-line calls into [`abi`]; everything else is written once, here, generically:
//!
//! - [`abi`]: pointers to checked slices and strings, `catch_unwind` at every entry point (a panic
//!   returns `fmi2Fatal` and never unwinds into C), error messages through the host's logger;
//! - the state machine below, and the checks the table allows before the model is called (unknown
//!   value reference, wrong type, not settable in this state, NaN or out of `[min, max]`, not an
//!   enumeration item);
//! - FMU states: `fmi2GetFMUstate` clones the model and the layer's session into a heap object the
//!   layer owns; `fmi2SerializeFMUstate` writes it with a checked header ([`StateWriter`]);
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
//!     Context, DefaultExperiment, Model, ModelInfo, SampleTime, StateReader, StateWriter,
//!     StepError, StepSizes, Table, Type, Variable,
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
//!     let mut t = Table::<Integrator, Outputs>::new();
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
//!     const MODEL_IDENTIFIER: &'static str = "integrator";
//!     type Outputs = Outputs;
//!     fn model_info() -> ModelInfo {
//!         ModelInfo {
//!             model_name: "integrator",
//!             description: "forward-Euler integrator",
//!             version: "1.0",
//!             default_experiment: DefaultExperiment { start_time: 0.0, stop_time: Some(1.0), tolerance: None, step_size: Some(0.01) },
//!             steps: StepSizes::Any,
//!             extra_units: &[],
//!         }
//!     }
//!     fn table() -> &'static Table<Self, Outputs> { &TABLE }
//!     fn instantiate(_ctx: &Context) -> Result<Self, String> { Ok(Integrator { x: 0.0, u: 0.0 }) }
//!     fn evaluate(&mut self) -> Result<Outputs, String> { Ok(Outputs { x: self.x }) }
//!     fn sample_time(&self) -> SampleTime { SampleTime { seconds: 0.01, parameter: "none" } }
//!     fn do_step(&mut self, _t: f64, h: f64, _ctx: &Context) -> Result<(), StepError> {
//!         self.x += h * self.u;
//!         Ok(())
//!     }
//!     fn serialize(&self, w: &mut StateWriter) { w.write_f64(self.x); w.write_f64(self.u); }
//!     fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
//!         self.x = r.read_f64()?;
//!         self.u = r.read_f64()?;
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
//! and its `cdylib` crate (`crate-type = ["cdylib"]`, library named after `MODEL_IDENTIFIER`),
//! whose `lib.rs` is one line:
//!
//! ```ignore
//! marths_fmi2::export_fmi2!(integrator_model::Integrator);
//! ```
//!
//! Do not build such a cdylib with `panic = "abort"`: the entry points catch panics and return
//! `fmi2Fatal` instead of taking the host process down.

pub mod abi;
pub mod ffi;
mod instance;
mod logging;
mod model;
mod model_description;
mod self_test;
mod serialization;
mod state;
mod table;
pub mod units;
mod uri;
mod validation;
mod variables;

pub use model::{
    Context, DefaultExperiment, Experiment, Model, ModelInfo, STEP_TOLERANCE_S, SampleTime,
    StepError, StepSizes,
};
pub use model_description::{guid, model_description, validate};
pub use self_test::self_test;
pub use serialization::{StateReader, StateWriter};
pub use table::{Table, store};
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

        /// FMI 2.0 `fmi2SetDebugLogging`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetDebugLogging(
            c: $crate::ffi::Component,
            logging_on: $crate::ffi::Boolean,
            n_categories: usize,
            categories: *const $crate::ffi::FmiString,
        ) -> $crate::ffi::Status {
            unsafe {
                $crate::abi::set_debug_logging::<$model>(c, logging_on, n_categories, categories)
            }
        }

        /// FMI 2.0 `fmi2Instantiate`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2Instantiate(
            instance_name: $crate::ffi::FmiString,
            fmu_type: ::std::ffi::c_int,
            fmu_guid: $crate::ffi::FmiString,
            fmu_resource_location: $crate::ffi::FmiString,
            functions: *const $crate::ffi::CallbackFunctions,
            visible: $crate::ffi::Boolean,
            logging_on: $crate::ffi::Boolean,
        ) -> $crate::ffi::Component {
            unsafe {
                $crate::abi::instantiate::<$model>(
                    instance_name,
                    fmu_type,
                    fmu_guid,
                    fmu_resource_location,
                    functions,
                    visible,
                    logging_on,
                )
            }
        }

        /// FMI 2.0 `fmi2FreeInstance`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2FreeInstance(c: $crate::ffi::Component) {
            unsafe { $crate::abi::free_instance::<$model>(c) }
        }

        /// FMI 2.0 `fmi2SetupExperiment`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetupExperiment(
            c: $crate::ffi::Component,
            tolerance_defined: $crate::ffi::Boolean,
            tolerance: f64,
            start_time: f64,
            stop_time_defined: $crate::ffi::Boolean,
            stop_time: f64,
        ) -> $crate::ffi::Status {
            unsafe {
                $crate::abi::setup_experiment::<$model>(
                    c,
                    tolerance_defined,
                    tolerance,
                    start_time,
                    stop_time_defined,
                    stop_time,
                )
            }
        }

        /// FMI 2.0 `fmi2EnterInitializationMode`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2EnterInitializationMode(
            c: $crate::ffi::Component,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::enter_initialization_mode::<$model>(c) }
        }

        /// FMI 2.0 `fmi2ExitInitializationMode`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2ExitInitializationMode(
            c: $crate::ffi::Component,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::exit_initialization_mode::<$model>(c) }
        }

        /// FMI 2.0 `fmi2Terminate`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2Terminate(c: $crate::ffi::Component) -> $crate::ffi::Status {
            unsafe { $crate::abi::terminate::<$model>(c) }
        }

        /// FMI 2.0 `fmi2Reset`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2Reset(c: $crate::ffi::Component) -> $crate::ffi::Status {
            unsafe { $crate::abi::reset::<$model>(c) }
        }

        /// FMI 2.0 `fmi2GetReal`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetReal(
            c: $crate::ffi::Component,
            vr: *const $crate::ffi::ValueReference,
            nvr: usize,
            value: *mut f64,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::get_real::<$model>(c, vr, nvr, value) }
        }

        /// FMI 2.0 `fmi2GetInteger`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetInteger(
            c: $crate::ffi::Component,
            vr: *const $crate::ffi::ValueReference,
            nvr: usize,
            value: *mut $crate::ffi::Integer,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::get_integer::<$model>(c, vr, nvr, value) }
        }

        /// FMI 2.0 `fmi2GetBoolean`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetBoolean(
            c: $crate::ffi::Component,
            vr: *const $crate::ffi::ValueReference,
            nvr: usize,
            value: *mut $crate::ffi::Boolean,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::get_boolean::<$model>(c, vr, nvr, value) }
        }

        /// FMI 2.0 `fmi2GetString`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetString(
            c: $crate::ffi::Component,
            vr: *const $crate::ffi::ValueReference,
            nvr: usize,
            value: *mut $crate::ffi::FmiString,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::get_string::<$model>(c, vr, nvr, value) }
        }

        /// FMI 2.0 `fmi2SetReal`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetReal(
            c: $crate::ffi::Component,
            vr: *const $crate::ffi::ValueReference,
            nvr: usize,
            value: *const f64,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::set_real::<$model>(c, vr, nvr, value) }
        }

        /// FMI 2.0 `fmi2SetInteger`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetInteger(
            c: $crate::ffi::Component,
            vr: *const $crate::ffi::ValueReference,
            nvr: usize,
            value: *const $crate::ffi::Integer,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::set_integer::<$model>(c, vr, nvr, value) }
        }

        /// FMI 2.0 `fmi2SetBoolean`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetBoolean(
            c: $crate::ffi::Component,
            vr: *const $crate::ffi::ValueReference,
            nvr: usize,
            value: *const $crate::ffi::Boolean,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::set_boolean::<$model>(c, vr, nvr, value) }
        }

        /// FMI 2.0 `fmi2SetString`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetString(
            c: $crate::ffi::Component,
            vr: *const $crate::ffi::ValueReference,
            nvr: usize,
            value: *const $crate::ffi::FmiString,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::set_string::<$model>(c, vr, nvr, value) }
        }

        /// FMI 2.0 `fmi2GetFMUstate`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetFMUstate(
            c: $crate::ffi::Component,
            state: *mut $crate::ffi::FmuStatePointer,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::get_fmu_state::<$model>(c, state) }
        }

        /// FMI 2.0 `fmi2SetFMUstate`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetFMUstate(
            c: $crate::ffi::Component,
            state: $crate::ffi::FmuStatePointer,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::set_fmu_state::<$model>(c, state) }
        }

        /// FMI 2.0 `fmi2FreeFMUstate`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2FreeFMUstate(
            c: $crate::ffi::Component,
            state: *mut $crate::ffi::FmuStatePointer,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::free_fmu_state::<$model>(c, state) }
        }

        /// FMI 2.0 `fmi2SerializedFMUstateSize`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
            c: $crate::ffi::Component,
            state: $crate::ffi::FmuStatePointer,
            size: *mut usize,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::serialized_fmu_state_size::<$model>(c, state, size) }
        }

        /// FMI 2.0 `fmi2SerializeFMUstate`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SerializeFMUstate(
            c: $crate::ffi::Component,
            state: $crate::ffi::FmuStatePointer,
            serialized_state: *mut $crate::ffi::Byte,
            size: usize,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::serialize_fmu_state::<$model>(c, state, serialized_state, size) }
        }

        /// FMI 2.0 `fmi2DeSerializeFMUstate`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
            c: $crate::ffi::Component,
            serialized_state: *const $crate::ffi::Byte,
            size: usize,
            state: *mut $crate::ffi::FmuStatePointer,
        ) -> $crate::ffi::Status {
            unsafe {
                $crate::abi::deserialize_fmu_state::<$model>(c, serialized_state, size, state)
            }
        }

        /// FMI 2.0 `fmi2GetDirectionalDerivative` (not supported).
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
            c: $crate::ffi::Component,
            v_unknown_ref: *const $crate::ffi::ValueReference,
            n_unknown: usize,
            v_known_ref: *const $crate::ffi::ValueReference,
            n_known: usize,
            dv_known: *const f64,
            dv_unknown: *mut f64,
        ) -> $crate::ffi::Status {
            unsafe {
                $crate::abi::get_directional_derivative::<$model>(
                    c,
                    v_unknown_ref,
                    n_unknown,
                    v_known_ref,
                    n_known,
                    dv_known,
                    dv_unknown,
                )
            }
        }

        /// FMI 2.0 `fmi2SetRealInputDerivatives` (not supported).
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
            c: $crate::ffi::Component,
            vr: *const $crate::ffi::ValueReference,
            nvr: usize,
            order: *const $crate::ffi::Integer,
            value: *const f64,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::set_real_input_derivatives::<$model>(c, vr, nvr, order, value) }
        }

        /// FMI 2.0 `fmi2GetRealOutputDerivatives` (not supported).
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
            c: $crate::ffi::Component,
            vr: *const $crate::ffi::ValueReference,
            nvr: usize,
            order: *const $crate::ffi::Integer,
            value: *mut f64,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::get_real_output_derivatives::<$model>(c, vr, nvr, order, value) }
        }

        /// FMI 2.0 `fmi2DoStep`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2DoStep(
            c: $crate::ffi::Component,
            current_communication_point: f64,
            communication_step_size: f64,
            no_set_fmu_state_prior_to_current_point: $crate::ffi::Boolean,
        ) -> $crate::ffi::Status {
            unsafe {
                $crate::abi::do_step::<$model>(
                    c,
                    current_communication_point,
                    communication_step_size,
                    no_set_fmu_state_prior_to_current_point,
                )
            }
        }

        /// FMI 2.0 `fmi2CancelStep` (not supported).
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2CancelStep(c: $crate::ffi::Component) -> $crate::ffi::Status {
            unsafe { $crate::abi::cancel_step::<$model>(c) }
        }

        /// FMI 2.0 `fmi2GetStatus` (not supported).
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetStatus(
            c: $crate::ffi::Component,
            kind: ::std::ffi::c_int,
            value: *mut $crate::ffi::Status,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::get_status::<$model>(c, kind, value) }
        }

        /// FMI 2.0 `fmi2GetRealStatus`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetRealStatus(
            c: $crate::ffi::Component,
            kind: ::std::ffi::c_int,
            value: *mut f64,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::get_real_status::<$model>(c, kind, value) }
        }

        /// FMI 2.0 `fmi2GetIntegerStatus` (not supported).
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetIntegerStatus(
            c: $crate::ffi::Component,
            kind: ::std::ffi::c_int,
            value: *mut $crate::ffi::Integer,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::get_integer_status::<$model>(c, kind, value) }
        }

        /// FMI 2.0 `fmi2GetBooleanStatus`.
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetBooleanStatus(
            c: $crate::ffi::Component,
            kind: ::std::ffi::c_int,
            value: *mut $crate::ffi::Boolean,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::get_boolean_status::<$model>(c, kind, value) }
        }

        /// FMI 2.0 `fmi2GetStringStatus` (not supported).
        ///
        /// # Safety
        /// Call as the FMI 2.0 standard prescribes.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetStringStatus(
            c: $crate::ffi::Component,
            kind: ::std::ffi::c_int,
            value: *mut $crate::ffi::FmiString,
        ) -> $crate::ffi::Status {
            unsafe { $crate::abi::get_string_status::<$model>(c, kind, value) }
        }
    };
}
