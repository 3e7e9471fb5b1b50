//! CSV tables, quoted as RFC 4180 says (by the `csv` crate) and safe to open in a spreadsheet.
//!
//! Contract: a text cell (a header, a variant name) is quoted when it holds a comma, a quote or
//! a line break, and one that starts with `=`, `+`, `-` or `@` is written with a leading `'`, so
//! that a spreadsheet shows it instead of running it as a formula. Numbers are written as Rust
//! prints an `f64` (`0.00005`, `-1.25`, `NaN`), exactly as before this module existed, and are
//! never prefixed. Records end with `\n` (as they always have; readers of RFC 4180 accept it) and
//! may differ in length.

use std::io::{self, Write};

/// One cell of a row.
pub enum Cell<'a> {
    Text(&'a str),
    Num(f64),
    Int(usize),
    /// A value that is missing (a sweep point whose run failed).
    Empty,
}

pub struct Writer<W: Write> {
    csv: ::csv::Writer<W>,
    buf: String,
}

impl<W: Write> Writer<W> {
    pub fn new(out: W) -> Writer<W> {
        Writer {
            csv: ::csv::WriterBuilder::new().flexible(true).from_writer(out),
            buf: String::new(),
        }
    }

    /// A header: every cell text.
    pub fn header<'a>(&mut self, names: impl IntoIterator<Item = &'a str>) -> io::Result<()> {
        self.row(names.into_iter().map(Cell::Text))
    }

    pub fn row<'a>(&mut self, cells: impl IntoIterator<Item = Cell<'a>>) -> io::Result<()> {
        use std::fmt::Write as _;
        for c in cells {
            self.buf.clear();
            match c {
                Cell::Text(s) => {
                    if s.starts_with(['=', '+', '-', '@']) {
                        self.buf.push('\'');
                    }
                    self.buf.push_str(s);
                }
                Cell::Num(x) => {
                    let _ = write!(self.buf, "{x}");
                }
                Cell::Int(n) => {
                    let _ = write!(self.buf, "{n}");
                }
                Cell::Empty => {}
            }
            self.csv.write_field(&self.buf)?;
        }
        self.csv.write_record(None::<&[u8]>)?;
        Ok(())
    }

    /// Flushes the table to the underlying writer.
    pub fn finish(mut self) -> io::Result<()> {
        self.csv.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(rows: Vec<Vec<Cell>>) -> String {
        let mut out = Vec::new();
        let mut w = Writer::new(&mut out);
        for r in rows {
            w.row(r).unwrap();
        }
        w.finish().unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn numbers_print_as_before_and_text_is_quoted_and_defused() {
        use Cell::*;
        let t = table(vec![
            vec![
                Text("t"),
                Text("C1.v"),
                Text("=HYPERLINK(\"x\")"),
                Text("a,b"),
            ],
            vec![Num(5e-5), Num(-1.25), Num(f64::NAN), Empty, Int(3)],
        ]);
        assert_eq!(
            t,
            "t,C1.v,\"'=HYPERLINK(\"\"x\"\")\",\"a,b\"\n0.00005,-1.25,NaN,,3\n"
        );
        for x in [0.1 + 0.2, 1e300, -2.5e-7, f64::INFINITY] {
            assert_eq!(table(vec![vec![Num(x)]]), format!("{x}\n"));
        }
        assert_eq!(
            table(vec![vec![Text("@x"), Text("+1"), Text("-")]]),
            "'@x,'+1,'-\n"
        );
    }
}
