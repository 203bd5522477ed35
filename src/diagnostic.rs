//! Located diagnostics (file:line:column, source line with a caret, what was expected), via miette.
//!
//! CONTRACT: any error caused by what a user wrote is (or wraps) a [`UserError`]; the CLI maps it to
//! exit code 2. Layers build `UserError`s with [`UserError::at`] (a span into a source file) or
//! [`UserError::plain`] (no location, e.g. a missing file).

use miette::{Diagnostic, NamedSource, SourceSpan};
use std::path::Path;

/// An error in user input, with its location when it has one.
#[derive(Debug, thiserror::Error, Diagnostic)]
#[error("{message}")]
pub struct UserError {
    pub message: String,
    #[source_code]
    pub src: Option<NamedSource<String>>,
    #[label("{label}")]
    pub span: Option<SourceSpan>,
    pub label: String,
    #[help]
    pub help: Option<String>,
    /// `file:line:column` of the span start, for the headline.
    pub location: Option<String>,
}

impl UserError {
    /// An error without a location.
    pub fn plain(message: impl Into<String>) -> Self {
        UserError {
            message: message.into(),
            src: None,
            span: None,
            label: String::new(),
            help: None,
            location: None,
        }
    }

    /// An error at byte range `span` of `text`, the contents of `file`.
    pub fn at(
        file: &Path,
        text: &str,
        span: std::ops::Range<usize>,
        message: impl Into<String>,
        label: impl Into<String>,
    ) -> Self {
        let mut span = span.start.min(text.len())..span.end.min(text.len());
        while !text.is_char_boundary(span.start) {
            span.start -= 1;
        }
        while !text.is_char_boundary(span.end) {
            span.end += 1;
        }
        let (line, col) = line_col(text, span.start);
        let location = format!("{}:{line}:{col}", file.display());
        let message = format!("{location}: {}", message.into());
        let shown = shows_source(file, text, &span);
        UserError {
            message,
            src: shown.then(|| NamedSource::new(file.display().to_string(), text.to_string())),
            span: shown.then(|| SourceSpan::from(span.start..span.end.max(span.start))),
            label: label.into(),
            help: None,
            location: Some(location),
        }
    }

    /// Adds a help line.
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }
}

/// Longest source line a diagnostic shows (miette cannot lay out columns past 65,535, and such a line
/// is no help to read); a longer one is named by its `file:line:column` only.
pub const MAX_SHOWN_LINE: usize = 1000;

/// Largest input file (scenario, curriculum, trainer config, state) read: 16 MiB.
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// Whether a diagnostic at `span` of `file` shows source lines: only for files of the formats `mrs`
/// reads (`.ron`, `.json`, `.jsonl`), so that a path given by mistake or by a hostile file
/// (`extends: "/etc/passwd"`) never has its contents printed, and only when the lines miette would
/// show (the span's and one on each side) are at most [`MAX_SHOWN_LINE`] characters long.
fn shows_source(file: &Path, text: &str, span: &std::ops::Range<usize>) -> bool {
    let format_ok = matches!(file.extension().and_then(|e| e.to_str()), Some("ron" | "json" | "jsonl"));
    let first = text[..span.start].rfind('\n').map_or(0, |i| i + 1);
    let first = text[..first.saturating_sub(1)].rfind('\n').map_or(0, |i| i + 1);
    let last = text[span.end..].find('\n').map_or(text.len(), |i| span.end + i);
    let last = text.get(last + 1..).and_then(|r| r.find('\n')).map_or(text.len(), |i| last + 1 + i);
    format_ok && text[first..last.max(first)].split('\n').all(|l| l.chars().count() <= MAX_SHOWN_LINE)
}

