//! Diagnostics: what went wrong, where in the model file, and how to fix it.
//!
//! Contract: a [`Diagnostic`] carries a stable [`Code`], a message in the model's own terms, the
//! JSON path and byte range of the offending item (rendered as line and column), and an optional
//! help line. Early stages collect every diagnostic they find; nothing here decides whether to
//! stop. Rendering is deterministic: diagnostics print in the order they were found, which
//! follows the file. Rendered text has no control characters but tabs and its own line breaks:
//! names, values and file names from the user are echoed with each control character escaped
//! ([`escape_controls`]), so that a model cannot send escape sequences to the terminal.

use std::borrow::Cow;
use std::fmt::Write as _;
use std::ops::Range;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Error,
    Warning,
    Note,
}

macro_rules! codes {
    ($($variant:ident = $id:literal, $title:literal;)*) => {
        /// Every kind of mistake the engine reports, with a stable identifier.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum Code { $($variant,)* }
        impl Code {
            pub const ALL: &'static [Code] = &[$(Code::$variant,)*];
            pub fn id(self) -> &'static str { match self { $(Code::$variant => $id,)* } }
            pub fn title(self) -> &'static str { match self { $(Code::$variant => $title,)* } }
        }
    };
}

codes! {
    FileUnreadable = "E001", "the model file cannot be read";
    JsonSyntax = "E002", "the file is not valid JSON";
    FileTooLarge = "E003", "the model file is larger than 512 MiB";
    WrongType = "E101", "a value has the wrong JSON type";
    UnknownKey = "E102", "a key that the format does not know";
    MissingKey = "E103", "a required key is missing";
    DuplicateKey = "E104", "a key appears twice in one object";
    BadFormatVersion = "E105", "the `format` is not `bondsim/1`";
    DuplicateName = "E106", "two components, parameters or analyses share a name";
    UnknownType = "E107", "an unknown component type";
    UnknownPort = "E108", "a port that the component type does not have";
    MissingPort = "E109", "a required port is not connected";
    UnknownParameter = "E110", "a parameter that the component type does not have";
    MissingParameter = "E111", "a required parameter is missing";
    ValueTooDeep = "E112", "a value nested more than 1000 levels deep (parentheses, signs, calls, `^`)";
    ValueTooLarge = "E113", "a value of more than 10000 tokens or 1000000 bytes";
    BadExpression = "E201", "a value that does not parse";
    UnknownName = "E202", "a name that is neither a parameter nor a constant";
    DimensionMismatch = "E203", "a value with the wrong physical dimension";
    ParameterCycle = "E204", "parameters defined in terms of each other";
    OutOfBounds = "E205", "a value outside its allowed range";
    NotFinite = "E206", "a value that evaluates to infinity or NaN";
    VariableNotAllowed = "E207", "a model variable or time where only constants are allowed";
    UnknownVariable = "E208", "a reference to a variable the model does not have";
    BadWaveform = "E209", "a waveform that is malformed";
    BadChoice = "E210", "a setting that is not one of the words it takes";
    NotApplicable = "E211", "a parameter that does not apply with the component's other settings";
    UnknownDomain = "E301", "an unknown domain name";
    DomainConflict = "E302", "a node whose ports belong to different domains";
    NoReference = "E303", "a connected part with no reference (ground)";
    AcrossSourceLoop = "E304", "across sources in a loop";
    ThroughSourceCutset = "E305", "through sources in a cut-set";
    UnknownComponentRef = "E306", "a variant or output names a component that does not exist";
    UnknownDomainOfNode = "E307", "a node whose domain cannot be told";
    UnknownLayoutNode = "E308", "a drawing hint (`layout.order`) that names no node of the model";
    BadAnalysis = "E401", "an analysis setting that is invalid";
    StructurallySingular = "E501", "equations that over- or under-determine part of the network";
    SolverFailed = "E502", "the solver could not continue the run";
    BadDefinition = "E601", "a definition (`definitions`) whose ports, units or equations cannot be used";
    UnbalancedDefinition = "E602", "a definition with more or fewer equations than unknowns";
    DefinitionCycle = "E603", "definitions that contain each other";
    ImportFailed = "E604", "an imported library file that cannot be read";
    CapacitorBetweenMovingNodes = "W301", "a capacitor between two moving mechanical nodes";
    DanglingNode = "W302", "a node that only one port touches";
    UnusedNode = "W303", "a node declared in `nodes` that no port uses";
    NoSpread = "W401", "a Monte Carlo distribution with no spread: a relative tolerance of a parameter that is 0";
    InitialValueIgnored = "W501", "a start value that the reduced equations cannot honour";
    DefaultUsed = "N001", "a default that changes results was used";
    VariantDropsReader = "N002", "an output or measure left out of a variant that removes the component it reads";
}

