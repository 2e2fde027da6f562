//! The options a library error may ask a user for, spelled the way each front end spells them, so
//! that one error text serves the CLI and the Python package: `--force` is `overwrite=True` in
//! Python. Options that only the CLI has are spelled as its flags.

use std::fmt;

/// One option a user may give, with its spelling per front end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UserOption {
    /// The CLI flag, e.g. `--force`.
    pub cli: &'static str,
    /// The Python keyword, e.g. `overwrite=True`; `None` where only the CLI has it.
    pub python: Option<&'static str>,
}

/// Replace an existing output.
pub const FORCE: UserOption = UserOption { cli: "--force", python: Some("overwrite=True") };
/// Continue the run in the output directory.
pub const RESUME: UserOption = UserOption { cli: "--resume", python: None };
/// The run directory a command writes.
pub const OUT: UserOption = UserOption { cli: "--out", python: None };
/// A learned phase detector as a policy's phase source.
pub const PHASE_MODEL: UserOption = UserOption { cli: "--phase-model", python: Some("phase_model=") };
/// The frozen base policy of a residual run.
pub const BASE: UserOption = UserOption { cli: "--base", python: None };
/// The per-object encoder of an object-set policy.
pub const OBJECT_ENCODER: UserOption = UserOption { cli: "--object-encoder", python: None };

impl fmt::Display for UserOption {
    /// `` `--force` (Python: `overwrite=True`) ``, or `` `--resume` `` where only the CLI has it.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.python {
            Some(p) => write!(f, "`{}` (Python: `{p}`)", self.cli),
            None => write!(f, "`{}`", self.cli),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_option_names_every_front_ends_spelling() {
        assert_eq!(FORCE.to_string(), "`--force` (Python: `overwrite=True`)");
        assert_eq!(RESUME.to_string(), "`--resume`");
    }
}
