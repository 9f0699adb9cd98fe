//! The controller's parameters as variable-table entries, written once for the two controller
//! FMUs: marths_controller (`fmu.rs`, the benchmark's two actuators) and marths_rig_controller
//! (`rig_fmu.rs`, a rig file's n). Each function appends a group of entries, in the order both
//! tables list them; the start values are `d`'s.

use crate::controller::{ControllerParams, Mode};
use marths_fmi2::{Table, Type, Variable, readable, static_str, store};

/// A controller FMU instance: its parameters, as the table's accessors reach them.
pub(crate) trait Parameters: 'static {
    /// The parameters.
    fn params(&self) -> &ControllerParams;
    /// The parameters, to set one.
    fn params_mut(&mut self) -> &mut ControllerParams;
}

/// `mode`.
pub(crate) fn mode<M: Parameters, O: 'static>(t: &mut Table<M, O>, d: &ControllerParams) {
    t.integer(
        Variable::parameter("mode", Type::integer_in(d.mode as i32, 0, 3)).description(
            "control law: 0 open loop (u = x_target), 1 H-infinity loop shaping alone, \
             2 RCHP (loop shaping + polynomial extrapolation), 3 LQG (reconstruction of the benchmark's baseline)",
        ),
        |m| m.params().mode as i32,
        |m, v| {
            m.params_mut().mode =
                Mode::from_i32(v).ok_or_else(|| format!("mode = {v}: must be 0..3"))?;
            Ok(())
        },
    );
}

/// W1_i of actuators `channels` (b1, b0, a0 each), named `names(i, k)` and described
/// `descriptions(i, k)` for actuator i (0-based) and coefficient k.
pub(crate) fn w1<M: Parameters, O: 'static>(
    t: &mut Table<M, O>,
    d: &ControllerParams,
    i: usize,
    names: [&'static str; 3],
    descriptions: [&'static str; 3],
) {
    for k in 0..3 {
        t.real(
            Variable::parameter(names[k], Type::real(d.weights.w1[i][k]))
                .description(descriptions[k]),
            move |m| m.params().weights.w1[i][k],
            move |m, v| store(&mut m.params_mut().weights.w1[i][k], v),
        );
    }
}

/// W2_i of actuator `i` (c1, d1), as [`w1`].
pub(crate) fn w2<M: Parameters, O: 'static>(
    t: &mut Table<M, O>,
    d: &ControllerParams,
    i: usize,
    names: [&'static str; 2],
    descriptions: [&'static str; 2],
) {
    for k in 0..2 {
        t.real(
            Variable::parameter(names[k], Type::real(d.weights.w2[i][k]).unit("s").min(0.0))
                .description(descriptions[k]),
            move |m| m.params().weights.w2[i][k],
            move |m, v| store(&mut m.params_mut().weights.w2[i][k], v),
        );
    }
}

/// `gamma_factor` and `pe_order`.
pub(crate) fn gamma_and_order<M: Parameters, O: 'static>(
    t: &mut Table<M, O>,
    d: &ControllerParams,
) {
    t.real(
        Variable::parameter("gamma_factor", Type::real(d.gamma_factor))
            .description("gamma = gamma_factor * gamma_min (> 1)"),
        |m| m.params().gamma_factor,
        |m, v| {
            if v <= 1.0 {
                let v = readable(v);
                return Err(format!(
                    "gamma_factor = {v}: must be > 1 (at gamma = gamma_min the central controller does not exist)"
                ));
            }
            store(&mut m.params_mut().gamma_factor, v)
        },
    )
    .integer(
        Variable::parameter("pe_order", Type::integer_in(d.pe_order as i32, 0, 8))
            .description("order of the polynomial extrapolation (0: off; up to 8, higher orders amplify noise)"),
        |m| m.params().pe_order as i32,
        |m, v| store(&mut m.params_mut().pe_order, v as usize),
    );
}

/// `pe_delay_1` .. `pe_delay_n`.
pub(crate) fn pe_delays<M: Parameters, O: 'static>(t: &mut Table<M, O>, d: &ControllerParams) {
    for i in 0..d.pe_delay_s.len() {
        let description = if i == 0 {
            "extrapolation horizon of actuator 1 (0: the designed loop's delay tau_1)".to_string()
        } else {
            format!(
                "extrapolation horizon of actuator {} (0: tau_{})",
                i + 1,
                i + 1
            )
        };
        t.real(
            Variable::parameter(
                static_str(format!("pe_delay_{}", i + 1)),
                Type::real(d.pe_delay_s[i]).unit("s").min(0.0),
            )
            .description(static_str(description)),
            move |m| m.params().pe_delay_s[i],
            move |m, v| store(&mut m.params_mut().pe_delay_s[i], v),
        );
    }
}

