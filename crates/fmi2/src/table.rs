//! [`Table`]: a model's variables, each with the code that reads and writes it, in one list.
//!
//! Every entry of a model's table is a [`Variable`] (name, causality, type, start value, unit,
//! range, description, direct dependencies) together with the code that reads it and, where it
//! can be set, writes it. The table is the single source for everything the layer does with
//! variables: it assigns the value references (the position in the table), answers `fmi2Get*`
//! and `fmi2Set*` through the accessors, sets the start values at instantiation and writes
//! `ModelVariables` and `ModelStructure` of the model description, and saves and restores every
//! parameter and input in FMU states through the accessors. Adding a variable is one entry.
//!
//! ```
//! use marths_fmi2::{StepSizes, Table, Type, Variable, model_info};
//!
//! struct Gain { k: f64, u: f64 }
//! struct Outputs { y: f64 }
//!
//! let mut table = Table::<Gain, Outputs>::new(model_info!("gain", StepSizes::Any, ""));
//! table
//!     .real(
//!         Variable::parameter("k", Type::real(2.0)).description("gain"),
//!         |m| m.k,
//!         |m, k| {
//!             m.k = k;
//!             Ok(())
//!         },
//!     )
//!     .real(Variable::input("u", Type::real(0.0)), |m| m.u, |m, u| {
//!         m.u = u;
//!         Ok(())
//!     })
//!     .output(Variable::output("y", Type::REAL).depends_on(&["u"]), |o| o.y);
//! assert_eq!(table.value_reference("y"), Some(2));
//! assert!(table.problems().is_empty());
//! ```

use crate::ffi::ValueReference;
use crate::hash::fnv1a_128;
use crate::info::ModelInfo;
use crate::serialization::{StateReader, StateWriter};
use crate::value::{Access, Binding, Value, Visitor};
use crate::variables::{BaseType, Causality, Type, Variable};

/// A model's attributes, variables and their accessors, with value references assigned by
/// position. Build it once (a `LazyLock` static) and return it from [`crate::Model::table`].
pub struct Table<M, O> {
    info: ModelInfo,
    /// A hash of the model identifier, which tags the model's instances.
    identifier_hash: u64,
    variables: Vec<Variable>,
    access: Vec<Access<M, O>>,
    /// Per value reference: `[min, max]` of a Real input with a setter (infinite where the
    /// variable has no bound), `None` for every other variable; `fmi2SetReal`'s fast path.
    input_ranges: Vec<Option<(f64, f64)>>,
}

impl<M, O> std::fmt::Debug for Table<M, O> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Table")
            .field("info", &self.info)
            .field("variables", &self.variables)
            .finish_non_exhaustive()
    }
}

/// `*field = value; Ok(())`: the setter of a variable that any value within its range suits,
/// as in `|m, v| store(&mut m.gain, v)`.
pub fn store<T>(field: &mut T, value: T) -> Result<(), String> {
    *field = value;
    Ok(())
}

impl<M: 'static, O: 'static> Table<M, O> {
    /// The table of a model with these attributes, without variables yet; each method below
    /// appends one variable, whose value reference is its position.
    pub fn new(info: ModelInfo) -> Self {
        Table {
            info,
            identifier_hash: fnv1a_128(info.identifier.as_bytes()) as u64,
            variables: Vec::new(),
            access: Vec::new(),
            input_ranges: Vec::new(),
        }
    }

    /// The model's attributes.
    pub fn info(&self) -> &ModelInfo {
        &self.info
    }

    /// A hash of the model identifier.
    pub(crate) fn identifier_hash(&self) -> u64 {
        self.identifier_hash
    }

    fn push(&mut self, mut variable: Variable, access: Access<M, O>) -> &mut Self {
        variable.value_reference = self.variables.len() as ValueReference;
        let range = match (variable.causality, variable.ty, &access) {
            (
                Causality::Input,
                Type::Real { min, max, .. },
                Access::Real(Binding::Stored { .. }),
            ) => Some((
                min.unwrap_or(f64::NEG_INFINITY),
                max.unwrap_or(f64::INFINITY),
            )),
            _ => None,
        };
        self.variables.push(variable);
        self.access.push(access);
        self.input_ranges.push(range);
        self
    }

    /// Whether every one of `vrs` is a Real input with a setter and every value of `values` is
    /// finite and within that input's range: what `fmi2SetReal` checks of such a call before it
    /// sets anything (so the caller may go straight to [`Table::set_real_input`]).
    pub(crate) fn real_inputs_accept(&self, vrs: &[ValueReference], values: &[f64]) -> bool {
        vrs.iter().zip(values).all(|(&vr, &x)| {
            matches!(self.input_ranges.get(vr as usize), Some(Some((min, max)))
                if x.is_finite() && x >= *min && x <= *max)
        })
    }

    /// Sets the Real input `vr` of `model` (one that [`Table::real_inputs_accept`] accepted);
    /// `Err` carries the setter's message with the variable's name.
    pub(crate) fn set_real_input(
        &self,
        model: &mut M,
        vr: ValueReference,
        x: f64,
    ) -> Result<(), String> {
        match self.access.get(vr as usize) {
            Some(Access::Real(Binding::Stored { set, .. })) => {
                set(model, x).map_err(|e| format!("'{}': {e}", self.variables[vr as usize].name))
            }
            _ => Err(format!("value reference {vr} is not a Real input")),
        }
    }

