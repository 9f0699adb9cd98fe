//! Linear-systems numerics for RCHP: state space, Riccati and Lyapunov solvers, Glover-McFarlane loop shaping, LQG, polynomial extrapolation (no FMI, no I/O)
