//! Syntax tree -> typed, constant-folded tree -> [`Program`]. Names are resolved to registers here, once.

use super::parse::{BinaryOp, Node, NodeKind, UnaryOp};
use super::program::{
    Binary, Instr, Kind, Program, Ternary, Unary, apply_binary, apply_ternary, apply_unary,
};

/// The type of an expression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Type {
    Number,
    Bool,
}

impl Type {
    fn article(self) -> &'static str {
        match self {
            Type::Number => "a number",
            Type::Bool => "a boolean",
        }
    }
}

/// What kind of mistake a [`CheckError`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum CheckErrorKind {
    UnknownSignal,
    UnknownFunction,
    TypeMismatch,
    Arity,
    NonFiniteConstant,
    DivisionByZero,
    InvalidArgument,
}

/// A semantic error at character offset `offset` of the expression.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CheckError {
    pub(crate) kind: CheckErrorKind,
    pub(crate) offset: usize,
    pub(crate) message: String,
}

/// A typed tree after constant folding. Booleans are 0.0 / 1.0.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Expr {
    Const(f64),
    Reg(u32),
    Unary(Unary, Box<Expr>),
    Binary(Binary, Box<Expr>, Box<Expr>),
    Ternary(Ternary, Box<Expr>, Box<Expr>, Box<Expr>),
}

/// A stateful helper call: its value lives in a register that is updated once per step.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum SlotKind {
    Prev,
    Delta,
    /// Exponential moving average with this weight on the new value.
    Ema(f64),
}

/// One stateful helper call site (shared by identical calls).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SlotDef {
    pub(crate) kind: SlotKind,
    pub(crate) arg: Expr,
}

/// Names visible to expressions, and the stateful slots allocated so far.
pub(crate) struct Scope<'a> {
    /// Declared signals, register i = signal i.
    pub(crate) signals: &'a [(String, Type)],
    /// Register of `episode_step`; `steps_in_phase` is the next one, slots follow.
    pub(crate) builtins: u32,
    pub(crate) slots: Vec<SlotDef>,
}

/// The built-in names and their offsets from [`Scope::builtins`].
pub(crate) const BUILTINS: [&str; 2] = ["episode_step", "steps_in_phase"];

const FUNCTIONS: &str = "abs, min, max, product, clamp, band, if, num, prev, delta, ema";

