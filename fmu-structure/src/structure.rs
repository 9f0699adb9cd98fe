//! The frame stepped at the communication points: the physics of the marths_structure FMU.
//!
//! # Timing (interfaces.md "One communication point")
//! At communication point t_n = n dt the inputs are ag(t_n) and the specimen force F(t_n). The outputs at
//! t_n are those of U_n, the Newmark solution computed from the *committed* state (U, V, A at t_n-1) and
//! these inputs: the structure has direct feedthrough from ag and the forces to every output (implicit
//! Newmark), as the benchmark's Simulink MATLAB Function blocks do (their Unit Delays hold the previous
//! step). The state before the first step is rest, so the outputs at t_0 are computed from rest and
//! ag(t_0), F(t_0).
//!
//! [`Structure::evaluate`] computes the outputs at t_n without committing (the step in modal coordinates,
//! [`crate::modal`]; repeated calls with unchanged inputs reuse the solution), so a wrapper can answer
//! output requests after each change of inputs. [`Structure::step`] evaluates (or reuses the evaluation)
//! and commits U_n, V_n, A_n: the next evaluation is then for t_n+1. After the step for t_n, `steps()` =
//! n + 1.
//!
//! # Force convention
//! The load of step n is P_n = -F_n - M Gamma ag_n (the package's `R = ... - F - M Ag`), i.e.
//! M a + C v + K u + F = -M Gamma ag: F is the specimen's restoring force along the frame's equations,
//! F(27) = f_x, F(21) = m_j7, F(29) = m_j6 ([`InterfaceForce`], produced by [`marths_benchmark::Specimen`]).
//! The reference ignores F; the substructure uses its own M_N in the ground term.

use marths_benchmark::{Coupler, InterfaceForce, dof};
use nalgebra::DVector;
use thiserror::Error;

use crate::frame::{Frame, FrameKind};
use crate::modal::ModalNewmark;
use crate::newmark::NewmarkConstants;

/// The outputs at one communication point (interfaces.md marths_structure).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    /// Actuator targets x_target_1, x_target_2 by the coupler kinematics of (x, theta), mm.
    pub x_target_mm: [f64; 2],
    /// Interface (joint 7) horizontal displacement x = 1000 U27, mm.
    pub x_mm: f64,
    /// Interface rotation theta = -U21 (counter-clockwise), rad.
    pub theta_rad: f64,
    /// Storey 2 horizontal displacement x2 = U26, m.
    pub x2_m: f64,
    /// Joint 12 rotation theta2 = U22 (no sign flip), rad.
    pub theta2_rad: f64,
    /// Storey 3 horizontal displacement x3 = U13, m.
    pub x3_m: f64,
    /// Joint 16 rotation theta3 = U3 (no sign flip), rad.
    pub theta3_rad: f64,
    /// The ground acceleration applied, m/s^2.
    pub ag_applied_mps2: f64,
}

/// The committed state in modal coordinates ([`crate::modal`]): what an FMU must save to restore a
/// run bit for bit (besides its inputs).
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Modal displacements q of the last committed step, 29 entries.
    pub q: DVector<f64>,
    /// Modal velocities q'.
    pub qd: DVector<f64>,
    /// Modal accelerations q''.
    pub qdd: DVector<f64>,
    /// Number of committed steps.
    pub steps: u64,
    /// Ground acceleration of the last committed step, m/s^2 (reported by [`Structure::outputs`]).
    pub ag_mps2: f64,
}

impl State {
    fn rest(n: usize) -> Self {
        Self {
            q: DVector::zeros(n),
            qd: DVector::zeros(n),
            qdd: DVector::zeros(n),
            steps: 0,
            ag_mps2: 0.0,
        }
    }
}

/// The committed state in the frame's equations: displacements U (m, rad), velocities V and
/// accelerations A (immaterial on the massless equations), 29 entries each.
#[derive(Debug, Clone, PartialEq)]
pub struct EquationState {
    /// U.
    pub u: DVector<f64>,
    /// V.
    pub v: DVector<f64>,
    /// A.
    pub a: DVector<f64>,
}

/// A state that does not fit the structure.
#[derive(Debug, Error, PartialEq)]
pub enum StateError {
    /// A vector has the wrong length.
    #[error("state vector {name} has {found} entries, the frame has {expected} equations")]
    Length {
        /// `q`, `qd`, `qdd` (or `u`, `v`, `a`).
        name: &'static str,
        /// The frame's number of equations (29).
        expected: usize,
        /// The vector's length.
        found: usize,
    },
}

