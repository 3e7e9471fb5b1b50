//! The ladder's drawings of what the layout (`mod.rs`) placed: each element's symbol in series,
//! as a shunt or as a two-port, the ground rails and their symbols, and the dashed box around the
//! elements of one component.
//!
//! Contract: a symbol draws between the points it is given, its body in the middle; an
//! electrical element keeps its circuit symbol in the mechanical style.

use super::{Kind, Slot, Style, BODY, BOTTOM, FONT, MID, SMALL};
use crate::components::Domain;
use crate::output::draw::svg::{Svg, ACCENT, FAINT, INK};
use crate::output::draw::{text_width, Elem, Physical, Scene, Symbol, Term};

/// Pieces of ground rail (circuit style: every ground; mechanical: electrical ground only,
/// mechanical elements get their own hatching), merged per domain, with a ground symbol each.
pub(super) fn ground_rails(svg: &mut Svg, scene: &Scene, slots: &[Slot], style: Style) {
    let mut pieces: Vec<(f64, f64, Domain)> = Vec::new();
    for s in slots {
        let d = |u: usize| scene.nodes[u].domain;
        match s.kind {
            Kind::Label(u) => pieces.push((s.x, s.x + s.w, d(u))),
            Kind::Shunt { node, .. } => pieces.push((s.x, s.x + s.w, d(node))),
            Kind::Series { left, .. } => pieces.push((s.x, s.x + s.w, d(left))),
            Kind::TwoPort {
                e,
                left,
                right,
                flipped,
            } => {
                let el = &scene.elems[e];
                let (bl, br) = if flipped {
                    (el.terms[3], el.terms[1])
                } else {
                    (el.terms[1], el.terms[3])
                };
                let split = if style == Style::Mechanical && el.physical == Physical::Motor {
                    0.5
                } else {
                    0.3
                };
                if bl == Term::Ground {
                    pieces.push((s.x, s.x + split * s.w, d(left)));
                }
                if br == Term::Ground {
                    pieces.push((s.x + (1.0 - split) * s.w, s.x + s.w, d(right)));
                }
            }
            Kind::Parallel { .. } => {}
            Kind::Loose(_) | Kind::Gap => pieces.push((f64::NAN, f64::NAN, Domain::Electrical)),
        }
    }
    let mut merged: Vec<(f64, f64, Domain)> = Vec::new();
    for p in pieces {
        if p.0.is_nan() {
            merged.push(p);
            continue;
        }
        match merged.last_mut() {
            Some(last) if last.2 == p.2 && !last.0.is_nan() && (last.1 - p.0).abs() < 1e-6 => {
                last.1 = p.1
            }
            _ => merged.push(p),
        }
    }
    // Grounds of different domains are drawn apart.
    for i in 1..merged.len() {
        let (a, b) = (merged[i - 1], merged[i]);
        if !a.0.is_nan() && !b.0.is_nan() && a.2 != b.2 && (a.1 - b.0).abs() < 1e-6 {
            merged[i - 1].1 -= 5.0;
            merged[i].0 += 5.0;
        }
    }
    for (x0, x1, domain) in merged {
        if x0.is_nan() || (style == Style::Mechanical && domain != Domain::Electrical) {
            continue;
        }
        svg.line((x0, BOTTOM), (x1, BOTTOM));
        let cx = (x0 + x1) / 2.0;
        ground_symbol(svg, (cx, BOTTOM));
        let what = match (domain, style) {
            (Domain::Electrical, _) => "electrical ground",
            (Domain::Translational, Style::Impedance) => "reference (F = 0)",
            (Domain::Rotational, Style::Impedance) => "reference (T = 0)",
            (Domain::Translational, _) => "frame (v = 0)",
            (Domain::Rotational, _) => "housing (w = 0)",
            (Domain::Thermal, _) => "0 K",
        };
        if text_width(what, SMALL) < x1 - x0 {
            svg.text_styled((cx, BOTTOM + 28.0), what, SMALL, "middle", FAINT, "");
        }
    }
}

