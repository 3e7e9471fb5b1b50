//! Reading the texts of a definition's equations, conditions and resets: `der(...)` replaced
//! by placeholders, `if(...)` rewritten as a step locked to its branch, `pre(...)` dropped,
//! the expression limits held before any rewriting. Pure functions of text.

use super::*;

/// An equation as messages quote it: whole when short, its first 80 characters otherwise.
pub(super) fn short(text: &str) -> String {
    if text.chars().count() <= 80 {
        text.to_string()
    } else {
        format!("{}...", text.chars().take(80).collect::<String>())
    }
}

/// One `der(...)` found in an equation: its argument, as text in which inner `der`s are
/// already placeholders.
pub(super) struct DerFound {
    pub(super) inner: String,
}

/// `der` of `der` nests at most this deep (an equation of higher order is written with
/// variables for the intermediate derivatives, as the built-in kinds are).
pub(super) const MAX_DER_ORDER: usize = 8;

/// Replaces every `der(...)` in `text` by a placeholder `_derK`, innermost first; returns the
/// new text and the arguments found, or a message.
pub(super) fn extract_ders(text: &str, found: &mut Vec<DerFound>) -> Result<String, String> {
    extract_ders_at(text, found, 0)
}

pub(super) fn extract_ders_at(
    text: &str,
    found: &mut Vec<DerFound>,
    order: usize,
) -> Result<String, String> {
    if order > MAX_DER_ORDER {
        return Err(format!(
            "`der` is nested more than {MAX_DER_ORDER} deep: give the intermediate derivatives variables of their own"
        ));
    }
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < bytes.len() {
        let starts_word = i == 0
            || !(bytes[i - 1].is_ascii_alphanumeric()
                || bytes[i - 1] == b'_'
                || bytes[i - 1] == b'.');
        if starts_word && text[i..].starts_with("der") {
            let mut j = i + 3;
            while j < bytes.len() && bytes[j] == b' ' {
                j += 1;
            }
            let word_ends = i + 3 >= bytes.len()
                || !(bytes[i + 3].is_ascii_alphanumeric() || bytes[i + 3] == b'_');
            if word_ends && j < bytes.len() && bytes[j] == b'(' {
                let mut depth = 0usize;
                let mut k = j;
                let mut close = None;
                while k < bytes.len() {
                    match bytes[k] {
                        b'(' => depth += 1,
                        b')' => {
                            depth -= 1;
                            if depth == 0 {
                                close = Some(k);
                                break;
                            }
                        }
                        _ => {}
                    }
                    k += 1;
                }
                let Some(close) = close else {
                    return Err("`der(` is not closed by `)`".into());
                };
                let inner = extract_ders_at(&text[j + 1..close], found, order + 1)?;
                if inner.trim().is_empty() {
                    return Err("`der()` needs an argument".into());
                }
                out.push_str(&format!("_der{}", found.len()));
                found.push(DerFound { inner });
                i = close + 1;
                continue;
            }
        }
        let ch = text[i..].chars().next().unwrap_or(' ');
        out.push(ch);
        i += ch.len_utf8();
    }
    Ok(out)
}

/// A condition `lhs op rhs` (`<`, `<=`, `>`, `>=`): the two sides' texts and the direction in
/// which `lhs - rhs` crosses zero when it becomes true (-1 falling, +1 rising).
pub(super) fn split_condition(text: &str) -> Result<(&str, &str, i32), String> {
    let ops: Vec<(usize, &str)> = ["<=", ">=", "<", ">"]
        .iter()
        .flat_map(|op| text.match_indices(op))
        .collect();
    // `<=` also matches `<` at the same place: keep the longest match at each position.
    let mut at: Vec<(usize, &str)> = Vec::new();
    for (i, o) in ops {
        if !at.iter().any(|(j, p)| *j == i && p.len() >= o.len()) {
            at.retain(|(j, _)| *j != i);
            at.push((i, o));
        }
    }
    match at.as_slice() {
        [(i, op)] => {
            let (lhs, rhs) = (&text[..*i], &text[i + op.len()..]);
            if lhs.trim().is_empty() || rhs.trim().is_empty() {
                return Err(format!(
                    "`{text}` needs an expression on each side of `{op}`"
                ));
            }
            Ok((lhs, rhs, if op.starts_with('<') { -1 } else { 1 }))
        }
        [] => Err(format!(
            "`{text}` is not a condition: compare two expressions with `<`, `<=`, `>` or `>=`"
        )),
        _ => Err(format!(
            "`{text}` compares more than once: one `<`, `<=`, `>` or `>=` only"
        )),
    }
}

/// The position of the `)` closing the `(` at `open`, if any.
pub(super) fn closing(text: &str, open: usize) -> Option<usize> {
    let mut depth = 0usize;
    for (k, b) in text.bytes().enumerate().skip(open) {
        match b {
            b'(' => depth += 1,
            b')' => {
                depth -= 1;
                if depth == 0 {
                    return Some(k);
                }
            }
            _ => {}
        }
    }
    None
}

