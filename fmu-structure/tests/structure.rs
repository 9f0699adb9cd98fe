//! End-to-end tests of the frame physics: modal check, the partition identity, the specimen coupling, the
//! El Centro reference response, the timing convention and determinism. Tolerances are stated at each
//! assertion.

use marths_benchmark::{
    Coupler, DEFAULT_INTENSITY, DT_S, IdealPs, InterfaceForce, Rayleigh, Record, Specimen, dof,
};
use marths_structure_model::{EquationState, Frame, FrameKind, Outputs, State, Structure};
use nalgebra::{DVector, Vector3};

fn el_centro() -> Vec<f64> {
    Record::builtin("el-centro")
        .unwrap()
        .sampled(DT_S, DEFAULT_INTENSITY)
}

fn run(kind: FrameKind, ag: &[f64]) -> Vec<Outputs> {
    let mut s = Structure::new(kind, DT_S);
    ag.iter()
        .map(|&a| s.step(a, InterfaceForce::ZERO))
        .collect()
}

fn peak(values: impl Iterator<Item = f64>) -> f64 {
    values.fold(0.0, |m, v| m.max(v.abs()))
}

#[test]
fn free_vibration_in_the_first_mode_matches_the_modal_analysis() {
    let frame = Frame::reference();
    let modes = frame.modes();
    let omega1 = modes.omega_rad_s[0];
    println!(
        "reference natural frequencies (rad/s): {:.3?}",
        &modes.omega_rad_s[..5]
    );
    println!(
        "substructure natural frequencies (rad/s): {:.3?}",
        &Frame::substructure().modes().omega_rad_s[..5]
    );
    // SAP2000's own modal table (package: REF_SAP2000_Model/Modes.PNG) lists 13.493, 79.803 and
    // 165.125 rad/s, the Rayleigh anchors being its modes 1 and 3. The exported K and M reproduce mode 3
    // (the first vertical mode) to 1e-5 and mode 2 to 0.4 %, but give a first (lateral) mode 6.7 % above
    // the anchor: omega1 = 14.396 rad/s, where the Rayleigh damping is 4.7 %, not 5 %.
    let sap = [13.493, 79.803, 165.125];
    assert!(
        (modes.omega_rad_s[2] / sap[2] - 1.0).abs() < 1e-4,
        "{:?}",
        modes.omega_rad_s
    );
    assert!(
        (modes.omega_rad_s[1] / sap[1] - 1.0).abs() < 5e-3,
        "{:?}",
        modes.omega_rad_s
    );
    assert!((omega1 - 14.396).abs() < 1e-3, "omega1 = {omega1}");

    // Start in mode 1 with U27 = 1 mm, V = 0, A = -omega1^2 U (equilibrium, C V = 0).
    let phi = modes.shapes.column(0);
    let u: DVector<f64> = phi * (1e-3 / phi[dof::STOREY_1_X]);
    let state = EquationState {
        a: &u * -(omega1 * omega1),
        v: DVector::zeros(29),
        u,
    };
    let mut s = Structure::new(FrameKind::Reference, DT_S);
    s.set_equation_state(&state, 0).unwrap();
    let n = 6 * 1024;
    let x: Vec<f64> = (0..n)
        .map(|_| s.step(0.0, InterfaceForce::ZERO).x_mm)
        .collect();

    // Rayleigh damping is classical: the motion stays in mode 1 (x2/x = phi26/phi27 to 1e-9).
    let ratio = phi[dof::STOREY_2_X] / phi[dof::STOREY_1_X];
    let last = s.outputs();
    assert!((last.x2_m * 1000.0 / last.x_mm - ratio).abs() < 1e-9);

    // Damped frequency from the upward zero crossings (linear interpolation between samples).
    let crossings: Vec<f64> = (1..n)
        .filter(|&k| x[k - 1] < 0.0 && x[k] >= 0.0)
        .map(|k| (k as f64 - 1.0 + x[k - 1] / (x[k - 1] - x[k])) * DT_S)
        .collect();
    let periods = crossings.len() - 1;
    let omega_d = 2.0 * std::f64::consts::PI * periods as f64 / (crossings[periods] - crossings[0]);
    let zeta = Rayleigh::benchmark().damping_ratio(omega1);
    let expected = omega1 * (1.0 - zeta * zeta).sqrt();
    println!(
        "omega1 = {omega1:.4} rad/s, zeta1 = {zeta:.5}, damped: measured {omega_d:.4}, expected {expected:.4}"
    );
    // Newmark's period elongation is (omega dt)^2 / 12 = 1.4e-5 here: 1e-4 relative.
    assert!(
        (omega_d / expected - 1.0).abs() < 1e-4,
        "{omega_d} vs {expected}"
    );
    // Logarithmic decrement over the run's positive peaks: zeta to 2 % of its value.
    let peaks: Vec<f64> = (1..n - 1)
        .filter(|&k| x[k] > x[k - 1] && x[k] >= x[k + 1] && x[k] > 0.0)
        .map(|k| x[k])
        .collect();
    let cycles = (peaks.len() - 1) as f64;
    let delta = (peaks[0] / peaks[peaks.len() - 1]).ln() / cycles;
    let zeta_measured =
        delta / (4.0 * std::f64::consts::PI * std::f64::consts::PI + delta * delta).sqrt();
    assert!(
        (zeta_measured / zeta - 1.0).abs() < 0.02,
        "zeta {zeta_measured} vs {zeta}"
    );
}