fn ground_symbol(svg: &mut Svg, at: (f64, f64)) {
    svg.line(at, (at.0, at.1 + 6.0));
    for (k, half) in [10.0, 6.5, 3.0].into_iter().enumerate() {
        let y = at.1 + 6.0 + 4.0 * k as f64;
        svg.line((at.0 - half, y), (at.0 + half, y));
    }
}

/// Ground hatching under a mechanical element's foot.
fn hatch(svg: &mut Svg, at: (f64, f64), half: f64) {
    svg.stroke_line((at.0 - half, at.1), (at.0 + half, at.1), INK, 2.0, "");
    let mut x = at.0 - half;
    while x < at.0 + half - 1.0 {
        svg.line((x + 5.0, at.1), (x, at.1 + 6.0));
        x += 5.0;
    }
}

/// Points along a segment: `u` along it from `a`, `v` to its left.
fn frame(a: (f64, f64), b: (f64, f64)) -> impl Fn(f64, f64) -> (f64, f64) {
    let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt().max(1e-9);
    let (ux, uy) = ((b.0 - a.0) / len, (b.1 - a.1) / len);
    move |u, v| (a.0 + u * ux - v * uy, a.1 + u * uy + v * ux)
}

/// A two-terminal symbol between `a` and `b`, its body in the middle and wires to the ends.
pub(super) fn two_terminal(svg: &mut Svg, el: &Elem, a: (f64, f64), b: (f64, f64), style: Style) {
    let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
    let p = frame(a, b);
    let (s0, s1) = (len / 2.0 - BODY, len / 2.0 + BODY);
    let mechanical = style == Style::Mechanical && el.physical != Physical::Electrical;
    let wire = |svg: &mut Svg, from: (f64, f64), to: (f64, f64)| {
        if mechanical {
            svg.stroke_line(from, to, INK, 3.0, "");
        } else {
            svg.line(from, to);
        }
    };
    let body_start = match (mechanical, el.physical) {
        (true, Physical::Damper) => s0 + 8.0,
        _ => s0,
    };
    wire(svg, p(0.0, 0.0), p(body_start, 0.0));
    wire(svg, p(s1, 0.0), p(len, 0.0));
    svg.occupy(&el.name, p(s0, -13.0), p(s1, 13.0));
    if mechanical {
        mechanical_body(svg, el, &p, s0, s1);
        return;
    }
    match el.symbol {
        Symbol::Resistor | Symbol::NonlinearResistor => {
            let mut pts = vec![p(s0, 0.0)];
            for k in 0..6 {
                let u = s0 + (k as f64 + 0.5) * (s1 - s0) / 6.0;
                pts.push(p(u, if k % 2 == 0 { 7.0 } else { -7.0 }));
            }
            pts.push(p(s1, 0.0));
            svg.polyline(&pts);
            if el.symbol == Symbol::NonlinearResistor {
                arrow(svg, p(s0 + 4.0, -12.0), p(s1 - 4.0, 12.0));
            }
        }
        Symbol::Capacitor => {
            let (c0, c1) = (len / 2.0 - 4.0, len / 2.0 + 4.0);
            svg.line(p(s0, 0.0), p(c0, 0.0));
            svg.line(p(c1, 0.0), p(s1, 0.0));
            svg.stroke_line(p(c0, -13.0), p(c0, 13.0), INK, 2.2, "");
            svg.stroke_line(p(c1, -13.0), p(c1, 13.0), INK, 2.2, "");
        }
        Symbol::Inductor => {
            let mut pts = Vec::new();
            let bumps = 4.0;
            let step = (s1 - s0) / bumps;
            for k in 0..4 {
                for j in 0..=10 {
                    let t = std::f64::consts::PI * j as f64 / 10.0;
                    let u = s0 + step * (k as f64 + 0.5 - 0.5 * t.cos());
                    pts.push(p(u, 8.0 * t.sin()));
                }
            }
            svg.polyline(&pts);
        }
        Symbol::AcrossSource | Symbol::ThroughSource => {
            let c = p(len / 2.0, 0.0);
            svg.line(p(s0, 0.0), p(len / 2.0 - 14.0, 0.0));
            svg.line(p(len / 2.0 + 14.0, 0.0), p(s1, 0.0));
            svg.circle(c, 14.0, "white");
            if el.symbol == Symbol::AcrossSource {
                // + at the `a` end.
                let plus = p(len / 2.0 - 7.0, 0.0);
                svg.line((plus.0 - 3.5, plus.1), (plus.0 + 3.5, plus.1));
                svg.line((plus.0, plus.1 - 3.5), (plus.0, plus.1 + 3.5));
                let minus = p(len / 2.0 + 7.0, 0.0);
                svg.line((minus.0 - 3.5, minus.1), (minus.0 + 3.5, minus.1));
            } else {
                // What the source delivers flows out of its `a` end into the node.
                arrow(svg, p(len / 2.0 + 8.0, 0.0), p(len / 2.0 - 8.0, 0.0));
            }
        }
        _ => {
            svg.rect(
                (p(len / 2.0, 0.0).0 - 12.0, p(len / 2.0, 0.0).1 - 12.0),
                24.0,
                24.0,
                "white",
                "",
            );
            // A user component's own bond-graph name may be long: the box stays empty then,
            // its label beside it says what it is.
            if el.bond.chars().count() <= 3 {
                svg.glyph(
                    (p(len / 2.0, 0.0).0, p(len / 2.0, 0.0).1 + 4.0),
                    el.bond,
                    SMALL,
                );
            }
        }
    }
}

