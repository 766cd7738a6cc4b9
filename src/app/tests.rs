//! Tests of the core: messages in, state and effects out.
use super::*;
