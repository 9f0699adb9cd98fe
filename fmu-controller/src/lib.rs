//! RCHP controller model (H-infinity loop shaping + polynomial extrapolation, LQG, open loop) and its FMI variable table