fn mechanical_body(svg: &mut Svg, el: &Elem, p: &dyn Fn(f64, f64) -> (f64, f64), s0: f64, s1: f64) {
    match el.physical {
        Physical::Spring => {
            let mut pts = vec![p(s0, 0.0)];
            for k in 0..8 {
                let u = s0 + (k as f64 + 0.5) * (s1 - s0) / 8.0;
                pts.push(p(u, if k % 2 == 0 { 8.0 } else { -8.0 }));
            }
            pts.push(p(s1, 0.0));
            svg.polyline_styled(&pts, INK, 1.6, "none");
        }
        Physical::Damper => {
            // The cylinder, open towards `a`, and the piston on its rod from `b`.
            let (c0, c1) = (s0 + 8.0, s1 - 10.0);
            svg.polyline_styled(
                &[p(c0, -10.0), p(c1, -10.0), p(c1, 10.0), p(c0, 10.0)],
                INK,
                1.6,
                "none",
            );
            svg.stroke_line(p(c1, 0.0), p(s1, 0.0), INK, 3.0, "");
            let piston = (c0 + c1) / 2.0 - 4.0;
            svg.stroke_line(p(piston, -7.0), p(piston, 7.0), INK, 2.4, "");
            svg.stroke_line(p(s0, 0.0), p(piston, 0.0), INK, 3.0, "");
        }
        // Between two nodes, friction, a force or a drive has no symbol of its own in a
        // mechanical sketch: a rigid link, with its label.
        _ => {
            svg.stroke_line(p(s0, 0.0), p(s1, 0.0), INK, 3.0, "");
        }
    }
}

fn arrow(svg: &mut Svg, from: (f64, f64), to: (f64, f64)) {
    svg.line(from, to);
    let p = frame(to, from);
    svg.polygon(&[to, p(7.0, 3.5), p(7.0, -3.5)], INK);
}

