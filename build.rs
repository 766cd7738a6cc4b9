//! Brings three.js for the browser view (web/) from the npm registry when it is
//! missing, and embeds the few files the page imports. Without npm the build
//! still succeeds: the page then says how to install three.js.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The files of the `three` package the page imports (web/index.html's import map).
const THREE: [&str; 5] = [
    "build/three.module.js",
    "build/three.core.js",
    "examples/jsm/controls/OrbitControls.js",
    "examples/jsm/controls/TransformControls.js",
    "examples/jsm/renderers/CSS2DRenderer.js",
];

fn main() {
    println!("cargo:rerun-if-changed=web/package.json");
    println!("cargo:rerun-if-changed=web/package-lock.json");
    println!("cargo:rerun-if-changed=web/node_modules/three/package.json");
    let three = Path::new("web/node_modules/three");
    if !THREE.iter().all(|f| three.join(f).exists()) {
        install();
    }
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR")).join("three");
    for f in THREE {
        let to = out.join(f);
        std::fs::create_dir_all(to.parent().expect("a file in a folder"))
            .expect("OUT_DIR is writable");
        // An empty file stands for a missing one; the server answers it with how to install.
        let bytes = std::fs::read(three.join(f)).unwrap_or_default();
        std::fs::write(&to, bytes).expect("OUT_DIR is writable");
    }
}

fn install() {
    let status = Command::new("npm")
        .args(["ci", "--no-audit", "--no-fund", "--loglevel=error"])
        .current_dir("web")
        .status();
    match status {
        Ok(s) if s.success() => {}
        Ok(s) => println!(
            "cargo:warning=`npm ci` in web/ failed ({s}): the browser view will say that three.js is missing; the console works regardless"
        ),
        Err(e) => println!(
            "cargo:warning=npm not found ({e}): install Node.js and npm, then rebuild, for the browser view; the console works regardless"
        ),
    }
}
