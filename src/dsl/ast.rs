//! The untyped syntax tree of one DSL expression, every node with its byte span in the source text.

use std::ops::Range;

/// A byte range within the expression text.
pub type Span = Range<usize>;

/// A unit written after a number literal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnitLit {
    Metre,
    Second,
    MetrePerSecond,
    Degree,
    Radian,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
    And,
    Or,
}

impl BinOp {
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::And => "and",
            BinOp::Or => "or",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnOp {
    Neg,
    Not,
}

/// One syntax node.
#[derive(Debug, Clone)]
pub struct Node {
    pub kind: Kind,
    pub span: Span,
    /// Height of the tree below this node (1 for a leaf), bounded by the parser.
    pub depth: usize,
}

impl Node {
    /// A node whose height is one more than its tallest child's.
    pub fn new(kind: Kind, span: Span) -> Node {
        let child = match &kind {
            Kind::Number { .. } | Kind::Str(_) | Kind::Name(_) => 0,
            Kind::Call { args, .. } => args.iter().map(|a| a.depth).max().unwrap_or(0),
            Kind::Binder { set, body, .. } => set.depth.max(body.depth),
            Kind::Unary(_, a) => a.depth,
            Kind::Binary(_, a, b) | Kind::Coalesce(a, b) => a.depth.max(b.depth),
            Kind::If(a, b, c) => a.depth.max(b.depth).max(c.depth),
        };
        Node { kind, span, depth: child + 1 }
    }
}

#[derive(Debug, Clone)]
pub enum Kind {
    /// A number literal with its optional unit (value as written, before unit conversion).
    Number {
        value: f64,
        unit: Option<UnitLit>,
    },
    /// A string literal (area names): the text between the quotes.
    Str(String),
    /// A bare name: constant, role, built-in, bound variable.
    Name(String),
    /// `name(args...)`.
    Call {
        name: String,
        name_span: Span,
        args: Vec<Node>,
    },
    /// `name(var in set: body)`.
    Binder {
        name: String,
        name_span: Span,
        var: String,
        var_span: Span,
        set: Box<Node>,
        body: Box<Node>,
    },
    Unary(UnOp, Box<Node>),
    Binary(BinOp, Box<Node>, Box<Node>),
    If(Box<Node>, Box<Node>, Box<Node>),
    /// `aggregate ?? default`.
    Coalesce(Box<Node>, Box<Node>),
}