/// An element from the rail point `top` down to ground.
pub(super) fn shunt(svg: &mut Svg, el: &Elem, top: (f64, f64), flipped: bool, style: Style) {
    let (cx, _) = top;
    let bottom = (cx, BOTTOM);
    if style != Style::Mechanical || el.physical == Physical::Electrical {
        let (a, b) = if flipped {
            (bottom, top)
        } else {
            (top, bottom)
        };
        two_terminal(svg, el, a, b, Style::Circuit);
        return;
    }
    let thick = |svg: &mut Svg, a: (f64, f64), b: (f64, f64)| svg.stroke_line(a, b, INK, 3.0, "");
    match el.physical {
        Physical::Mass => {
            // The body, hanging on its node's rod; its reference (the frame) is not drawn.
            thick(svg, top, (cx, 30.0));
            svg.occupy(&el.name, (cx - 18.0, 30.0), (cx + 18.0, 64.0));
            svg.rect((cx - 18.0, 30.0), 36.0, 34.0, "#d9d9d9", "");
            svg.glyph(
                (cx, 51.0),
                if el.state.as_deref().is_some_and(|s| s.starts_with("w(")) {
                    "J"
                } else {
                    "m"
                },
                FONT,
            );
        }
        Physical::Spring | Physical::Damper => {
            two_terminal(svg, el, top, (cx, BOTTOM - 4.0), Style::Mechanical);
            hatch(svg, (cx, BOTTOM - 4.0), 14.0);
        }
        Physical::Friction => {
            // A shoe pressed on the frame.
            thick(svg, top, (cx, BOTTOM - 18.0));
            svg.rect((cx - 14.0, BOTTOM - 18.0), 28.0, 14.0, "#bbbbbb", "");
            hatch(svg, (cx, BOTTOM - 4.0), 18.0);
        }
        Physical::Force => {
            // The force, applied to the node from outside.
            let (from, to) = if flipped {
                ((cx, 8.0), (cx, 80.0))
            } else {
                ((cx, 80.0), (cx, 8.0))
            };
            svg.stroke_line(from, to, ACCENT, 2.4, "");
            let p = frame(to, from);
            svg.polygon(&[to, p(10.0, 5.0), p(10.0, -5.0)], ACCENT);
        }
        Physical::Velocity => {
            // A drive imposing the motion, against the frame.
            thick(svg, top, (cx, MID - 16.0));
            svg.circle((cx, MID), 16.0, "white");
            arrow(svg, (cx - 8.0, MID + 6.0), (cx + 8.0, MID - 6.0));
            thick(svg, (cx, MID + 16.0), (cx, BOTTOM - 4.0));
            hatch(svg, (cx, BOTTOM - 4.0), 14.0);
        }
        _ => {
            two_terminal(svg, el, top, bottom, Style::Circuit);
        }
    }
}

fn coil(svg: &mut Svg, x: f64, facing: f64) {
    let mut pts = Vec::new();
    for k in 0..4 {
        for j in 0..=10 {
            let t = std::f64::consts::PI * j as f64 / 10.0;
            let y = MID - BODY + (2.0 * BODY / 4.0) * (k as f64 + 0.5 - 0.5 * t.cos());
            pts.push((x + facing * 7.0 * t.sin(), y));
        }
    }
    svg.polyline(&pts);
}

