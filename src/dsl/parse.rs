//! Text → [`ast::Node`] with the pest grammar in `grammar/expr.pest`; syntax errors become [`DslError`]s.

use super::DslError;
use super::ast::{BinOp, Kind, Node, Span, UnOp, UnitLit};
use pest::Parser;
use pest::iterators::Pair;

#[derive(pest_derive::Parser)]
#[grammar = "grammar/expr.pest"]
struct ExprParser;

/// Deepest nesting of parentheses, calls and `if`s accepted (keeps every recursive pass far from the
/// stack limit, whatever the input).
pub const MAX_NESTING: usize = 40;

/// Tallest syntax tree accepted (a chain `1 + 1 + ... + 1` is as tall as it is long).
pub const MAX_DEPTH: usize = 128;

/// Longest expression accepted, in bytes: checked before parsing, so that no pass (parsing, building,
/// checking, dropping the tree) meets an input whose size could exhaust the stack or memory.
pub const MAX_LEN: usize = 10_000;

/// Parses one expression.
pub fn parse(source: &str) -> Result<Node, DslError> {
    if source.len() > MAX_LEN {
        return Err(DslError::new(
            0..source.len().min(40),
            format!("expression too long: {} bytes, at most {MAX_LEN}", source.len()),
        )
        .with_help("split it into named constants or simpler terms"));
    }
    check_nesting(source)?;
    let mut pairs = ExprParser::parse(Rule::main, source).map_err(|e| syntax_error(source, &e))?;
    let main = pairs.next().ok_or_else(|| DslError::new(0..0, "expected an expression"))?;
    let expr = main
        .into_inner()
        .find(|p| p.as_rule() == Rule::expr)
        .ok_or_else(|| DslError::new(0..source.len(), "expected an expression"))?;
    let tree = build(expr);
    if tree.depth > MAX_DEPTH {
        return Err(DslError::new(
            0..source.len(),
            format!("expression too deep: {} levels of operators, at most {MAX_DEPTH}", tree.depth),
        )
        .with_help("split it into named constants or simpler terms"));
    }
    Ok(tree)
}

/// Rejects inputs nested deeper than [`MAX_NESTING`] before the recursive-descent parser sees them.
fn check_nesting(source: &str) -> Result<(), DslError> {
    let mut depth: usize = 0;
    let mut in_string = false;
    let bytes = source.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if in_string {
            if c == b'"' || c == b'\n' {
                in_string = false;
            }
            i += 1;
            continue;
        }
        match c {
            b'"' => in_string = true,
            b'(' => depth += 1,
            b')' => depth = depth.saturating_sub(1),
            _ if c.is_ascii_alphabetic() => {
                let start = i;
                while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                    i += 1;
                }
                let word = &source[start..i];
                if word == "if" {
                    depth += 1;
                } else if word == "else" {
                    depth = depth.saturating_sub(1);
                }
                if depth > MAX_NESTING {
                    return Err(DslError::new(
                        start..i,
                        format!("expression nested too deeply (more than {MAX_NESTING} levels)"),
                    ));
                }
                continue;
            }
            _ => {}
        }
        if depth > MAX_NESTING {
            return Err(DslError::new(
                i..i + 1,
                format!("expression nested too deeply (more than {MAX_NESTING} levels)"),
            ));
        }
        i += 1;
    }
    Ok(())
}

fn span_of(p: &Pair<'_, Rule>) -> Span {
    let s = p.as_span();
    s.start()..s.end()
}

