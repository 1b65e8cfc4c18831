//! The compiled form of an expression: a flat postfix program over a register file, evaluated with a
//! preallocated stack. No allocation, no name lookup, no loops or calls: evaluation time is linear in
//! the program's length.

/// Binary operations (arithmetic, comparisons, logic, min and max).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Binary {
    Add,
    Sub,
    Mul,
    Div,
    Min,
    Max,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

/// Three-operand operations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Ternary {
    /// clamp(x, lo, hi)
    Clamp,
    /// band(x, lo, hi): 1 when lo <= x <= hi.
    Band,
    /// if(c, a, b)
    Select,
}

/// One-operand operations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Unary {
    Neg,
    Not,
    Abs,
}

fn truth(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

/// The semantics of every binary operation, shared by constant folding and evaluation.
#[inline(always)]
pub(crate) fn apply_binary(op: Binary, a: f64, b: f64) -> f64 {
    match op {
        Binary::Add => a + b,
        Binary::Sub => a - b,
        Binary::Mul => a * b,
        // Division by a value that is zero at run time gives 0 (a constant zero divisor is a load error).
        Binary::Div => {
            if b == 0.0 {
                0.0
            } else {
                a / b
            }
        }
        Binary::Min => a.min(b),
        Binary::Max => a.max(b),
        Binary::Lt => truth(a < b),
        Binary::Le => truth(a <= b),
        Binary::Gt => truth(a > b),
        Binary::Ge => truth(a >= b),
        Binary::Eq => truth(a == b),
        Binary::Ne => truth(a != b),
        Binary::And => truth(a != 0.0 && b != 0.0),
        Binary::Or => truth(a != 0.0 || b != 0.0),
    }
}

/// The semantics of every unary operation.
#[inline(always)]
pub(crate) fn apply_unary(op: Unary, a: f64) -> f64 {
    match op {
        Unary::Neg => -a,
        Unary::Not => truth(a == 0.0),
        Unary::Abs => a.abs(),
    }
}

/// The semantics of every ternary operation.
#[inline(always)]
pub(crate) fn apply_ternary(op: Ternary, a: f64, b: f64, c: f64) -> f64 {
    match op {
        // Written without f64::clamp, which panics when lo > hi.
        Ternary::Clamp => a.max(b).min(c),
        Ternary::Band => truth(b <= a && a <= c),
        Ternary::Select => {
            if a != 0.0 {
                b
            } else {
                c
            }
        }
    }
}

/// An operation (the operands are registers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Add,
    Sub,
    Mul,
    Div,
    Min,
    Max,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
    Neg,
    Not,
    Abs,
    Clamp,
    Band,
    Select,
}

impl Kind {
    pub(crate) fn binary(op: Binary) -> Kind {
        match op {
            Binary::Add => Kind::Add,
            Binary::Sub => Kind::Sub,
            Binary::Mul => Kind::Mul,
            Binary::Div => Kind::Div,
            Binary::Min => Kind::Min,
            Binary::Max => Kind::Max,
            Binary::Lt => Kind::Lt,
            Binary::Le => Kind::Le,
            Binary::Gt => Kind::Gt,
            Binary::Ge => Kind::Ge,
            Binary::Eq => Kind::Eq,
            Binary::Ne => Kind::Ne,
            Binary::And => Kind::And,
            Binary::Or => Kind::Or,
        }
    }

    pub(crate) fn unary(op: Unary) -> Kind {
        match op {
            Unary::Neg => Kind::Neg,
            Unary::Not => Kind::Not,
            Unary::Abs => Kind::Abs,
        }
    }

    pub(crate) fn ternary(op: Ternary) -> Kind {
        match op {
            Ternary::Clamp => Kind::Clamp,
            Ternary::Band => Kind::Band,
            Ternary::Select => Kind::Select,
        }
    }
}

/// `regs[dst] = kind(regs[a], regs[b], regs[c])` (unary operations read `a`, binary `a` and `b`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Instr {
    pub(crate) kind: Kind,
    pub(crate) dst: u32,
    pub(crate) a: u32,
    pub(crate) b: u32,
    pub(crate) c: u32,
}