    /// A variable of type `T` that the model stores (every variable that can be set is one):
    /// read by `get`, written by `set`, which may reject a value with a message that says what
    /// is expected. The layer saves it in FMU states through these accessors.
    fn stored<T: Value>(
        &mut self,
        variable: Variable,
        get: impl Fn(&M) -> T + Send + Sync + 'static,
        set: impl Fn(&mut M, T) -> Result<(), String> + Send + Sync + 'static,
    ) -> &mut Self {
        let binding = Binding::Stored {
            get: Box::new(get),
            set: Box::new(set),
        };
        self.push(variable, T::access(binding))
    }

    /// A variable of type `T` that the model computes and that cannot be set: `get` may do work
    /// (say, run a design) and fail.
    fn computed<T: Value>(
        &mut self,
        variable: Variable,
        get: impl Fn(&mut M) -> Result<T, String> + Send + Sync + 'static,
    ) -> &mut Self {
        self.push(variable, T::access(Binding::Computed(Box::new(get))))
    }

    /// A Real that the model stores (a parameter or an input); see [`Table`] for the setter.
    pub fn real(
        &mut self,
        variable: Variable,
        get: impl Fn(&M) -> f64 + Send + Sync + 'static,
        set: impl Fn(&mut M, f64) -> Result<(), String> + Send + Sync + 'static,
    ) -> &mut Self {
        self.stored(variable, get, set)
    }

    /// A Real that the model computes and that cannot be set (a calculated parameter, a local):
    /// `get` may do work (say, run a design) and fail.
    pub fn real_computed(
        &mut self,
        variable: Variable,
        get: impl Fn(&mut M) -> Result<f64, String> + Send + Sync + 'static,
    ) -> &mut Self {
        self.computed(variable, get)
    }

    /// A Real output, picked from the model's evaluated outputs.
    pub fn output(
        &mut self,
        variable: Variable,
        pick: impl Fn(&O) -> f64 + Send + Sync + 'static,
    ) -> &mut Self {
        self.push(variable, Access::Output(Box::new(pick)))
    }

    /// An Integer (or enumeration) that the model stores.
    pub fn integer(
        &mut self,
        variable: Variable,
        get: impl Fn(&M) -> i32 + Send + Sync + 'static,
        set: impl Fn(&mut M, i32) -> Result<(), String> + Send + Sync + 'static,
    ) -> &mut Self {
        self.stored(variable, get, set)
    }

    /// An Integer that the model computes and that cannot be set.
    pub fn integer_computed(
        &mut self,
        variable: Variable,
        get: impl Fn(&mut M) -> Result<i32, String> + Send + Sync + 'static,
    ) -> &mut Self {
        self.computed(variable, get)
    }

    /// A Boolean that the model stores.
    pub fn boolean(
        &mut self,
        variable: Variable,
        get: impl Fn(&M) -> bool + Send + Sync + 'static,
        set: impl Fn(&mut M, bool) -> Result<(), String> + Send + Sync + 'static,
    ) -> &mut Self {
        self.stored(variable, get, set)
    }

    /// A String that the model stores.
    pub fn string(
        &mut self,
        variable: Variable,
        get: impl Fn(&M) -> String + Send + Sync + 'static,
        set: impl Fn(&mut M, &str) -> Result<(), String> + Send + Sync + 'static,
    ) -> &mut Self {
        self.stored(variable, get, move |m, s: String| set(m, &s))
    }

    /// A String that the model computes and that cannot be set.
    pub fn string_computed(
        &mut self,
        variable: Variable,
        get: impl Fn(&mut M) -> Result<String, String> + Send + Sync + 'static,
    ) -> &mut Self {
        self.computed(variable, get)
    }

