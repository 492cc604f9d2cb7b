//! The generated solver modules behind the control loop's traits, through
//! the macros of `fastmpc-control` (which assume only the generated API),
//! with the iteration override the Fig. 7 study needs.

fastmpc_control::generated_axis_mpc!(pub GeneratedAxis, fastmpc_generated::ardrone_axis, with_iterations);
fastmpc_control::generated_planar_mpc!(pub GeneratedPlanar, fastmpc_generated::ardrone_planar, with_iterations);
