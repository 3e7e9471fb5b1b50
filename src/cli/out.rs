//! Standard output and standard error: every write may fail, none panics.
//!
//! Contract: the macros `out!`, `outln!`, `err!` and `errln!` (defined in `mod.rs`, used like
//! `print!`) and [`json`] write to the locked stream and flush it. What they write has its
//! control characters escaped, line breaks and tabs aside ([`escape`]): names and text from a
//! model reach the terminal as text, not as escape sequences. A failed write ends the command,
//! the macros returning from the function they are in with the exit code [`failed`] chose: 141
//! and nothing said for a closed pipe (`bondsim ... | head`, as Unix tools do), otherwise 2 after
//! "bondsim: could not write to standard output: ..." on standard error.

use std::borrow::Cow;
use std::io::{self, Write};
use std::process::ExitCode;

#[derive(Clone, Copy)]
pub enum Stream {
    Out,
    Err,
}

impl Stream {
    fn name(self) -> &'static str {
        match self {
            Stream::Out => "standard output",
            Stream::Err => "standard error",
        }
    }
}

/// Writes `text`, escaped, to the stream.
pub fn write(stream: Stream, text: &str) -> Result<(), ExitCode> {
    write_raw(stream, &escape(text))
}

/// Writes `text` as it is: for the progress line's own `\r`.
pub fn write_raw(stream: Stream, text: &str) -> Result<(), ExitCode> {
    let r = match stream {
        Stream::Out => {
            let mut w = io::stdout().lock();
            w.write_all(text.as_bytes()).and_then(|_| w.flush())
        }
        Stream::Err => {
            let mut w = io::stderr().lock();
            w.write_all(text.as_bytes()).and_then(|_| w.flush())
        }
    };
    r.map_err(|e| failed(stream, &e))
}

/// A JSON value, pretty-printed, on standard output. serde_json escapes C0 controls in strings;
/// DEL and the C1 controls, which it leaves, are written as `\u007f` and so on (valid JSON, the
/// same string).
pub fn json(v: &serde_json::Value) -> Result<(), ExitCode> {
    let text = serde_json::to_string_pretty(v).unwrap_or_default();
    let text: String = text
        .chars()
        .map(|c| {
            if c.is_control() && c != '\n' {
                format!("\\u{:04x}", c as u32)
            } else {
                c.to_string()
            }
        })
        .collect();
    write_raw(Stream::Out, &(text + "\n"))
}

/// The exit code for a failed write, after saying what failed (unless the pipe was closed).
pub fn failed(stream: Stream, e: &io::Error) -> ExitCode {
    if e.kind() == io::ErrorKind::BrokenPipe {
        return ExitCode::from(141);
    }
    // "No space left on device", without " (os error 28)".
    let text = e.to_string();
    let text = text.split(" (os error").next().unwrap_or(&text);
    let _ = writeln!(
        io::stderr().lock(),
        "bondsim: could not write to {}: {text}",
        stream.name()
    );
    ExitCode::from(2)
}

/// `text` with every control character but line breaks and tabs escaped (`\u{1b}`).
pub fn escape(text: &str) -> Cow<'_, str> {
    if !text
        .chars()
        .any(|c| c.is_control() && c != '\n' && c != '\t')
    {
        return Cow::Borrowed(text);
    }
    Cow::Owned(
        text.split('\n')
            .map(bondsim::diagnostics::escape_controls)
            .collect::<Vec<_>>()
            .join("\n"),
    )
}