/// The ideal PS's restoring force along [27, 29, 21] from the frame state: KP u + CP v + MP (a + ag) on x.
/// `absolute_inertia` = false takes the inertia of the relative acceleration only.
fn ideal_ps_force(
    ps: &IdealPs,
    state: &EquationState,
    ag: f64,
    absolute_inertia: bool,
) -> InterfaceForce {
    let pick = |x: &DVector<f64>| Vector3::from_fn(|i, _| x[dof::IDEAL_PS[i]]);
    let mut f = ps.k * pick(&state.u) + ps.c * pick(&state.v);
    f[0] += ps.mass_x_kg * (state.a[dof::STOREY_1_X] + if absolute_inertia { ag } else { 0.0 });
    InterfaceForce {
        f_x: f[0],
        m_j6: f[1],
        m_j7: f[2],
    }
}

/// Runs the reference and, fed step by step with the ideal PS's force computed from the reference's own
/// state, the substructure; returns the largest difference of U relative to the reference's peak |U|
/// (translations and rotations separately).
fn partition_mismatch(absolute_inertia: bool) -> (f64, f64) {
    let ag = el_centro();
    let ps = IdealPs::benchmark();
    let mut reference = Structure::new(FrameKind::Reference, DT_S);
    let mut ns = Structure::new(FrameKind::Substructure, DT_S);
    let rotations = [
        dof::JOINT_7_ROTATION,
        dof::JOINT_6_ROTATION,
        dof::JOINT_12_ROTATION,
        dof::JOINT_16_ROTATION,
    ];
    let translations = [dof::STOREY_1_X, dof::STOREY_2_X, dof::STOREY_3_X];
    let (mut diff, mut size) = ([0.0_f64; 2], [0.0_f64; 2]);
    for &a in &ag {
        reference.step(a, InterfaceForce::ZERO);
        let reference_state = reference.equation_state();
        ns.step(
            a,
            ideal_ps_force(&ps, &reference_state, a, absolute_inertia),
        );
        let ns_u = ns.equation_state().u;
        let reference_u = reference.equation_state().u;
        for (class, dofs) in [&translations[..], &rotations[..]].into_iter().enumerate() {
            for &i in dofs {
                diff[class] = diff[class].max((ns_u[i] - reference_u[i]).abs());
                size[class] = size[class].max(reference_u[i].abs());
            }
        }
    }
    (diff[0] / size[0], diff[1] / size[1])
}

#[test]
fn substructure_plus_ideal_ps_reproduces_the_reference() {
    // M_N a + C_N v + K_N u + F = -M_N Gamma ag with F = KP u + CP v + MP (a + Gamma ag) is, term by term,
    // M a + C v + K u = -M Gamma ag: the NS fed with the ideal PS's force follows the reference to round-off.
    let (translation, rotation) = partition_mismatch(true);
    println!(
        "NS + ideal PS (absolute inertia) vs reference: {translation:.2e} (x), {rotation:.2e} (theta)"
    );
    assert!(
        translation < 1e-9 && rotation < 1e-9,
        "{translation:e}, {rotation:e}"
    );

    // The benchmark's NS keeps M_N in its ground term, so a specimen that resists with its relative
    // acceleration only (a fixed-base specimen) misses MP(1,1) ag = 902.5 kg x ag at DOF 27.
    let (translation, rotation) = partition_mismatch(false);
    println!(
        "NS + ideal PS (relative inertia) vs reference: {translation:.2e} (x), {rotation:.2e} (theta)"
    );
    assert!(
        translation > 1e-3,
        "the ground-inertia term of the PS mass is not negligible: {translation:e}"
    );
}

