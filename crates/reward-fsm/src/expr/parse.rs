//! Expression text -> syntax tree. A hand-written recursive-descent parser with a nesting limit, so no
//! input can overflow the stack.

/// How deeply parentheses, unary operators and calls may nest.
const MAX_DEPTH: usize = 64;

/// The longest expression accepted, in characters (bounds the depth of operator chains too).
pub(crate) const MAX_LEN: usize = 1000;

/// A syntax error: the character offset (0-based) inside the expression and what is wrong there.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SyntaxError {
    pub(crate) offset: usize,
    pub(crate) message: String,
}

/// Binary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BinaryOp {
    Add,
    Sub,
    Mul,
    Div,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

impl BinaryOp {
    pub(crate) fn symbol(self) -> &'static str {
        match self {
            BinaryOp::Add => "+",
            BinaryOp::Sub => "-",
            BinaryOp::Mul => "*",
            BinaryOp::Div => "/",
            BinaryOp::Lt => "<",
            BinaryOp::Le => "<=",
            BinaryOp::Gt => ">",
            BinaryOp::Ge => ">=",
            BinaryOp::Eq => "==",
            BinaryOp::Ne => "!=",
            BinaryOp::And => "&&",
            BinaryOp::Or => "||",
        }
    }
}

/// Unary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum UnaryOp {
    Neg,
    Not,
}

/// A node of the syntax tree; `start..end` are character offsets into the expression.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Node {
    pub(crate) kind: NodeKind,
    pub(crate) start: usize,
    pub(crate) end: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) enum NodeKind {
    Number(f64),
    Bool(bool),
    Name(String),
    Call(String, Vec<Node>),
    Unary(UnaryOp, Box<Node>),
    Binary(BinaryOp, Box<Node>, Box<Node>),
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Number(f64),
    Name(String),
    LParen,
    RParen,
    Comma,
    Op(&'static str),
    End,
}

fn describe(token: &Token) -> String {
    match token {
        Token::Number(x) => format!("number {x}"),
        Token::Name(name) => format!("`{name}`"),
        Token::LParen => "`(`".into(),
        Token::RParen => "`)`".into(),
        Token::Comma => "`,`".into(),
        Token::Op(op) => format!("`{op}`"),
        Token::End => "the end of the expression".into(),
    }
}

fn tokenize(text: &str) -> Result<Vec<(Token, usize, usize)>, SyntaxError> {
    let chars: Vec<char> = text.chars().collect();
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let start = i;
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        if c.is_ascii_digit() || (c == '.' && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit())) {
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    i = j;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let literal: String = chars[start..i].iter().collect();
            let value = literal.parse::<f64>().map_err(|_| SyntaxError {
                offset: start,
                message: format!("malformed number `{literal}`"),
            })?;
            tokens.push((Token::Number(value), start, i));
            continue;
        }
        if c.is_ascii_alphabetic() || c == '_' {
            while i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            tokens.push((Token::Name(chars[start..i].iter().collect()), start, i));
            continue;
        }
        let next = chars.get(i + 1).copied();
        let (token, len) = match (c, next) {
            ('(', _) => (Token::LParen, 1),
            (')', _) => (Token::RParen, 1),
            (',', _) => (Token::Comma, 1),
            ('&', Some('&')) => (Token::Op("&&"), 2),
            ('|', Some('|')) => (Token::Op("||"), 2),
            ('<', Some('=')) => (Token::Op("<="), 2),
            ('>', Some('=')) => (Token::Op(">="), 2),
            ('=', Some('=')) => (Token::Op("=="), 2),
            ('!', Some('=')) => (Token::Op("!="), 2),
            ('<', _) => (Token::Op("<"), 1),
            ('>', _) => (Token::Op(">"), 1),
            ('!', _) => (Token::Op("!"), 1),
            ('+', _) => (Token::Op("+"), 1),
            ('-', _) => (Token::Op("-"), 1),
            ('*', _) => (Token::Op("*"), 1),
            ('/', _) => (Token::Op("/"), 1),
            ('&', _) | ('|', _) => {
                return Err(SyntaxError {
                    offset: start,
                    message: format!("unexpected `{c}` (did you mean `{c}{c}`?)"),
                });
            }
            ('=', _) => {
                return Err(SyntaxError {
                    offset: start,
                    message: "unexpected `=` (did you mean `==`?)".into(),
                });
            }
            _ => {
                return Err(SyntaxError {
                    offset: start,
                    message: format!("unexpected character `{c}`"),
                });
            }
        };
        tokens.push((token, start, start + len));
        i += len;
    }
    tokens.push((Token::End, chars.len(), chars.len()));
    Ok(tokens)
}

struct Parser {
    tokens: Vec<(Token, usize, usize)>,
    at: usize,
    depth: usize,
}