/// Where a diagnostic points: a JSON path and the byte range in the file; `file` is set for a
/// place in another file than the model's (an imported library).
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Location {
    pub path: String,
    pub span: Range<usize>,
    pub file: Option<std::sync::Arc<SourceFile>>,
}

impl Location {
    pub fn new(path: impl Into<String>, span: Range<usize>) -> Location {
        Location {
            path: path.into(),
            span,
            file: None,
        }
    }
}

/// A file other than the model that diagnostics may point into: its name as the user wrote
/// it (relative to the model) and its text.
#[derive(PartialEq, Eq)]
pub struct SourceFile {
    pub name: String,
    pub text: String,
}

// The name only: a location's debug text (which keys the cache of user kinds) should not hold
// the whole library.
impl std::fmt::Debug for SourceFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SourceFile({:?}, {} bytes)", self.name, self.text.len())
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    pub severity: Severity,
    pub code: Code,
    pub message: String,
    pub location: Option<Location>,
    pub help: Option<String>,
    pub notes: Vec<String>,
}

impl Diagnostic {
    pub fn error(code: Code, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Error,
            code,
            message: message.into(),
            location: None,
            help: None,
            notes: Vec::new(),
        }
    }
    pub fn warning(code: Code, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, message)
        }
    }
    pub fn note(code: Code, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Note,
            ..Diagnostic::error(code, message)
        }
    }
    pub fn at(mut self, path: impl Into<String>, span: Range<usize>) -> Diagnostic {
        self.location = Some(Location::new(path, span));
        self
    }
    pub fn at_loc(mut self, loc: &Location) -> Diagnostic {
        self.location = Some(loc.clone());
        self
    }
    pub fn help(mut self, h: impl Into<String>) -> Diagnostic {
        self.help = Some(h.into());
        self
    }
    pub fn with_note(mut self, n: impl Into<String>) -> Diagnostic {
        self.notes.push(n.into());
        self
    }
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }

    /// Renders as
    /// ```text
    /// error[E110]: unknown parameter `Rr` for component `R1` (resistor)
    ///  --> models/rc.json:7:44 (components[0].Rr)
    ///   |
    /// 7 |     { "name": "R1", "type": "resistor", "Rr": 5 }
    ///   |                                         ^^^^
    ///   = help: resistor parameters: `R` [ohm]; did you mean `R`?
    /// ```
    pub fn render(&self, file: &str, source: &str) -> String {
        let mut out = String::new();
        let sev = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
            Severity::Note => "note",
        };
        let e = escape_controls;
        let _ = writeln!(out, "{sev}[{}]: {}", self.code.id(), e(&self.message));
        if let Some(loc) = self.location.as_ref().filter(|l| l.path.starts_with("--")) {
            // A value given on the command line (`--set`, `--remove`, `--sweep`, `--stop`, ...):
            // there is no line of the file to show.
            let _ = writeln!(out, " --> the command line ({})", e(&loc.path));
        } else if let Some(loc) = &self.location {
            let (file, source) = match &loc.file {
                Some(f) => (f.name.as_str(), f.text.as_str()),
                None => (file, source),
            };
            let (line, col) = line_col(source, loc.span.start);
            let path = if loc.path.is_empty() {
                String::new()
            } else {
                format!(" ({})", e(&loc.path))
            };
            let _ = writeln!(out, " --> {}:{line}:{col}{path}", e(file));
            if let Some(text) = source.lines().nth(line - 1) {
                // Tabs stay (the marker below lines up with them); other controls are escaped.
                let shown: String = text.chars().take(160).map(escape_char).collect();
                let gutter = " ".repeat(line.to_string().len());
                let width = loc.span.end.saturating_sub(loc.span.start).max(1);
                let line_start = source[..loc.span.start.min(source.len())]
                    .rfind('\n')
                    .map(|i| i + 1)
                    .unwrap_or(0);
                let line_len = text.len();
                let marker_width = width
                    .min(line_len.saturating_sub(loc.span.start - line_start))
                    .max(1);
                let pad: String = e(&source[line_start..loc.span.start.min(source.len())])
                    .chars()
                    .map(|c| if c == '\t' { '\t' } else { ' ' })
                    .collect();
                if col <= 160 {
                    let _ = writeln!(out, "{gutter} |");
                    let _ = writeln!(out, "{line} | {shown}");
                    let _ = writeln!(out, "{gutter} | {pad}{}", "^".repeat(marker_width.min(80)));
                }
            }
        }
        for n in &self.notes {
            let _ = writeln!(out, "  = note: {}", e(n));
        }
        if let Some(h) = &self.help {
            let _ = writeln!(out, "  = help: {}", e(h));
        }
        out
    }

    pub fn to_json(&self, source: &str) -> serde_json::Value {
        let mut v = serde_json::json!({
            "severity": self.severity,
            "code": self.code.id(),
            "message": self.message,
        });
        if let Some(loc) = &self.location {
            let source = match &loc.file {
                Some(f) => {
                    v["file"] = f.name.clone().into();
                    f.text.as_str()
                }
                None => source,
            };
            let (line, col) = line_col(source, loc.span.start);
            v["path"] = loc.path.clone().into();
            v["line"] = line.into();
            v["column"] = col.into();
        }
        if let Some(h) = &self.help {
            v["help"] = h.clone().into();
        }
        if !self.notes.is_empty() {
            v["notes"] = self.notes.clone().into();
        }
        v
    }
}

