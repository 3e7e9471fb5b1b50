//! `bondsim check MODEL.json [--json]`: validate a model and summarize it in the analogy's terms.

use bondsim::validate::{Checked, DomainSource};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// The model file.
    model: PathBuf,
    /// Print the diagnostics as JSON on stdout instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> ExitCode {
    let source = match super::read_model_file(&args.model) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let file = args.model.display().to_string();
    let outcome = bondsim::check_source(super::model_text(&source, &args.model));
    let report = &outcome.report;
    if args.json {
        out_json!(&report.to_json(&file, &source));
    } else {
        if !report.items.is_empty() {
            err!("{}", report.render(&file, &source));
            errln!();
        }
        if let (false, Some(base)) = (report.has_errors(), &outcome.base) {
            out!("{}", summary(base, &outcome.variants));
        }
        let (e, w) = (report.errors(), report.warnings());
        if e > 0 {
            errln!("{file}: {e} error{}, {w} warning{}", s(e), s(w));
        } else {
            outln!("{file}: valid ({w} warning{})", s(w));
        }
    }
    if report.has_errors() {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

fn s(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

/// The model in the analogy's words: each component's meaning and analog element, the nodes by
/// domain, variants and analyses.
pub fn summary(m: &Checked, variants: &[String]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "model `{}`{}",
        m.name,
        m.description
            .as_ref()
            .map(|d| format!(": {d}"))
            .unwrap_or_default()
    );
    let _ = writeln!(out, "\ncomponents ({}):", m.components.len());
    let w = m.components.iter().map(|c| c.name.len()).max().unwrap_or(0);
    for c in &m.components {
        let ports: Vec<String> = c
            .ports
            .iter()
            .map(|p| format!("{}={}", p.port, m.node_name(p.node)))
            .collect();
        let _ = writeln!(
            out,
            "  {:w$}  {}  [{}]",
            c.name,
            c.describe(),
            ports.join(" ")
        );
    }
    let _ = writeln!(out, "\nnodes:");
    for d in bondsim::components::Domain::ALL {
        let nodes: Vec<&bondsim::validate::Node> =
            m.nodes.iter().filter(|n| n.domain == d).collect();
        if nodes.is_empty() {
            continue;
        }
        let names: Vec<&str> = nodes.iter().map(|n| n.name.as_str()).collect();
        let by_default = nodes
            .iter()
            .any(|n| n.domain_source == DomainSource::Default);
        let _ = writeln!(
            out,
            "  {:14} {}{}",
            format!("{}:", d.name()),
            names.join(", "),
            if by_default {
                "  (by default: only generic elements meet there; declare them in `nodes` to say so)"
            } else {
                ""
            }
        );
    }
    let _ = writeln!(out, "  {:14} the reference of every domain (electrical ground, the inertial frame, the housing)", "ground:");
    if !variants.is_empty() {
        let _ = writeln!(out, "\nvariants (checked): {}", variants.join(", "));
    }
    if !m.analyses.is_empty() {
        let _ = writeln!(out, "\nanalyses:");
        for a in &m.analyses {
            let _ = writeln!(out, "  {}", describe_analysis(a));
        }
    }
    out.push('\n');
    out
}

/// One line per analysis: what it runs, and what it measures.
pub fn describe_analysis(a: &bondsim::validate::Analysis) -> String {
    use bondsim::output::format_si;
    let variants = |v: &[Option<String>]| {
        let names: Vec<&str> = v.iter().map(|x| x.as_deref().unwrap_or("(base)")).collect();
        names.join(", ")
    };
    if let Some(t) = &a.target {
        return format!(
            "{}: target, {} such that `{}` of `{}` = {} (between {} and {}), for {}",
            a.name,
            t.parameter,
            t.measure,
            t.analysis,
            bondsim::expr::format_number(t.value),
            bondsim::expr::format_number(t.bracket.0),
            bondsim::expr::format_number(t.bracket.1),
            variants(&t.variants)
        );
    }
    if let Some(mc) = a
        .sweep
        .as_ref()
        .and_then(|sw| sw.monte_carlo.as_ref().map(|mc| (sw, mc)))
    {
        let (sw, mc) = mc;
        let names: Vec<&str> = mc.distributions.iter().map(|d| d.0.as_str()).collect();
        return format!(
            "{}: Monte Carlo study of `{}`, {} (seed {}) of {}, for {}",
            a.name,
            sw.analysis,
            bondsim::output::counted(mc.samples, "sample"),
            mc.seed,
            names.join(", "),
            variants(&sw.variants)
        );
    }
    if let Some(sw) = &a.sweep {
        let params: Vec<String> = sw
            .parameters
            .iter()
            .map(|(n, v)| format!("{n} over {}", bondsim::output::counted(v.len(), "value")))
            .collect();
        return format!(
            "{}: sweep of `{}`, {}, for {}",
            a.name,
            sw.analysis,
            params.join(" x "),
            variants(&sw.variants)
        );
    }
    let outs: Vec<&str> = a.outputs.iter().map(|o| o.0.as_str()).collect();
    let mut line = format!(
        "{}: transient from {} to {}, output every {}",
        a.name,
        format_si(a.start, "s"),
        format_si(a.stop, "s"),
        format_si(a.step, "s"),
    );
    if let Some(p) = &a.periodic {
        line.push_str(&format!(
            ", until periodic in `{}` (rtol {:e} over {}; `stop` is the time limit)",
            p.angle_text,
            p.rtol,
            bondsim::output::counted(p.periods, "revolution")
        ));
    }
    if !outs.is_empty() {
        line.push_str(&format!(": {}", outs.join(", ")));
    }
    if !a.measures.is_empty() {
        let ms: Vec<String> = a
            .measures
            .iter()
            .map(|m| format!("{} = {}({})", m.name, m.stat.name(), m.text))
            .collect();
        line.push_str(&format!("; measures {}", ms.join(", ")));
    }
    line
}