/// Builds the AST from a successful parse. The grammar guarantees the shape of each pair, so the
/// fallbacks below (`unreachable_node`) are never taken on inputs the parser accepted.
fn build(pair: Pair<'_, Rule>) -> Node {
    let span = span_of(&pair);
    match pair.as_rule() {
        Rule::expr | Rule::and_expr | Rule::add_expr | Rule::mul_expr => {
            let mut inner = pair.into_inner();
            let Some(first) = inner.next() else { return unreachable_node(span) };
            let mut acc = build(first);
            while let (Some(op), Some(rhs)) = (inner.next(), inner.next()) {
                let bin = match op.as_rule() {
                    Rule::kw_or => BinOp::Or,
                    Rule::kw_and => BinOp::And,
                    _ => match op.as_str() {
                        "+" => BinOp::Add,
                        "-" => BinOp::Sub,
                        "*" => BinOp::Mul,
                        _ => BinOp::Div,
                    },
                };
                let rhs = build(rhs);
                let span = acc.span.start..rhs.span.end;
                acc = Node::new(Kind::Binary(bin, Box::new(acc), Box::new(rhs)), span);
            }
            acc
        }
        Rule::not_expr | Rule::unary | Rule::default => {
            let inner: Vec<_> = pair.into_inner().collect();
            let Some((last, ops)) = inner.split_last() else { return unreachable_node(span) };
            let mut node = build(last.clone());
            for op in ops.iter().rev() {
                let un = if op.as_rule() == Rule::kw_not { UnOp::Not } else { UnOp::Neg };
                let span = op.as_span().start()..node.span.end;
                node = Node::new(Kind::Unary(un, Box::new(node)), span);
            }
            node
        }
        Rule::cmp_expr => {
            let mut inner = pair.into_inner();
            let Some(first) = inner.next() else { return unreachable_node(span) };
            let lhs = build(first);
            match (inner.next(), inner.next()) {
                (Some(op), Some(rhs)) => {
                    let bin = match op.as_str() {
                        "==" => BinOp::Eq,
                        "!=" => BinOp::Ne,
                        "<=" => BinOp::Le,
                        ">=" => BinOp::Ge,
                        "<" => BinOp::Lt,
                        _ => BinOp::Gt,
                    };
                    Node::new(Kind::Binary(bin, Box::new(lhs), Box::new(build(rhs))), span)
                }
                _ => lhs,
            }
        }
        Rule::postfix => {
            let mut inner = pair.into_inner();
            let Some(first) = inner.next() else { return unreachable_node(span) };
            let lhs = build(first);
            match (inner.next(), inner.next()) {
                (Some(_op), Some(default)) => {
                    Node::new(Kind::Coalesce(Box::new(lhs), Box::new(build(default))), span)
                }
                _ => lhs,
            }
        }
        Rule::paren => match pair.into_inner().next() {
            // Keep the parentheses in the span so errors point at what the user wrote.
            Some(e) => Node { span, ..build(e) },
            None => unreachable_node(span),
        },
        Rule::if_expr => {
            let parts: Vec<_> = pair.into_inner().filter(|p| p.as_rule() == Rule::expr).map(build).collect();
            match <[Node; 3]>::try_from(parts) {
                Ok([c, t, e]) => Node::new(Kind::If(Box::new(c), Box::new(t), Box::new(e)), span),
                Err(_) => unreachable_node(span),
            }
        }
        Rule::literal => {
            let mut inner = pair.into_inner();
            let value = inner.next().and_then(|n| n.as_str().parse::<f64>().ok()).unwrap_or(f64::NAN);
            let unit = inner.next().map(|u| match u.as_str() {
                "m/s" => UnitLit::MetrePerSecond,
                "deg" => UnitLit::Degree,
                "rad" => UnitLit::Radian,
                "m" => UnitLit::Metre,
                _ => UnitLit::Second,
            });
            Node::new(Kind::Number { value, unit }, span)
        }
        Rule::string => {
            let text = pair.into_inner().next().map(|s| s.as_str().to_string()).unwrap_or_default();
            Node::new(Kind::Str(text), span)
        }
        Rule::ident => Node::new(Kind::Name(pair.as_str().to_string()), span),
        Rule::call => {
            let mut inner = pair.into_inner();
            let Some(name) = inner.next() else { return unreachable_node(span) };
            let name_span = span_of(&name);
            let args = inner.map(build).collect();
            Node::new(Kind::Call { name: name.as_str().to_string(), name_span, args }, span)
        }
        Rule::binder => {
            let parts: Vec<_> = pair.into_inner().collect();
            match parts.as_slice() {
                [name, var, _in, set, body] => Node::new(
                    Kind::Binder {
                        name: name.as_str().to_string(),
                        name_span: span_of(name),
                        var: var.as_str().to_string(),
                        var_span: span_of(var),
                        set: Box::new(build(set.clone())),
                        body: Box::new(build(body.clone())),
                    },
                    span,
                ),
                _ => unreachable_node(span),
            }
        }
        _ => unreachable_node(span),
    }
}