/// Reads an input file as text, at most [`MAX_INPUT_BYTES`] of it; `what` names the file's role in
/// errors ("scenario file", "trainer config"). A missing, unreadable, too large or non-UTF-8 file is a
/// [`UserError`] naming the file (never showing its contents).
pub fn read_input(path: &Path, what: &str) -> Result<String, UserError> {
    use std::io::Read;
    let fail = |why: String| UserError::plain(format!("{}: cannot read {what}: {why}", path.display()));
    if path.is_dir() {
        return Err(fail("it is a directory".into()));
    }
    let file = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
    let mut bytes = Vec::new();
    file.take(MAX_INPUT_BYTES + 1).read_to_end(&mut bytes).map_err(|e| fail(e.to_string()))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(fail(format!("larger than {} MiB", MAX_INPUT_BYTES >> 20)));
    }
    String::from_utf8(bytes)
        .map_err(|e| fail(format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to())))
}

/// 1-based line and column (in characters) of byte offset `at` in `text`.
pub fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Byte offset of 1-based `line` and `col` (in characters) in `text`: the inverse of [`line_col`], for
/// parsers (ron, serde_json) that report positions as line and column. A column past the end of its line
/// gives the line's end (before the newline); a line past the end of the text gives `text.len()`.
pub fn byte_offset(text: &str, line: usize, col: usize) -> usize {
    let mut start = 0;
    for _ in 1..line {
        match text[start..].find('\n') {
            Some(i) => start += i + 1,
            None => return text.len(),
        }
    }
    let rest = &text[start..];
    let line_end = rest.find('\n').unwrap_or(rest.len());
    start + rest[..line_end].char_indices().nth(col.saturating_sub(1)).map_or(line_end, |(i, _)| i)
}

/// A serde_json error in `file` (contents `text`) as a [`UserError`] at its line and column, saying
/// what the file should hold (`what`, e.g. "audit JSON"). serde_json counts columns in bytes, which is
/// [`byte_offset`]'s character count for ASCII text (what `mrs` writes).
pub fn json_error(file: &Path, text: &str, err: &serde_json::Error, what: &str) -> UserError {
    let at = byte_offset(text, err.line(), err.column());
    UserError::at(file, text, at..at, format!("invalid {what}: {err}"), "here")
}

/// How the errors of one kind of RON file are worded and marked (see [`ron_error`]).
#[derive(Debug, Clone, Copy)]
pub struct RonStyle<'a> {
    /// Put before the message, saying what the file is (`"invalid config: "`; `""` for none).
    pub prefix: &'a str,
    /// A help line under the error (after the "did you mean" suggestion, when there is one).
    pub help: Option<&'a str>,
    /// Whose words: [`Wording::Ours`] (`unknown field `x` in `S`; expected one of: ...`) or
    /// [`Wording::Ron`] (ron's own message); both suggest a close name for an unknown field or variant.
    pub wording: Wording,
    /// What the error marks in the file.
    pub marks: Marks,
}

/// Whose words a RON error is given in ([`RonStyle::wording`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wording {
    /// mrs's wording.
    Ours,
    /// ron's own message, with the same suggestion (curriculum files: their diagnostics are pinned in
    /// that wording).
    Ron,
}

/// What a RON error marks ([`RonStyle::marks`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marks {
    /// ron's span, widened to one character when it is empty.
    Span,
    /// ron's span as it is (a syntax error marks a point).
    SpanAsIs,
    /// The first character of ron's span.
    FirstChar,
}

/// THE way a RON error becomes a diagnostic, for every RON file `mrs` reads (scenario, curriculum,
/// trainer config, state): `err` came from parsing `parsed`, which starts at byte `base` of `text`,
/// the contents of `file` (a curriculum's trainer override is a part of its file; elsewhere `parsed`
/// is the whole `text` and `base` is 0).
pub fn ron_error(
    file: &Path,
    text: &str,
    base: usize,
    parsed: &str,
    err: &ron::error::SpannedError,
    style: &RonStyle,
) -> UserError {
    let start = base + byte_offset(parsed, err.span.start.line, err.span.start.col);
    let end = (base + byte_offset(parsed, err.span.end.line, err.span.end.col)).max(start);
    let span = match style.marks {
        Marks::Span if end == start && start < text.len() => {
            start..start + text[start..].chars().next().map_or(1, char::len_utf8)
        }
        Marks::Span | Marks::SpanAsIs => start..end,
        Marks::FirstChar => start..start + 1,
    };
    let (message, label, suggestion) = match style.wording {
        Wording::Ours => ron_words(&err.code),
        Wording::Ron => (err.code.to_string(), "here".to_string(), ron_words(&err.code).2),
    };
    let err = UserError::at(file, text, span, format!("{}{message}", style.prefix), label);
    match (suggestion, style.help) {
        (Some(s), Some(h)) => err.with_help(format!("{s} ({h})")),
        (Some(h), None) => err.with_help(h),
        (None, Some(h)) => err.with_help(h),
        (None, None) => err,
    }
}