/// Parses one expression.
pub(crate) fn parse(text: &str) -> Result<Node, SyntaxError> {
    if text.chars().count() > MAX_LEN {
        return Err(SyntaxError {
            offset: MAX_LEN,
            message: format!("expression longer than {MAX_LEN} characters"),
        });
    }
    let tokens = tokenize(text)?;
    let mut parser = Parser {
        tokens,
        at: 0,
        depth: 0,
    };
    if parser.peek() == &Token::End {
        return Err(SyntaxError {
            offset: 0,
            message: "empty expression".into(),
        });
    }
    let node = parser.or()?;
    match parser.peek() {
        Token::End => Ok(node),
        other => Err(SyntaxError {
            offset: parser.offset(),
            message: format!(
                "expected an operator or the end of the expression, found {}",
                describe(other)
            ),
        }),
    }
}

impl Parser {
    fn peek(&self) -> &Token {
        self.tokens.get(self.at).map_or(&Token::End, |t| &t.0)
    }
    fn offset(&self) -> usize {
        self.tokens.get(self.at).map_or(0, |t| t.1)
    }
    fn end_of_previous(&self) -> usize {
        self.at
            .checked_sub(1)
            .and_then(|i| self.tokens.get(i))
            .map_or(0, |t| t.2)
    }
    fn bump(&mut self) {
        self.at += 1;
    }
    fn op_is(&self, op: &str) -> bool {
        matches!(self.peek(), Token::Op(o) if *o == op)
    }

