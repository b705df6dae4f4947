//! How the JSON artifacts are laid out: the top levels one entry per line,
//! as docs/formats.md#conventions describes, everything inside compact, and a number
//! without a fraction written as an integer (`1`, not `1.0`). Pretty
//! printing down to the last number made `graph.json` five times longer
//! (a pose alone took 24 lines), and the largest artifacts are mostly poses.

use serde::Serialize;
use serde_json::ser::{CompactFormatter, Formatter};
use std::io::{self, Write};

/// A serde_json formatter that breaks lines inside the containers of the
/// outer `lines_to` levels only.
struct Layout {
    lines_to: usize,
    depth: usize,
    has_value: bool,
}

impl Layout {
    fn breaks(&self) -> bool {
        self.depth <= self.lines_to
    }

    fn open<W: ?Sized + Write>(&mut self, w: &mut W, bracket: &[u8]) -> io::Result<()> {
        self.depth += 1;
        self.has_value = false;
        w.write_all(bracket)
    }

    fn close<W: ?Sized + Write>(&mut self, w: &mut W, bracket: &[u8]) -> io::Result<()> {
        if self.breaks() && self.has_value {
            w.write_all(b"\n")?;
            indent(w, self.depth - 1)?;
        }
        self.depth -= 1;
        w.write_all(bracket)
    }

    fn entry<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        if self.breaks() {
            w.write_all(if first { b"\n" } else { b",\n" })?;
            indent(w, self.depth)
        } else if first {
            Ok(())
        } else {
            w.write_all(b",")
        }
    }
}

impl Formatter for Layout {
    fn write_f64<W: ?Sized + Write>(&mut self, w: &mut W, v: f64) -> io::Result<()> {
        // Below 2^53 every integral f64 is an exact i64 (and the emitters'
        // `round` has already made `-0` into `0`).
        if v.fract() == 0.0 && v.abs() < 9.0e15 {
            self.write_i64(w, v as i64)
        } else {
            CompactFormatter.write_f64(w, v)
        }
    }

    fn begin_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.open(w, b"[")
    }

    fn end_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.close(w, b"]")
    }

    fn begin_array_value<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        self.entry(w, first)
    }

    fn end_array_value<W: ?Sized + Write>(&mut self, _: &mut W) -> io::Result<()> {
        self.has_value = true;
        Ok(())
    }

    fn begin_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.open(w, b"{")
    }

    fn end_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.close(w, b"}")
    }

    fn begin_object_key<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        self.entry(w, first)
    }

    fn begin_object_value<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        w.write_all(if self.breaks() { b": " } else { b":" })
    }

    fn end_object_value<W: ?Sized + Write>(&mut self, _: &mut W) -> io::Result<()> {
        self.has_value = true;
        Ok(())
    }
}

fn indent<W: ?Sized + Write>(w: &mut W, depth: usize) -> io::Result<()> {
    for _ in 0..depth {
        w.write_all(b"  ")?;
    }
    Ok(())
}

/// `value` with the lines of its outer `lines_to` levels broken, then a
/// newline: a whole artifact.
pub fn laid_out(value: &impl Serialize, lines_to: usize) -> Vec<u8> {
    let mut out = Vec::new();
    write_with(&mut out, value, lines_to);
    out.push(b'\n');
    out
}

/// `value` on one line, appended to `out`.
pub fn compact(out: &mut Vec<u8>, value: &impl Serialize) {
    write_with(out, value, 0);
}

/// `value`, an object, on one line but left open (without its closing
/// brace), for a caller that goes on with entries of its own made once
/// (the start of a part's entry before its pose, a job's fields before the
/// scene its state shares).
pub fn compact_open(out: &mut Vec<u8>, value: &impl Serialize) {
    compact(out, value);
    let closed = out.pop();
    assert_eq!(closed, Some(b'}'), "compact_open is for objects");
}

fn write_with(out: &mut Vec<u8>, value: &impl Serialize, lines_to: usize) {
    let layout = Layout {
        lines_to,
        depth: 0,
        has_value: false,
    };
    value
        .serialize(&mut serde_json::Serializer::with_formatter(out, layout))
        .expect("serialising an artifact to memory cannot fail");
}

/// An object written one entry at a time, each on its own line, for an
/// artifact streamed in pieces; a `list` puts each item on a line of its
/// own.
pub struct Lines<'a> {
    out: &'a mut Vec<u8>,
    depth: usize,
    empty: bool,
}

