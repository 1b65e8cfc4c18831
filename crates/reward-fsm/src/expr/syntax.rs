//! The public syntax tree of an expression, for tools that carry a machine's guards to another language
//! (robobo-lab's policy bundle evaluates them in Python).

use super::parse::{self, BinaryOp, Node, NodeKind, UnaryOp};

/// An expression as its text writes it: parsed, but with names not yet resolved, types not checked and
/// constants not folded. Every guard, term and condition of a loaded [`crate::Machine`] parses; see
/// [`crate::file_format`] for what the operators and functions mean.
///
/// ```
/// use reward_fsm::Expression;
///
/// let tree = Expression::parse("red_center > 20 && !red_bottom").unwrap();
/// let Expression::Binary { op: "&&", left, .. } = &tree else { panic!("{tree:?}") };
/// assert_eq!(left.names(), ["red_center"]);
/// assert_eq!(tree.names(), ["red_center", "red_bottom"]);
/// ```
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Expression {
    /// A number literal.
    Number(f64),
    /// `true` or `false`.
    Bool(bool),
    /// A name: a signal, or the counter `episode_step` or `steps_in_phase`.
    Name(String),
    /// A function call, e.g. `max(a, b, c)` or `delta(x)`.
    Call {
        /// The function's name.
        function: String,
        /// Its arguments, in order.
        args: Vec<Expression>,
    },
    /// `-x` (`op` is `"-"`) or `!x` (`op` is `"!"`).
    Unary {
        /// `"-"` or `"!"`.
        op: &'static str,
        /// The operand.
        operand: Box<Expression>,
    },
    /// `left op right`, `op` one of `+ - * / < <= > >= == != && ||`.
    Binary {
        /// The operator's symbol.
        op: &'static str,
        /// The left operand.
        left: Box<Expression>,
        /// The right operand.
        right: Box<Expression>,
    },
}

/// Why an expression's text does not parse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("character {offset} of the expression: {message}")]
#[non_exhaustive]
pub struct ExpressionSyntaxError {
    /// The character offset (0-based) in the text where the error is.
    pub offset: usize,
    /// What is wrong there.
    pub message: String,
}

impl Expression {
    /// Parses an expression's text (a guard's `when`, a term's `expr`).
    ///
    /// # Errors
    /// The text is not an expression of the language, or longer than its 1,000 characters.
    pub fn parse(text: &str) -> Result<Expression, ExpressionSyntaxError> {
        parse::parse(text)
            .map(|node| from_node(&node))
            .map_err(|e| ExpressionSyntaxError {
                offset: e.offset,
                message: e.message,
            })
    }

    /// The names the expression reads, each once, in the order they first appear.
    pub fn names(&self) -> Vec<&str> {
        let mut names = Vec::new();
        self.collect_names(&mut names);
        names
    }

    fn collect_names<'a>(&'a self, names: &mut Vec<&'a str>) {
        match self {
            Expression::Number(_) | Expression::Bool(_) => {}
            Expression::Name(name) => {
                if !names.contains(&name.as_str()) {
                    names.push(name);
                }
            }
            Expression::Call { args, .. } => args.iter().for_each(|a| a.collect_names(names)),
            Expression::Unary { operand, .. } => operand.collect_names(names),
            Expression::Binary { left, right, .. } => {
                left.collect_names(names);
                right.collect_names(names);
            }
        }
    }
}

fn from_node(node: &Node) -> Expression {
    match &node.kind {
        NodeKind::Number(x) => Expression::Number(*x),
        NodeKind::Bool(b) => Expression::Bool(*b),
        NodeKind::Name(name) => Expression::Name(name.clone()),
        NodeKind::Call(function, args) => Expression::Call {
            function: function.clone(),
            args: args.iter().map(from_node).collect(),
        },
        NodeKind::Unary(op, operand) => Expression::Unary {
            op: match op {
                UnaryOp::Neg => "-",
                UnaryOp::Not => "!",
            },
            operand: Box::new(from_node(operand)),
        },
        NodeKind::Binary(op, left, right) => Expression::Binary {
            op: BinaryOp::symbol(*op),
            left: Box::new(from_node(left)),
            right: Box::new(from_node(right)),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn precedence_and_calls_give_the_tree_the_text_means() {
        let tree = Expression::parse("a + b * 2 < max(c, -d) || !e").unwrap();
        let name = |n: &str| Box::new(Expression::Name(n.into()));
        let expected = Expression::Binary {
            op: "||",
            left: Box::new(Expression::Binary {
                op: "<",
                left: Box::new(Expression::Binary {
                    op: "+",
                    left: name("a"),
                    right: Box::new(Expression::Binary {
                        op: "*",
                        left: name("b"),
                        right: Box::new(Expression::Number(2.0)),
                    }),
                }),
                right: Box::new(Expression::Call {
                    function: "max".into(),
                    args: vec![
                        Expression::Name("c".into()),
                        Expression::Unary {
                            op: "-",
                            operand: name("d"),
                        },
                    ],
                }),
            }),
            right: Box::new(Expression::Unary {
                op: "!",
                operand: name("e"),
            }),
        };
        assert_eq!(tree, expected);
        assert_eq!(tree.names(), ["a", "b", "c", "d", "e"]);
    }

    #[test]
    fn a_syntax_error_names_its_offset() {
        let error = Expression::parse("a + (b").unwrap_err();
        assert_eq!(error.offset, 6, "{error}");
        assert!(
            error.to_string().starts_with("character 6 of the expression: "),
            "{error}"
        );
    }
}
