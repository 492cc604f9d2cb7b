//! The generated solver modules behind the control loop's traits, through
//! the macros of `fastmpc-control` (which assume only the generated API).

fastmpc_control::generated_axis_mpc!(pub GeneratedAxis, fastmpc_generated::ardrone_axis);
fastmpc_control::generated_planar_mpc!(pub GeneratedPlanar, fastmpc_generated::ardrone_planar);
