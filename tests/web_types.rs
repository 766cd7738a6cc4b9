//! The page's modules type-check against the protocol's generated types
//! (web/protocol.d.ts, from src/web/protocol.rs): `tsc --noEmit -p web`.
//!
//! Needs web/node_modules (`npm ci` in web/, as `.ci/run` does).

use std::path::Path;
use std::process::Command;

#[test]
fn the_pages_modules_type_check() {
    let web = Path::new(env!("CARGO_MANIFEST_DIR")).join("web");
    let tsc = web.join("node_modules/.bin/tsc");
    assert!(
        tsc.exists(),
        "{} is missing: run `npm ci` in web/ (it needs Node.js and npm)",
        tsc.display()
    );
    let out = Command::new(&tsc)
        .args(["--noEmit", "-p"])
        .arg(&web)
        .output()
        .expect("tsc runs");
    assert!(
        out.status.success(),
        "`web/node_modules/.bin/tsc --noEmit -p web` found type errors:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
