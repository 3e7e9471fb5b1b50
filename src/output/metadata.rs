//! How a result was made: the JSON written beside every result table (`FILE.meta.json` next to
//! `FILE.csv`, `metadata.json` in an `--out` folder) and the `provenance` of `--json` reports.
//!
//! Contract: everything that decides the numbers is recorded: the bondsim version, the model
//! file's SHA-256 and name, the analysis and its effective settings, the variants, every
//! command-line change (`--set`, `--remove`, `--sweep`, `--stop`, `--step`, `--rtol`) and each
//! table's columns with their units. Nothing that differs between two identical runs (no date,
//! no host, no timing), so a result folder can be compared byte for byte.

use serde::Serialize;
use std::path::{Path, PathBuf};

/// What made a result, less the analysis's own settings (added per result).
#[derive(Clone, Debug, Serialize)]
pub struct Provenance {
    pub bondsim: &'static str,
    /// The model file as named on the command line.
    pub model_file: String,
    pub model_sha256: String,
    pub model_name: String,
    pub analysis: String,
    /// The variants run (`base` for the model as written), in order.
    pub variants: Vec<String>,
    /// `--set NAME=VALUE`, as written.
    pub set: Vec<(String, String)>,
    /// `--remove COMPONENT`.
    pub remove: Vec<String>,
    /// `--sweep NAME=RANGE`, as written.
    pub sweep: Vec<String>,
    /// `--stop`, `--step`, `--rtol`: (flag, value as written).
    pub settings: Vec<(String, String)>,
}

/// A column of a table with its unit (empty for a number without one).
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct Column {
    pub name: String,
    pub unit: String,
}

impl Provenance {
    pub fn new(model_file: &str, model_text: &str, model_name: &str, analysis: &str) -> Self {
        Provenance {
            bondsim: env!("CARGO_PKG_VERSION"),
            model_file: model_file.to_string(),
            model_sha256: sha256_hex(model_text.as_bytes()),
            model_name: model_name.to_string(),
            analysis: analysis.to_string(),
            variants: Vec::new(),
            set: Vec::new(),
            remove: Vec::new(),
            sweep: Vec::new(),
            settings: Vec::new(),
        }
    }

    /// The record as JSON, with the analysis's effective settings and a table's columns.
    pub fn json(&self, settings: serde_json::Value, columns: &[Column]) -> serde_json::Value {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        v["set"] = pairs(&self.set);
        v["settings_changed"] = pairs(&self.settings);
        if let Some(o) = v.as_object_mut() {
            o.remove("settings");
        }
        if !settings.is_null() {
            v["analysis_settings"] = settings;
        }
        if !columns.is_empty() {
            v["columns"] = serde_json::to_value(columns).unwrap_or_default();
        }
        v
    }
}

fn pairs(p: &[(String, String)]) -> serde_json::Value {
    p.iter()
        .map(|(k, v)| (k.clone(), serde_json::Value::from(v.clone())))
        .collect::<serde_json::Map<_, _>>()
        .into()
}

/// The lowercase hex SHA-256 of the bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    let d = sha2::Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// Where the metadata of a table goes: `run.csv` -> `run.meta.json`, beside it.
pub fn sidecar(table: &Path) -> PathBuf {
    let stem = table
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "result".to_string());
    table.with_file_name(format!("{stem}.meta.json"))
}

/// A table's header cell: `supply.power [W]`, or the name alone without a unit.
pub fn header_cell(name: &str, unit: &str) -> String {
    if unit.is_empty() {
        name.to_string()
    } else {
        format!("{name} [{unit}]")
    }
}

/// Writes the record beside a table (or into a folder), atomically.
pub fn write(path: &Path, record: &serde_json::Value) -> Result<(), String> {
    let mut text = serde_json::to_string_pretty(record).unwrap_or_default();
    text.push('\n');
    super::files::write_atomic(path, text.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_a_known_text() {
        // FIPS 180-2's example "abc".
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn sidecar_beside_the_table() {
        assert_eq!(
            sidecar(Path::new("out/run.csv")),
            PathBuf::from("out/run.meta.json")
        );
        assert_eq!(header_cell("supply.power", "W"), "supply.power [W]");
        assert_eq!(header_cell("mu", ""), "mu");
    }
}
