//! What more than one test binary needs. Each binary uses only part of it.
#![allow(dead_code)]

pub mod kortex_mock;

/// Runs the built `ibcdmp` with `args`: whether it succeeded, its stdout, its stderr.
pub fn ibcdmp<I, S>(args: I) -> (bool, String, String)
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_ibcdmp"))
        .args(args)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

/// The mock arm's password in a file under `dir` that only its owner reads
/// (issue 22: not on the command line); its path.
pub fn password_file(dir: &std::path::Path) -> String {
    let password = dir.join("password");
    std::fs::write(&password, kortex_mock::PASSWORD).unwrap();
    let mut mode = std::fs::metadata(&password).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut mode, 0o600);
    std::fs::set_permissions(&password, mode).unwrap();
    password.to_str().unwrap().to_string()
}
