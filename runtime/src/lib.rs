//! fastmpc: the runtime around the generated Fast MPC solvers. Scenarios
//! ([`scenario`]), the simulated vehicle ([`sim`]), flights with the
//! control loop of `fastmpc-control` ([`flight`]), the solvers in use
//! ([`solvers`]) and the plots of the paper's section IV.C ([`plots`]).

pub mod flight;
pub mod generated_adapter;
pub mod plots;
pub mod reference_adapter;
pub mod report;
pub mod scenario;
pub mod sim;
pub mod solvers;