pub(super) fn two_port(
    svg: &mut Svg,
    scene: &Scene,
    el: &Elem,
    s: &Slot,
    flipped: bool,
    style: Style,
) {
    let (x0, w) = (s.x, s.w);
    let (xl, xr) = (x0 + 0.3 * w, x0 + 0.7 * w);
    // Bottom terminals on each side: ground, or another node (named).
    let (bl, br) = if flipped {
        (el.terms[3], el.terms[1])
    } else {
        (el.terms[1], el.terms[3])
    };
    let (dl, dr) = if flipped {
        (scene.domain_of(el, 2), scene.domain_of(el, 0))
    } else {
        (scene.domain_of(el, 0), scene.domain_of(el, 2))
    };
    let bottom_end = |svg: &mut Svg, t: Term, x: f64, outer: f64| {
        if t == Term::Ground {
            svg.line((x, MID + BODY), (x, BOTTOM));
            svg.line((x, BOTTOM), (outer, BOTTOM));
        } else {
            svg.line((x, MID + BODY), (x, BOTTOM - 10.0));
            let anchor = if outer < x { "end" } else { "start" };
            svg.text_styled(
                (x, BOTTOM + 2.0),
                scene.node_name(t),
                SMALL,
                anchor,
                FAINT,
                "italic",
            );
        }
    };
    if style == Style::Mechanical && el.physical != Physical::Electrical {
        svg.occupy(&el.name, (x0 + 0.15 * w, -27.0), (x0 + 0.85 * w, 27.0));
        mechanical_two_port(svg, el, s, flipped, (dl, dr));
        return;
    }
    svg.occupy(
        &el.name,
        (xl - 2.0, MID - BODY - 6.0),
        (xr + 2.0, MID + BODY + 6.0),
    );
    match el.symbol {
        Symbol::Gyrator | Symbol::Box => {
            svg.polyline(&[(x0, 0.0), (xl, 0.0), (xl, MID - BODY)]);
            svg.polyline(&[(x0 + w, 0.0), (xr, 0.0), (xr, MID - BODY)]);
            svg.rect((xl, MID - BODY), xr - xl, 2.0 * BODY, "white", "");
            if el.symbol == Symbol::Gyrator {
                svg.glyph(((xl + xr) / 2.0, MID + 4.0), "GY", FONT);
            }
        }
        _ => {
            svg.polyline(&[(x0, 0.0), (xl, 0.0), (xl, MID - BODY)]);
            svg.polyline(&[(x0 + w, 0.0), (xr, 0.0), (xr, MID - BODY)]);
            coil(svg, xl, 1.0);
            coil(svg, xr, -1.0);
            let c = (xl + xr) / 2.0;
            svg.stroke_line((c - 3.0, MID - BODY), (c - 3.0, MID + BODY), INK, 1.6, "");
            svg.stroke_line((c + 3.0, MID - BODY), (c + 3.0, MID + BODY), INK, 1.6, "");
            if el.symbol == Symbol::ModulatedTransformer {
                arrow(
                    svg,
                    (c - 10.0, MID + BODY + 6.0),
                    (c + 10.0, MID - BODY - 6.0),
                );
            }
        }
    }
    bottom_end(svg, bl, xl, x0);
    bottom_end(svg, br, xr, x0 + w);
}

