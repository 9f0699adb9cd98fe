//! The co-simulation master: instances, connections, the evaluation order from declared direct
//! feedthrough, multi-rate fixed-step stepping, recording.
//!
//! At each communication point (dependency-ordered "Gauss-Seidel" algorithm, as Simulink sorts
//! blocks): every instance due at this point gets its inputs from the current outputs of its
//! sources and publishes its outputs, in topological order of the feedthrough graph; inputs whose
//! sources come later in that order (no feedthrough, e.g. the command into the plant) are set
//! before stepping; then every due instance steps. An instance may step at an integer fraction of
//! the macro step; between its points its outputs are held. Time is always `t0 + n h`.
//! The Jacobi option steps every instance on inputs from the previous point (one step of delay
//! on every connection): libcosim's fixed-step algorithm, call for call. In Initialization Mode,
//! N rounds (N instances) of reading every output and setting every connected input; then, at
//! each point, every connected input is set from the outputs read after the previous step, every
//! instance steps, and every output is read (and recorded) before any input of the new point is
//! set. Ecos and the fmu-manipulation-toolbox container differ only in what they read and when
//! (see docs/third-party.md).

use crate::engine::fmu::{Fmu, Slave, Value, VarType};
use crate::engine::ssp::{FmuSource, SystemDescription};
use anyhow::{Context, Result, anyhow, bail};
use fmi::fmi2::schema::Causality;
use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

/// At most this many FMUs stay loaded per thread for later systems ([`System::build`]).
const LOADED_FMUS_KEPT: usize = 16;

thread_local! {
    /// The FMUs this thread has loaded, by [`FmuSource::identity`]: a campaign builds thousands
    /// of systems from the same archives, and unpacking and loading an FMU costs milliseconds.
    /// Instances of one loaded FMU are independent (the FMUs keep no global state).
    static LOADED: RefCell<Vec<(String, Rc<Fmu>)>> = const { RefCell::new(Vec::new()) };
}

/// The FMU at `source`, loaded now or earlier by this thread.
fn load_fmu(source: &FmuSource, name: &str) -> Result<Rc<Fmu>> {
    let identity = source.identity(name)?;
    if let Some(fmu) = LOADED.with_borrow(|loaded| {
        loaded
            .iter()
            .find(|(id, _)| *id == identity)
            .map(|(_, f)| Rc::clone(f))
    }) {
        return Ok(fmu);
    }
    let (label, bytes) = source.read(name)?;
    let fmu = Rc::new(Fmu::from_bytes(&label, bytes)?);
    LOADED.with_borrow_mut(|loaded| {
        if loaded.len() >= LOADED_FMUS_KEPT {
            loaded.remove(0);
        }
        loaded.push((identity, Rc::clone(&fmu)));
    });
    Ok(fmu)
}

/// Coupling algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Algorithm {
    /// Outputs propagated in dependency order at each point.
    GaussSeidel,
    /// All instances step on the previous point's values.
    Jacobi,
}

/// A resolved connection: output `src_pos` of instance `src` (position in its output buffer) to
/// input `dst_pos` of instance `dst` (position in its input buffer).
#[derive(Debug, Clone, Copy)]
struct Link {
    src: usize,
    src_pos: usize,
    dst: usize,
    dst_pos: usize,
    /// The source's step count when the value was last set: a new sample of the source is set
    /// even when its value repeats (an FMU may tell a held input from a new sample by whether it
    /// was set, as the controller's extrapolation does).
    sent_at_source_step: Option<u64>,
}

struct Node {
    name: String,
    fmu: usize,
    slave: Slave,
    /// Real outputs read at each of its points.
    out_vrs: Vec<u32>,
    out_names: Vec<String>,
    out: Vec<f64>,
    /// Connected Real inputs.
    in_vrs: Vec<u32>,
    in_vals: Vec<f64>,
    /// Whether `in_vals` are what the instance holds (FMI inputs keep their values until set again,
    /// so an unchanged set is skipped).
    inputs_sent: bool,
    /// Steps per macro step.
    substeps: u32,
    /// Sub-ticks between its steps (max substeps / substeps).
    stride: u32,
    /// Steps taken.
    steps: u64,
}

