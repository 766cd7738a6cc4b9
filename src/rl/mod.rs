//! The learning core: presets, the DMP, the task and its reward, the agents and
//! their networks, the demonstrations, training (Algorithm 1), evaluation and the optimiser.
//! May import `util`; never the store, the study, the stacking task, the arm, the host or a view.

pub mod agent;
pub mod config;
pub mod demo;
pub mod dmp;
pub mod eval;
pub mod nn;
pub mod optimise;
pub mod paths;
pub mod policy;
pub mod task;
pub mod train;
pub mod transition;
