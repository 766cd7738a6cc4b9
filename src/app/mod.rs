//! The application core: one state, messages and an update function, with no
//! terminal or socket in it. The console and the browser view render it and send it messages.

pub mod follow;