impl Scope<'_> {
    fn slot_base(&self) -> u32 {
        self.builtins + BUILTINS.len() as u32
    }

    fn slot(&mut self, kind: SlotKind, arg: Expr) -> Expr {
        let def = SlotDef { kind, arg };
        let index = match self.slots.iter().position(|s| *s == def) {
            Some(i) => i,
            None => {
                self.slots.push(def);
                self.slots.len() - 1
            }
        };
        Expr::Reg(self.slot_base() + index as u32)
    }

    /// Type-checks and folds `node`.
    pub(crate) fn check(&mut self, node: &Node) -> Result<(Expr, Type), CheckError> {
        let err = |kind, message: String| CheckError {
            kind,
            offset: node.start,
            message,
        };
        match &node.kind {
            NodeKind::Number(value) => {
                if !value.is_finite() {
                    return Err(err(
                        CheckErrorKind::NonFiniteConstant,
                        "the constant is not finite".into(),
                    ));
                }
                Ok((Expr::Const(*value), Type::Number))
            }
            NodeKind::Bool(b) => Ok((Expr::Const(if *b { 1.0 } else { 0.0 }), Type::Bool)),
            NodeKind::Name(name) => {
                if let Some(i) = BUILTINS.iter().position(|b| b == name) {
                    return Ok((Expr::Reg(self.builtins + i as u32), Type::Number));
                }
                match self.signals.iter().position(|(s, _)| s == name) {
                    Some(i) => Ok((Expr::Reg(i as u32), self.signals[i].1)),
                    None => {
                        let known: Vec<&str> = self.signals.iter().map(|(s, _)| s.as_str()).collect();
                        Err(err(
                            CheckErrorKind::UnknownSignal,
                            format!(
                                "unknown signal `{name}` (declared signals: {}; built-ins: {})",
                                if known.is_empty() {
                                    "none".to_string()
                                } else {
                                    known.join(", ")
                                },
                                BUILTINS.join(", ")
                            ),
                        ))
                    }
                }
            }
            NodeKind::Unary(op, operand) => {
                let (inner, ty) = self.check(operand)?;
                let (op, want) = match op {
                    UnaryOp::Neg => (Unary::Neg, Type::Number),
                    UnaryOp::Not => (Unary::Not, Type::Bool),
                };
                let symbol = if want == Type::Number { "-" } else { "!" };
                expect(operand, ty, want, &format!("`{symbol}`"))?;
                Ok((fold_unary(op, inner), want))
            }
            NodeKind::Binary(op, left, right) => self.binary(*op, left, right),
            NodeKind::Call(name, args) => self.call(node, name, args),
        }
    }

    fn binary(&mut self, op: BinaryOp, left: &Node, right: &Node) -> Result<(Expr, Type), CheckError> {
        let (a, ta) = self.check(left)?;
        let (b, tb) = self.check(right)?;
        let what = format!("`{}`", op.symbol());
        let (bin, result) = match op {
            BinaryOp::Add | BinaryOp::Sub | BinaryOp::Mul | BinaryOp::Div => {
                expect(left, ta, Type::Number, &what)?;
                expect(right, tb, Type::Number, &what)?;
                let bin = match op {
                    BinaryOp::Add => Binary::Add,
                    BinaryOp::Sub => Binary::Sub,
                    BinaryOp::Mul => Binary::Mul,
                    _ => Binary::Div,
                };
                (bin, Type::Number)
            }
            BinaryOp::Lt | BinaryOp::Le | BinaryOp::Gt | BinaryOp::Ge => {
                expect(left, ta, Type::Number, &what)?;
                expect(right, tb, Type::Number, &what)?;
                let bin = match op {
                    BinaryOp::Lt => Binary::Lt,
                    BinaryOp::Le => Binary::Le,
                    BinaryOp::Gt => Binary::Gt,
                    _ => Binary::Ge,
                };
                (bin, Type::Bool)
            }
            BinaryOp::Eq | BinaryOp::Ne => {
                expect(
                    right,
                    tb,
                    ta,
                    &format!("{what} with {} on the left", ta.article()),
                )?;
                (
                    if op == BinaryOp::Eq {
                        Binary::Eq
                    } else {
                        Binary::Ne
                    },
                    Type::Bool,
                )
            }
            BinaryOp::And | BinaryOp::Or => {
                expect(left, ta, Type::Bool, &what)?;
                expect(right, tb, Type::Bool, &what)?;
                (
                    if op == BinaryOp::And {
                        Binary::And
                    } else {
                        Binary::Or
                    },
                    Type::Bool,
                )
            }
        };
        if bin == Binary::Div && b == Expr::Const(0.0) {
            return Err(CheckError {
                kind: CheckErrorKind::DivisionByZero,
                offset: right.start,
                message: "division by a constant zero".into(),
            });
        }
        let folded = fold_binary(bin, a, b);
        if let Expr::Const(value) = folded
            && !value.is_finite()
        {
            return Err(CheckError {
                kind: CheckErrorKind::NonFiniteConstant,
                offset: left.start,
                message: "this constant expression is not finite".into(),
            });
        }
        Ok((folded, result))
    }

    fn call(&mut self, node: &Node, name: &str, args: &[Node]) -> Result<(Expr, Type), CheckError> {
        let arity = |n: usize| -> Result<(), CheckError> {
            if args.len() == n {
                Ok(())
            } else {
                Err(CheckError {
                    kind: CheckErrorKind::Arity,
                    offset: node.start,
                    message: format!(
                        "`{name}` takes {n} argument{}, found {}",
                        if n == 1 { "" } else { "s" },
                        args.len()
                    ),
                })
            }
        };
        let at_least_two = || -> Result<(), CheckError> {
            if args.len() >= 2 {
                Ok(())
            } else {
                Err(CheckError {
                    kind: CheckErrorKind::Arity,
                    offset: node.start,
                    message: format!("`{name}` takes two or more arguments, found {}", args.len()),
                })
            }
        };
        let what = format!("`{name}`");
        match name {
            "abs" => {
                arity(1)?;
                let x = self.number(&args[0], &what)?;
                Ok((fold_unary(Unary::Abs, x), Type::Number))
            }
            "min" | "max" | "product" => {
                at_least_two()?;
                let op = match name {
                    "min" => Binary::Min,
                    "max" => Binary::Max,
                    _ => Binary::Mul,
                };
                let mut acc = self.number(&args[0], &what)?;
                for arg in &args[1..] {
                    let x = self.number(arg, &what)?;
                    acc = fold_binary(op, acc, x);
                }
                if let Expr::Const(value) = acc
                    && !value.is_finite()
                {
                    return Err(CheckError {
                        kind: CheckErrorKind::NonFiniteConstant,
                        offset: node.start,
                        message: "this constant expression is not finite".into(),
                    });
                }
                Ok((acc, Type::Number))
            }
            "clamp" | "band" => {
                arity(3)?;
                let x = self.number(&args[0], &what)?;
                let lo = self.number(&args[1], &what)?;
                let hi = self.number(&args[2], &what)?;
                if let (Expr::Const(l), Expr::Const(h)) = (&lo, &hi)
                    && l > h
                {
                    return Err(CheckError {
                        kind: CheckErrorKind::InvalidArgument,
                        offset: node.start,
                        message: format!("`{name}` has its lower bound {l} above its upper bound {h}"),
                    });
                }
                let op = if name == "clamp" {
                    Ternary::Clamp
                } else {
                    Ternary::Band
                };
                Ok((fold_ternary(op, x, lo, hi), Type::Number))
            }
            "if" => {
                arity(3)?;
                let (c, tc) = self.check(&args[0])?;
                expect(&args[0], tc, Type::Bool, "the condition of `if`")?;
                let (a, ta) = self.check(&args[1])?;
                let (b, tb) = self.check(&args[2])?;
                expect(
                    &args[2],
                    tb,
                    ta,
                    &format!(
                        "the `else` branch of `if` (the `then` branch is {})",
                        ta.article()
                    ),
                )?;
                Ok((fold_ternary(Ternary::Select, c, a, b), ta))
            }
            "num" => {
                arity(1)?;
                let (c, tc) = self.check(&args[0])?;
                expect(&args[0], tc, Type::Bool, "`num`")?;
                Ok((c, Type::Number))
            }
            "prev" => {
                arity(1)?;
                let (x, tx) = self.check(&args[0])?;
                Ok((self.stateful(SlotKind::Prev, x), tx))
            }
            "delta" => {
                arity(1)?;
                let x = self.number(&args[0], &what)?;
                Ok((self.stateful(SlotKind::Delta, x), Type::Number))
            }
            "ema" => {
                arity(2)?;
                let x = self.number(&args[0], &what)?;
                let alpha = self.number(&args[1], &what)?;
                match alpha {
                    Expr::Const(a) if a > 0.0 && a <= 1.0 => {
                        Ok((self.stateful(SlotKind::Ema(a), x), Type::Number))
                    }
                    _ => Err(CheckError {
                        kind: CheckErrorKind::InvalidArgument,
                        offset: args[1].start,
                        message: "the smoothing factor of `ema` must be a constant in (0, 1]".into(),
                    }),
                }
            }
            _ => Err(CheckError {
                kind: CheckErrorKind::UnknownFunction,
                offset: node.start,
                message: format!("unknown function `{name}` (functions: {FUNCTIONS})"),
            }),
        }
    }

    fn number(&mut self, node: &Node, what: &str) -> Result<Expr, CheckError> {
        let (x, t) = self.check(node)?;
        expect(node, t, Type::Number, what)?;
        Ok(x)
    }

    /// A stateful call of a constant is the constant itself (prev(c) = c, delta(c) = 0, ema(c) = c).
    fn stateful(&mut self, kind: SlotKind, arg: Expr) -> Expr {
        match (&kind, &arg) {
            (SlotKind::Delta, Expr::Const(_)) => Expr::Const(0.0),
            (_, Expr::Const(c)) => Expr::Const(*c),
            _ => self.slot(kind, arg),
        }
    }
}

