//! Upper-level policies: maps from a context to low-level policy parameters.

pub mod creps;