/// A compiled expression. The common one-operation shapes are evaluated without a loop.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Program {
    /// A constant (after folding).
    Const(f64),
    /// One register, read as is.
    Load(u32),
    /// `register <op> constant`, e.g. `red_center > 30`.
    LoadConst(Binary, u32, f64),
    /// `op(register)`, e.g. `!block_in_pusher`.
    UnaryLoad(Unary, u32),
    /// Straight-line code; the value is the last instruction's result.
    Code(Box<[Instr]>),
}

impl Program {
    /// The value of the program. `regs` is the register file; the program writes only its temporaries.
    #[inline(always)]
    pub(crate) fn eval(&self, regs: &mut [f64]) -> f64 {
        match self {
            Program::Const(value) => *value,
            Program::Load(reg) => regs[*reg as usize],
            Program::LoadConst(op, reg, value) => apply_binary(*op, regs[*reg as usize], *value),
            Program::UnaryLoad(op, reg) => apply_unary(*op, regs[*reg as usize]),
            Program::Code(code) => run(code, regs),
        }
    }

    /// Rewrites the placeholder operands of constants and temporaries (see [`super::check::Emitter`]).
    pub(crate) fn resolve(&mut self, resolve: impl Fn(u32) -> u32) {
        if let Program::Code(code) = self {
            resolve_code(code, resolve);
        }
    }
}

/// Rewrites the placeholder operands of `code`.
pub(crate) fn resolve_code(code: &mut [Instr], resolve: impl Fn(u32) -> u32) {
    for instr in code.iter_mut() {
        instr.dst = resolve(instr.dst);
        instr.a = resolve(instr.a);
        instr.b = resolve(instr.b);
        instr.c = resolve(instr.c);
    }
}

/// Runs straight-line code; returns the last result (0 for no code).
#[inline(never)]
pub(crate) fn run(code: &[Instr], regs: &mut [f64]) -> f64 {
    let mut value = 0.0;
    for instr in code {
        let a = regs[instr.a as usize];
        value = match instr.kind {
            Kind::Add => apply_binary(Binary::Add, a, regs[instr.b as usize]),
            Kind::Sub => apply_binary(Binary::Sub, a, regs[instr.b as usize]),
            Kind::Mul => apply_binary(Binary::Mul, a, regs[instr.b as usize]),
            Kind::Div => apply_binary(Binary::Div, a, regs[instr.b as usize]),
            Kind::Min => apply_binary(Binary::Min, a, regs[instr.b as usize]),
            Kind::Max => apply_binary(Binary::Max, a, regs[instr.b as usize]),
            Kind::Lt => apply_binary(Binary::Lt, a, regs[instr.b as usize]),
            Kind::Le => apply_binary(Binary::Le, a, regs[instr.b as usize]),
            Kind::Gt => apply_binary(Binary::Gt, a, regs[instr.b as usize]),
            Kind::Ge => apply_binary(Binary::Ge, a, regs[instr.b as usize]),
            Kind::Eq => apply_binary(Binary::Eq, a, regs[instr.b as usize]),
            Kind::Ne => apply_binary(Binary::Ne, a, regs[instr.b as usize]),
            Kind::And => apply_binary(Binary::And, a, regs[instr.b as usize]),
            Kind::Or => apply_binary(Binary::Or, a, regs[instr.b as usize]),
            Kind::Neg => apply_unary(Unary::Neg, a),
            Kind::Not => apply_unary(Unary::Not, a),
            Kind::Abs => apply_unary(Unary::Abs, a),
            Kind::Clamp => apply_ternary(Ternary::Clamp, a, regs[instr.b as usize], regs[instr.c as usize]),
            Kind::Band => apply_ternary(Ternary::Band, a, regs[instr.b as usize], regs[instr.c as usize]),
            Kind::Select => apply_ternary(Ternary::Select, a, regs[instr.b as usize], regs[instr.c as usize]),
        };
        regs[instr.dst as usize] = value;
    }
    value
}
