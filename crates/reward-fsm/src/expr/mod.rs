//! The expression language: [`parse`] text, [`check`] types and fold constants, [`emit`] a [`Program`].

mod check;
mod parse;
mod program;
mod syntax;

pub(crate) use check::{BUILTINS, CheckErrorKind, Emitter, Expr, Scope, SlotKind, Type};
pub(crate) use program::{Instr, Program, resolve_code, run};
pub use syntax::{Expression, ExpressionSyntaxError};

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

#[cfg(test)]
mod tests {
    use super::*;

    const SIGNALS: [(&str, Type); 3] = [("x", Type::Number), ("y", Type::Number), ("b", Type::Bool)];

    fn signals() -> Vec<(String, Type)> {
        SIGNALS.iter().map(|(n, t)| (n.to_string(), *t)).collect()
    }

    /// Compiles `text` and evaluates it with x, y, b, episode_step = 7, steps_in_phase = 3.
    fn eval(text: &str, x: f64, y: f64, b: bool) -> (f64, Type) {
        let signals = signals();
        let mut scope = Scope {
            signals: &signals,
            builtins: 3,
            slots: Vec::new(),
        };
        let (expr, ty) = check_text(text, &mut scope).unwrap_or_else(|e| panic!("{text}: {e:?}"));
        assert!(
            scope.slots.is_empty(),
            "stateful helpers are tested through BoundMachine"
        );
        let mut emitter = Emitter::default();
        let mut program = emitter.emit(&expr);
        let (layout, resolve) = emitter.finish(5);
        program.resolve(resolve);
        let mut regs = vec![f64::NAN; layout.registers];
        regs[..5].copy_from_slice(&[x, y, f64::from(u8::from(b)), 7.0, 3.0]);
        regs[layout.const_base..layout.const_base + layout.constants.len()]
            .copy_from_slice(&layout.constants);
        (program.eval(&mut regs), ty)
    }

    fn error(text: &str) -> ExprError {
        let signals = signals();
        let mut scope = Scope {
            signals: &signals,
            builtins: 3,
            slots: Vec::new(),
        };
        check_text(text, &mut scope).unwrap_err()
    }

    #[test]
    fn evaluates_hand_computed_values() {
        let n = Type::Number;
        let t = Type::Bool;
        let cases: [(&str, f64, f64, bool, f64, Type); 24] = [
            ("x + y * 2", 1.0, 3.0, false, 7.0, n),
            ("(x + y) * 2", 1.0, 3.0, false, 8.0, n),
            ("x - y - 1", 10.0, 3.0, false, 6.0, n),
            ("x / y", 7.0, 2.0, false, 3.5, n),
            ("x / y", 7.0, 0.0, false, 0.0, n), // run-time division by zero gives 0
            ("-x * -y", 2.0, 3.0, false, 6.0, n),
            ("abs(x - y)", 2.0, 5.0, false, 3.0, n),
            ("min(x, y, 4)", 6.0, 5.0, false, 4.0, n),
            ("max(x, y)", -6.0, -5.0, false, -5.0, n),
            ("product(x, y, 0.5)", 4.0, 3.0, false, 6.0, n),
            ("clamp(x, 0, 10)", 12.5, 0.0, false, 10.0, n),
            ("clamp(x, y, 10)", -1.0, 2.0, false, 2.0, n),
            ("band(x, 20, 40)", 30.0, 0.0, false, 1.0, n),
            ("band(x, 20, 40)", 40.5, 0.0, false, 0.0, n),
            ("band(x, 20, 40) * y", 20.0, 3.0, false, 3.0, n), // the gate multiplies a term
            ("if(b, x, y)", 1.0, 2.0, true, 1.0, n),
            ("if(b, x, y)", 1.0, 2.0, false, 2.0, n),
            ("num(b) * 5 + num(!b)", 0.0, 0.0, true, 5.0, n),
            ("episode_step * 10 + steps_in_phase", 0.0, 0.0, false, 73.0, n),
            ("x > 1 && y <= 2", 1.5, 2.0, false, 1.0, t),
            ("x > 1 && y < 2", 1.5, 2.0, false, 0.0, t),
            ("!b || x == y", 3.0, 3.0, true, 1.0, t),
            ("b != (x >= y)", 3.0, 4.0, true, 1.0, t),
            ("if(b, x < 0, true)", 1.0, 0.0, true, 0.0, t),
        ];
        for (text, x, y, b, value, ty) in cases {
            assert_eq!(eval(text, x, y, b), (value, ty), "{text} with x={x} y={y} b={b}");
        }
    }

