//! MuJoCo plant models of the three MEMS devices (SPEC §3.7–3.8, §4.1, §5.1, §6.1): the MJCF
//! under `mjcf/`, stepped from Rust with the forcing MuJoCo does not have (electrostatic comb
//! torque ½·dC/dθ·V², piezo drive), exported as plant FMUs through the shared FMI layer of
//! `fmu-estimator`. The plant issue fills this crate; the set-up (`scripts/setup.sh`) already
//! provides the `libmujoco.so` link folder that mujoco-rs links against.
