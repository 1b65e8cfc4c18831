//! The expression language: [`parse`] text, [`check`] types and fold constants, [`emit`] a [`Program`].

mod check;
mod parse;
mod program;

pub(crate) use check::{BUILTINS, CheckErrorKind, Emitter, Expr, Scope, SlotKind, Type};
pub(crate) use program::Program;

/// Why an expression was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ExprErrorKind {
    Syntax,
    Check(CheckErrorKind),
}

/// An expression error at character offset `offset` (0-based) of the expression text.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ExprError {
    pub(crate) kind: ExprErrorKind,
    pub(crate) offset: usize,
    pub(crate) message: String,
}

/// Parses and checks `text` in `scope`: the folded typed tree and its type.
pub(crate) fn check_text(text: &str, scope: &mut Scope<'_>) -> Result<(Expr, Type), ExprError> {
    let node = parse::parse(text).map_err(|e| ExprError {
        kind: ExprErrorKind::Syntax,
        offset: e.offset,
        message: e.message,
    })?;
    scope.check(&node).map_err(|e| ExprError {
        kind: ExprErrorKind::Check(e.kind),
        offset: e.offset,
        message: e.message,
    })
}
