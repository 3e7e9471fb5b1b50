//! Changes to a model made on the command line: components removed (`--remove springs`), a
//! sweep over an analysis (`--sweep "k=100 N/m..1 kN/m:100 N/m"`), and an analysis's settings
//! (`--stop 2 s`, `--step`, `--rtol`), and the variants a study runs (`--variant`).
//!
//! Contract: an edit becomes the model items a file would hold (an analysis, a setting), each
//! located at its flag (`--sweep k`) instead of a line of the file, so that validation checks it
//! exactly as it checks the file and its mistakes name the flag. Edits are applied to the model
//! as read, before any variant; removals after the variant (`lib::select_variant`). Parsing a
//! flag's text is the only check here; units, names and limits are validation's.

use super::{AnalysisDecl, Block, Model, Param, Spanned, SweepParamDecl, ValueSrc};
use crate::diagnostics::{Code, Diagnostic, Location, Report};

/// Every change the command line makes to a model, in the order given.
#[derive(Clone, Debug, Default)]
pub struct ModelEdits {
    /// `--remove NAME`: components removed after the variant is applied.
    pub removals: Vec<String>,
    /// `--sweep NAME=RANGE`: the parameters of one sweep over `sweep_of`.
    pub sweeps: Vec<SweepParamDecl>,
    /// The analysis the sweep runs (a transient or a target); set with `sweeps`.
    pub sweep_of: Option<String>,
    /// `--variant` names a sweep runs (empty: the base model).
    pub sweep_variants: Vec<String>,
    /// `--variant` names given for a target or sweep of the file: (the study, the names), which
    /// replace its own `variants` so that validation checks what runs.
    pub study_variants: Option<(String, Vec<String>)>,
    /// `--stop`, `--step`, `--rtol` for one analysis: (analysis, key, value as written).
    pub settings: Vec<(String, String, String)>,
}

impl ModelEdits {
    pub fn is_empty(&self) -> bool {
        self.removals.is_empty() && self.sweeps.is_empty() && self.settings.is_empty()
    }

    /// The name of the analysis a command-line sweep becomes.
    pub fn sweep_name(&self, m: &Model) -> Option<String> {
        let of = self.sweep_of.as_ref()?;
        let mut name = format!("{of}-sweep");
        while m.analyses.iter().any(|a| a.name.value == name) {
            name.push_str("-cli");
        }
        Some(name)
    }
}

fn at(flag: &str) -> Location {
    Location::new(flag.to_string(), 0..0)
}

fn text(value: &str, flag: &str) -> Spanned<ValueSrc> {
    Spanned {
        value: ValueSrc::Text(value.trim().to_string()),
        loc: at(flag),
    }
}