fn expect(node: &Node, found: Type, want: Type, context: &str) -> Result<(), CheckError> {
    if found == want {
        return Ok(());
    }
    Err(CheckError {
        kind: CheckErrorKind::TypeMismatch,
        offset: node.start,
        message: format!(
            "type mismatch: {context} needs {}, found {}",
            want.article(),
            found.article()
        ),
    })
}

fn fold_unary(op: Unary, x: Expr) -> Expr {
    match x {
        Expr::Const(a) => Expr::Const(apply_unary(op, a)),
        x => Expr::Unary(op, Box::new(x)),
    }
}

fn fold_binary(op: Binary, a: Expr, b: Expr) -> Expr {
    match (a, b) {
        (Expr::Const(a), Expr::Const(b)) => Expr::Const(apply_binary(op, a, b)),
        // Logic with one constant side (both sides are pure, so dropping one is exact).
        (Expr::Const(c), e) | (e, Expr::Const(c)) if op == Binary::And || op == Binary::Or => {
            match (op, c != 0.0) {
                (Binary::And, false) => Expr::Const(0.0),
                (Binary::Or, true) => Expr::Const(1.0),
                _ => e,
            }
        }
        (a, b) => Expr::Binary(op, Box::new(a), Box::new(b)),
    }
}

fn fold_ternary(op: Ternary, a: Expr, b: Expr, c: Expr) -> Expr {
    match (a, b, c) {
        (Expr::Const(a), Expr::Const(b), Expr::Const(c)) => Expr::Const(apply_ternary(op, a, b, c)),
        (Expr::Const(cond), b, c) if op == Ternary::Select => {
            if cond != 0.0 {
                b
            } else {
                c
            }
        }
        (a, b, c) => Expr::Ternary(op, Box::new(a), Box::new(b), Box::new(c)),
    }
}

