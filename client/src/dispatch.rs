//! Running a subcommand that `ssgc` does not hold itself, as cargo and git do: the executable
//! is looked for next to the `ssgc` executable first, then on `PATH`, and replaces this process
//! (`exec`: same pid, signals, stdio and exit status), so `ssgc up` behaves as `ssgc-lab up`.
//!
//! ```no_run
//! use ssgc_client::dispatch;
//! // Returns only if the executable is missing or exec failed.
//! let error = dispatch::run("up", true, "ssgc-lab", &["up".into()]);
//! eprintln!("ssgc: {error}");
//! ```

use std::ffi::OsString;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};

use crate::exit::{self, Failure};

/// Why a delegated subcommand could not be run.
#[derive(Debug, thiserror::Error)]
pub enum DispatchError {
    /// A listed subcommand whose executable is neither next to `ssgc` nor on `PATH`.
    #[error("`{command}` is run by {}, not found next to {} or on PATH (build it: cargo build --release --workspace)", missing.name, missing.beside.display())]
    Missing {
        /// The subcommand.
        command: String,
        /// Where its executable was looked for.
        missing: NotFound,
    },
    /// Neither a subcommand of `ssgc` nor an `ssgc-<name>` executable.
    #[error("no command `{command}`: no {} next to {} or on PATH (see ssgc --help)", missing.name, missing.beside.display())]
    Unknown {
        /// The subcommand.
        command: String,
        /// Where an executable of that name was looked for.
        missing: NotFound,
    },
    /// It was found but could not be executed.
    #[error("cannot run {}: {source}", path.display())]
    Exec {
        /// The executable.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// An executable found neither next to the current executable nor on `PATH`.
#[derive(Debug, thiserror::Error)]
#[error("{name} not found next to {} or on PATH", beside.display())]
pub struct NotFound {
    /// The executable's name.
    pub name: String,
    /// The directory searched first.
    pub beside: PathBuf,
}

impl Failure for DispatchError {
    fn exit_code(&self) -> u8 {
        // A missing command is a usage error.
        exit::FAILURE
    }
}

/// The executable `name`: next to the current executable, else the first on `PATH`.
pub fn locate(name: &str) -> Result<PathBuf, NotFound> {
    let beside = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(Path::to_path_buf))
        .unwrap_or_default();
    let candidate = beside.join(name);
    if is_executable(&candidate) {
        return Ok(candidate);
    }
    std::env::var_os("PATH")
        .iter()
        .flat_map(std::env::split_paths)
        .map(|dir| dir.join(name))
        .find(|path| is_executable(path))
        .ok_or_else(|| NotFound {
            name: name.to_owned(),
            beside,
        })
}

fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt as _;
    path.metadata()
        .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// Replaces this process with `program args…` (found by [`locate`]) to run the subcommand
/// `command` (`listed`: one of [`crate::cli::DELEGATED`]); returns only on failure.
pub fn run(command: &str, listed: bool, program: &str, args: &[OsString]) -> DispatchError {
    let path = match locate(program) {
        Ok(path) => path,
        Err(missing) if listed => {
            return DispatchError::Missing {
                command: command.to_owned(),
                missing,
            }
        }
        Err(missing) => {
            return DispatchError::Unknown {
                command: command.to_owned(),
                missing,
            }
        }
    };
    let source = std::process::Command::new(&path).args(args).exec();
    DispatchError::Exec { path, source }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_executable_is_one_line_naming_where_it_was_looked_for() {
        let e = run("no-such", false, "ssgc-no-such", &[]);
        let text = e.to_string();
        assert!(
            text.starts_with("no command `no-such`: no ssgc-no-such next to /"),
            "{text}"
        );
        assert!(text.ends_with("or on PATH (see ssgc --help)"), "{text}");
        assert!(!text.contains('\n'));
        assert_eq!(e.exit_code(), exit::FAILURE);
        let e = run("up", true, "ssgc-lab-not-built", &[]);
        assert!(
            e.to_string()
                .starts_with("`up` is run by ssgc-lab-not-built, not found next to /"),
            "{e}"
        );
    }

    #[test]
    fn executables_on_path_are_found() {
        // `sh` is on PATH on every Linux.
        assert!(locate("sh").is_ok_and(|p| p.ends_with("sh")));
    }
}
