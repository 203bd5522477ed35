//! A positional index of a RON file: where every value, field and string literal sits (byte offsets).
//!
//! `ron` reports positions for its own errors but its values carry none, so semantic errors (unknown
//! role, radius constraint, DSL error inside a string; an unknown scenario or a bad number in a
//! curriculum) are located by walking this index along the path of the offending value. Both loaders,
//! [`crate::scenario`] and [`crate::curriculum`], use it. The index is built after `ron` accepted the file; on input it cannot
//! read it gives up (returns `None`) rather than guess, and callers fall back to the file start.

use std::ops::Range;

/// One RON value with its byte span.
#[derive(Debug, Clone)]
pub struct Node {
    /// The whole value, e.g. `Rect(min: (0, 0), max: (1, 1))`.
    pub span: Range<usize>,
    /// The value's first token (struct name or opening bracket), used to point at large values.
    pub head: Range<usize>,
    pub kind: Kind,
}

#[derive(Debug, Clone)]
pub enum Kind {
    /// `Name(field: v, ...)` or `(field: v, ...)`; field names with their spans.
    Struct { name: Option<String>, fields: Vec<(String, Range<usize>, Node)> },
    /// `Name(v, ...)`, `(v, ...)` or `[v, ...]`.
    Seq { name: Option<String>, items: Vec<Node> },
    /// `{ k: v, ... }`.
    Map(Vec<(Node, Node)>),
    /// A string literal; `contents` is the byte range between the quotes, `raw` for `r"..."`.
    Str { value: String, contents: Range<usize>, raw: bool },
    /// Number, identifier (`None`, `true`, `Local`), char.
    Atom,
}

/// One step of a path into a value.
#[derive(Debug, Clone, PartialEq)]
pub enum Seg {
    /// A named field of a struct.
    Field(&'static str),
    /// The element of a list at this position.
    Index(usize),
    /// The element of a list of structs whose `name` field is this string.
    Named(String),
    /// The value under this key of a map (string keys).
    Key(String),
    /// The key itself (string keys).
    KeyOf(String),
}

impl Node {
    /// The span to underline when reporting this value: strings and atoms whole, containers by head.
    pub fn label_span(&self) -> Range<usize> {
        match self.kind {
            Kind::Str { .. } | Kind::Atom => self.span.clone(),
            _ => self.head.clone(),
        }
    }

    /// `Some(x)` unwrapped to `x`.
    fn unwrap_some(&self) -> &Node {
        match &self.kind {
            Kind::Seq { name: Some(n), items } if n == "Some" && items.len() == 1 => &items[0],
            _ => self,
        }
    }

    /// The string value, when this is a string literal.
    pub fn str_value(&self) -> Option<&str> {
        match &self.unwrap_some().kind {
            Kind::Str { value, .. } => Some(value),
            _ => None,
        }
    }

    fn step(&self, seg: &Seg) -> Option<&Node> {
        let node = self.unwrap_some();
        match (seg, &node.kind) {
            (Seg::Field(f), Kind::Struct { fields, .. }) => {
                fields.iter().rev().find(|(n, _, _)| n == f).map(|(_, _, v)| v)
            }
            (Seg::Index(i), Kind::Seq { items, .. }) => items.get(*i),
            (Seg::Named(name), Kind::Seq { items, .. }) => items
                .iter()
                .find(|item| item.step(&Seg::Field("name")).and_then(Node::str_value) == Some(name.as_str())),
            (Seg::Key(k), Kind::Map(entries)) => {
                entries.iter().rev().find(|(key, _)| key.str_value() == Some(k.as_str())).map(|(_, v)| v)
            }
            (Seg::KeyOf(k), Kind::Map(entries)) => {
                entries.iter().rev().find(|(key, _)| key.str_value() == Some(k.as_str())).map(|(key, _)| key)
            }
            _ => None,
        }
    }