/// Splits `a, b, max(c, d)` at the commas outside parentheses.
fn split_top_level(s: &str) -> Vec<&str> {
    let (mut depth, mut start, mut parts) = (0i32, 0, Vec::new());
    for (i, c) in s.char_indices() {
        match c {
            '(' | '[' => depth += 1,
            ')' | ']' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&s[start..]);
    parts
}

/// Reads one `--sweep` flag: `NAME=FROM..TO:STEP`, `NAME=FROM..TO:N points` or
/// `NAME=[V1, V2, ...]`, each value with its unit (`f_drive=50 Hz..150 Hz:5 Hz`).
pub fn parse_sweep(flag: &str) -> Result<SweepParamDecl, String> {
    let usage = "--sweep expects NAME=FROM..TO:STEP, NAME=FROM..TO:N points or NAME=[V1, V2, ...] \
                 (for example --sweep \"k=100 N/m..1 kN/m:100 N/m\")";
    let Some((name, values)) = flag.split_once('=') else {
        return Err(format!("{usage}, not `{flag}`"));
    };
    let name = name.trim();
    if name.is_empty() {
        return Err(format!("{usage}, not `{flag}`"));
    }
    let here = format!("--sweep {name}");
    let values = values.trim();
    let decl = |range: Option<Block>, values: Vec<Spanned<ValueSrc>>| SweepParamDecl {
        name: Spanned {
            value: name.to_string(),
            loc: at(&here),
        },
        range,
        values,
        loc: at(&here),
    };
    if let Some(list) = values.strip_prefix('[') {
        let Some(list) = list.strip_suffix(']') else {
            return Err(format!(
                "--sweep {name}: the list `{values}` has no closing `]`"
            ));
        };
        let items: Vec<Spanned<ValueSrc>> = split_top_level(list)
            .into_iter()
            .filter(|v| !v.trim().is_empty())
            .map(|v| text(v, &here))
            .collect();
        if items.is_empty() {
            return Err(format!("--sweep {name}: the list `{values}` is empty"));
        }
        return Ok(decl(None, items));
    }
    let Some((from, rest)) = values.split_once("..") else {
        return Err(format!("{usage}, not `{flag}`"));
    };
    let Some((to, by)) = rest.rsplit_once(':') else {
        return Err(format!(
            "--sweep {name}: `{values}` gives no step: write FROM..TO:STEP or FROM..TO:N points"
        ));
    };
    let field = |key: &str, value: &str| Param {
        name: Spanned {
            value: key.to_string(),
            loc: at(&here),
        },
        value: text(value, &here),
    };
    let by = by.trim();
    let last = match by
        .strip_suffix("points")
        .or_else(|| by.strip_suffix("point"))
    {
        Some(n) => field("count", n),
        None => field("step", by),
    };
    Ok(decl(
        Some(Block {
            fields: vec![field("from", from), field("to", to), last],
            loc: at(&here),
        }),
        Vec::new(),
    ))
}

/// Applies the analyses and settings of `edits` to the model as read.
pub fn apply(m: &mut Model, edits: &ModelEdits, report: &mut Report) {
    for (analysis, key, value) in &edits.settings {
        let flag = format!("--{key}");
        let Some(a) = m.analyses.iter_mut().find(|a| &a.name.value == analysis) else {
            report.push(Diagnostic::error(
                Code::BadAnalysis,
                format!("{flag} {value}: the model has no analysis `{analysis}`"),
            ));
            continue;
        };
        let setting = Param {
            name: Spanned {
                value: key.clone(),
                loc: at(&flag),
            },
            value: text(value, &format!("{flag} {value}")),
        };
        match a.settings.iter_mut().find(|p| &p.name.value == key) {
            Some(p) => *p = setting,
            None => a.settings.push(setting),
        }
    }
    if let Some((study, names)) = &edits.study_variants {
        if let Some(a) = m.analyses.iter_mut().find(|a| &a.name.value == study) {
            let list = (
                Spanned {
                    value: "variants".to_string(),
                    loc: at("--variant"),
                },
                names
                    .iter()
                    .map(|v| Spanned {
                        value: v.clone(),
                        loc: at(&format!("--variant {v}")),
                    })
                    .collect(),
            );
            match a.lists.iter_mut().find(|l| l.0.value == "variants") {
                Some(l) => *l = list,
                None => a.lists.push(list),
            }
        }
    }
    if let (Some(of), Some(name)) = (&edits.sweep_of, edits.sweep_name(m)) {
        let here = at("--sweep");
        let setting = |key: &str, value: &str| Param {
            name: Spanned {
                value: key.to_string(),
                loc: here.clone(),
            },
            value: Spanned {
                value: ValueSrc::Text(value.to_string()),
                loc: here.clone(),
            },
        };
        let mut lists = Vec::new();
        if !edits.sweep_variants.is_empty() {
            lists.push((
                Spanned {
                    value: "variants".to_string(),
                    loc: here.clone(),
                },
                edits
                    .sweep_variants
                    .iter()
                    .map(|v| Spanned {
                        value: v.clone(),
                        loc: at(&format!("--variant {v}")),
                    })
                    .collect(),
            ));
        }
        m.analyses.push(AnalysisDecl {
            name: Spanned {
                value: name,
                loc: here.clone(),
            },
            kind: Spanned {
                value: "sweep".to_string(),
                loc: here.clone(),
            },
            settings: vec![setting("analysis", of)],
            outputs: Vec::new(),
            measures: Vec::new(),
            periodic: None,
            sweep: edits.sweeps.clone(),
            lists,
            bracket: None,
            continuation: None,
            loc: here,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(d: &SweepParamDecl, key: &str) -> String {
        let b = d.range.as_ref().expect("a range");
        match &b
            .fields
            .iter()
            .find(|f| f.name.value == key)
            .unwrap()
            .value
            .value
        {
            ValueSrc::Text(t) => t.clone(),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn reads_ranges_counts_and_lists() {
        let d = parse_sweep("f_drive=50 Hz..150 Hz:5 Hz").unwrap();
        assert_eq!(d.name.value, "f_drive");
        assert_eq!(field(&d, "from"), "50 Hz");
        assert_eq!(field(&d, "to"), "150 Hz");
        assert_eq!(field(&d, "step"), "5 Hz");
        let d = parse_sweep("k=100..1000:10 points").unwrap();
        assert_eq!(field(&d, "count"), "10");
        let d = parse_sweep("c=[0.1, 0.2, max(0.3, 0.4)]").unwrap();
        assert_eq!(d.values.len(), 3);
        assert!(parse_sweep("c").is_err());
        assert!(parse_sweep("c=1..2").is_err());
        assert!(parse_sweep("c=[1,2").is_err());
        assert!(parse_sweep("c=[]").is_err());
    }
}
