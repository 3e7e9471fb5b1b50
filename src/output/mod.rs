//! Output formatting shared by every command: numbers with SI prefixes, tables.
//!
//! Contract: this file is pure formatting, deterministic, no I/O. Files are written only
//! through `files` (atomically, under names it checks); `csv` and `plot` make their contents.

pub mod csv;
pub mod diff;
pub mod draw;
pub mod equations;
pub mod explain;
pub mod files;
pub mod metadata;
pub mod plot;
pub mod png;
pub mod shards;

/// `1, "unknown"` -> `1 unknown`; `3, "unknown"` -> `3 unknowns`: every count a user reads
/// agrees with its noun (the nouns counted all take a plain `s`).
pub fn counted(n: impl std::fmt::Display, noun: &str) -> String {
    let n = n.to_string();
    if n == "1" {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// A number for a JSON report. JSON has no NaN or infinity: those are written as the strings
/// "NaN", "inf" and "-inf", so that a reader can tell them from `null` (a value that does not
/// exist, such as a measure whose window never completed).
pub fn json_f64(x: f64) -> serde_json::Value {
    if x.is_finite() {
        x.into()
    } else {
        nonfinite_name(x).into()
    }
}

/// A measure's value for JSON: `null` when its window never completed, else [`json_f64`].
pub fn json_measure(x: f64, complete: bool) -> serde_json::Value {
    if complete {
        json_f64(x)
    } else {
        serde_json::Value::Null
    }
}

/// "NaN", "inf" or "-inf" (and the number itself when it is finite).
pub fn nonfinite_name(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x == f64::INFINITY {
        "inf".into()
    } else if x == f64::NEG_INFINITY {
        "-inf".into()
    } else {
        crate::expr::format_number(x)
    }
}

/// `0.003, "F"` -> `3 mF`; `1184, "N/m"` -> `1.184 kN/m`. Units that take no prefix (`1`, `rad/s`
/// and compound units whose first symbol would read wrongly) print the number in plain form.
pub fn format_si(value: f64, unit: &str) -> String {
    if !value.is_finite() {
        return format!("{value} {unit}").trim_end().to_string();
    }
    let plain = |v: f64| {
        let s = crate::expr::format_number(v);
        if unit.is_empty() || unit == "1" {
            s
        } else {
            format!("{s} {unit}")
        }
    };
    if unit == "kg" && value.abs() < 1.0 {
        return format_si(value * 1e3, "g");
    }
    let prefixable = unit == "g"
        || matches!(
            unit,
            "V" | "A"
                | "ohm"
                | "F"
                | "H"
                | "N"
                | "W"
                | "J"
                | "Hz"
                | "s"
                | "m"
                | "N*m"
                | "N/m"
                | "C"
                | "m/s"
        );
    if value == 0.0 || !prefixable {
        return plain(value);
    }
    const PREFIXES: [(f64, &str); 9] = [
        (1e9, "G"),
        (1e6, "M"),
        (1e3, "k"),
        (1.0, ""),
        (1e-3, "m"),
        (1e-6, "u"),
        (1e-9, "n"),
        (1e-12, "p"),
        (1e-15, "f"),
    ];
    let a = value.abs();
    for (scale, p) in PREFIXES {
        if a >= scale * 0.9999999 {
            let scaled = value / scale;
            let rounded = (scaled * 1e6).round() / 1e6;
            return format!("{} {p}{unit}", crate::expr::format_number(rounded));
        }
    }
    plain(value)
}

/// `format_si` of the value rounded to `digits` significant digits: `1.80248 W`.
pub fn format_sig(value: f64, unit: &str, digits: usize) -> String {
    if !value.is_finite() || value == 0.0 {
        return format_si(value, unit);
    }
    let rounded: f64 = format!("{:.*e}", digits.saturating_sub(1), value)
        .parse()
        .unwrap_or(value);
    format_si(rounded, unit)
}

/// The unit a value was written in (`"0.2 mN*m"` -> `("mN*m", 1e-3)`), to show swept values
/// as the user wrote them; None for a bare number or an expression.
pub fn written_unit(text: &str) -> Option<(String, f64)> {
    let (number, unit) = text.trim().split_once(' ')?;
    number.parse::<f64>().ok()?;
    let unit = unit.trim();
    let e = crate::expr::parse(&format!("1 {unit}")).ok()?;
    let scale = e.eval(&mut |_| None)?;
    (scale.is_finite() && scale > 0.0).then(|| (unit.to_string(), scale))
}

/// The unit a model variable prints in: angular velocities in rad/s rather than 1/s.
pub fn unit_of(dim: Option<crate::units::Dim>) -> String {
    match dim {
        Some(d) if d == crate::units::Dim::FREQUENCY => "rad/s".into(),
        Some(d) if d.is_none() => String::new(),
        Some(d) => d.unit(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::{format_si, format_sig};

    #[test]
    fn significant_digits() {
        assert_eq!(format_sig(1.8024793873551057, "W", 6), "1.80248 W");
        assert_eq!(format_sig(0.0060376, "m/s", 4), "6.038 mm/s");
        assert_eq!(format_sig(-628.85093, "rad/s", 6), "-628.851 rad/s");
    }

    #[test]
    fn si_prefixes_read_naturally() {
        assert_eq!(format_si(0.003, "F"), "3 mF");
        assert_eq!(format_si(45e-6, "H"), "45 uH");
        assert_eq!(format_si(1184.0, "N/m"), "1.184 kN/m");
        assert_eq!(format_si(2.7e-7, "kg*m^2"), "2.7e-7 kg*m^2");
        assert_eq!(format_si(0.0, "V"), "0 V");
        assert_eq!(format_si(1.0 / 1184.0, "H"), "844.594595 uH");
    }
}
