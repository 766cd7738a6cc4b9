//! ibc-dmp: robot motion planning by reinforcement learning from human
//! demonstrations, with a multi-DoF dynamic movement primitive as the environment
//! (Zhang, Hong, Soufi Enayati, Najjaran: IBC-DMP).

pub mod app;
pub mod arm;
pub mod detect;
pub mod geom;
pub mod rl;
pub mod stack;
pub mod store;
pub mod study;
pub mod tui;
pub mod util;
pub mod web;

/// Cases per property test (fuzz target): 64 by default, `PROPTEST_CASES` for a long run.
#[doc(hidden)]
pub fn fuzz_cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(64)
}