/// A subset of a node's outputs, read with one call (the outputs re-read after the late inputs
/// are set, or those read at sub-steps).
#[derive(Debug, Default)]
struct Refresh {
    /// Positions in the node's outputs.
    positions: Vec<usize>,
    /// Their value references, and a buffer for their values.
    vrs: Vec<u32>,
    values: Vec<f64>,
}

/// The links into an instance whose inputs [`System::set_link_inputs`] sets.
#[derive(Debug, Clone, Copy)]
enum Links {
    /// From instances evaluated before it: set before it publishes its outputs.
    Early,
    /// The others: set just before stepping.
    Late,
}

/// Which outputs of an instance [`System::read_subset`] reads.
#[derive(Debug, Clone, Copy)]
enum Subset {
    /// Those that depend directly on its late inputs: re-read after those were set.
    DependingOnLateInputs,
    /// Those that feed other instances: all that is read at a sub-step.
    Linked,
}

/// The error of an output that became non-finite.
fn unstable(instance: &str, variable: &str, value: f64, t: f64) -> anyhow::Error {
    anyhow::anyhow!(
        "{instance}.{variable} became {value} at t = {t} s: the loop is unstable (stopped there)"
    )
}

/// A system ready to run.
pub struct System {
    // Field order matters: instances are freed before their FMU imports.
    nodes: Vec<Node>,
    links: Vec<Link>,
    /// Evaluation order (indices into `nodes`).
    order: Vec<usize>,
    /// For each node, the links that end in it and whose source is evaluated before it (set before
    /// it publishes) and those set just before stepping.
    early_links: Vec<Vec<usize>>,
    late_links: Vec<Vec<usize>>,
    /// For each node, the positions (in its outputs) of the outputs that depend directly on its
    /// late inputs: re-read after those are set (only those).
    refresh: Vec<Refresh>,
    /// For each node, its outputs that feed other instances: all that is read between macro
    /// points (sub-steps record nothing).
    linked: Vec<Refresh>,
    /// Macro communication step (s), from [`SystemOptions::dt`].
    pub dt: f64,
    /// Start time (s), the system's `DefaultExperiment@startTime`.
    pub t0: f64,
    algorithm: Algorithm,
    max_substeps: u32,
    /// Macro points completed.
    macro_steps: u64,
    fmus: Vec<Rc<Fmu>>,
}

/// How to build a system.
#[derive(Debug, Clone)]
pub struct SystemOptions {
    /// Macro communication step (s).
    pub dt: f64,
    /// How the instances are coupled at each communication point.
    pub algorithm: Algorithm,
    /// Steps per macro step, by instance name (default 1).
    pub substeps: HashMap<String, u32>,
    /// Parameter overrides `instance.variable = text`, applied after the system's own values.
    pub overrides: Vec<(String, String, String)>,
}

impl Default for SystemOptions {
    fn default() -> Self {
        Self {
            dt: marths_benchmark::DT_S,
            algorithm: Algorithm::GaussSeidel,
            substeps: HashMap::new(),
            overrides: Vec::new(),
        }
    }
}

