//! Byte spans of values inside RON text, so validation errors can point at what the user wrote.
//!
//! serde (and so `ron`) forgets where a value came from once it is deserialized. This module scans
//! text that `ron` has already accepted into a light tree of spans (structs, sequences, maps, atoms)
//! and answers "where is `stages[2].scenario`?". It is lenient by design: it never rejects input,
//! it only looks for what the typed parse already found.

use std::ops::Range;

/// One step of a path into a RON value: a struct field or a sequence index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seg<'a> {
    Field(&'a str),
    Index(usize),
}

/// A value with its byte span and, for compound values, its children.
#[derive(Debug, Clone)]
pub struct Node {
    pub span: Range<usize>,
    /// Named fields (`name: value`), with the span of the name.
    pub fields: Vec<(String, Range<usize>, Node)>,
    /// Positional items (sequence or tuple elements, or `Some(x)`'s content).
    pub items: Vec<Node>,
}

impl Node {
    /// The node at `path`, looking through `Some(..)` and newtype wrappers on the way.
    pub fn get(&self, path: &[Seg<'_>]) -> Option<&Node> {
        let Some((first, rest)) = path.split_first() else {
            return Some(self);
        };
        let next = match first {
            Seg::Field(name) => self.fields.iter().find(|(n, _, _)| n == name).map(|(_, _, v)| v),
            Seg::Index(i) => self.items.get(*i),
        };
        match next {
            Some(n) => n.get(rest),
            // `Some(x)` / `Episodes(x)`: one positional item wrapping the real value.
            None if self.fields.is_empty() && self.items.len() == 1 => self.items[0].get(path),
            None => None,
        }
    }

    /// The span of the field name `name` in this struct, if present.
    pub fn field_name_span(&self, name: &str) -> Option<Range<usize>> {
        self.fields.iter().find(|(n, _, _)| n == name).map(|(_, s, _)| s.clone())
    }
}

/// Parses `text` into a span tree. Never fails; unrecognised bytes become atoms.
pub fn tree(text: &str) -> Node {
    let mut p = Scanner { b: text.as_bytes(), i: 0 };
    p.skip_ws();
    p.value()
}

/// The span at `path` in `text`, or the nearest enclosing value's span that exists.
pub fn span_of(text: &str, path: &[Seg<'_>]) -> Range<usize> {
    let root = tree(text);
    for n in (0..=path.len()).rev() {
        if let Some(node) = root.get(&path[..n]) {
            return node.span.clone();
        }
    }
    root.span
}

struct Scanner<'a> {
    b: &'a [u8],
    i: usize,
}

impl Scanner<'_> {
    fn peek(&self) -> Option<u8> {
        self.b.get(self.i).copied()
    }

    fn skip_ws(&mut self) {
        loop {
            match self.peek() {
                Some(c) if c.is_ascii_whitespace() || c == b',' => self.i += 1,
                Some(b'/') if self.b.get(self.i + 1) == Some(&b'/') => {
                    while let Some(c) = self.peek() {
                        if c == b'\n' {
                            break;
                        }
                        self.i += 1;
                    }
                }
                Some(b'/') if self.b.get(self.i + 1) == Some(&b'*') => {
                    self.i += 2;
                    let mut depth = 1;
                    while depth > 0 && self.i < self.b.len() {
                        if self.b[self.i..].starts_with(b"/*") {
                            depth += 1;
                            self.i += 2;
                        } else if self.b[self.i..].starts_with(b"*/") {
                            depth -= 1;
                            self.i += 2;
                        } else {
                            self.i += 1;
                        }
                    }
                }
                _ => return,
            }
        }
    }

