//! The controller modes of the benchmark's controller FMU.

/// Controller modes (the controller FMU's `mode`, see [`ControllerMode::fmi_value`]):
///
/// * `OpenLoop` (`mode` = 0): the command is the target itself, u = x_target, without feedback;
/// * `Hinf` (1): H-infinity loop shaping alone, without extrapolation;
/// * `Rchp` (2): RCHP, H-infinity loop shaping with polynomial extrapolation of the targets (the
///   controller's default: the quadratic least-squares fitted to the last 12 targets);
/// * `RchpLagrange` (2 with `pe_order` = 3, `pe_window` = 0): RCHP exactly as the paper's eq. 17,
///   the cubic Lagrange polynomial through the last 4 targets (its command is not realizable under
///   one-step coupling: docs/realizability.md);
/// * `Lqg` (3): the reconstructed LQG tracker, the benchmark's baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[expect(
    missing_docs,
    reason = "clap turns a variant's doc comment into `--help` text (and the whole `marths run \
              --help` page into its long layout); the modes are documented above instead"
)]
pub enum ControllerMode {
    OpenLoop,
    Hinf,
    Rchp,
    RchpLagrange,
    Lqg,
}

impl ControllerMode {
    /// The value of the controller FMU's Integer parameter `mode` that selects this mode.
    pub fn fmi_value(self) -> i32 {
        match self {
            ControllerMode::OpenLoop => 0,
            ControllerMode::Hinf => 1,
            ControllerMode::Rchp | ControllerMode::RchpLagrange => 2,
            ControllerMode::Lqg => 3,
        }
    }
    /// The name reports and tables give the mode (`"RCHP"`, `"H-infinity"`, ...).
    pub fn label(self) -> &'static str {
        match self {
            ControllerMode::OpenLoop => "open loop",
            ControllerMode::Hinf => "H-infinity",
            ControllerMode::Rchp => "RCHP",
            ControllerMode::RchpLagrange => "RCHP-Lagrange",
            ControllerMode::Lqg => "LQG",
        }
    }
}