    fn enter(&mut self) -> Result<(), SyntaxError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(SyntaxError {
                offset: self.offset(),
                message: format!("expression nested more than {MAX_DEPTH} deep"),
            });
        }
        Ok(())
    }

    fn binary_level(
        &mut self,
        ops: &[(&str, BinaryOp)],
        next: fn(&mut Self) -> Result<Node, SyntaxError>,
    ) -> Result<Node, SyntaxError> {
        let mut left = next(self)?;
        'outer: loop {
            for (symbol, op) in ops {
                if self.op_is(symbol) {
                    self.bump();
                    let right = next(self)?;
                    let (start, end) = (left.start, right.end);
                    left = Node {
                        kind: NodeKind::Binary(*op, Box::new(left), Box::new(right)),
                        start,
                        end,
                    };
                    continue 'outer;
                }
            }
            return Ok(left);
        }
    }

    fn or(&mut self) -> Result<Node, SyntaxError> {
        self.binary_level(&[("||", BinaryOp::Or)], Self::and)
    }
    fn and(&mut self) -> Result<Node, SyntaxError> {
        self.binary_level(&[("&&", BinaryOp::And)], Self::comparison)
    }
    fn comparison(&mut self) -> Result<Node, SyntaxError> {
        const OPS: [(&str, BinaryOp); 6] = [
            ("<=", BinaryOp::Le),
            (">=", BinaryOp::Ge),
            ("<", BinaryOp::Lt),
            (">", BinaryOp::Gt),
            ("==", BinaryOp::Eq),
            ("!=", BinaryOp::Ne),
        ];
        let left = self.sum()?;
        for (symbol, op) in OPS {
            if self.op_is(symbol) {
                self.bump();
                let right = self.sum()?;
                if let Some((again, _)) = OPS.iter().find(|(s, _)| self.op_is(s)) {
                    return Err(SyntaxError {
                        offset: self.offset(),
                        message: format!(
                            "comparisons do not chain: put parentheses around one side of `{again}`"
                        ),
                    });
                }
                let (start, end) = (left.start, right.end);
                return Ok(Node {
                    kind: NodeKind::Binary(op, Box::new(left), Box::new(right)),
                    start,
                    end,
                });
            }
        }
        Ok(left)
    }
    fn sum(&mut self) -> Result<Node, SyntaxError> {
        self.binary_level(&[("+", BinaryOp::Add), ("-", BinaryOp::Sub)], Self::product)
    }
    fn product(&mut self) -> Result<Node, SyntaxError> {
        self.binary_level(&[("*", BinaryOp::Mul), ("/", BinaryOp::Div)], Self::unary)
    }

    fn unary(&mut self) -> Result<Node, SyntaxError> {
        let op = if self.op_is("-") {
            UnaryOp::Neg
        } else if self.op_is("!") {
            UnaryOp::Not
        } else {
            return self.primary();
        };
        let start = self.offset();
        self.bump();
        self.enter()?;
        let operand = self.unary()?;
        self.depth -= 1;
        let end = operand.end;
        Ok(Node {
            kind: NodeKind::Unary(op, Box::new(operand)),
            start,
            end,
        })
    }

    fn primary(&mut self) -> Result<Node, SyntaxError> {
        let (token, start, end) = self.tokens.get(self.at).cloned().unwrap_or((Token::End, 0, 0));
        match token {
            Token::Number(value) => {
                self.bump();
                Ok(Node {
                    kind: NodeKind::Number(value),
                    start,
                    end,
                })
            }
            Token::Name(name) => {
                self.bump();
                if self.peek() != &Token::LParen {
                    let kind = match name.as_str() {
                        "true" => NodeKind::Bool(true),
                        "false" => NodeKind::Bool(false),
                        _ => NodeKind::Name(name),
                    };
                    return Ok(Node { kind, start, end });
                }
                self.bump();
                self.enter()?;
                let mut args = vec![self.or()?];
                while self.peek() == &Token::Comma {
                    self.bump();
                    args.push(self.or()?);
                }
                self.depth -= 1;
                self.expect_close(start)?;
                Ok(Node {
                    kind: NodeKind::Call(name, args),
                    start,
                    end: self.end_of_previous(),
                })
            }
            Token::LParen => {
                self.bump();
                self.enter()?;
                let mut inner = self.or()?;
                self.depth -= 1;
                self.expect_close(start)?;
                inner.start = start;
                inner.end = self.end_of_previous();
                Ok(inner)
            }
            other => Err(SyntaxError {
                offset: start,
                message: format!("expected a number, a name or `(`, found {}", describe(&other)),
            }),
        }
    }

    fn expect_close(&mut self, opened_at: usize) -> Result<(), SyntaxError> {
        match self.peek() {
            Token::RParen => {
                self.bump();
                Ok(())
            }
            other => Err(SyntaxError {
                offset: self.offset(),
                message: format!(
                    "expected `)` to close the `(` at column {}, found {}",
                    opened_at + 1,
                    describe(other)
                ),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(node: &Node) -> String {
        match &node.kind {
            NodeKind::Number(x) => format!("{x}"),
            NodeKind::Bool(b) => format!("{b}"),
            NodeKind::Name(n) => n.clone(),
            NodeKind::Call(f, args) => {
                format!("{f}({})", args.iter().map(shape).collect::<Vec<_>>().join(", "))
            }
            NodeKind::Unary(UnaryOp::Neg, x) => format!("(-{})", shape(x)),
            NodeKind::Unary(UnaryOp::Not, x) => format!("(!{})", shape(x)),
            NodeKind::Binary(op, a, b) => format!("({} {} {})", shape(a), op.symbol(), shape(b)),
        }
    }

    #[test]
    fn precedence_and_associativity() {
        let cases = [
            ("1 + 2 * 3", "(1 + (2 * 3))"),
            ("1 - 2 - 3", "((1 - 2) - 3)"),
            ("8 / 4 / 2", "((8 / 4) / 2)"),
            ("-a * b", "((-a) * b)"),
            ("a < 1 && !b || c >= 2.5e1", "(((a < 1) && (!b)) || (c >= 25))"),
            ("min(a, b + 1, .5)", "min(a, (b + 1), 0.5)"),
            ("(a + b) * c", "((a + b) * c)"),
            ("true != false", "(true != false)"),
        ];
        for (text, expected) in cases {
            assert_eq!(shape(&parse(text).unwrap()), expected, "{text}");
        }
    }

    #[test]
    fn spans_are_character_offsets() {
        let node = parse("abs(x) + 10").unwrap();
        assert_eq!((node.start, node.end), (0, 11));
        let NodeKind::Binary(_, left, right) = node.kind else {
            panic!()
        };
        assert_eq!((left.start, left.end), (0, 6));
        assert_eq!((right.start, right.end), (9, 11));
    }

    #[test]
    fn errors_point_at_the_offending_character() {
        let cases = [
            ("", 0, "empty expression"),
            (
                "a +",
                3,
                "expected a number, a name or `(`, found the end of the expression",
            ),
            (
                "abs(x",
                5,
                "expected `)` to close the `(` at column 1, found the end of the expression",
            ),
            ("a & b", 2, "unexpected `&` (did you mean `&&`?)"),
            ("a = 1", 2, "unexpected `=` (did you mean `==`?)"),
            ("a # b", 2, "unexpected character `#`"),
            (
                "1 < a < 2",
                6,
                "comparisons do not chain: put parentheses around one side of `<`",
            ),
            (
                "a b",
                2,
                "expected an operator or the end of the expression, found `b`",
            ),
            ("1.2.3", 0, "malformed number `1.2.3`"),
        ];
        for (text, offset, message) in cases {
            assert_eq!(
                parse(text),
                Err(SyntaxError {
                    offset,
                    message: message.into()
                }),
                "{text}"
            );
        }
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_stack_overflow() {
        let text = format!("{}1{}", "(".repeat(200), ")".repeat(200));
        assert_eq!(
            parse(&text).unwrap_err().message,
            "expression nested more than 64 deep"
        );
        let text = format!("{}x", "-".repeat(500));
        assert!(parse(&text).is_err());
    }
}
