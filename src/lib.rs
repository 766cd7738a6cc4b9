//! ibc-dmp: robot motion planning by reinforcement learning from human
//! demonstrations, with a multi-DoF dynamic movement primitive as the environment
//! (Zhang, Hong, Soufi Enayati, Najjaran: IBC-DMP).

pub mod config;
pub mod csv;
pub mod demo;
pub mod dmp;
pub mod task;