/// Where the function call `name(` starts in `text` (as a whole word), from `from`.
pub(super) fn find_call(text: &str, name: &str, from: usize) -> Option<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut i = from;
    while let Some(k) = text[i..].find(name).map(|k| k + i) {
        let starts = k == 0
            || !(bytes[k - 1].is_ascii_alphanumeric()
                || bytes[k - 1] == b'_'
                || bytes[k - 1] == b'.');
        let mut j = k + name.len();
        let ends = j >= bytes.len() || !(bytes[j].is_ascii_alphanumeric() || bytes[j] == b'_');
        while j < bytes.len() && bytes[j] == b' ' {
            j += 1;
        }
        if starts && ends && j < bytes.len() && bytes[j] == b'(' {
            return Some((k, j));
        }
        i = k + name.len();
    }
    None
}

/// Splits a call's argument text at its top-level commas.
pub(super) fn arguments(inner: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let (mut depth, mut start) = (0usize, 0usize);
    for (k, b) in inner.bytes().enumerate() {
        match b {
            b'(' => depth += 1,
            b')' => depth = depth.saturating_sub(1),
            b',' if depth == 0 => {
                out.push(&inner[start..k]);
                start = k + 1;
            }
            _ => {}
        }
    }
    out.push(&inner[start..]);
    out
}

/// Rewrites every `if(condition, a, b)` as `b + step(lhs - rhs)*(a - b)` (the step of
/// `rhs - lhs` for `<`): the step function is locked to its branch between events, so the
/// condition's crossing is located as an event, exactly as for `abs` or `max`.
pub(super) fn rewrite_ifs(text: &str) -> Result<String, String> {
    let mut out = text.to_string();
    let mut guard = 0;
    while let Some((k, open)) = find_call(&out, "if", 0) {
        guard += 1;
        if guard > 1000 {
            return Err("too many `if(...)`".into());
        }
        let close = closing(&out, open).ok_or("`if(` is not closed by `)`")?;
        let inner = rewrite_ifs(&out[open + 1..close])?;
        let args = arguments(&inner);
        let [cond, a, b] = args.as_slice() else {
            return Err(format!(
                "`if` takes three arguments, `if(condition, value if true, value if false)`, found {}",
                args.len()
            ));
        };
        let (lhs, rhs, direction) = split_condition(cond.trim())?;
        let gate = if direction > 0 {
            format!("step(({lhs}) - ({rhs}))")
        } else {
            format!("step(({rhs}) - ({lhs}))")
        };
        let new = format!("(({b}) + {gate}*(({a}) - ({b})))");
        out.replace_range(k..=close, &new);
    }
    Ok(out)
}

/// `pre(v)` is the value just before the event, which is what a reset's value reads anyway:
/// the call is dropped, its argument kept.
pub(super) fn drop_pre(text: &str) -> Result<String, String> {
    let mut out = text.to_string();
    while let Some((k, open)) = find_call(&out, "pre", 0) {
        let close = closing(&out, open).ok_or("`pre(` is not closed by `)`")?;
        let inner = out[open + 1..close].to_string();
        out.replace_range(k..=close, &format!("({inner})"));
    }
    Ok(out)
}

/// An equation, condition or reset as written is read by the expression parser's rules: at most
/// [`expr::MAX_TEXT`] bytes, parentheses nested at most [`expr::MAX_DEPTH`] deep (checked before
/// `der`, `if` and `pre` are rewritten, which walk the nesting).
pub(super) fn within_limits(text: &str) -> Result<(), (Code, String)> {
    if text.len() > expr::MAX_TEXT {
        return Err((
            Code::ValueTooLarge,
            format!(
                "is {} bytes long: at most {} are allowed",
                text.len(),
                expr::MAX_TEXT
            ),
        ));
    }
    let (mut depth, mut deepest) = (0usize, 0usize);
    for b in text.bytes() {
        match b {
            b'(' => {
                depth += 1;
                deepest = deepest.max(depth);
            }
            b')' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    if deepest > expr::MAX_DEPTH {
        return Err((
            Code::ValueTooDeep,
            format!(
                "nests {deepest} parentheses deep: at most {} are allowed",
                expr::MAX_DEPTH
            ),
        ));
    }
    Ok(())
}

/// Whether an equation's text mentions port `port` (`p.v`, `p.i`, `p.through`...).
pub(super) fn expr_mentions_port(text: &str, port: &str) -> bool {
    let prefix = format!("{port}.");
    let bytes = text.as_bytes();
    text.match_indices(&prefix).any(|(i, _)| {
        i == 0
            || !(bytes[i - 1].is_ascii_alphanumeric()
                || bytes[i - 1] == b'_'
                || bytes[i - 1] == b'.')
    })
}

/// The names an expression's text reads (empty when it cannot be read).
pub(super) fn names_in(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let _ = expr::rename(text, |n| {
        out.push(n.to_string());
        None
    });
    out
}
