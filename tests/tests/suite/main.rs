//! The cross-crate tests, one module per study, in one test binary: linked
//! once instead of once per file, which took most of the test build's time
//! (26 binaries, each linking the codegen, the generated solvers, Clarabel
//! and nalgebra). `cargo test -p fastmpc-tests --test suite -- m4f::` runs
//! one study; each module's doc says what it checks against what.
//!
//! Tests of different modules run side by side on the test threads (one per
//! core by default), where each file used to run alone in its own process.

mod c_cross;
mod c_equivalence;
mod c_snapshot;
mod control_fuzz;
mod control_safety;
mod convexify;
mod description_fuzz;
mod discretisation;
mod disturbance;
mod doc_links;
mod f32_accuracy;
mod f32_solvers;
mod factorizations;
mod flight;
mod fma;
mod generated_vs_reference;
mod golden;
mod hard_rows;
mod ltv_flight;
mod m4f;
mod random_specs;
mod route_planner;
mod rust_snapshot;
mod schedule;
mod shipped_models;
mod spec_errors;
mod status_codes;
mod stm32f405;