    /// Follows `path` as far as it leads; returns the deepest node reached (`Some(x)` as `x`) and how
    /// many steps matched.
    pub fn walk(&self, path: &[Seg]) -> (&Node, usize) {
        let mut node = self;
        for (i, seg) in path.iter().enumerate() {
            match node.step(seg) {
                Some(next) => node = next,
                None => return (node.unwrap_some(), i),
            }
        }
        (node.unwrap_some(), path.len())
    }

    /// The byte offset in the file of byte `offset` of this string literal's decoded value.
    pub fn string_offset(&self, text: &str, offset: usize) -> Option<usize> {
        let Kind::Str { contents, raw, .. } = &self.unwrap_some().kind else { return None };
        let src = text.get(contents.clone())?;
        if *raw {
            return Some(contents.start + offset.min(src.len()));
        }
        // Walk the literal, counting decoded bytes, until `offset` decoded bytes are consumed.
        let mut decoded = 0usize;
        let mut chars = src.char_indices().peekable();
        while let Some((i, c)) = chars.next() {
            if decoded >= offset {
                return Some(contents.start + i);
            }
            if c == '\\' {
                let (_, esc) = chars.next()?;
                decoded += match esc {
                    'u' => {
                        // \u{XXXX}
                        let mut s = String::new();
                        for (_, c) in chars.by_ref() {
                            if c == '}' {
                                break;
                            }
                            if c != '{' {
                                s.push(c);
                            }
                        }
                        u32::from_str_radix(&s, 16).ok().and_then(char::from_u32).map_or(1, char::len_utf8)
                    }
                    'x' => {
                        chars.next();
                        chars.next();
                        1
                    }
                    _ => 1,
                };
            } else {
                decoded += c.len_utf8();
            }
        }
        Some(contents.end)
    }
}

/// Builds the index of `text`, or `None` when it is not RON this reader understands.
pub fn index(text: &str) -> Option<Node> {
    let mut p = Parser { s: text.as_bytes(), text, i: 0, depth: 0 };
    p.skip_ws();
    // `#![enable(...)]` attributes.
    while p.peek() == Some(b'#') {
        while p.peek().is_some_and(|c| c != b']') {
            p.i += 1;
        }
        p.i += 1;
        p.skip_ws();
    }
    let node = p.value()?;
    p.skip_ws();
    (p.i >= p.s.len()).then_some(node)
}

struct Parser<'a> {
    s: &'a [u8],
    text: &'a str,
    i: usize,
    depth: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    fn peek_at(&self, k: usize) -> Option<u8> {
        self.s.get(self.i + k).copied()
    }

    fn skip_ws(&mut self) {
        loop {
            match self.peek() {
                Some(c) if c.is_ascii_whitespace() => self.i += 1,
                Some(b'/') if self.peek_at(1) == Some(b'/') => {
                    while self.peek().is_some_and(|c| c != b'\n') {
                        self.i += 1;
                    }
                }
                Some(b'/') if self.peek_at(1) == Some(b'*') => {
                    // RON block comments nest.
                    let mut level = 0usize;
                    while self.i < self.s.len() {
                        if self.peek() == Some(b'/') && self.peek_at(1) == Some(b'*') {
                            level += 1;
                            self.i += 2;
                        } else if self.peek() == Some(b'*') && self.peek_at(1) == Some(b'/') {
                            level -= 1;
                            self.i += 2;
                            if level == 0 {
                                break;
                            }
                        } else {
                            self.i += 1;
                        }
                    }
                }
                _ => return,
            }
        }
    }

    fn eat(&mut self, c: u8) -> bool {
        self.skip_ws();
        if self.peek() == Some(c) {
            self.i += 1;
            true
        } else {
            false
        }
    }

    fn ident(&mut self) -> Option<(String, Range<usize>)> {
        let start = self.i;
        if self.peek() == Some(b'r') && self.peek_at(1) == Some(b'#') {
            self.i += 2;
        }
        while self.peek().is_some_and(|c| c.is_ascii_alphanumeric() || c == b'_' || c >= 0x80) {
            self.i += 1;
        }
        (self.i > start).then(|| (self.text.get(start..self.i).unwrap_or("").to_string(), start..self.i))
    }