    #[test]
    fn folds_constants() {
        let signals = signals();
        let mut scope = Scope {
            signals: &signals,
            builtins: 3,
            slots: Vec::new(),
        };
        let (expr, _) = check_text("2 * (3 + 4) - abs(-1) + max(1, 2)", &mut scope).unwrap();
        assert_eq!(expr, Expr::Const(15.0));
        let (expr, _) = check_text("if(true, x, y)", &mut scope).unwrap();
        assert_eq!(expr, Expr::Reg(0));
        // prev/delta/ema of a constant need no state.
        let (expr, _) = check_text("delta(3) + prev(2) + ema(4, 0.5)", &mut scope).unwrap();
        assert_eq!(expr, Expr::Const(6.0));
        assert!(scope.slots.is_empty());
        // Identical stateful calls share one slot.
        check_text("delta(x) + delta(x) * prev(x)", &mut scope).unwrap();
        assert_eq!(scope.slots.len(), 2);
    }

    #[test]
    fn type_errors_and_their_columns() {
        let cases: [(&str, usize, &str); 9] = [
            ("x && b", 0, "type mismatch: `&&` needs a boolean, found a number"),
            ("b + 1", 0, "type mismatch: `+` needs a number, found a boolean"),
            ("!x", 1, "type mismatch: `!` needs a boolean, found a number"),
            ("-b", 1, "type mismatch: `-` needs a number, found a boolean"),
            ("x < b", 4, "type mismatch: `<` needs a number, found a boolean"),
            (
                "x == b",
                5,
                "type mismatch: `==` with a number on the left needs a number, found a boolean",
            ),
            (
                "if(x, 1, 2)",
                3,
                "type mismatch: the condition of `if` needs a boolean, found a number",
            ),
            (
                "num(x)",
                4,
                "type mismatch: `num` needs a boolean, found a number",
            ),
            (
                "delta(b)",
                6,
                "type mismatch: `delta` needs a number, found a boolean",
            ),
        ];
        for (text, offset, message) in cases {
            let e = error(text);
            assert_eq!(
                e.kind,
                ExprErrorKind::Check(CheckErrorKind::TypeMismatch),
                "{text}"
            );
            assert_eq!((e.offset, e.message.as_str()), (offset, message), "{text}");
        }
    }

    #[test]
    fn other_check_errors() {
        let cases: [(&str, CheckErrorKind, usize); 8] = [
            ("z + 1", CheckErrorKind::UnknownSignal, 0),
            ("pow(x, 2)", CheckErrorKind::UnknownFunction, 0),
            ("min(x)", CheckErrorKind::Arity, 0),
            ("abs(x, y)", CheckErrorKind::Arity, 0),
            ("x / (3 - 3)", CheckErrorKind::DivisionByZero, 4),
            ("x * 1e400", CheckErrorKind::NonFiniteConstant, 4),
            ("ema(x, y)", CheckErrorKind::InvalidArgument, 7),
            ("clamp(x, 2, 1)", CheckErrorKind::InvalidArgument, 0),
        ];
        for (text, kind, offset) in cases {
            let e = error(text);
            assert_eq!(
                (e.kind, e.offset),
                (ExprErrorKind::Check(kind), offset),
                "{text}: {}",
                e.message
            );
        }
    }
}
