//! Errors the user can fix (bad files, flags, values) versus failures of the run itself.

use std::fmt;

/// Bad input from the user: a file, a flag or a value. `stride` exits with code 2 for it
/// (as for a usage error), and 1 for anything else.
#[derive(Debug)]
pub struct BadInput(pub String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// An `anyhow::Error` that exits with code 2.
pub fn bad_input(message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(BadInput(message.into()))
}

/// The error and its causes, outermost first, joined by `: `, each said once: a cause whose
/// text an outer message already holds (`environment: {0}` over the same error, a file's
/// path over its I/O error) is not repeated.
pub fn said_once(err: &anyhow::Error) -> String {
    let mut said = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        let text = text.trim();
        if text.is_empty() || said.contains(text) {
            continue;
        }
        if !said.is_empty() {
            said.push_str(": ");
        }
        said.push_str(text);
    }
    said
}

/// Whether the error is a closed stdout (`stride … | head`), which is not a failure.
pub fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|cause| {
        let io = cause.downcast_ref::<std::io::Error>().or_else(|| {
            match cause.downcast_ref::<csv::Error>()?.kind() {
                csv::ErrorKind::Io(io) => Some(io),
                _ => None,
            }
        });
        io.is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An outer error that embeds its source's text and also returns it as its source.
    #[derive(Debug)]
    struct Wrapped(std::io::Error);

    impl fmt::Display for Wrapped {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "environment: {}", self.0)
        }
    }

    impl std::error::Error for Wrapped {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn each_cause_is_said_once_outermost_first() {
        let io = || std::io::Error::new(std::io::ErrorKind::StorageFull, "No space left on device");
        // As thiserror's `{0}` with `#[from]` makes it.
        let err = anyhow::Error::new(Wrapped(io())).context("training");
        assert_eq!(
            said_once(&err),
            "training: environment: No space left on device"
        );
        assert_eq!(
            format!("{err:#}"),
            "training: environment: No space left on device: No space left on device"
        );
        // Contexts that add a clause each keep every clause.
        let err = anyhow::Error::new(io())
            .context("cannot write a.ckpt")
            .context("checkpoint");
        assert_eq!(
            said_once(&err),
            "checkpoint: cannot write a.ckpt: No space left on device"
        );
    }
}
