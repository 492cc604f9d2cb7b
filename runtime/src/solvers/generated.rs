//! The generated solver modules behind the control loop's traits, through
//! the macros of `fastmpc-control` (which assume only the generated API).

fastmpc_control::generated_axis_mpc!(pub GeneratedAxis, fastmpc_generated::ardrone_axis);
fastmpc_control::generated_planar_mpc!(pub GeneratedPlanar, fastmpc_generated::ardrone_planar);

// The same specs generated in f32; the loop's model stays the f64 module's.
fastmpc_control::generated_axis_mpc!(
    pub GeneratedAxisF32,
    fastmpc_generated::f32::ardrone_axis,
    model: fastmpc_generated::ardrone_axis
);
fastmpc_control::generated_planar_mpc!(
    pub GeneratedPlanarF32,
    fastmpc_generated::f32::ardrone_planar,
    model: fastmpc_generated::ardrone_planar
);