/// The reference structure or the numerical substructure, stepped by Newmark's average acceleration rule.
/// `Clone` copies everything (also a way to save and restore a run); stepping does not allocate.
#[derive(Debug, Clone)]
pub struct Structure {
    kind: FrameKind,
    dt_s: f64,
    newmark: ModalNewmark,
    coupler: Coupler,
    state: State,
    /// q_n of the last evaluation.
    trial_q: DVector<f64>,
    /// The inputs (bit patterns of ag, f_x, m_j7, m_j6) that `trial_q` was solved for, if still valid.
    trial_inputs: Option<[u64; 4]>,
}

/// The output equations, in the order of [`ModalNewmark::outputs`].
pub(crate) const OUTPUT_EQUATIONS: [usize; 6] = [
    dof::STOREY_1_X,
    dof::JOINT_7_ROTATION,
    dof::STOREY_2_X,
    dof::JOINT_12_ROTATION,
    dof::STOREY_3_X,
    dof::JOINT_16_ROTATION,
];

/// The modal Newmark step of the benchmark's `frame` (Rayleigh damping of the benchmark, average
/// acceleration at `dt_s`) with its load shapes: the ground load, and for the substructure the
/// three interface forces; P_n = -M Gamma ag_n - e27 F27 - e21 F21 - e29 F29.
pub(crate) fn benchmark_step(
    frame: &Frame,
    kind: FrameKind,
    dt_s: f64,
) -> (ModalNewmark, Vec<DVector<f64>>) {
    let n = frame.k.nrows();
    let unit = |j: usize| DVector::from_fn(n, |i, _| f64::from(u8::from(i == j)));
    let mut loads = vec![frame.ground_load_vector()];
    if kind == FrameKind::Substructure {
        let interface = [
            dof::STOREY_1_X,
            dof::JOINT_7_ROTATION,
            dof::JOINT_6_ROTATION,
        ];
        loads.extend(interface.map(unit));
    }
    let rayleigh = marths_benchmark::Rayleigh::benchmark();
    let newmark = ModalNewmark::new(
        &frame.m,
        &frame.c,
        &frame.k,
        (rayleigh.a0_per_s, rayleigh.a1_s),
        NewmarkConstants::average_acceleration(dt_s),
        &loads,
        &OUTPUT_EQUATIONS,
    )
    .expect("the benchmark's frames have a modal form");
    (newmark, loads)
}

impl Structure {
    /// The frame of `kind` at rest, with time step `dt_s` (the benchmark: 1/1024 s).
    pub fn new(kind: FrameKind, dt_s: f64) -> Self {
        assert!(
            dt_s > 0.0 && dt_s.is_finite(),
            "the time step must be positive, got {dt_s}"
        );
        let frame = Frame::new(kind);
        let n = frame.k.nrows();
        let (newmark, _) = benchmark_step(&frame, kind, dt_s);
        Self {
            kind,
            dt_s,
            newmark,
            coupler: Coupler::benchmark(),
            state: State::rest(n),
            trial_q: DVector::zeros(n),
            trial_inputs: None,
        }
    }

    /// Which frame.
    pub fn kind(&self) -> FrameKind {
        self.kind
    }

    /// The time step, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The outputs at the current communication point for the inputs `ag_mps2` (m/s^2) and `force`,
    /// without committing (see the module's timing notes). The reference ignores `force`.
    pub fn evaluate(&mut self, ag_mps2: f64, force: InterfaceForce) -> Outputs {
        self.solve(ag_mps2, force);
        self.outputs_of(&self.trial_q, ag_mps2)
    }

    /// q_n for the inputs into `trial_q` (reused while the inputs are unchanged).
    fn solve(&mut self, ag_mps2: f64, force: InterfaceForce) {
        let force = match self.kind {
            FrameKind::Reference => InterfaceForce::ZERO,
            FrameKind::Substructure => force,
        };
        let key = [ag_mps2, force.f_x, force.m_j7, force.m_j6].map(f64::to_bits);
        if self.trial_inputs != Some(key) {
            let State { q, qd, qdd, .. } = &self.state;
            let p = [-ag_mps2, -force.f_x, -force.m_j7, -force.m_j6];
            let p = match self.kind {
                FrameKind::Reference => &p[..1],
                FrameKind::Substructure => &p[..],
            };
            self.newmark.solve_into(
                q.as_slice(),
                qd.as_slice(),
                qdd.as_slice(),
                p,
                self.trial_q.as_mut_slice(),
            );
            self.trial_inputs = Some(key);
        }
    }

