//! FMI 2.0 Co-Simulation export layer: C ABI, state machine, logging, FMU state, model-description writer (no physics)