/// Operands of constants and temporaries before their registers are known: tagged in the top bits.
const CONST_TAG: u32 = 1 << 30;
const TEMP_TAG: u32 = 2 << 30;
const OUTPUT_TAG: u32 = 3 << 30;
const TAGS: u32 = 3 << 30;

/// Emits programs for a whole machine, sharing one pool of constants and one area of temporaries.
/// After the last program, [`Emitter::finish`] gives the register layout and resolves the operands:
/// inputs, then constants, then block outputs, then temporaries.
#[derive(Debug, Default)]
pub(crate) struct Emitter {
    constants: Vec<f64>,
    temps_in_use: u32,
    temps: u32,
    outputs: u32,
}

/// Where the constants and temporaries are in the register file.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Layout {
    pub(crate) constants: Vec<f64>,
    pub(crate) const_base: usize,
    pub(crate) registers: usize,
}

impl Emitter {
    /// The program of a checked expression.
    pub(crate) fn emit(&mut self, expr: &Expr) -> Program {
        match expr {
            Expr::Const(value) => return Program::Const(*value),
            Expr::Reg(reg) => return Program::Load(*reg),
            Expr::Binary(op, a, b) => {
                if let (Expr::Reg(reg), Expr::Const(value)) = (&**a, &**b) {
                    return Program::LoadConst(*op, *reg, *value);
                }
            }
            Expr::Unary(op, x) => {
                if let Expr::Reg(reg) = **x {
                    return Program::UnaryLoad(*op, reg);
                }
            }
            Expr::Ternary(..) => {}
        }
        let mut code = Vec::new();
        self.temps_in_use = 0;
        self.operand(expr, &mut code);
        Program::Code(code.into_boxed_slice())
    }