/// Joins names as "`a`, `b`, `c`".
pub fn list(names: impl IntoIterator<Item = impl AsRef<str>>) -> String {
    names.into_iter().map(|n| format!("`{}`", n.as_ref())).collect::<Vec<_>>().join(", ")
}

/// THE "did you mean" metric, for every name `mrs` reads (fields, variants, roles, areas, constants,
/// functions): the candidate (other than `name`) at the smallest Damerau–Levenshtein distance, if
/// that distance is small for the longer of the two names (0 edits up to 1 character, 1 up to 5,
/// 2 up to 8, 3 beyond). The first of equally close candidates wins.
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let len = name.chars().count();
    candidates
        .into_iter()
        .filter(|c| *c != name)
        .map(|c| (c, strsim::damerau_levenshtein(name, c)))
        .filter(|&(c, d)| {
            let allowed = match len.max(c.chars().count()) {
                0..=1 => 0,
                2..=5 => 1,
                6..=8 => 2,
                _ => 3,
            };
            d <= allowed
        })
        .min_by_key(|&(_, d)| d)
        .map(|(c, _)| c)
}

/// `did you mean `x`?` for the closest of `candidates` ([`suggest`]).
pub fn did_you_mean<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<String> {
    suggest(name, candidates).map(|k| format!("did you mean `{k}`?"))
}

/// mrs's wording of ron's errors: message, label, and a suggestion for an unknown name.
fn ron_words(code: &ron::Error) -> (String, String, Option<String>) {
    use ron::Error as E;
    let outer = |o: &Option<String>| o.as_ref().map(|o| format!(" in `{o}`")).unwrap_or_default();
    match code {
        E::NoSuchStructField { expected, found, outer: o } => (
            format!("unknown field `{found}`{}; expected one of: {}", outer(o), list(expected.iter())),
            "unknown field".into(),
            did_you_mean(found, expected.iter().copied()),
        ),
        E::MissingStructField { field, outer: o } => {
            (format!("missing field `{field}`{}", outer(o)), "this value needs it".into(), None)
        }
        E::DuplicateStructField { field, outer: o } => {
            (format!("field `{field}` given twice{}", outer(o)), "second time here".into(), None)
        }
        E::NoSuchEnumVariant { expected, found, outer: o } => (
            format!("unknown variant `{found}`{}; expected one of: {}", outer(o), list(expected.iter())),
            "unknown variant".into(),
            did_you_mean(found, expected.iter().copied()),
        ),
        E::InvalidValueForType { expected, found } => {
            (format!("wrong type: expected {expected}, found {found}"), "wrong type".into(), None)
        }
        E::ExpectedDifferentLength { expected, found } => (
            format!("wrong length: expected {expected}, found {found} element(s)"),
            "wrong length".into(),
            None,
        ),
        E::ExpectedDifferentStructName { expected, found } => {
            (format!("expected `{expected}(...)`, found `{found}(...)`"), "wrong name".into(), None)
        }
        E::ExpectedInteger
        | E::ExpectedFloat
        | E::ExpectedBoolean
        | E::ExpectedString
        | E::ExpectedChar
        | E::ExpectedArray
        | E::ExpectedMap
        | E::ExpectedStructLike
        | E::ExpectedNamedStructLike(_)
        | E::ExpectedOption
        | E::ExpectedUnit
        | E::ExpectedIdentifier => {
            let what = code.to_string();
            let what = what.strip_prefix("Expected ").unwrap_or(&what).to_string();
            (format!("wrong type or malformed value: expected {what}"), format!("expected {what}"), None)
        }
        other => (format!("RON syntax error: {other}"), "here".into(), None),
    }
}

