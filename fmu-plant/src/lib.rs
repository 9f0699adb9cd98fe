//! Uncertain actuator-specimen plant (the virtual laboratory) and its FMI variable table