    /// Writes every variable that can be set, in value-reference order, through its reader:
    /// the layer's part of a model's FMU state.
    pub(crate) fn write_settable(&self, model: &M, w: &mut StateWriter) {
        struct Write<'a, M> {
            model: &'a M,
            w: &'a mut StateWriter,
        }
        impl<M> Visitor<M> for Write<'_, M> {
            type Output = ();
            fn visit<T: Value>(&mut self, binding: &Binding<M, T>) {
                if let Binding::Stored { get, .. } = binding {
                    get(self.model).write(self.w);
                }
            }
        }
        let mut write = Write { model, w };
        for access in &self.access {
            access.visit(&mut write);
        }
    }

    /// Reads what [`Table::write_settable`] wrote into `model` through the setters (after the
    /// table's checks; [`crate::Model::parameters_changed`] is not called).
    pub(crate) fn read_settable(
        &self,
        model: &mut M,
        r: &mut StateReader<'_>,
    ) -> Result<(), String> {
        struct Read<'a, 'r, M> {
            model: &'a mut M,
            r: &'a mut StateReader<'r>,
            variable: &'a Variable,
        }
        impl<M> Visitor<M> for Read<'_, '_, M> {
            type Output = Result<(), String>;
            fn visit<T: Value>(&mut self, binding: &Binding<M, T>) -> Result<(), String> {
                if let Binding::Stored { set, .. } = binding {
                    let x = T::read(self.r)?;
                    T::check(self.variable, &x)?;
                    set(self.model, x)?;
                }
                Ok(())
            }
        }
        for (variable, access) in self.bindings() {
            let mut read = Read {
                model: &mut *model,
                r: &mut *r,
                variable,
            };
            access
                .visit(&mut read)
                .transpose()
                .map_err(|e| format!("serialized FMU state, '{}': {e}", variable.name))?;
        }
        Ok(())
    }

    /// The variables, in value-reference order.
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    /// The value reference of the variable `name`.
    pub fn value_reference(&self, name: &str) -> Option<ValueReference> {
        self.variables
            .iter()
            .position(|v| v.name == name)
            .map(|i| i as ValueReference)
    }

    /// Disagreements between variables and their accessors (part of
    /// [`crate::validate_table`]'s checks): an accessor of another type than the variable's,
    /// a variable that can be set (parameter, input) without a setter, or one that cannot be
    /// set with one.
    pub fn problems(&self) -> Vec<String> {
        let mut problems = Vec::new();
        for (v, a) in self.variables.iter().zip(&self.access) {
            if a.base_type() != v.ty.base_type() {
                problems.push(format!(
                    "{} is of type {} but bound with {} accessors",
                    v.describe(),
                    v.ty.base_type(),
                    a.base_type()
                ));
            }
            let settable = matches!(v.causality, Causality::Parameter | Causality::Input);
            if settable != a.settable() {
                problems.push(format!(
                    "{} {} a setter",
                    v.describe(),
                    if settable {
                        "can be set but has no"
                    } else {
                        "cannot be set but has"
                    }
                ));
            }
            if matches!(a, Access::Output(_)) && v.causality != Causality::Output {
                problems.push(format!(
                    "{} is bound as an output but is not one",
                    v.describe()
                ));
            }
        }
        problems
    }

    /// The variable `vr` and its accessor, which must be read and written with `base`'s
    /// functions.
    #[inline]
    pub(crate) fn lookup(
        &self,
        vr: ValueReference,
        base: BaseType,
    ) -> Result<(&Variable, &Access<M, O>), String> {
        let i = vr as usize;
        let (v, a) = self
            .variables
            .get(i)
            .zip(self.access.get(i))
            .ok_or_else(|| format!("unknown value reference {vr}"))?;
        let actual = v.ty.base_type();
        if actual != base {
            return Err(format!(
                "variable '{}' (value reference {vr}) is of type {actual}, not {base}: use fmi2Get{actual}/fmi2Set{actual}",
                v.name
            ));
        }
        Ok((v, a))
    }

    /// The accessor of the variable `vr`.
    pub(crate) fn access(&self, vr: ValueReference) -> Option<&Access<M, O>> {
        self.access.get(vr as usize)
    }

    pub(crate) fn bindings(&self) -> impl Iterator<Item = (&Variable, &Access<M, O>)> {
        self.variables.iter().zip(&self.access)
    }
}

/// The tables of a model whose variables depend on its resources ([`crate::Model::table_for`]),
/// one per distinct resource text (a rig file), built the first time an instance asks and kept for
/// the process: a table is `'static`, and never changes once built. A `static` of the model crate:
///
/// ```
/// use marths_fmi2::{StepSizes, Table, TableCache, model_info};
///
/// struct M;
/// static TABLES: TableCache<M, f64> = TableCache::new();
/// let build = || Ok(Table::new(model_info!("m", StepSizes::Any, "")));
/// let a = TABLES.get_or_build("n = 2", build).unwrap();
/// let b = TABLES.get_or_build("n = 2", || unreachable!("built once")).unwrap();
/// assert!(std::ptr::eq(a, b));
/// ```
pub struct TableCache<M: 'static, O: 'static> {
    tables: std::sync::Mutex<Vec<(String, &'static Table<M, O>)>>,
}

impl<M: 'static, O: 'static> Default for TableCache<M, O> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M: 'static, O: 'static> TableCache<M, O> {
    /// An empty cache.
    pub const fn new() -> Self {
        Self {
            tables: std::sync::Mutex::new(Vec::new()),
        }
    }

    /// The table built for `key` (the resource text), building it with `build` the first time.
    pub fn get_or_build(
        &self,
        key: &str,
        build: impl FnOnce() -> Result<Table<M, O>, String>,
    ) -> Result<&'static Table<M, O>, String> {
        let mut tables = self.tables.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((_, t)) = tables.iter().find(|(k, _)| k == key) {
            return Ok(t);
        }
        let t: &'static Table<M, O> = Box::leak(Box::new(build()?));
        tables.push((key.to_owned(), t));
        Ok(t)
    }
}

/// `s` as a string that lives as long as the process: the names, units and descriptions of a
/// table built at run time (a table is `'static`, built once per resource text).
pub fn static_str(s: String) -> &'static str {
    Box::leak(s.into_boxed_str())
}