/// Characters of one source line a rendered excerpt shows; longer lines are cut around the span.
const SHOWN_LINE: usize = 240;

/// Characters of a message, label or help a rendered diagnostic shows (they may quote what a file says,
/// e.g. a name with 50,000 spaces in it).
const SHOWN_MESSAGE: usize = 2_000;

/// `t` cut to [`SHOWN_MESSAGE`] characters, with `…` where it was cut.
fn clip_text(t: &str) -> String {
    match t.char_indices().nth(SHOWN_MESSAGE) {
        Some((at, _)) => format!("{}…", &t[..at]),
        None => t.to_string(),
    }
}

/// The text `mrs` prints for a [`UserError`]: miette's rendering with the source excerpt, or the plain
/// message when rendering fails. Source lines longer than [`SHOWN_LINE`] characters and messages longer
/// than [`SHOWN_MESSAGE`] are cut (with `…`), so that a file with one huge line or name cannot make a huge
/// diagnostic; the headline's `file:line:column` still names the place in the file as it is.
pub fn render(user: &UserError) -> String {
    let handler = miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor());
    let mut out = String::new();
    let long = |t: &str| t.chars().count() > SHOWN_MESSAGE;
    let clipped_src = user.src.as_ref().and_then(|src| clip_long_lines(src.inner(), user.span));
    let clipped = (clipped_src.is_some()
        || long(&user.message)
        || long(&user.label)
        || user.help.as_deref().is_some_and(long))
    .then(|| {
        let (src, span) = match (&user.src, clipped_src) {
            (Some(src), Some((text, span))) => (Some(NamedSource::new(src.name(), text)), span),
            (src, _) => (src.clone(), user.span),
        };
        UserError {
            message: clip_text(&user.message),
            src,
            span,
            label: clip_text(&user.label),
            help: user.help.as_deref().map(clip_text),
            location: user.location.clone(),
        }
    });
    if handler.render_report(&mut out, clipped.as_ref().unwrap_or(user)).is_err() {
        out = user.to_string();
    }
    out.trim_end().to_string()
}

/// `text` with every line cut to [`SHOWN_LINE`] characters — the span's line to a window around the
/// span's start — and the span moved to the same characters in the cut text (shortened to the window);
/// `None` when no line is that long.
fn clip_long_lines(text: &str, span: Option<SourceSpan>) -> Option<(String, Option<SourceSpan>)> {
    if text.lines().all(|l| l.chars().count() <= SHOWN_LINE) {
        return None;
    }
    let start = span.map(|s| s.offset().min(text.len()));
    let mut out = String::with_capacity(text.len().min(1 << 16));
    let mut new_span = None;
    let mut line_start = 0;
    for piece in text.split_inclusive('\n') {
        let line_end = line_start + piece.len();
        let (body, newline) = match piece.strip_suffix('\n') {
            Some(b) => (b, "\n"),
            None => (piece, ""),
        };
        let chars: Vec<(usize, char)> = body.char_indices().collect();
        let here = start.filter(|&s| s >= line_start && (s < line_end || (s == text.len() && line_end == s)));
        // The characters shown: a window around the span's start on its line, the head elsewhere.
        let at = here.map_or(0, |s| chars.iter().take_while(|(i, _)| line_start + i < s).count());
        let from = if chars.len() <= SHOWN_LINE { 0 } else { at.saturating_sub(SHOWN_LINE / 2) };
        let to = (from + SHOWN_LINE).min(chars.len());
        let byte = |k: usize| chars.get(k).map_or(body.len(), |(i, _)| *i);
        if from > 0 {
            out.push('…');
        }
        let shown_start = out.len();
        out.push_str(&body[byte(from)..byte(to)]);
        if let (Some(s), Some(sp)) = (here, span) {
            let offset = shown_start + (s - line_start).saturating_sub(byte(from)).min(byte(to) - byte(from));
            let len = sp.len().min(shown_start + byte(to) - byte(from) - offset);
            new_span = Some(SourceSpan::new(offset.into(), len));
        }
        if to < chars.len() {
            out.push('…');
        }
        out.push_str(newline);
        line_start = line_end;
    }
    let end = SourceSpan::new(out.len().into(), 0);
    Some((out, new_span.or(span.map(|_| end))))
}