/// `s` with every control character but the tab (C0, DEL, C1; ESC among them) written as a
/// Rust escape, `\u{1b}`: what a model file says is shown, never acted on by a terminal.
pub fn escape_controls(s: &str) -> Cow<'_, str> {
    if !s.chars().any(|c| c.is_control() && c != '\t') {
        return Cow::Borrowed(s);
    }
    Cow::Owned(s.chars().map(escape_char).collect())
}

/// One character as [`escape_controls`] shows it.
fn escape_char(c: char) -> String {
    if c.is_control() && c != '\t' {
        format!("\\u{{{:x}}}", c as u32)
    } else {
        c.to_string()
    }
}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_col(source: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(source.len());
    while !source.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &source[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
    let col = source[line_start..offset].chars().count() + 1;
    (line, col)
}

/// "did you mean `R`?" when a candidate is close enough to the typo.
pub fn did_you_mean<'a>(
    typo: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<String> {
    closest(typo, candidates).map(|c| format!("did you mean `{c}`?"))
}

/// The candidate [`did_you_mean`] suggests.
pub fn closest<'a>(typo: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let mut best: Option<(usize, &str)> = None;
    for c in candidates {
        let d = edit_distance(&typo.to_lowercase(), &c.to_lowercase());
        let limit = (typo.chars().count().max(c.chars().count()) / 3).max(1);
        if d <= limit && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c)
}

/// Edits (insert, delete, replace, or swap two neighbours: `angel` is one from `angle`)
/// between `a` and `b`.
fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut before: Vec<usize> = vec![0; b.len() + 1];
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                cur[j] = cur[j].min(before[j - 2] + 1);
            }
        }
        before = std::mem::replace(&mut prev, cur);
    }
    prev[b.len()]
}

