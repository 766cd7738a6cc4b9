//! The run store: run directories and their logs, checkpoints, the training
//! session that writes them and the hub that broadcasts it.
//! May import `rl` and `util`; never the study, the stacking task, the arm, the host or a view.

pub mod checkpoint;
pub mod hub;
pub mod run;
pub mod session;
