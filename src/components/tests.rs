//! Registry-wide checks: unique names, declared units, and every kind locally balanced.

use super::*;
use crate::expr::Expr;

#[test]
fn names_are_unique_and_documented() {
    let mut types: Vec<&str> = REGISTRY.iter().map(|k| k.type_name).collect();
    types.sort();
    let n = types.len();
    types.dedup();
    assert_eq!(types.len(), n, "component type names are unique");
    for k in REGISTRY {
        for names in [
            k.ports.iter().map(|p| p.name).collect::<Vec<_>>(),
            k.params.iter().map(|p| p.name).collect(),
            k.variables.iter().map(|v| v.name).collect(),
        ] {
            let mut s = names.clone();
            s.sort();
            s.dedup();
            assert_eq!(
                s.len(),
                names.len(),
                "{}: duplicate names in {names:?}",
                k.type_name
            );
        }
        assert!(!k.summary.is_empty());
        assert!(
            k.params.iter().all(|p| !p.doc.is_empty()),
            "{}",
            k.type_name
        );
        assert!(
            k.variables.iter().any(|v| v.name == "power"),
            "{} exposes power",
            k.type_name
        );
        for g in k.one_of.iter() {
            for p in *g {
                assert!(
                    k.param(p).is_some(),
                    "{}: one_of names unknown {p}",
                    k.type_name
                );
            }
        }
    }
}

/// Builds each kind with every port connected and every parameter given, and counts.
#[test]
fn every_kind_is_locally_balanced_and_its_dimensions_resolve() {
    for k in REGISTRY {
        for domain in Domain::ALL {
            let groups = vec![Some(domain); 2];
            let text = |_: &str| Some("1".to_string());
            let value = |_: &str| Some(1.0);
            let inst = Instance {
                name: "x",
                kind: k,
                group_domains: &groups,
                param_text: &text,
                param_value: &value,
            };
            let param = |_: &str| Some(Expr::num(1.0));
            let connected = |p: &str| k.port(p).is_some();
            let mut b = Builder::new(&inst, &param, &connected);
            (k.build)(&mut b);
            assert_eq!(
                b.equations.len(),
                b.unknowns.len(),
                "{} ({}): {} equations for {} unknowns",
                k.type_name,
                domain.name(),
                b.equations.len(),
                b.unknowns.len()
            );
            let connected_ports = k.ports.len();
            assert_eq!(
                b.throughs.len(),
                connected_ports,
                "{}: a through value for every connected port",
                k.type_name
            );
            for p in k.params {
                assert!(
                    p.dim
                        .resolve(|g| groups.get(g as usize).copied().flatten())
                        .is_some(),
                    "{}.{}",
                    k.type_name,
                    p.name
                );
            }
            for v in k.variables {
                let known = b.unknowns.iter().any(|u| u.0 == v.name)
                    || b.observables.iter().any(|o| o.0 == v.name);
                assert!(
                    known,
                    "{}: variable `{}` is neither an unknown nor an observable",
                    k.type_name, v.name
                );
            }
            // describe() never panics on an instance.
            let _ = (k.describe)(&inst);
        }
    }
}