/// `delay_band`, `sample_time` and `target_sample_time`.
pub(crate) fn timing<M: Parameters, O: 'static>(t: &mut Table<M, O>, d: &ControllerParams) {
    t.real(
        Variable::parameter(
            "delay_band",
            Type::real(d.delay_band_rad_s).unit("rad/s").min(0.0),
        )
        .description("band over which tau_i = mean of -phase(T_ii)/w is taken"),
        |m| m.params().delay_band_rad_s,
        |m, v| store(&mut m.params_mut().delay_band_rad_s, v),
    )
    .real(
        Variable::parameter(
            "sample_time",
            Type::real(d.sample_time_s).unit("s").min(0.0),
        )
        .description("the controller's sample time: every doStep is a whole number of samples"),
        |m| m.params().sample_time_s,
        |m, v| {
            if v <= 0.0 {
                let v = readable(v);
                return Err(format!("sample_time = {v} s must be > 0"));
            }
            store(&mut m.params_mut().sample_time_s, v)
        },
    )
    .real(
        Variable::parameter(
            "target_sample_time",
            Type::real(d.target_sample_time_s).unit("s").min(0.0),
        )
        .description("period of the target samples the extrapolation works on (0: sample_time)"),
        |m| m.params().target_sample_time_s,
        |m, v| store(&mut m.params_mut().target_sample_time_s, v),
    );
}

/// The LQG tracker's six weights.
pub(crate) fn lqg<M: Parameters, O: 'static>(t: &mut Table<M, O>, d: &ControllerParams) {
    t.real(
        Variable::parameter("lqg_q_integral", Type::real(d.lqg.q_integral).min(0.0))
            .description("LQG weight on the integrated tracking error (per mm2 s2)"),
        |m| m.params().lqg.q_integral,
        |m, v| store(&mut m.params_mut().lqg.q_integral, v),
    )
    .real(
        Variable::parameter("lqg_q_output", Type::real(d.lqg.q_output).min(0.0))
            .description("LQG weight on the measured displacement (per mm2)"),
        |m| m.params().lqg.q_output,
        |m, v| store(&mut m.params_mut().lqg.q_output, v),
    )
    .real(
        Variable::parameter("lqg_r_input", Type::real(d.lqg.r_input).min(0.0))
            .description("LQG weight on the command (per mm2)"),
        |m| m.params().lqg.r_input,
        |m, v| store(&mut m.params_mut().lqg.r_input, v),
    )
    .real(
        Variable::parameter(
            "lqg_w_process",
            Type::real(d.lqg.w_process).min(0.0).unit("mm2"),
        )
        .description("LQG Kalman filter: process-noise variance on the command per sample"),
        |m| m.params().lqg.w_process,
        |m, v| store(&mut m.params_mut().lqg.w_process, v),
    )
    .real(
        Variable::parameter(
            "lqg_v_measurement",
            Type::real(d.lqg.v_measurement).min(0.0).unit("mm2"),
        )
        .description("LQG Kalman filter: measurement-noise variance"),
        |m| m.params().lqg.v_measurement,
        |m, v| store(&mut m.params_mut().lqg.v_measurement, v),
    )
    .real(
        Variable::parameter(
            "lqg_feedforward",
            Type::real(d.lqg.feedforward).min(0.0).max(1.0),
        )
        .description("LQG: fraction (0..1) of the static reference feedforward"),
        |m| m.params().lqg.feedforward,
        |m, v| store(&mut m.params_mut().lqg.feedforward, v),
    );
}

/// `pe_window` and `startup_time`.
pub(crate) fn window_and_startup<M: Parameters, O: 'static>(
    t: &mut Table<M, O>,
    d: &ControllerParams,
) {
    t.integer(
        Variable::parameter(
            "pe_window",
            Type::integer_in(
                d.pe_window as i32,
                0,
                marths_control::rchp::MAX_PE_WINDOW as i32,
            ),
        )
        .description(
            "target samples the extrapolating polynomial is least-squares fitted to (0 up to pe_order + 1: the Lagrange polynomial through pe_order + 1 samples, the paper's eq. 17)",
        ),
        |m| m.params().pe_window as i32,
        |m, v| store(&mut m.params_mut().pe_window, v as usize),
    );
    t.real(
        Variable::parameter(
            "startup_time",
            Type::real(d.startup_s).unit("s").min(0.0).max(60.0),
        )
        .description(
            "the feedback laws' reference fades in from zero over this time at the start (raised cosine), so a target that does not start at rest is not met with a kick (0: no fade-in)",
        ),
        |m| m.params().startup_s,
        |m, v| store(&mut m.params_mut().startup_s, v),
    );
}