#[test]
fn el_centro_reference_response() {
    let out = run(FrameKind::Reference, &el_centro());
    assert_eq!(out.len(), 42_169);
    let x = peak(out.iter().map(|o| o.x_mm));
    let theta = peak(out.iter().map(|o| o.theta_rad));
    let x2 = peak(out.iter().map(|o| o.x2_m));
    let x3 = peak(out.iter().map(|o| o.x3_m));
    let theta2 = peak(out.iter().map(|o| o.theta2_rad));
    let theta3 = peak(out.iter().map(|o| o.theta3_rad));
    let t_peak = out.iter().position(|o| o.x_mm.abs() == x).unwrap() as f64 * DT_S;
    println!(
        "El Centro x 0.4, reference: peak x = {x:.4} mm at {t_peak:.3} s, theta = {theta:.4e} rad, \
         x2 = {:.4} mm, theta2 = {theta2:.4e}, x3 = {:.4} mm, theta3 = {theta3:.4e}",
        x2 * 1000.0,
        x3 * 1000.0
    );
    // Regression values of this implementation (1e-6 relative); the fmpy/numpy check re-derives them.
    let measured = [x, theta, x2 * 1000.0, theta2, x3 * 1000.0, theta3];
    let expected = [
        3.991709638,
        1.0064630572e-2,
        11.531700429,
        1.2592741426e-2,
        19.815013580,
        1.2842197711e-2,
    ];
    for (m, e) in measured.iter().zip(expected) {
        assert!((m / e - 1.0).abs() < 1e-6, "{measured:?}");
    }
    // Displacements relative to the ground grow up the height (first-mode dominated).
    assert!(x < x2 * 1000.0 && x2 < x3, "{x} {x2} {x3}");
    // The actuator targets follow the coupler kinematics of (x, theta).
    let c = Coupler::benchmark();
    for o in out.iter().step_by(97) {
        let expected = c.actuator_targets_mm(o.x_mm / 1000.0, o.theta_rad);
        for (target, expected) in o.x_target_mm.iter().zip(expected) {
            assert!((target - expected).abs() < 1e-12, "{o:?}");
        }
    }
    // The record ends with 5 s of zeros: the response has decayed (Rayleigh, 5 %).
    assert!(out.last().unwrap().x_mm.abs() < 1e-3 * x);
}

#[test]
fn outputs_at_a_point_have_direct_feedthrough_and_do_not_depend_on_how_often_they_are_read() {
    let ag = el_centro();
    let plain = run(FrameKind::Substructure, &ag[..3000]);

    let mut s = Structure::new(FrameKind::Substructure, DT_S);
    // t_0 with a nonzero ag: the outputs at t_0 already respond (implicit Newmark from rest).
    let first = s.evaluate(1.0, InterfaceForce::ZERO);
    assert!(first.x_mm != 0.0 && first.ag_applied_mps2 == 1.0);
    assert_eq!(s.state().steps, 0, "evaluate does not commit");
    // A force input moves the outputs too (NS only).
    let with_force = s.evaluate(
        1.0,
        InterfaceForce {
            f_x: 1e3,
            m_j7: 0.0,
            m_j6: 0.0,
        },
    );
    assert!(with_force.x_mm < first.x_mm, "a restoring force reduces x");
    s.reset();

    for (k, &a) in ag[..3000].iter().enumerate() {
        // Reads with other inputs in between (a master iterating) leave no trace.
        s.evaluate(
            a + 1.0,
            InterfaceForce {
                f_x: 5.0,
                m_j7: -3.0,
                m_j6: 2.0,
            },
        );
        let seen = s.evaluate(a, InterfaceForce::ZERO);
        let committed = s.step(a, InterfaceForce::ZERO);
        assert_eq!(seen, committed);
        assert_eq!(committed, plain[k], "step {k}");
        assert_eq!(s.outputs(), committed);
        assert_eq!(s.state().steps, k as u64 + 1);
    }

    let mut r = Structure::new(FrameKind::Reference, DT_S);
    let a = r.evaluate(0.7, InterfaceForce::ZERO);
    let b = r.evaluate(
        0.7,
        InterfaceForce {
            f_x: 1e6,
            m_j7: 1e4,
            m_j6: 1e4,
        },
    );
    assert_eq!(a, b, "the reference ignores the force inputs");
}

#[test]
fn runs_are_deterministic_and_restorable() {
    let ag = el_centro();
    let first = run(FrameKind::Substructure, &ag);
    let second = run(FrameKind::Substructure, &ag);
    assert!(first == second, "two runs are bit for bit identical");

    let mut s = Structure::new(FrameKind::Substructure, DT_S);
    for &a in &ag[..20_000] {
        s.step(a, InterfaceForce::ZERO);
    }
    let saved: State = s.state().clone();
    let clone = s.clone();
    let rest: Vec<Outputs> = ag[20_000..]
        .iter()
        .map(|&a| s.step(a, InterfaceForce::ZERO))
        .collect();
    assert!(rest[..] == first[20_000..]);

    let mut restored = Structure::new(FrameKind::Substructure, DT_S);
    restored.set_state(&saved).unwrap();
    let again: Vec<Outputs> = ag[20_000..]
        .iter()
        .map(|&a| restored.step(a, InterfaceForce::ZERO))
        .collect();
    assert!(again == rest, "set_state restores the run");
    let mut clone = clone;
    assert!(
        ag[20_000..]
            .iter()
            .map(|&a| clone.step(a, InterfaceForce::ZERO))
            .eq(rest.iter().copied())
    );

    let bad = State {
        q: DVector::zeros(28),
        ..saved
    };
    assert!(restored.set_state(&bad).is_err());
}