    /// A value starting at the current (non-space) byte.
    fn value(&mut self) -> Node {
        let start = self.i;
        match self.peek() {
            Some(b'"') => {
                self.string();
                leaf(start..self.i)
            }
            Some(b'r') if matches!(self.b.get(self.i + 1), Some(b'"' | b'#')) => {
                self.raw_string();
                leaf(start..self.i)
            }
            Some(b'\'') => {
                self.i += 1;
                while let Some(c) = self.peek() {
                    self.i += 1;
                    match c {
                        b'\\' => self.i += 1,
                        b'\'' => break,
                        _ => {}
                    }
                }
                leaf(start..self.i)
            }
            Some(b'(') => self.group(start, b')'),
            Some(b'[') => self.group(start, b']'),
            Some(b'{') => self.group(start, b'}'),
            Some(_) => {
                // An identifier or number; an identifier directly followed by `(` names a struct.
                while let Some(c) = self.peek() {
                    if c.is_ascii_alphanumeric() || matches!(c, b'_' | b'.' | b'+' | b'-') {
                        self.i += 1;
                    } else {
                        break;
                    }
                }
                if self.i == start {
                    self.i += 1;
                    return leaf(start..self.i);
                }
                let save = self.i;
                self.skip_ws_only();
                if self.peek() == Some(b'(') {
                    let mut n = self.group(self.i, b')');
                    n.span.start = start;
                    n
                } else {
                    self.i = save;
                    leaf(start..self.i)
                }
            }
            None => leaf(start..start),
        }
    }

    fn skip_ws_only(&mut self) {
        while matches!(self.peek(), Some(c) if c.is_ascii_whitespace()) {
            self.i += 1;
        }
    }

    /// `( ... )`, `[ ... ]` or `{ ... }` starting at `start` (the open bracket).
    fn group(&mut self, start: usize, close: u8) -> Node {
        self.i = start + 1;
        let mut node = leaf(start..start);
        loop {
            self.skip_ws();
            match self.peek() {
                None => break,
                Some(c) if c == close => {
                    self.i += 1;
                    break;
                }
                Some(b')' | b']' | b'}') => {
                    self.i += 1;
                    break;
                }
                _ => {}
            }
            let item_start = self.i;
            let item = self.value();
            let save = self.i;
            self.skip_ws_only();
            if self.peek() == Some(b':') {
                self.i += 1;
                self.skip_ws();
                let value = self.value();
                let name = String::from_utf8_lossy(&self.b[item.span.clone()]).into_owned();
                let name = name.trim_matches('"').to_string();
                node.fields.push((name, item_start..item.span.end, value));
            } else {
                self.i = save;
                node.items.push(item);
            }
            if self.i == item_start {
                self.i += 1;
            }
        }
        node.span = start..self.i;
        node
    }

    fn string(&mut self) {
        self.i += 1;
        while let Some(c) = self.peek() {
            self.i += 1;
            match c {
                b'\\' => self.i += 1,
                b'"' => return,
                _ => {}
            }
        }
    }

    fn raw_string(&mut self) {
        self.i += 1;
        let mut hashes = 0;
        while self.peek() == Some(b'#') {
            hashes += 1;
            self.i += 1;
        }
        self.i += 1;
        while self.i < self.b.len() {
            if self.b[self.i] == b'"'
                && self.b[self.i + 1..].iter().take(hashes).filter(|&&c| c == b'#').count() == hashes
            {
                self.i += 1 + hashes;
                return;
            }
            self.i += 1;
        }
    }
}

fn leaf(span: Range<usize>) -> Node {
    Node { span, fields: Vec::new(), items: Vec::new() }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"// a comment with ( and "
Curriculum(
    stages: [
        (scenario: "a.ron", budget: Episodes(10)),
        (scenario: "b (x).ron", /* ) */ budget: Steps(5), until: Some((metric: "return"))),
    ],
    seeds: [1, 2],
)"#;

    fn at(path: &[Seg<'_>]) -> &'static str {
        &TEXT[span_of(TEXT, path)]
    }

    #[test]
    fn finds_nested_fields_items_and_wrapped_values() {
        use Seg::*;
        assert_eq!(at(&[Field("stages"), Index(1), Field("scenario")]), "\"b (x).ron\"");
        assert_eq!(at(&[Field("stages"), Index(0), Field("budget")]), "Episodes(10)");
        assert_eq!(at(&[Field("stages"), Index(1), Field("until"), Field("metric")]), "\"return\"");
        assert_eq!(at(&[Field("seeds"), Index(1)]), "2");
        // A missing path falls back to the nearest value that exists.
        assert_eq!(
            at(&[Field("stages"), Index(0), Field("replay")]),
            "(scenario: \"a.ron\", budget: Episodes(10))"
        );
    }
}
