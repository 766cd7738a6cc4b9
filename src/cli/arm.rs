//! `--arm`, `--user`, `--password-file`: which arm runs confirmed plans (the
//! simulated one, or a Kinova Gen3 over Kortex), shared by `stack`, `tui` and
//! `serve`. The user comes from `--user` or KORTEX_USER; the password from
//! KORTEX_PASSWORD, a `--password-file` only its owner can read, or a prompt
//! on the terminal; never from the command line (the process list shows it),
//! and it is never printed.

use anyhow::{bail, Context, Result};
use ibc_dmp::arm::kortex::client::Credentials;
use ibc_dmp::arm::{ArmChoice, ArmUrl};
use std::io::IsTerminal;

pub const USER_VAR: &str = "KORTEX_USER";
pub const PASSWORD_VAR: &str = "KORTEX_PASSWORD";

#[derive(clap::Args, Clone)]
pub struct ArmArgs {
    /// The arm confirmed plans run on: `sim` (simulated) or `kortex://HOST[:PORT]`
    /// (a Kinova Gen3; port 10000 by default).
    #[arg(long, default_value = "sim", value_name = "ARM")]
    pub arm: String,
    /// The Kortex user (default: $KORTEX_USER).
    #[arg(long, value_name = "NAME")]
    pub user: Option<String>,
    /// A file holding the Kortex password (one line), readable by its owner
    /// only (chmod 600). Default: $KORTEX_PASSWORD, else a prompt on the terminal.
    #[arg(long, value_name = "FILE")]
    pub password_file: Option<std::path::PathBuf>,
    /// Refused: a password on the command line shows in the process list.
    #[arg(long, hide = true, value_name = "SECRET")]
    pub password: Option<String>,
}

impl std::fmt::Debug for ArmArgs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArmArgs")
            .field("arm", &self.arm)
            .finish_non_exhaustive()
    }
}

impl Default for ArmArgs {
    fn default() -> ArmArgs {
        ArmArgs {
            arm: "sim".into(),
            user: None,
            password_file: None,
            password: None,
        }
    }
}

impl ArmArgs {
    /// The arm named, with its credentials for a Gen3.
    pub fn choice(&self) -> Result<ArmChoice> {
        if self.password.is_some() {
            bail!(
                "--password: a password on the command line shows in the process list; \
                 set {PASSWORD_VAR}, give --password-file FILE (chmod 600), or let the terminal ask"
            );
        }
        let address = match ArmUrl::parse(&self.arm)? {
            ArmUrl::Sim => {
                if self.user.is_some() || self.password_file.is_some() {
                    bail!("--user and --password-file are for --arm kortex://HOST, not --arm sim");
                }
                return Ok(ArmChoice::Sim);
            }
            ArmUrl::Kortex(address) => address,
        };
        let var = |name: &str| std::env::var(name).ok().filter(|s| !s.is_empty());
        let Some(user) = self
            .user
            .clone()
            .filter(|s| !s.is_empty())
            .or_else(|| var(USER_VAR))
        else {
            bail!("--arm kortex://{address}: no user; set {USER_VAR} or give --user NAME");
        };
        let password = match (&self.password_file, var(PASSWORD_VAR)) {
            (Some(file), _) => password_file(file)?,
            (None, Some(p)) => p,
            (None, None) if std::io::stdin().is_terminal() => prompt(&format!(
                "Kortex password for {user} at {address}: "
            ))?,
            (None, None) => bail!(
                "--arm kortex://{address}: no password; set {PASSWORD_VAR}, give --password-file FILE, \
                 or run on a terminal to be asked"
            ),
        };
        Ok(ArmChoice::Kortex {
            address,
            credentials: Credentials { user, password },
        })
    }
}

/// The password in a file only its owner may read: its first line.
fn password_file(path: &std::path::Path) -> Result<String> {
    use std::os::unix::fs::PermissionsExt;
    let shown = path.display();
    let meta = std::fs::metadata(path).with_context(|| format!("--password-file {shown}"))?;
    let mode = meta.permissions().mode() & 0o777;
    if mode & 0o077 != 0 {
        bail!(
            "--password-file {shown}: mode {mode:03o} lets others read it; expected the owner's only (chmod 600 {shown})"
        );
    }
    let text = ibc_dmp::util::fsutil::read_text_capped(path, 4096)
        .with_context(|| format!("--password-file {shown}"))?;
    match text.lines().next().map(str::trim_end) {
        Some(p) if !p.is_empty() => Ok(p.to_string()),
        _ => bail!("--password-file {shown}: empty; expected the password on its first line"),
    }
}

/// Asks on the terminal without echoing what is typed.
fn prompt(question: &str) -> Result<String> {
    use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
    use std::io::Write;
    eprint!("{question}");
    std::io::stderr().flush()?;
    crossterm::terminal::enable_raw_mode().context("asking for the password")?;
    let mut typed = String::new();
    let read = loop {
        match event::read() {
            Ok(Event::Key(k)) if k.kind != KeyEventKind::Release => match k.code {
                KeyCode::Enter => break Ok(()),
                KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => {
                    break Err(anyhow::anyhow!("no password given (Ctrl-C)"))
                }
                KeyCode::Char(c) => typed.push(c),
                KeyCode::Backspace => {
                    typed.pop();
                }
                KeyCode::Esc => break Err(anyhow::anyhow!("no password given (Esc)")),
                _ => {}
            },
            Ok(_) => {}
            Err(e) => break Err(e.into()),
        }
    };
    let _ = crossterm::terminal::disable_raw_mode();
    eprintln!();
    read?;
    if typed.is_empty() {
        bail!("no password given");
    }
    Ok(typed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn a_password_file_others_can_read_is_refused_and_its_first_line_taken() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("pw");
        std::fs::write(&file, "s3cret\nignored\n").unwrap();
        std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o644)).unwrap();
        let e = password_file(&file).unwrap_err().to_string();
        assert!(
            e.contains("mode 644 lets others read it") && e.contains("chmod 600"),
            "{e}"
        );
        assert!(!e.contains("s3cret"), "{e}");
        std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o600)).unwrap();
        assert_eq!(password_file(&file).unwrap(), "s3cret");
        std::fs::write(&file, "\n").unwrap();
        assert!(password_file(&file)
            .unwrap_err()
            .to_string()
            .contains("empty"));
    }

    #[test]
    fn a_password_on_the_command_line_is_refused_without_echoing_it() {
        let args = ArmArgs {
            arm: "kortex://10.0.0.1".into(),
            password: Some("hunter2".into()),
            ..ArmArgs::default()
        };
        let e = args.choice().unwrap_err().to_string();
        assert!(e.contains("process list") && !e.contains("hunter2"), "{e}");
    }
}
