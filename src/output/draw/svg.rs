//! A small SVG writer: shapes in user coordinates, the document sized to what was drawn.
//!
//! A pen ([`Svg::set_pen`]) recolours and dashes everything drawn while it is set (fills stay,
//! but for the ink-filled arrowheads): how a highlighted component is drawn, inside a group
//! (`<g data-component=...>`) that names it.

use std::fmt::Write as _;

pub struct Svg {
    body: String,
    /// Every text's box and every symbol's body, to find what overlaps.
    texts: Vec<(String, [f64; 4])>,
    bodies: Vec<(String, [f64; 4])>,
    min: (f64, f64),
    max: (f64, f64),
    pen: Option<Pen>,
}

/// A highlight's colour and dash pattern (`""`: solid).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pen {
    pub colour: &'static str,
    pub dash: &'static str,
}

pub const INK: &str = "#222";
pub const FAINT: &str = "#777";
pub const ACCENT: &str = "#c0392b";
pub const ADDED: &str = "#1e8449";
pub const REMOVED: &str = "#9a9a9a";
pub const CHANGED: &str = "#d35400";

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Svg {
    pub fn new() -> Svg {
        Svg {
            body: String::new(),
            texts: Vec::new(),
            bodies: Vec::new(),
            min: (f64::INFINITY, f64::INFINITY),
            max: (f64::NEG_INFINITY, f64::NEG_INFINITY),
            pen: None,
        }
    }

    /// Draws everything from here on with `pen` (None: as asked).
    pub fn set_pen(&mut self, pen: Option<Pen>) {
        self.pen = pen;
    }

    /// Opens a group for the drawing of one component; `class` says how it is highlighted.
    pub fn begin_group(&mut self, component: &str, class: &str) {
        let _ = writeln!(
            self.body,
            "<g data-component=\"{}\" class=\"{class}\">",
            esc(component).replace('"', "&quot;")
        );
    }

    pub fn end_group(&mut self) {
        self.body.push_str("</g>\n");
    }

    /// The lowest and the leftmost coordinate drawn so far (0 when nothing is).
    pub fn bottom_left(&self) -> (f64, f64) {
        if self.min.0.is_finite() {
            (self.min.0, self.max.1)
        } else {
            (0.0, 0.0)
        }
    }

    /// The stroke colour and dash attribute under the current pen.
    fn stroke_of<'a>(&self, colour: &'a str, dash: &'a str) -> (&'a str, String) {
        let (colour, dash) = match self.pen {
            Some(p) => (p.colour, if dash.is_empty() { p.dash } else { dash }),
            None => (colour, dash),
        };
        let dash = if dash.is_empty() {
            String::new()
        } else {
            format!(" stroke-dasharray=\"{dash}\"")
        };
        (colour, dash)
    }

    /// Ink fills (arrowheads) take the pen's colour; white and grey fills stay.
    fn fill_of<'a>(&self, fill: &'a str) -> &'a str {
        match self.pen {
            Some(p) if fill == INK || fill == ACCENT => p.colour,
            _ => fill,
        }
    }

    fn grow(&mut self, x: f64, y: f64) {
        self.min = (self.min.0.min(x), self.min.1.min(y));
        self.max = (self.max.0.max(x), self.max.1.max(y));
    }

    pub fn line(&mut self, a: (f64, f64), b: (f64, f64)) {
        self.stroke_line(a, b, INK, 1.4, "");
    }

    pub fn stroke_line(
        &mut self,
        a: (f64, f64),
        b: (f64, f64),
        colour: &str,
        width: f64,
        dash: &str,
    ) {
        self.grow(a.0, a.1);
        self.grow(b.0, b.1);
        let (colour, dash) = self.stroke_of(colour, dash);
        let _ = writeln!(
            self.body,
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{colour}\" stroke-width=\"{width}\"{dash}/>",
            a.0, a.1, b.0, b.1
        );
    }

    pub fn polyline(&mut self, pts: &[(f64, f64)]) {
        self.polyline_styled(pts, INK, 1.4, "none");
    }

    /// `x,y x,y ...` for a points attribute, growing the extent to cover them.
    fn points(&mut self, pts: &[(f64, f64)]) -> String {
        let mut d = String::new();
        for &(x, y) in pts {
            self.grow(x, y);
            let _ = write!(d, "{x:.1},{y:.1} ");
        }
        d.trim_end().to_string()
    }

    pub fn polyline_styled(&mut self, pts: &[(f64, f64)], colour: &str, width: f64, fill: &str) {
        let d = self.points(pts);
        let (colour, dash) = self.stroke_of(colour, "");
        let fill = self.fill_of(fill);
        let _ = writeln!(
            self.body,
            "<polyline points=\"{d}\" fill=\"{fill}\" stroke=\"{colour}\" stroke-width=\"{width}\" stroke-linejoin=\"round\"{dash}/>"
        );
    }

    pub fn polygon(&mut self, pts: &[(f64, f64)], fill: &str) {
        let d = self.points(pts);
        let (stroke, dash) = self.stroke_of(INK, "");
        let fill = self.fill_of(fill);
        let _ = writeln!(
            self.body,
            "<polygon points=\"{d}\" fill=\"{fill}\" stroke=\"{stroke}\" stroke-width=\"1.2\"{dash}/>"
        );
    }

    pub fn circle(&mut self, c: (f64, f64), r: f64, fill: &str) {
        self.grow(c.0 - r, c.1 - r);
        self.grow(c.0 + r, c.1 + r);
        let (stroke, dash) = self.stroke_of(INK, "");
        let fill = self.fill_of(fill);
        let _ = writeln!(
            self.body,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{r:.1}\" fill=\"{fill}\" stroke=\"{stroke}\" stroke-width=\"1.4\"{dash}/>",
            c.0, c.1
        );
    }

    pub fn rect(&mut self, a: (f64, f64), w: f64, h: f64, fill: &str, dash: &str) {
        self.grow(a.0, a.1);
        self.grow(a.0 + w, a.1 + h);
        let (stroke, dash) = self.stroke_of(if dash.is_empty() { INK } else { FAINT }, dash);
        let _ = writeln!(
            self.body,
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{w:.1}\" height=\"{h:.1}\" fill=\"{fill}\" stroke=\"{stroke}\" stroke-width=\"1.2\"{dash}/>",
            a.0, a.1
        );
    }

    /// Text with its anchor (`start`, `middle`, `end`) at `at`, the baseline at `at.1`.
    pub fn text(&mut self, at: (f64, f64), s: &str, size: f64, anchor: &str) {
        self.text_styled(at, s, size, anchor, INK, "");
    }

    /// Text that is part of a symbol (`GY`, `M`): drawn, but not a label that must keep clear.
    pub fn glyph(&mut self, at: (f64, f64), s: &str, size: f64) {
        let n = self.texts.len();
        self.text(at, s, size, "middle");
        self.texts.truncate(n);
    }

    pub fn text_styled(
        &mut self,
        at: (f64, f64),
        s: &str,
        size: f64,
        anchor: &str,
        colour: &str,
        style: &str,
    ) {
        if s.is_empty() {
            return;
        }
        let w = super::text_width(s, size);
        let x0 = match anchor {
            "middle" => at.0 - w / 2.0,
            "end" => at.0 - w,
            _ => at.0,
        };
        self.grow(x0, at.1 - size);
        self.grow(x0 + w, at.1 + size * 0.3);
        self.texts.push((
            s.to_string(),
            [x0, at.1 - 0.76 * size, x0 + w, at.1 + 0.22 * size],
        ));
        let style = if style.is_empty() {
            String::new()
        } else {
            format!(" font-style=\"{style}\"")
        };
        let colour = self.pen.map_or(colour, |p| p.colour);
        let _ = writeln!(
            self.body,
            "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"{size}\" text-anchor=\"{anchor}\" fill=\"{colour}\"{style}>{}</text>",
            at.0,
            at.1,
            esc(s)
        );
    }

    /// Marks a symbol's body, which no text may cover.
    pub fn occupy(&mut self, what: &str, a: (f64, f64), b: (f64, f64)) {
        let r = [a.0.min(b.0), a.1.min(b.1), a.0.max(b.0), a.1.max(b.1)];
        self.bodies.push((what.to_string(), r));
    }

    /// Pairs of texts that overlap each other or a symbol's body.
    pub fn collisions(&self) -> Vec<(String, String)> {
        let hit = |a: &[f64; 4], b: &[f64; 4]| {
            let tol = 0.5;
            a[0] < b[2] - tol && b[0] < a[2] - tol && a[1] < b[3] - tol && b[1] < a[3] - tol
        };
        let mut out = Vec::new();
        for (i, (t, a)) in self.texts.iter().enumerate() {
            for (u, b) in &self.texts[i + 1..] {
                if hit(a, b) {
                    out.push((t.clone(), u.clone()));
                }
            }
            for (u, b) in &self.bodies {
                if hit(a, b) {
                    out.push((t.clone(), format!("the symbol of {u}")));
                }
            }
        }
        out
    }

    /// The document, with a white margin around everything drawn.
    pub fn finish(&self) -> String {
        let pad = 16.0;
        let (x0, y0) = if self.min.0.is_finite() {
            (self.min.0 - pad, self.min.1 - pad)
        } else {
            (0.0, 0.0)
        };
        let (x1, y1) = if self.max.0.is_finite() {
            (self.max.0 + pad, self.max.1 + pad)
        } else {
            (100.0, 100.0)
        };
        let (w, h) = (x1 - x0, y1 - y0);
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"{x0:.1} {y0:.1} {w:.1} {h:.1}\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\">\n<rect x=\"{x0:.1}\" y=\"{y0:.1}\" width=\"{w:.1}\" height=\"{h:.1}\" fill=\"white\"/>\n{}</svg>\n",
            self.body
        )
    }
}
