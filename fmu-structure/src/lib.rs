//! Frame substructure / reference structure (Newmark) and its FMI variable table