/// Prints an error (with source excerpt when it is a located [`UserError`]) and returns the exit code.
pub fn report(err: &anyhow::Error) -> i32 {
    if let Some(user) = err.chain().find_map(|e| e.downcast_ref::<UserError>()) {
        eprintln!("error: {}", render(user));
        2
    } else {
        eprintln!("error: {err:#}");
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `byte_offset` inverts `line_col`, counts columns in characters, and clamps past a line's or the
    /// text's end.
    /// One metric suggests for every file: what the scenario, DSL, state and config errors pin.
    #[test]
    fn suggestions() {
        let areas = ["protected", "sensitive", "intruding"];
        assert_eq!(suggest("intruder", areas), Some("intruding"));
        assert_eq!(suggest("protect", areas), Some("protected"));
        assert_eq!(suggest("sensitve", areas), Some("sensitive"));
        assert_eq!(suggest("pray", ["predator", "prey"]), Some("prey"));
        assert_eq!(suggest("jammer", ["predator", "prey"]), None);
        assert_eq!(suggest("k3", ["k1", "k2"]), Some("k1"), "the first of equally close candidates");
        assert_eq!(suggest("gamam", ["actor_lr", "gamma", "tau"]), Some("gamma"));
        assert_eq!(suggest("zzz", ["exp", "min", "max"]), None);
    }

    /// A span on a 50,000-character line renders a bounded excerpt around it; short files are untouched.
    #[test]
    fn long_lines_are_cut_around_the_span() {
        let text = format!("(\n  a: 1,\n{}x)\n", " ".repeat(50_000));
        let at = text.find('x').unwrap();
        let e = UserError {
            message: "unexpected `x`".into(),
            src: Some(NamedSource::new("f.ron", text.clone())),
            span: Some(SourceSpan::new(at.into(), 1)),
            label: "here".into(),
            help: None,
            location: Some("f.ron:3:50001".into()),
        };
        let out = render(&e);
        assert!(out.len() < 4_000, "{} bytes", out.len());
        assert!(out.contains("x)") && out.contains('…') && out.contains("here"), "{out}");
        let (cut, span) = clip_long_lines(&text, e.span).unwrap();
        let span = span.unwrap();
        assert_eq!(&cut[span.offset()..span.offset() + span.len()], "x");
        assert!(clip_long_lines("(\n  a: 1,\n)", e.span).is_none());
        // A message quoting a huge name is cut too.
        let named =
            UserError::plain(format!("constant name `r_{}x` is not an identifier", " ".repeat(50_000)));
        let out = render(&named);
        assert!(out.len() < 4_000 && out.ends_with('…'), "{} bytes", out.len());
    }

    #[test]
    fn byte_offset_inverts_line_col() {
        let text = "ab\nçd\n\nx";
        for offset in [0, 1, 3, 5, 6, 8] {
            let (line, col) = line_col(text, offset);
            assert_eq!(byte_offset(text, line, col), offset, "offset {offset} at {line}:{col}");
        }
        assert_eq!(byte_offset(text, 2, 2), 5, "column 2 of line 2 is after the two-byte ç");
        assert_eq!(byte_offset(text, 1, 9), 2, "past the end of line 1: its end, before the newline");
        assert_eq!(byte_offset(text, 9, 1), text.len(), "past the last line: the text's end");
    }
}
