//! marths master library.