/// A node the type checker rejects; only built if the grammar and this builder disagree.
fn unreachable_node(span: Span) -> Node {
    Node::new(Kind::Name(String::from("<internal parse error>")), span)
}

/// What a grammar rule is called in messages.
fn describe(rule: Rule) -> &'static str {
    match rule {
        Rule::EOI => "end of expression",
        Rule::expr
        | Rule::and_expr
        | Rule::not_expr
        | Rule::cmp_expr
        | Rule::add_expr
        | Rule::mul_expr
        | Rule::unary
        | Rule::postfix
        | Rule::default
        | Rule::paren
        | Rule::if_expr
        | Rule::literal
        | Rule::string
        | Rule::binder
        | Rule::call
        | Rule::ident
        | Rule::primary
        | Rule::main => "an expression",
        Rule::number => "a number",
        Rule::unit => "a unit (m, s, m/s, deg, rad)",
        Rule::string_inner => "string text",
        Rule::keyword => "a keyword",
        Rule::cmp_op | Rule::add_op | Rule::mul_op | Rule::coalesce_op | Rule::kw_and | Rule::kw_or => {
            "an operator"
        }
        Rule::neg_op => "`-`",
        Rule::kw_if => "`if`",
        Rule::kw_then => "`then`",
        Rule::kw_else => "`else`",
        Rule::kw_not => "`not`",
        Rule::kw_in => "`in`",
        Rule::WHITESPACE => "whitespace",
    }
}

fn syntax_error(source: &str, e: &pest::error::Error<Rule>) -> DslError {
    use pest::error::{ErrorVariant, InputLocation};
    let pos = match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    }
    .min(source.len());
    let found = source[pos..].chars().next();
    // Point at the whole word when the error sits on one.
    let word_len: usize =
        source[pos..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').map(char::len_utf8).sum();
    let end = match found {
        None => pos,
        Some(_) if word_len > 0 => pos + word_len,
        Some(c) => pos + c.len_utf8(),
    };
    let found_text = match found {
        None => "the end of the expression".to_string(),
        Some(_) => format!("`{}`", &source[pos..end]),
    };
    let mut expected: Vec<&'static str> = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => positives.iter().map(|r| describe(*r)).collect(),
        ErrorVariant::CustomError { .. } => Vec::new(),
    };
    // A unit can follow any number; listing it next to real alternatives is noise.
    if expected.len() > 1 {
        expected.retain(|e| !e.starts_with("a unit"));
    }
    // pest reports punctuation (`)`, `,`, `:`) as literals, not rules: add the closing parenthesis
    // when one is missing at the point of the error.
    let open = source[..pos].matches('(').count();
    let close = source[..pos].matches(')').count();
    if open > close && found != Some('(') {
        expected.push("`)`");
    }
    if expected.is_empty() {
        expected.push("an expression");
    }
    expected.sort_unstable();
    expected.dedup();
    let list = match expected.as_slice() {
        [one] => (*one).to_string(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
        [] => String::from("an expression"),
    };
    let help = match found {
        Some('<' | '>' | '=' | '!') => Some("comparisons do not chain: write `a < b and b < c`".to_string()),
        Some('"') => {
            Some("a string is an area name in double quotes on one line, as in `\"sensitive\"`".into())
        }
        Some(c) if c.is_alphabetic() && source[..pos].trim_end().ends_with(|p: char| p.is_ascii_digit()) => {
            Some("units are m, s, m/s, deg and rad; other words need an operator before them".into())
        }
        _ if source.contains(" in ") && !source.contains(':') => {
            Some("an aggregate binds a robot as `any(p in prey: condition)`".into())
        }
        _ if open > close => {
            Some("check that every `(` has a matching `)` and arguments are separated by `,`".into())
        }
        _ => None,
    };
    let message = match found {
        Some('"') if !source[pos + 1..].contains('"') => "syntax error: unterminated string".to_string(),
        _ => format!("syntax error: expected {list}, found {found_text}"),
    };
    DslError { span: pos..end, message, help }
}