    fn value(&mut self) -> Option<Node> {
        self.depth += 1;
        if self.depth > 128 {
            return None;
        }
        self.skip_ws();
        let start = self.i;
        let c = self.peek()?;
        let node = match c {
            b'"' => self.string(start, false)?,
            b'r' if matches!(self.peek_at(1), Some(b'"' | b'#')) => self.string(start, true)?,
            b'[' => {
                self.i += 1;
                let items = self.items(b']')?;
                Node { span: start..self.i, head: start..start + 1, kind: Kind::Seq { name: None, items } }
            }
            b'{' => {
                self.i += 1;
                let mut entries = Vec::new();
                loop {
                    self.skip_ws();
                    if self.eat(b'}') {
                        break;
                    }
                    let k = self.value()?;
                    if !self.eat(b':') {
                        return None;
                    }
                    let v = self.value()?;
                    entries.push((k, v));
                    if !self.eat(b',') {
                        if !self.eat(b'}') {
                            return None;
                        }
                        break;
                    }
                }
                Node { span: start..self.i, head: start..start + 1, kind: Kind::Map(entries) }
            }
            b'(' => self.paren(None, start)?,
            b'\'' => {
                self.i += 1;
                while self.peek().is_some_and(|c| c != b'\'') {
                    if self.peek() == Some(b'\\') {
                        self.i += 1;
                    }
                    self.i += 1;
                }
                self.i += 1;
                Node { span: start..self.i, head: start..self.i, kind: Kind::Atom }
            }
            c if c.is_ascii_alphabetic() || c == b'_' => {
                let (name, range) = self.ident()?;
                let after_ident = self.i;
                self.skip_ws();
                if self.peek() == Some(b'(') {
                    let mut node = self.paren(Some(name), start)?;
                    node.head = range;
                    node
                } else {
                    self.i = after_ident;
                    Node { span: range.clone(), head: range, kind: Kind::Atom }
                }
            }
            c if c.is_ascii_digit() || matches!(c, b'-' | b'+' | b'.') => {
                self.i += 1;
                while self
                    .peek()
                    .is_some_and(|c| c.is_ascii_alphanumeric() || matches!(c, b'.' | b'_' | b'-' | b'+'))
                {
                    // `-` and `+` only after an exponent marker.
                    if matches!(self.peek(), Some(b'-' | b'+'))
                        && !matches!(self.s.get(self.i - 1), Some(b'e' | b'E'))
                    {
                        break;
                    }
                    self.i += 1;
                }
                Node { span: start..self.i, head: start..self.i, kind: Kind::Atom }
            }
            _ => return None,
        };
        self.depth -= 1;
        Some(node)
    }

    /// `( ... )` after an optional name: named fields when it starts with `ident:`.
    fn paren(&mut self, name: Option<String>, start: usize) -> Option<Node> {
        let open = self.i;
        self.i += 1;
        self.skip_ws();
        let save = self.i;
        let named = match self.ident() {
            Some(_) => {
                self.skip_ws();
                self.peek() == Some(b':') && self.peek_at(1) != Some(b':')
            }
            None => false,
        };
        self.i = save;
        let head = if name.is_some() { start..open } else { open..open + 1 };
        if named {
            let mut fields = Vec::new();
            loop {
                self.skip_ws();
                if self.eat(b')') {
                    break;
                }
                let (field, range) = self.ident()?;
                if !self.eat(b':') {
                    return None;
                }
                let v = self.value()?;
                fields.push((field, range, v));
                if !self.eat(b',') {
                    if !self.eat(b')') {
                        return None;
                    }
                    break;
                }
            }
            Some(Node { span: start..self.i, head, kind: Kind::Struct { name, fields } })
        } else {
            let items = self.items(b')')?;
            Some(Node { span: start..self.i, head, kind: Kind::Seq { name, items } })
        }
    }