    /// One straight-line block computing several expressions; each result lands in a register of its
    /// own (returned in order) that later expressions of the block do not overwrite.
    pub(crate) fn block(&mut self, exprs: &[&Expr]) -> (Box<[Instr]>, Vec<u32>) {
        let mut code = Vec::new();
        let mut results = Vec::with_capacity(exprs.len());
        for expr in exprs {
            self.temps_in_use = 0;
            let mut result = self.operand(expr, &mut code);
            if result & TAGS == TEMP_TAG
                && let Some(last) = code.last_mut()
            {
                // The last instruction produced this temporary: give it an output register instead.
                result = OUTPUT_TAG | self.outputs;
                self.outputs += 1;
                last.dst = result;
            }
            results.push(result);
        }
        (code.into_boxed_slice(), results)
    }

    fn constant(&mut self, value: f64) -> u32 {
        let index = match self.constants.iter().position(|c| c.to_bits() == value.to_bits()) {
            Some(i) => i,
            None => {
                self.constants.push(value);
                self.constants.len() - 1
            }
        };
        CONST_TAG | index as u32
    }

    fn release(&mut self, operand: u32) {
        if operand & TAGS == TEMP_TAG {
            self.temps_in_use -= 1;
        }
    }

    fn temp(&mut self) -> u32 {
        let t = self.temps_in_use;
        self.temps_in_use += 1;
        self.temps = self.temps.max(self.temps_in_use);
        TEMP_TAG | t
    }

    /// Emits the code computing `expr` and returns the operand that holds it. Temporaries are used as a
    /// stack: operands are released (last first) before the result is allocated.
    fn operand(&mut self, expr: &Expr, code: &mut Vec<Instr>) -> u32 {
        let (kind, a, b, c) = match expr {
            Expr::Const(value) => return self.constant(*value),
            Expr::Reg(reg) => return *reg,
            Expr::Unary(op, x) => {
                let a = self.operand(x, code);
                self.release(a);
                (Kind::unary(*op), a, a, a)
            }
            Expr::Binary(op, x, y) => {
                let a = self.operand(x, code);
                let b = self.operand(y, code);
                self.release(b);
                self.release(a);
                (Kind::binary(*op), a, b, b)
            }
            Expr::Ternary(op, x, y, z) => {
                let a = self.operand(x, code);
                let b = self.operand(y, code);
                let c = self.operand(z, code);
                self.release(c);
                self.release(b);
                self.release(a);
                (Kind::ternary(*op), a, b, c)
            }
        };
        let dst = self.temp();
        code.push(Instr { kind, dst, a, b, c });
        dst
    }

    /// The layout, with constants and temporaries placed after the first `inputs` registers; `resolve`
    /// maps a program's placeholder operands to registers.
    pub(crate) fn finish(self, inputs: usize) -> (Layout, impl Fn(u32) -> u32) {
        let const_base = inputs as u32;
        let output_base = const_base + self.constants.len() as u32;
        let temp_base = output_base + self.outputs;
        let layout = Layout {
            registers: temp_base as usize + self.temps as usize,
            const_base: const_base as usize,
            constants: self.constants,
        };
        let resolve = move |operand: u32| match operand & TAGS {
            CONST_TAG => const_base + (operand & !TAGS),
            TEMP_TAG => temp_base + (operand & !TAGS),
            OUTPUT_TAG => output_base + (operand & !TAGS),
            _ => operand,
        };
        (layout, resolve)
    }
}
