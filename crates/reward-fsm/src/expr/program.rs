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

/// One instruction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Op {
    Const(f64),
    Load(u32),
    Unary(Unary),
    Binary(Binary),
    /// `top = top <op> constant`
    BinaryConst(Binary, f64),
    /// `top = top <op> register`
    BinaryLoad(Binary, u32),
    Ternary(Ternary),
}

/// A compiled expression.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Program {
    /// A constant (after folding).
    Const(f64),
    /// One register, read as is.
    Load(u32),
    /// A postfix program; `depth` is the stack it needs.
    Code { code: Box<[Op]>, depth: usize },
}

impl Program {
    /// The stack this program needs.
    pub(crate) fn depth(&self) -> usize {
        match self {
            Program::Code { depth, .. } => *depth,
            _ => 0,
        }
    }

    /// The value of the program on `regs`. `stack` must hold at least [`Program::depth`] values.
    #[inline]
    pub(crate) fn eval(&self, regs: &[f64], stack: &mut [f64]) -> f64 {
        match self {
            Program::Const(value) => *value,
            Program::Load(reg) => regs[*reg as usize],
            Program::Code { code, .. } => run(code, regs, stack),
        }
    }
}

#[inline]
fn run(code: &[Op], regs: &[f64], stack: &mut [f64]) -> f64 {
    let mut sp = 0usize;
    for op in code {
        match *op {
            Op::Const(value) => {
                stack[sp] = value;
                sp += 1;
            }
            Op::Load(reg) => {
                stack[sp] = regs[reg as usize];
                sp += 1;
            }
            Op::Unary(op) => stack[sp - 1] = apply_unary(op, stack[sp - 1]),
            Op::Binary(op) => {
                sp -= 1;
                stack[sp - 1] = apply_binary(op, stack[sp - 1], stack[sp]);
            }
            Op::BinaryConst(op, value) => stack[sp - 1] = apply_binary(op, stack[sp - 1], value),
            Op::BinaryLoad(op, reg) => stack[sp - 1] = apply_binary(op, stack[sp - 1], regs[reg as usize]),
            Op::Ternary(op) => {
                sp -= 2;
                stack[sp - 1] = apply_ternary(op, stack[sp - 1], stack[sp], stack[sp + 1]);
            }
        }
    }
    stack[0]
}