    fn items(&mut self, close: u8) -> Option<Vec<Node>> {
        let mut items = Vec::new();
        loop {
            self.skip_ws();
            if self.eat(close) {
                return Some(items);
            }
            items.push(self.value()?);
            if !self.eat(b',') {
                return self.eat(close).then_some(items);
            }
        }
    }

    fn string(&mut self, start: usize, raw: bool) -> Option<Node> {
        if raw {
            self.i += 1; // r
            let mut hashes = 0usize;
            while self.peek() == Some(b'#') {
                hashes += 1;
                self.i += 1;
            }
            if self.peek() != Some(b'"') {
                return None;
            }
            self.i += 1;
            let cstart = self.i;
            loop {
                if self.i >= self.s.len() {
                    return None;
                }
                if self.peek() == Some(b'"') && (1..=hashes).all(|k| self.peek_at(k) == Some(b'#')) {
                    let contents = cstart..self.i;
                    self.i += 1 + hashes;
                    let value = self.text.get(contents.clone())?.to_string();
                    return Some(Node {
                        span: start..self.i,
                        head: start..self.i,
                        kind: Kind::Str { value, contents, raw: true },
                    });
                }
                self.i += 1;
            }
        }
        self.i += 1;
        let cstart = self.i;
        while self.peek().is_some_and(|c| c != b'"') {
            if self.peek() == Some(b'\\') {
                self.i += 1;
            }
            self.i += 1;
        }
        if self.i >= self.s.len() {
            return None;
        }
        let contents = cstart..self.i;
        self.i += 1;
        let value = unescape(self.text.get(contents.clone())?);
        Some(Node {
            span: start..self.i,
            head: start..self.i,
            kind: Kind::Str { value, contents, raw: false },
        })
    }
}

/// Decodes the escapes RON strings allow (enough to compare names; exotic escapes are kept verbatim).
fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('n') => out.push('\n'),
            Some('t') => out.push('\t'),
            Some('r') => out.push('\r'),
            Some('0') => out.push('\0'),
            Some(other) => out.push(other),
            None => {}
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"// c
Scenario(
  roles: [ (name: "a", x: 1), (name: "b", when: "p \"q\" r", y: Some(2.5e-3)) ],
  m: { "k": 3, "j": [1, 2] }, /* nested /* block */ */
  t: (1, -2),
)"#;

    #[test]
    fn walks_paths_to_the_right_spans() {
        let root = index(TEXT).expect("index");
        let (n, k) = root.walk(&[Seg::Field("roles"), Seg::Named("b".into()), Seg::Field("y")]);
        assert_eq!(k, 3);
        assert_eq!(&TEXT[n.label_span()], "2.5e-3");
        let (n, _) = root.walk(&[Seg::Field("m"), Seg::Key("j".into()), Seg::Index(1)]);
        assert_eq!(&TEXT[n.span.clone()], "2");
        let (n, _) = root.walk(&[Seg::Field("t"), Seg::Index(1)]);
        assert_eq!(&TEXT[n.span.clone()], "-2");
        let (n, k) = root.walk(&[Seg::Field("roles"), Seg::Named("zz".into())]);
        assert_eq!((k, &TEXT[n.head.clone()]), (1, "["));
    }

    #[test]
    fn maps_offsets_inside_escaped_strings() {
        let root = index(TEXT).expect("index");
        let (n, _) = root.walk(&[Seg::Field("roles"), Seg::Index(1), Seg::Field("when")]);
        assert_eq!(n.str_value(), Some("p \"q\" r"));
        // decoded offset 5 is `r`... decoded "p \"q\" r": p,space,",q,",space,r → offset 6 is `r`.
        let at = n.string_offset(TEXT, 6).expect("offset");
        assert_eq!(&TEXT[at..at + 1], "r");
    }

    #[test]
    fn gives_up_on_garbage() {
        assert!(index("Scenario(a: [1, 2").is_none());
        assert!(index("\"unterminated").is_none());
    }
}