impl System {
    /// Loads the FMUs of `desc`, instantiates and parameterises them, resolves the connections
    /// and the evaluation order, and initialises (through exit of initialisation mode and the
    /// first output propagation).
    pub fn build(
        desc: &SystemDescription,
        source: &FmuSource,
        opts: &SystemOptions,
    ) -> Result<Self> {
        if !(opts.dt.is_finite() && opts.dt > 0.0) {
            bail!("communication step {} s must be finite and > 0", opts.dt);
        }
        // One import per distinct source.
        let mut fmus: Vec<Rc<Fmu>> = Vec::new();
        let mut fmu_of_source: HashMap<String, usize> = HashMap::new();
        let mut nodes = Vec::new();
        for c in &desc.components {
            let fi = match fmu_of_source.get(&c.source) {
                Some(&i) => i,
                None => {
                    fmus.push(
                        load_fmu(source, &c.source)
                            .with_context(|| format!("component '{}'", c.name))?,
                    );
                    fmu_of_source.insert(c.source.clone(), fmus.len() - 1);
                    fmus.len() - 1
                }
            };
            let fmu = &fmus[fi];
            let slave = fmu.instantiate(&c.name)?;
            let substeps = opts.substeps.get(&c.name).copied().unwrap_or(1);
            if substeps == 0 {
                bail!("instance '{}': substeps must be >= 1", c.name);
            }
            let outs: Vec<_> = fmu
                .variables
                .iter()
                .filter(|v| v.causality == Causality::Output && v.ty == VarType::Real)
                .collect();
            nodes.push(Node {
                name: c.name.clone(),
                fmu: fi,
                slave,
                out_vrs: outs.iter().map(|v| v.vr).collect(),
                out_names: outs.iter().map(|v| v.name.clone()).collect(),
                out: vec![0.0; outs.len()],
                in_vrs: Vec::new(),
                in_vals: Vec::new(),
                inputs_sent: false,
                substeps,
                stride: 1,
                steps: 0,
            });
        }
        for name in opts.substeps.keys() {
            if !nodes.iter().any(|n| &n.name == name) {
                bail!("substeps given for the unknown instance '{name}'");
            }
        }
        let max_substeps = nodes.iter().map(|n| n.substeps).max().unwrap_or(1);
        for n in &mut nodes {
            if max_substeps % n.substeps != 0 {
                bail!(
                    "instance '{}' steps {} times per macro step, which does not divide the fastest rate ({max_substeps})",
                    n.name,
                    n.substeps
                );
            }
            n.stride = max_substeps / n.substeps;
        }
        let index: HashMap<String, usize> = nodes
            .iter()
            .enumerate()
            .map(|(i, n)| (n.name.clone(), i))
            .collect();
        // Resolve connections.
        let mut links = Vec::new();
        let mut driven: HashMap<(usize, u32), String> = HashMap::new();
        for c in &desc.connections {
            let what = format!(
                "connection {}.{} -> {}.{}",
                c.start_element, c.start_connector, c.end_element, c.end_connector
            );
            let (si, di) = (index[&c.start_element], index[&c.end_element]);
            let sf = &fmus[nodes[si].fmu];
            let df = &fmus[nodes[di].fmu];
            let sv = sf.variable(&c.start_connector).ok_or_else(|| {
                anyhow!(
                    "{what}: '{}' ({}) has no variable '{}'",
                    c.start_element,
                    sf.model_identifier,
                    c.start_connector
                )
            })?;
            let dv = df.variable(&c.end_connector).ok_or_else(|| {
                anyhow!(
                    "{what}: '{}' ({}) has no variable '{}'",
                    c.end_element,
                    df.model_identifier,
                    c.end_connector
                )
            })?;
            if sv.causality != Causality::Output {
                bail!(
                    "{what}: {}.{} is not an output (causality {:?})",
                    c.start_element,
                    c.start_connector,
                    sv.causality
                );
            }
            if dv.causality != Causality::Input {
                bail!(
                    "{what}: {}.{} is not an input (causality {:?})",
                    c.end_element,
                    c.end_connector,
                    dv.causality
                );
            }
            if sv.ty != dv.ty {
                bail!(
                    "{what}: type mismatch: {} is {} but {} is {}",
                    c.start_connector,
                    sv.ty.as_str(),
                    c.end_connector,
                    dv.ty.as_str()
                );
            }
            if sv.ty != VarType::Real {
                bail!(
                    "{what}: only Real connections are supported (this one is {})",
                    sv.ty.as_str()
                );
            }
            if let Some(prev) = driven.insert((di, dv.vr), what.clone()) {
                bail!(
                    "{what}: input {}.{} is already driven by {prev}",
                    c.end_element,
                    c.end_connector
                );
            }
            let src_pos = nodes[si]
                .out_vrs
                .iter()
                .position(|&v| v == sv.vr)
                .expect("Real output in the buffer");
            let dst_pos = nodes[di].in_vrs.len();
            nodes[di].in_vrs.push(dv.vr);
            nodes[di].in_vals.push(0.0);
            links.push(Link {
                sent_at_source_step: None,
                src: si,
                src_pos,
                dst: di,
                dst_pos,
            });
        }
        let order = evaluation_order(&nodes, &fmus, &links)?;
        let rank: Vec<usize> = {
            let mut r = vec![0; nodes.len()];
            for (k, &i) in order.iter().enumerate() {
                r[i] = k;
            }
            r
        };
        let mut early_links = vec![Vec::new(); nodes.len()];
        let mut late_links = vec![Vec::new(); nodes.len()];
        for (li, l) in links.iter().enumerate() {
            if opts.algorithm == Algorithm::GaussSeidel && rank[l.src] < rank[l.dst] {
                early_links[l.dst].push(li);
            } else {
                late_links[l.dst].push(li);
            }
        }
        let refresh: Vec<Refresh> = (0..nodes.len())
            .map(|i| {
                let f = &fmus[nodes[i].fmu];
                let late_inputs: Vec<usize> = late_links[i]
                    .iter()
                    .map(|&li| {
                        let vr = nodes[i].in_vrs[links[li].dst_pos];
                        f.variables
                            .iter()
                            .position(|v| v.vr == vr && v.causality == Causality::Input)
                            .expect("known")
                    })
                    .collect();
                let positions: Vec<usize> = nodes[i]
                    .out_vrs
                    .iter()
                    .enumerate()
                    .filter(|&(_, &vr)| {
                        f.variables.iter().any(|o| {
                            o.vr == vr
                                && o.causality == Causality::Output
                                && late_inputs.iter().any(|d| o.depends_on.contains(d))
                        })
                    })
                    .map(|(p, _)| p)
                    .collect();
                Refresh {
                    vrs: positions.iter().map(|&p| nodes[i].out_vrs[p]).collect(),
                    values: vec![0.0; positions.len()],
                    positions,
                }
            })
            .collect();
        let linked: Vec<Refresh> = (0..nodes.len())
            .map(|i| {
                let mut positions: Vec<usize> = links
                    .iter()
                    .filter(|l| l.src == i)
                    .map(|l| l.src_pos)
                    .collect();
                positions.sort_unstable();
                positions.dedup();
                Refresh {
                    vrs: positions.iter().map(|&p| nodes[i].out_vrs[p]).collect(),
                    values: vec![0.0; positions.len()],
                    positions,
                }
            })
            .collect();
        let mut sys = System {
            nodes,
            links,
            linked,
            order,
            early_links,
            late_links,
            refresh,
            dt: opts.dt,
            t0: desc.start_time,
            algorithm: opts.algorithm,
            max_substeps,
            macro_steps: 0,
            fmus,
        };
        sys.initialise(desc, opts)?;
        Ok(sys)
    }