/// J = 100 std(ns - ref) / std(ref) and 100 max|ns - ref| / max|ref| (docs/benchmark.md "Evaluation
/// criteria", std N-1).
fn j_std_and_peak(ns: &[f64], reference: &[f64]) -> (f64, f64) {
    let std = |v: &[f64]| {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    };
    let diff: Vec<f64> = ns.iter().zip(reference).map(|(a, b)| a - b).collect();
    let peak_of = |v: &[f64]| peak(v.iter().copied());
    (
        100.0 * std(&diff) / std(reference),
        100.0 * peak_of(&diff) / peak_of(reference),
    )
}

/// The substructure coupled to the 5-DOF specimen with perfect tracking: at every point the specimen
/// sees the NS's own (x, theta) and the force is fed back within the point (fixed-point iteration on
/// `evaluate`). With `flip_theta` the specimen is (wrongly) driven by +U21 and fed back with F(21) = +f2.
fn ns_with_perfect_specimen(ag: &[f64], flip_theta: bool) -> Vec<Outputs> {
    let sign = if flip_theta { -1.0 } else { 1.0 };
    let mut ns = Structure::new(FrameKind::Substructure, DT_S);
    let mut specimen = Specimen::new();
    ag.iter()
        .map(|&a| {
            let mut force = InterfaceForce::ZERO;
            let mut out = ns.evaluate(a, force);
            for _ in 0..100 {
                let f = specimen.force(out.x_mm / 1000.0, sign * out.theta_rad, DT_S);
                let next = InterfaceForce {
                    f_x: f.f_x,
                    m_j7: sign * f.m_j7,
                    m_j6: sign * f.m_j6,
                };
                let converged = (next.f_x - force.f_x).abs() <= 1e-9 * next.f_x.abs().max(1.0);
                force = next;
                out = ns.evaluate(a, force);
                if converged {
                    break;
                }
            }
            specimen.step(out.x_mm / 1000.0, sign * out.theta_rad, DT_S);
            ns.step(a, force)
        })
        .collect()
}

#[test]
fn substructure_with_the_specimen_under_perfect_tracking_sits_at_the_papers_floor() {
    // The specimen is not the ideal PS, so even perfect actuators leave J8/J10 > 0 (docs/benchmark.md
    // "The J7-J10 floor"). The paper's RCHP, El Centro (Table 2): J8 = 7.09, 6.66, 6.82, 6.66 and J10 = 5.39,
    // 5.35, 5.26, 5.29 for x2, theta2, x3, theta3. Perfect tracking must land within 1 point of them; a
    // wrong theta convention lands near 50-60 %.
    let ag = el_centro();
    let reference = run(FrameKind::Reference, &ag);
    let series = |out: &[Outputs]| -> [Vec<f64>; 4] {
        [
            out.iter().map(|o| o.x2_m).collect(),
            out.iter().map(|o| o.theta2_rad).collect(),
            out.iter().map(|o| o.x3_m).collect(),
            out.iter().map(|o| o.theta3_rad).collect(),
        ]
    };
    let reference_series = series(&reference);
    let j = |out: &[Outputs]| -> Vec<(f64, f64)> {
        series(out)
            .iter()
            .zip(&reference_series)
            .map(|(ns, r)| j_std_and_peak(ns, r))
            .collect()
    };
    let ours = j(&ns_with_perfect_specimen(&ag, false));
    println!("perfect tracking, El Centro: (J8, J10) for x2, theta2, x3, theta3 = {ours:.2?}");
    let paper = [(7.09, 5.39), (6.66, 5.35), (6.82, 5.26), (6.66, 5.29)];
    for ((j8, j10), (p8, p10)) in ours.iter().zip(paper) {
        assert!((j8 - p8).abs() < 1.0 && (j10 - p10).abs() < 1.0, "{ours:?}");
    }
    let flipped = j(&ns_with_perfect_specimen(&ag, true));
    println!("with theta = +U21: {flipped:.2?}");
    assert!(flipped.iter().all(|&(j8, _)| j8 > 30.0), "{flipped:?}");
}
