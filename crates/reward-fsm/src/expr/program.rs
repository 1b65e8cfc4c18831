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

/// One instruction. Binary operations come in three forms (both operands on the stack; the right one
/// a constant; the right one a register) so that each instruction is one dispatch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Op {
    Const(f64),
    Load(u32),
    Neg,
    Not,
    Abs,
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
    AddK(f64),
    SubK(f64),
    MulK(f64),
    DivK(f64),
    MinK(f64),
    MaxK(f64),
    LtK(f64),
    LeK(f64),
    GtK(f64),
    GeK(f64),
    EqK(f64),
    NeK(f64),
    AndK(f64),
    OrK(f64),
    AddR(u32),
    SubR(u32),
    MulR(u32),
    DivR(u32),
    MinR(u32),
    MaxR(u32),
    LtR(u32),
    LeR(u32),
    GtR(u32),
    GeR(u32),
    EqR(u32),
    NeR(u32),
    AndR(u32),
    OrR(u32),
    Clamp,
    Band,
    Select,
}

impl Op {
    /// The instruction for `op` with both operands on the stack.
    pub(crate) fn binary(op: Binary) -> Op {
        match op {
            Binary::Add => Op::Add,
            Binary::Sub => Op::Sub,
            Binary::Mul => Op::Mul,
            Binary::Div => Op::Div,
            Binary::Min => Op::Min,
            Binary::Max => Op::Max,
            Binary::Lt => Op::Lt,
            Binary::Le => Op::Le,
            Binary::Gt => Op::Gt,
            Binary::Ge => Op::Ge,
            Binary::Eq => Op::Eq,
            Binary::Ne => Op::Ne,
            Binary::And => Op::And,
            Binary::Or => Op::Or,
        }
    }

    /// The instruction for `op` with a constant right operand.
    pub(crate) fn binary_const(op: Binary, value: f64) -> Op {
        match op {
            Binary::Add => Op::AddK(value),
            Binary::Sub => Op::SubK(value),
            Binary::Mul => Op::MulK(value),
            Binary::Div => Op::DivK(value),
            Binary::Min => Op::MinK(value),
            Binary::Max => Op::MaxK(value),
            Binary::Lt => Op::LtK(value),
            Binary::Le => Op::LeK(value),
            Binary::Gt => Op::GtK(value),
            Binary::Ge => Op::GeK(value),
            Binary::Eq => Op::EqK(value),
            Binary::Ne => Op::NeK(value),
            Binary::And => Op::AndK(value),
            Binary::Or => Op::OrK(value),
        }
    }

    /// The instruction for `op` with a register right operand.
    pub(crate) fn binary_load(op: Binary, reg: u32) -> Op {
        match op {
            Binary::Add => Op::AddR(reg),
            Binary::Sub => Op::SubR(reg),
            Binary::Mul => Op::MulR(reg),
            Binary::Div => Op::DivR(reg),
            Binary::Min => Op::MinR(reg),
            Binary::Max => Op::MaxR(reg),
            Binary::Lt => Op::LtR(reg),
            Binary::Le => Op::LeR(reg),
            Binary::Gt => Op::GtR(reg),
            Binary::Ge => Op::GeR(reg),
            Binary::Eq => Op::EqR(reg),
            Binary::Ne => Op::NeR(reg),
            Binary::And => Op::AndR(reg),
            Binary::Or => Op::OrR(reg),
        }
    }

    /// The instruction for a unary operation.
    pub(crate) fn unary(op: Unary) -> Op {
        match op {
            Unary::Neg => Op::Neg,
            Unary::Not => Op::Not,
            Unary::Abs => Op::Abs,
        }
    }

    /// The instruction for a ternary operation.
    pub(crate) fn ternary(op: Ternary) -> Op {
        match op {
            Ternary::Clamp => Op::Clamp,
            Ternary::Band => Op::Band,
            Ternary::Select => Op::Select,
        }
    }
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
    #[inline(always)]
    pub(crate) fn eval(&self, regs: &[f64], stack: &mut [f64]) -> f64 {
        match self {
            Program::Const(value) => *value,
            Program::Load(reg) => regs[*reg as usize],
            Program::LoadConst(op, reg, value) => apply_binary(*op, regs[*reg as usize], *value),
            Program::UnaryLoad(op, reg) => apply_unary(*op, regs[*reg as usize]),
            Program::Code { code, .. } => run(code, regs, stack),
        }
    }
}

