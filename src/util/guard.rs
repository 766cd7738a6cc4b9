//! Work on a background thread that must not die silently: a panic there (a
//! bug) becomes an error value naming the work, which the thread reports the
//! way it reports any failure, so the views show it.

use std::panic::{catch_unwind, AssertUnwindSafe};

/// `work`'s value, or what it panicked with, as "WHAT failed: an internal error (...)".
pub fn guarded<T>(what: &str, work: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(work)).map_err(|payload| {
        let why = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "no message".into());
        format!(
            "{what} failed: an internal error ({}); please report it",
            crate::util::excerpt::message(&why)
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_is_a_message_naming_the_work() {
        assert_eq!(guarded("adding", || 1 + 1), Ok(2));
        let e = guarded("detecting f.png", || -> u8 { panic!("boom {}", 7) }).unwrap_err();
        assert_eq!(
            e,
            "detecting f.png failed: an internal error (boom 7); please report it"
        );
        let e = guarded("x", || std::panic::panic_any(3u8)).unwrap_err();
        assert!(e.contains("(no message)"), "{e}");
    }
}