/// The diagnostics of one file, in the order they were found.
#[derive(Default, Debug)]
pub struct Report {
    pub items: Vec<Diagnostic>,
}

impl Report {
    /// What `bondsim check --json` prints for `file` (and `bondsim serve`'s `/api/check`
    /// answers): whether it is valid, and every diagnostic with its JSON path, line and column.
    pub fn to_json(&self, file: &str, source: &str) -> serde_json::Value {
        let items: Vec<_> = self.items.iter().map(|d| d.to_json(source)).collect();
        serde_json::json!({ "file": file, "valid": !self.has_errors(), "diagnostics": items })
    }

    pub fn push(&mut self, d: Diagnostic) {
        // The same finding reached along two routes (a variant repeating the base) prints once.
        if !self.items.contains(&d) && !self.follows_a_misspelt_key(&d) {
            self.items.push(d);
        }
    }

    /// Whether `d` says an object "has no `K`" where a key of that object was reported unknown
    /// with the suggestion `K`: one mistake, reported once, as the misspelling (whose help
    /// names the key).
    fn follows_a_misspelt_key(&self, d: &Diagnostic) -> bool {
        if d.code != Code::MissingKey {
            return false;
        }
        let Some(missing) = d
            .message
            .split_once("has no `")
            .and_then(|(_, rest)| rest.split_once('`'))
            .map(|(key, _)| key)
        else {
            return false;
        };
        // `d` is located at the object, or at a key of it (an analysis's `name`).
        let at = d.location.as_ref().map(|l| l.path.as_str()).unwrap_or("");
        let suggestion = format!("did you mean `{missing}`?");
        self.items.iter().any(|e| {
            let object = e
                .location
                .as_ref()
                .map(|l| l.path.rsplit_once('.').map(|(o, _)| o).unwrap_or(""));
            e.code == Code::UnknownKey
                && e.help
                    .as_deref()
                    .is_some_and(|h| h.starts_with(&suggestion))
                && object.is_some_and(|o| {
                    at == o || at.rsplit_once('.').map(|(o2, _)| o2).unwrap_or("") == o
                })
        })
    }
    pub fn has_errors(&self) -> bool {
        self.items.iter().any(Diagnostic::is_error)
    }
    pub fn errors(&self) -> usize {
        self.items.iter().filter(|d| d.is_error()).count()
    }
    pub fn warnings(&self) -> usize {
        self.items
            .iter()
            .filter(|d| d.severity == Severity::Warning)
            .count()
    }
    pub fn render(&self, file: &str, source: &str) -> String {
        self.items
            .iter()
            .map(|d| d.render(file, source))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_unique() {
        let mut ids: Vec<&str> = Code::ALL.iter().map(|c| c.id()).collect();
        ids.sort();
        let n = ids.len();
        ids.dedup();
        assert_eq!(ids.len(), n);
    }

    #[test]
    fn suggestions_find_close_names() {
        assert_eq!(
            did_you_mean("Rr", ["R", "L"]).as_deref(),
            Some("did you mean `R`?")
        );
        assert_eq!(
            did_you_mean("capacitr", ["capacitor", "inductor"]).as_deref(),
            Some("did you mean `capacitor`?")
        );
        assert_eq!(did_you_mean("zzzz", ["R", "L"]), None);
        // Two neighbours swapped is one slip, as for `angle` and `step`.
        assert_eq!(
            did_you_mean("angel", ["angle", "rtol", "periods"]).as_deref(),
            Some("did you mean `angle`?")
        );
        assert_eq!(edit_distance("stpe", "step"), 1);
        assert_eq!(edit_distance("ab", "ba"), 1);
        assert_eq!(edit_distance("abc", "ca"), 3);
    }

    #[test]
    fn line_and_column_count_characters() {
        let src = "ab\ncdé f";
        assert_eq!(line_col(src, 0), (1, 1));
        assert_eq!(line_col(src, 3), (2, 1));
        assert_eq!(line_col(src, src.find('f').unwrap()), (2, 5));
        assert_eq!(line_col(src, 1000), (2, 6));
    }
}
