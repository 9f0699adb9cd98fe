//! The maRTHS benchmark's data and geometry: ground motions, frame matrices, plant constants, coupler kinematics