    fn initialise(&mut self, desc: &SystemDescription, opts: &SystemOptions) -> Result<()> {
        for (i, c) in desc.components.iter().enumerate() {
            let n = &mut self.nodes[i];
            n.slave.setup_experiment(self.t0, None)?;
            for (k, p) in c.parameters.iter().enumerate() {
                n.slave
                    .set_named(&self.fmus[n.fmu], std::slice::from_ref(p))
                    .with_context(|| match c.parameter_origins.get(k) {
                        Some(at) => format!("{at}, parameter '{}'", p.0),
                        None => format!("parameter {}.{}", c.name, p.0),
                    })?;
            }
        }
        for (inst, name, text) in &opts.overrides {
            let i = self
                .nodes
                .iter()
                .position(|n| &n.name == inst)
                .ok_or_else(|| {
                    anyhow!(
                        "--set {inst}.{name}={text}: no instance '{inst}' (instances: {})",
                        self.nodes
                            .iter()
                            .map(|n| n.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                })?;
            let fmu = &self.fmus[self.nodes[i].fmu];
            let var = fmu.variable(name).ok_or_else(|| {
                let settable = fmu
                    .variables
                    .iter()
                    .filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
                    .map(|v| v.name.as_str());
                let hint = closest(name, settable)
                    .map(|n| format!(" (did you mean '{n}'?)"))
                    .unwrap_or_default();
                anyhow!(
                    "--set {inst}.{name}={text}: {} has no variable '{name}'{hint}",
                    fmu.model_identifier
                )
            })?;
            if !matches!(var.causality, Causality::Parameter | Causality::Input) {
                bail!(
                    "--set {inst}.{name}={text}: '{name}' is not a parameter (causality {:?})",
                    var.causality
                );
            }
            let value = Value::parse(var.ty, text)
                .map_err(|m| anyhow!("--set {inst}.{name}={text}: {m}"))?;
            self.nodes[i].slave.set(var, &value)?;
        }
        for n in &mut self.nodes {
            n.slave.enter_initialization_mode()?;
        }
        if self.algorithm == Algorithm::Jacobi {
            self.propagate_initial_values_jacobi()?;
        }
        for n in &mut self.nodes {
            n.slave.exit_initialization_mode()?;
        }
        self.propagate(0)?;
        Ok(())
    }

    /// The initial-value propagation of libcosim's fixed-step algorithm (Ecos' is equivalent for
    /// this system), in Initialization Mode: as many rounds as there are instances, each reading
    /// every instance's outputs and then setting every connected input from them; the last set
    /// reaches the instances before they leave Initialization Mode. Without an algebraic loop the
    /// inputs at t0 are then consistent (a chain of direct feedthrough is at most that long), so
    /// the first step starts from the same values as in dependency order.
    fn propagate_initial_values_jacobi(&mut self) -> Result<()> {
        for _round in 0..self.nodes.len() {
            for i in 0..self.nodes.len() {
                self.read_outputs(i, 0)?;
            }
            for i in 0..self.nodes.len() {
                self.set_link_inputs(i, Links::Late)?;
            }
        }
        Ok(())
    }

    /// Every parameter and calculated parameter of every instance as it stands now (after
    /// initialisation: what the run uses), as `(instance.variable, value)` in instance order.
    pub fn parameters(&mut self) -> Result<Vec<(String, Value)>> {
        let mut out = Vec::new();
        for n in &mut self.nodes {
            let fmu = &self.fmus[n.fmu];
            for var in &fmu.variables {
                if matches!(
                    var.causality,
                    Causality::Parameter | Causality::CalculatedParameter
                ) {
                    out.push((format!("{}.{}", n.name, var.name), n.slave.get(var)?));
                }
            }
        }
        Ok(out)
    }

    /// Instance names in evaluation order.
    pub fn order(&self) -> Vec<&str> {
        self.order
            .iter()
            .map(|&i| self.nodes[i].name.as_str())
            .collect()
    }

    /// `instance.variable` names of every Real output, in recording order.
    pub fn output_names(&self) -> Vec<String> {
        self.nodes
            .iter()
            .flat_map(|n| n.out_names.iter().map(move |v| format!("{}.{v}", n.name)))
            .collect()
    }

    /// The unit of every Real output (same order as [`output_names`](Self::output_names); `""`
    /// where the FMU declares none).
    pub fn output_units(&self) -> Vec<String> {
        self.nodes
            .iter()
            .flat_map(|n| {
                let fmu = &self.fmus[n.fmu];
                n.out_names.iter().map(move |v| {
                    fmu.variable(v)
                        .and_then(|x| x.unit.clone())
                        .unwrap_or_default()
                })
            })
            .collect()
    }

    /// The current values of every Real output (same order as [`output_names`](Self::output_names)).
    pub fn outputs_into(&self, out: &mut Vec<f64>) {
        out.clear();
        for n in &self.nodes {
            out.extend_from_slice(&n.out);
        }
    }

    /// Current time: `t0 + macro_steps * dt`.
    pub fn time(&self) -> f64 {
        self.t0 + self.macro_steps as f64 * self.dt
    }

    fn due(&self, i: usize, tick: u32) -> bool {
        let stride = self.nodes[i].stride;
        stride == 1 || tick.is_multiple_of(stride)
    }

    fn set_inputs(&mut self, i: usize, links: &[usize]) -> Result<()> {
        if links.is_empty() {
            return Ok(());
        }
        // Jacobi sets every connected input at every point, as libcosim, Ecos and FMU containers do;
        // dependency order sets them when a value changed or its source took a new sample (an FMU
        // may tell a held input from a new sample by whether it was set).
        let mut changed = !self.nodes[i].inputs_sent || self.algorithm == Algorithm::Jacobi;
        for &li in links {
            let l = &mut self.links[li];
            let source_step = self.nodes[l.src].steps;
            changed |= l.sent_at_source_step != Some(source_step);
            l.sent_at_source_step = Some(source_step);
            let v = self.nodes[l.src].out[l.src_pos];
            let slot = &mut self.nodes[l.dst].in_vals[l.dst_pos];
            changed |= slot.to_bits() != v.to_bits();
            *slot = v;
        }
        if !changed {
            return Ok(());
        }
        let n = &mut self.nodes[i];
        n.slave.set_reals(&n.in_vrs, &n.in_vals)?;
        n.inputs_sent = true;
        Ok(())
    }

    /// Sets the inputs of node `i` that come through its early or its late links.
    fn set_link_inputs(&mut self, i: usize, which: Links) -> Result<()> {
        let links = match which {
            Links::Early => &mut self.early_links[i],
            Links::Late => &mut self.late_links[i],
        };
        let taken = std::mem::take(links);
        let result = self.set_inputs(i, &taken);
        match which {
            Links::Early => self.early_links[i] = taken,
            Links::Late => self.late_links[i] = taken,
        }
        result
    }

    /// The time `tick` sub-ticks into the current macro step, s.
    fn time_at(&self, tick: u32) -> f64 {
        self.t0 + (self.macro_steps as f64 + tick as f64 / self.max_substeps as f64) * self.dt
    }

    /// Reads the outputs of node `i` and stops on a non-finite value (an unstable loop), naming
    /// the variable and the time (`tick` sub-ticks into the current macro step).
    fn read_outputs(&mut self, i: usize, tick: u32) -> Result<()> {
        let n = &mut self.nodes[i];
        n.slave.get_reals(&n.out_vrs, &mut n.out)?;
        if let Some(j) = n.out.iter().position(|v| !v.is_finite()) {
            let (name, var, value) = (n.name.clone(), n.out_names[j].clone(), n.out[j]);
            return Err(unstable(&name, &var, value, self.time_at(tick)));
        }
        Ok(())
    }

    /// Reads the outputs of node `i` in `subset` and stops on a non-finite value, as
    /// [`Self::read_outputs`].
    fn read_subset(&mut self, i: usize, tick: u32, subset: Subset) -> Result<()> {
        let n = &mut self.nodes[i];
        let r = match subset {
            Subset::DependingOnLateInputs => &mut self.refresh[i],
            Subset::Linked => &mut self.linked[i],
        };
        if r.vrs.is_empty() {
            return Ok(());
        }
        n.slave.get_reals(&r.vrs, &mut r.values)?;
        for (&p, &v) in r.positions.iter().zip(&r.values) {
            n.out[p] = v;
        }
        if let Some(j) = r.values.iter().position(|v| !v.is_finite()) {
            let (name, var, value) = (
                n.name.clone(),
                n.out_names[r.positions[j]].clone(),
                r.values[j],
            );
            return Err(unstable(&name, &var, value, self.time_at(tick)));
        }
        Ok(())
    }

    /// Publishes the outputs of the instances due at `tick` (in order, Gauss-Seidel): all of
    /// them at a macro point (tick 0, where they are recorded), only those that feed other
    /// instances at a sub-step.
    fn propagate(&mut self, tick: u32) -> Result<()> {
        for k in 0..self.order.len() {
            let i = self.order[k];
            if !self.due(i, tick) {
                continue;
            }
            self.set_link_inputs(i, Links::Early)?;
            if tick == 0 {
                self.read_outputs(i, tick)?;
            } else {
                self.read_subset(i, tick, Subset::Linked)?;
            }
        }
        if self.algorithm == Algorithm::GaussSeidel && tick == 0 {
            for k in 0..self.order.len() {
                let i = self.order[k];
                if !self.refresh[i].positions.is_empty() && self.due(i, tick) {
                    self.set_link_inputs(i, Links::Late)?;
                    self.read_subset(i, tick, Subset::DependingOnLateInputs)?;
                }
            }
        }
        Ok(())
    }

    /// Advances one macro step (all sub-steps). The outputs at the new point are published.
    pub fn step(&mut self) -> Result<()> {
        for tick in 0..self.max_substeps {
            if tick > 0 && self.algorithm == Algorithm::GaussSeidel {
                self.propagate(tick)?;
            }
            for k in 0..self.order.len() {
                let i = self.order[k];
                if !self.due(i, tick) {
                    continue;
                }
                self.set_link_inputs(i, Links::Late)?;
            }
            for k in 0..self.order.len() {
                let i = self.order[k];
                if !self.due(i, tick) {
                    continue;
                }
                let n = &mut self.nodes[i];
                let h = self.dt / n.substeps as f64;
                let t = self.t0 + n.steps as f64 * h;
                n.slave
                    .do_step(t, h)
                    .with_context(|| format!("stopped at t = {t} s, the last completed point"))?;
                n.steps += 1;
            }
            if self.algorithm == Algorithm::Jacobi {
                for i in 0..self.nodes.len() {
                    self.read_outputs(i, tick + 1)?;
                }
            }
        }
        self.macro_steps += 1;
        if self.algorithm == Algorithm::GaussSeidel {
            self.propagate(0)?;
        }
        Ok(())
    }

    /// Terminates every instance.
    pub fn terminate(&mut self) -> Result<()> {
        for n in &mut self.nodes {
            n.slave.terminate()?;
        }
        Ok(())
    }
}

/// The name among `names` nearest to `name` by edit distance, if it is near enough to be a slip
/// (at most a third of its length, and at least one edit away from every other candidate).
fn closest<'a>(name: &str, names: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    fn distance(a: &str, b: &str) -> usize {
        let b: Vec<char> = b.chars().collect();
        let mut row: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut prev = row[0];
            row[0] = i + 1;
            for j in 0..b.len() {
                let cur = row[j + 1];
                row[j + 1] = (prev + usize::from(ca != b[j]))
                    .min(row[j] + 1)
                    .min(cur + 1);
                prev = cur;
            }
        }
        row[b.len()]
    }
    let mut scored: Vec<(usize, &str)> = names.map(|n| (distance(name, n), n)).collect();
    scored.sort();
    let limit = (name.chars().count() / 3).max(1);
    match scored.as_slice() {
        [(d, n), rest @ ..] if *d <= limit && rest.first().is_none_or(|r| r.0 > *d) => Some(n),
        _ => None,
    }
}