fn mechanical_two_port(
    svg: &mut Svg,
    el: &Elem,
    s: &Slot,
    flipped: bool,
    domains: (Domain, Domain),
) {
    let (x0, w) = (s.x, s.w);
    let x1 = x0 + w;
    let c = x0 + w / 2.0;
    let thick = |svg: &mut Svg, a: (f64, f64), b: (f64, f64)| svg.stroke_line(a, b, INK, 3.0, "");
    let side = |d: Domain, svg: &mut Svg, a: (f64, f64), b: (f64, f64)| {
        if d == Domain::Electrical {
            svg.line(a, b)
        } else {
            thick(svg, a, b)
        }
    };
    match el.physical {
        Physical::Motor => {
            // The motor: its terminals on the electrical side, its shaft on the other.
            let elec_left = domains.0 == Domain::Electrical;
            let (xe, xs) = if elec_left { (x0, x1) } else { (x1, x0) };
            let back = if elec_left { -8.0 } else { 8.0 };
            svg.line((xe, 0.0), (c, 0.0));
            svg.polyline(&[(c, 0.0), (c, BOTTOM), (c + back, BOTTOM)]);
            thick(svg, (c, 0.0), (xs, 0.0));
            svg.circle((c, 0.0), 17.0, "white");
            svg.glyph((c, 5.0), "M", 14.0);
        }
        Physical::Crank => {
            // The crank on the shaft, its pin in the yoke's slot, the yoke's rod to the output.
            let (xa, xb) = if flipped { (x1, x0) } else { (x0, x1) };
            let dir = if flipped { -1.0 } else { 1.0 };
            let hub = xa + dir * 0.3 * w;
            side(domains.0, svg, (xa, 0.0), (hub, 0.0));
            svg.circle((hub, 0.0), 15.0, "#eeeeee");
            svg.circle((hub + dir * 9.0, -6.0), 3.0, INK);
            let yoke = hub + dir * 24.0;
            svg.rect((yoke - 4.0, -26.0), 8.0, 52.0, "white", "");
            svg.line((yoke, -20.0), (yoke, 20.0));
            thick(svg, (yoke + dir * 4.0, 0.0), (xb, 0.0));
        }
        Physical::Lever => {
            svg.stroke_line((x0, 0.0), (x1, 0.0), INK, 4.0, "");
            svg.polygon(&[(c, 2.0), (c - 9.0, 18.0), (c + 9.0, 18.0)], "white");
            hatch(svg, (c, 18.0), 14.0);
        }
        Physical::RackPinion => {
            let (xr, xt) = if domains.0 == Domain::Rotational {
                (x0, x1)
            } else {
                (x1, x0)
            };
            let dir = if xt > xr { 1.0 } else { -1.0 };
            let hub = xr + dir * 0.3 * w;
            thick(svg, (xr, 0.0), (hub, 0.0));
            svg.circle((hub, 0.0), 14.0, "#eeeeee");
            let rack_y = 16.0;
            thick(svg, (hub - dir * 14.0, rack_y), (xt, rack_y));
            let mut x = hub - dir * 12.0;
            while (xt - x) * dir > 4.0 {
                svg.line((x, rack_y - 4.0), (x, rack_y));
                x += dir * 6.0;
            }
            thick(svg, (xt, rack_y), (xt, 0.0));
        }
        Physical::Gear => {
            let (a, b) = (x0 + 0.38 * w, x0 + 0.62 * w);
            thick(svg, (x0, 0.0), (a, 0.0));
            thick(svg, (b, 0.0), (x1, 0.0));
            svg.circle((a, 0.0), 12.0, "#eeeeee");
            svg.circle((b, 0.0), 12.0, "#eeeeee");
        }
        _ => {
            svg.line((x0, 0.0), (x1, 0.0));
        }
    }
}

/// A dashed box around the elements of one component, where they sit side by side (a motor's
/// winding, gyrator and rotor).
pub(super) fn group_boxes(svg: &mut Svg, scene: &Scene, slots: &[Slot], style: Style) {
    // (component, its slots, the element its first slot draws): the label names the component
    // through an element, since slot and element indices differ once a chain has rungs.
    let mut by_component: Vec<(usize, Vec<usize>, usize)> = Vec::new();
    for (i, s) in slots.iter().enumerate() {
        let e = match s.kind {
            Kind::Shunt { e, .. }
            | Kind::Series { e, .. }
            | Kind::Parallel { e, .. }
            | Kind::TwoPort { e, .. } => e,
            _ => continue,
        };
        let c = scene.elems[e].component;
        match by_component.iter_mut().find(|(k, _, _)| *k == c) {
            Some((_, v, _)) => v.push(i),
            None => by_component.push((c, vec![i], e)),
        }
    }
    for (c, idx, first_elem) in by_component {
        let count = scene.elems.iter().filter(|e| e.component == c).count();
        if idx.len() < 2 || idx.len() != count {
            continue;
        }
        let (first, last) = (idx[0], idx[idx.len() - 1]);
        let contiguous = slots[first..=last]
            .iter()
            .enumerate()
            .all(|(k, s)| idx.contains(&(first + k)) || matches!(s.kind, Kind::Label(_)));
        if !contiguous {
            continue;
        }
        let x0 = slots[first].x + 4.0;
        let x1 = slots[last].x + slots[last].w - 4.0;
        let top = if style == Style::Mechanical {
            -62.0
        } else {
            -44.0
        };
        svg.rect((x0, top), x1 - x0, BOTTOM + 54.0 - top, "none", "4 3");
        let name = scene.elems[first_elem].name.split(' ').next().unwrap_or("");
        svg.text_styled(
            (x0 + 4.0, BOTTOM + 48.0),
            name,
            SMALL,
            "start",
            FAINT,
            "italic",
        );
    }
}