#[inline(never)]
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
            Op::Neg => stack[sp - 1] = apply_unary(Unary::Neg, stack[sp - 1]),
            Op::Not => stack[sp - 1] = apply_unary(Unary::Not, stack[sp - 1]),
            Op::Abs => stack[sp - 1] = apply_unary(Unary::Abs, stack[sp - 1]),
            Op::Add => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Add, stack[sp - 1], stack[sp]);
            }
            Op::Sub => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Sub, stack[sp - 1], stack[sp]);
            }
            Op::Mul => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Mul, stack[sp - 1], stack[sp]);
            }
            Op::Div => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Div, stack[sp - 1], stack[sp]);
            }
            Op::Min => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Min, stack[sp - 1], stack[sp]);
            }
            Op::Max => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Max, stack[sp - 1], stack[sp]);
            }
            Op::Lt => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Lt, stack[sp - 1], stack[sp]);
            }
            Op::Le => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Le, stack[sp - 1], stack[sp]);
            }
            Op::Gt => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Gt, stack[sp - 1], stack[sp]);
            }
            Op::Ge => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Ge, stack[sp - 1], stack[sp]);
            }
            Op::Eq => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Eq, stack[sp - 1], stack[sp]);
            }
            Op::Ne => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Ne, stack[sp - 1], stack[sp]);
            }
            Op::And => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::And, stack[sp - 1], stack[sp]);
            }
            Op::Or => {
                sp -= 1;
                stack[sp - 1] = apply_binary(Binary::Or, stack[sp - 1], stack[sp]);
            }
            Op::AddK(value) => stack[sp - 1] = apply_binary(Binary::Add, stack[sp - 1], value),
            Op::SubK(value) => stack[sp - 1] = apply_binary(Binary::Sub, stack[sp - 1], value),
            Op::MulK(value) => stack[sp - 1] = apply_binary(Binary::Mul, stack[sp - 1], value),
            Op::DivK(value) => stack[sp - 1] = apply_binary(Binary::Div, stack[sp - 1], value),
            Op::MinK(value) => stack[sp - 1] = apply_binary(Binary::Min, stack[sp - 1], value),
            Op::MaxK(value) => stack[sp - 1] = apply_binary(Binary::Max, stack[sp - 1], value),
            Op::LtK(value) => stack[sp - 1] = apply_binary(Binary::Lt, stack[sp - 1], value),
            Op::LeK(value) => stack[sp - 1] = apply_binary(Binary::Le, stack[sp - 1], value),
            Op::GtK(value) => stack[sp - 1] = apply_binary(Binary::Gt, stack[sp - 1], value),
            Op::GeK(value) => stack[sp - 1] = apply_binary(Binary::Ge, stack[sp - 1], value),
            Op::EqK(value) => stack[sp - 1] = apply_binary(Binary::Eq, stack[sp - 1], value),
            Op::NeK(value) => stack[sp - 1] = apply_binary(Binary::Ne, stack[sp - 1], value),
            Op::AndK(value) => stack[sp - 1] = apply_binary(Binary::And, stack[sp - 1], value),
            Op::OrK(value) => stack[sp - 1] = apply_binary(Binary::Or, stack[sp - 1], value),
            Op::AddR(reg) => stack[sp - 1] = apply_binary(Binary::Add, stack[sp - 1], regs[reg as usize]),
            Op::SubR(reg) => stack[sp - 1] = apply_binary(Binary::Sub, stack[sp - 1], regs[reg as usize]),
            Op::MulR(reg) => stack[sp - 1] = apply_binary(Binary::Mul, stack[sp - 1], regs[reg as usize]),
            Op::DivR(reg) => stack[sp - 1] = apply_binary(Binary::Div, stack[sp - 1], regs[reg as usize]),
            Op::MinR(reg) => stack[sp - 1] = apply_binary(Binary::Min, stack[sp - 1], regs[reg as usize]),
            Op::MaxR(reg) => stack[sp - 1] = apply_binary(Binary::Max, stack[sp - 1], regs[reg as usize]),
            Op::LtR(reg) => stack[sp - 1] = apply_binary(Binary::Lt, stack[sp - 1], regs[reg as usize]),
            Op::LeR(reg) => stack[sp - 1] = apply_binary(Binary::Le, stack[sp - 1], regs[reg as usize]),
            Op::GtR(reg) => stack[sp - 1] = apply_binary(Binary::Gt, stack[sp - 1], regs[reg as usize]),
            Op::GeR(reg) => stack[sp - 1] = apply_binary(Binary::Ge, stack[sp - 1], regs[reg as usize]),
            Op::EqR(reg) => stack[sp - 1] = apply_binary(Binary::Eq, stack[sp - 1], regs[reg as usize]),
            Op::NeR(reg) => stack[sp - 1] = apply_binary(Binary::Ne, stack[sp - 1], regs[reg as usize]),
            Op::AndR(reg) => stack[sp - 1] = apply_binary(Binary::And, stack[sp - 1], regs[reg as usize]),
            Op::OrR(reg) => stack[sp - 1] = apply_binary(Binary::Or, stack[sp - 1], regs[reg as usize]),
            Op::Clamp => {
                sp -= 2;
                stack[sp - 1] = apply_ternary(Ternary::Clamp, stack[sp - 1], stack[sp], stack[sp + 1]);
            }
            Op::Band => {
                sp -= 2;
                stack[sp - 1] = apply_ternary(Ternary::Band, stack[sp - 1], stack[sp], stack[sp + 1]);
            }
            Op::Select => {
                sp -= 2;
                stack[sp - 1] = apply_ternary(Ternary::Select, stack[sp - 1], stack[sp], stack[sp + 1]);
            }
        }
    }
    stack[0]
}