/// Topological order of the instances over the direct-feedthrough graph; an algebraic loop is
/// reported with its cycle of variables.
fn evaluation_order(nodes: &[Node], fmus: &[Rc<Fmu>], links: &[Link]) -> Result<Vec<usize>> {
    // Variable-level graph: node = (instance, variable index). Edges: connection output -> input;
    // input -> every output of the same instance that depends on it.
    let mut ids: HashMap<(usize, usize), usize> = HashMap::new();
    let mut labels: Vec<String> = Vec::new();
    let mut id = |inst: usize, var: usize, labels: &mut Vec<String>| -> usize {
        *ids.entry((inst, var)).or_insert_with(|| {
            labels.push(format!(
                "{}.{}",
                nodes[inst].name, fmus[nodes[inst].fmu].variables[var].name
            ));
            labels.len() - 1
        })
    };
    let mut edges: Vec<(usize, usize)> = Vec::new();
    let mut inst_edges: Vec<(usize, usize)> = Vec::new();
    for l in links {
        let sf = &fmus[nodes[l.src].fmu];
        let df = &fmus[nodes[l.dst].fmu];
        let sv = sf
            .variable_index(&nodes[l.src].out_names[l.src_pos])
            .expect("known");
        let dvr = nodes[l.dst].in_vrs[l.dst_pos];
        let dv = df
            .variables
            .iter()
            .position(|v| v.vr == dvr && v.causality == Causality::Input)
            .expect("known");
        let a = id(l.src, sv, &mut labels);
        let b = id(l.dst, dv, &mut labels);
        edges.push((a, b));
        // The instance-level order only needs the outputs that feed other instances; outputs that
        // depend on late inputs but feed nobody (e.g. the plant's command voltages) are refreshed
        // after the late inputs are set.
        let mut feeds = false;
        for (oi, o) in df.variables.iter().enumerate() {
            if o.causality == Causality::Output && o.depends_on.contains(&dv) {
                let c = id(l.dst, oi, &mut labels);
                edges.push((b, c));
                let coupled = links
                    .iter()
                    .any(|m| m.src == l.dst && nodes[m.src].out_names[m.src_pos] == o.name);
                feeds |= coupled;
            }
        }
        if feeds {
            inst_edges.push((l.src, l.dst));
        }
    }
    // Cycle detection (iterative DFS with colours) on the variable graph.
    let nv = labels.len();
    let mut adj = vec![Vec::new(); nv];
    for &(a, b) in &edges {
        adj[a].push(b);
    }
    let mut colour = vec![0u8; nv];
    let mut parent = vec![usize::MAX; nv];
    for s in 0..nv {
        if colour[s] != 0 {
            continue;
        }
        let mut stack = vec![(s, 0usize)];
        colour[s] = 1;
        while let Some(&mut (u, ref mut k)) = stack.last_mut() {
            if *k < adj[u].len() {
                let v = adj[u][*k];
                *k += 1;
                match colour[v] {
                    0 => {
                        colour[v] = 1;
                        parent[v] = u;
                        stack.push((v, 0));
                    }
                    1 => {
                        let mut cycle = vec![labels[v].clone()];
                        let mut w = u;
                        while w != v {
                            cycle.push(labels[w].clone());
                            w = parent[w];
                        }
                        cycle.push(labels[v].clone());
                        cycle[1..].reverse();
                        bail!(
                            "algebraic loop through direct feedthrough: {}",
                            cycle.join(" -> ")
                        );
                    }
                    _ => {}
                }
            } else {
                colour[u] = 2;
                stack.pop();
            }
        }
    }
    // Kahn's algorithm on instances, ties by declaration order.
    let n = nodes.len();
    let mut indeg = vec![0usize; n];
    let mut out_adj = vec![Vec::new(); n];
    inst_edges.sort();
    inst_edges.dedup();
    for &(a, b) in &inst_edges {
        if a != b {
            indeg[b] += 1;
            out_adj[a].push(b);
        }
    }
    let mut order = Vec::with_capacity(n);
    let mut ready: Vec<usize> = (0..n).filter(|&i| indeg[i] == 0).collect();
    while !ready.is_empty() {
        ready.sort_unstable_by(|a, b| b.cmp(a));
        let i = ready.pop().expect("non-empty");
        order.push(i);
        for &j in &out_adj[i] {
            indeg[j] -= 1;
            if indeg[j] == 0 {
                ready.push(j);
            }
        }
    }
    if order.len() != n {
        let stuck: Vec<&str> = (0..n)
            .filter(|i| !order.contains(i))
            .map(|i| nodes[i].name.as_str())
            .collect();
        bail!(
            "the instances {stuck:?} depend on each other through direct feedthrough in both directions; no evaluation order exists"
        );
    }
    Ok(order)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slip_gets_the_name_it_meant() {
        let names = ["gamma_factor", "pe_order", "pe_window", "mode"];
        assert_eq!(
            closest("gama_factor", names.into_iter()),
            Some("gamma_factor")
        );
        assert_eq!(closest("pe_windw", names.into_iter()), Some("pe_window"));
        assert_eq!(closest("sample_rate", names.into_iter()), None);
    }
}