impl<'a> Lines<'a> {
    /// Opens an object whose closing brace will be at `depth` levels of
    /// indentation.
    pub fn open(out: &'a mut Vec<u8>, depth: usize) -> Lines<'a> {
        out.push(b'{');
        Lines {
            out,
            depth,
            empty: true,
        }
    }

    /// Goes on with an object that already has entries (written elsewhere).
    pub fn resume(out: &'a mut Vec<u8>, depth: usize) -> Lines<'a> {
        Lines {
            out,
            depth,
            empty: false,
        }
    }

    /// Starts the entry `key`, whose value the caller writes.
    pub fn key(&mut self, key: &str) {
        self.out
            .extend_from_slice(if self.empty { b"\n" } else { b",\n" });
        self.empty = false;
        indent_vec(self.out, self.depth + 1);
        compact(self.out, &key);
        self.out.extend_from_slice(b": ");
    }

    pub fn field(&mut self, key: &str, value: &impl Serialize) {
        self.field_with(key, |out| compact(out, value));
    }

    /// The entry `key`, whose value `write` writes.
    pub fn field_with(&mut self, key: &str, write: impl FnOnce(&mut Vec<u8>)) {
        self.key(key);
        write(self.out);
    }

    pub fn list<T: Serialize>(&mut self, key: &str, items: impl Iterator<Item = T>) {
        self.list_with(key, items, |out, item| compact(out, &item));
    }

    /// A `list` whose items `write` writes, each on one line.
    pub fn list_with<T>(
        &mut self,
        key: &str,
        items: impl Iterator<Item = T>,
        write: impl Fn(&mut Vec<u8>, T),
    ) {
        self.key(key);
        self.out.push(b'[');
        let mut any = false;
        for item in items {
            self.out.extend_from_slice(if any { b",\n" } else { b"\n" });
            indent_vec(self.out, self.depth + 2);
            write(self.out, item);
            any = true;
        }
        if any {
            self.out.push(b'\n');
            indent_vec(self.out, self.depth + 1);
        }
        self.out.push(b']');
    }

    pub fn close(self) {
        self.out.push(b'\n');
        indent_vec(self.out, self.depth);
        self.out.push(b'}');
    }
}

fn indent_vec(out: &mut Vec<u8>, depth: usize) {
    indent(out, depth).expect("writing to memory cannot fail");
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn text(value: &impl Serialize) -> String {
        let mut out = Vec::new();
        compact(&mut out, value);
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn integral_numbers_are_integers_and_the_rest_round_trip() {
        assert_eq!(
            text(&[1.0, 0.0, -3.0, 0.25, 1e-9, 1010.6]),
            "[1,0,-3,0.25,1e-9,1010.6]"
        );
        assert_eq!(text(&[1e16, f64::NAN]), "[1e+16,null]");
        let back: Vec<f64> = serde_json::from_str(&text(&[1.0, 0.1 + 0.2])).unwrap();
        assert_eq!(back, [1.0, 0.1 + 0.2]);
    }

    #[test]
    fn only_the_outer_levels_break_lines() {
        let v = json!({"a": [{"b": [1.0, 2.5]}, {}], "c": {"d": []}, "e": []});
        let two = String::from_utf8(laid_out(&v, 2)).unwrap();
        assert_eq!(
            two,
            "{\n  \"a\": [\n    {\"b\":[1,2.5]},\n    {}\n  ],\n  \"c\": {\n    \"d\": []\n  },\n  \"e\": []\n}\n"
        );
        let parsed: serde_json::Value = serde_json::from_str(&two).unwrap();
        assert_eq!(
            parsed,
            json!({"a": [{"b": [1, 2.5]}, {}], "c": {"d": []}, "e": []})
        );
        assert_eq!(text(&v), r#"{"a":[{"b":[1,2.5]},{}],"c":{"d":[]},"e":[]}"#);
    }

    #[test]
    fn an_open_object_goes_on_with_the_callers_entries() {
        let mut out = b"[".to_vec();
        compact_open(&mut out, &json!({"id": "S0"}));
        out.extend_from_slice(b",\"pose\":1}]");
        assert_eq!(String::from_utf8(out).unwrap(), r#"[{"id":"S0","pose":1}]"#);
    }

    #[test]
    fn lines_write_an_object_an_entry_per_line() {
        let mut out = Vec::new();
        let mut o = Lines::open(&mut out, 1);
        o.field("id", &"S0");
        o.list("parts", [json!({"x": 1.0}), json!({"x": 2})].into_iter());
        o.list("none", std::iter::empty::<u8>());
        o.close();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "{\n    \"id\": \"S0\",\n    \"parts\": [\n      {\"x\":1},\n      {\"x\":2}\n    ],\n    \"none\": []\n  }"
        );
    }
}