    /// Commits the current communication point for these inputs (as [`Structure::step`], without
    /// computing the outputs).
    pub fn commit(&mut self, ag_mps2: f64, force: InterfaceForce) {
        self.solve(ag_mps2, force);
        let State {
            q,
            qd,
            qdd,
            steps,
            ag_mps2: ag,
        } = &mut self.state;
        self.newmark.advance(
            q.as_mut_slice(),
            qd.as_mut_slice(),
            qdd.as_mut_slice(),
            self.trial_q.as_slice(),
        );
        *steps += 1;
        *ag = ag_mps2;
        self.trial_inputs = None;
    }

    /// Evaluates the current communication point and commits it (advances to the next one). Returns the
    /// outputs at the committed point.
    pub fn step(&mut self, ag_mps2: f64, force: InterfaceForce) -> Outputs {
        let outputs = self.evaluate(ag_mps2, force);
        self.commit(ag_mps2, force);
        outputs
    }

    /// The outputs of the last committed step (all zero at rest).
    pub fn outputs(&self) -> Outputs {
        self.outputs_of(&self.state.q, self.state.ag_mps2)
    }

    /// Back to rest, step count 0 (in place, no allocation).
    pub fn reset(&mut self) {
        let State {
            q,
            qd,
            qdd,
            steps,
            ag_mps2,
        } = &mut self.state;
        for x in [q, qd, qdd] {
            x.fill(0.0);
        }
        *steps = 0;
        *ag_mps2 = 0.0;
        self.trial_inputs = None;
    }

    /// Whether the committed state (U, V, A) is finite: one sum per vector (an infinity or NaN
    /// anywhere makes it non-finite), cheap enough for every step.
    pub fn state_is_finite(&self) -> bool {
        let s = &self.state;
        let sum = |x: &DVector<f64>| x.as_slice().iter().sum::<f64>();
        (sum(&s.q) + sum(&s.qd) + sum(&s.qdd)).is_finite()
    }

    /// The committed state (modal coordinates).
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Number of committed steps.
    pub fn steps(&self) -> u64 {
        self.state.steps
    }

    /// The committed state in the frame's equations (allocates).
    pub fn equation_state(&self) -> EquationState {
        let s = &self.state;
        EquationState {
            u: self.newmark.to_equations(&s.q),
            v: self.newmark.to_equations(&s.qd),
            a: self.newmark.to_equations(&s.qdd),
        }
    }

    /// Sets the committed state from the frame's equations (an initial condition; allocates), with
    /// `steps` committed steps. Round trips through modal coordinates: use [`Structure::set_state`]
    /// with a saved [`State`] to restore a run bit for bit.
    pub fn set_equation_state(
        &mut self,
        state: &EquationState,
        steps: u64,
    ) -> Result<(), StateError> {
        let n = self.state.q.len();
        for (name, vector) in [("u", &state.u), ("v", &state.v), ("a", &state.a)] {
            if vector.len() != n {
                return Err(StateError::Length {
                    name,
                    expected: n,
                    found: vector.len(),
                });
            }
        }
        let modal = State {
            q: self.newmark.to_modes(&state.u),
            qd: self.newmark.to_modes(&state.v),
            qdd: self.newmark.to_modes(&state.a),
            steps,
            ag_mps2: self.state.ag_mps2,
        };
        self.set_state(&modal)
    }

    /// Restores a committed state (e.g. deserialised from an FMU state). Copies into the existing buffers.
    pub fn set_state(&mut self, state: &State) -> Result<(), StateError> {
        let expected = self.state.q.len();
        for (name, vector) in [("q", &state.q), ("qd", &state.qd), ("qdd", &state.qdd)] {
            if vector.len() != expected {
                return Err(StateError::Length {
                    name,
                    expected,
                    found: vector.len(),
                });
            }
        }
        self.state.q.copy_from(&state.q);
        self.state.qd.copy_from(&state.qd);
        self.state.qdd.copy_from(&state.qdd);
        self.state.steps = state.steps;
        self.state.ag_mps2 = state.ag_mps2;
        self.trial_inputs = None;
        Ok(())
    }

    fn outputs_of(&self, q: &DVector<f64>, ag_mps2: f64) -> Outputs {
        let u = self.newmark.outputs(q.as_slice());
        let x_m = u[0];
        let theta_rad = -u[1];
        Outputs {
            x_target_mm: self.coupler.actuator_targets_mm(x_m, theta_rad),
            x_mm: 1000.0 * x_m,
            theta_rad,
            x2_m: u[2],
            theta2_rad: u[3],
            x3_m: u[4],
            theta3_rad: u[5],
            ag_applied_mps2: ag_mps2,
        }
    }
}
