//! Positions in a RON source: where each string literal starts, and how an offset inside a literal's
//! decoded text maps back to a line and column of the file.
//!
//! serde does not tell a `Deserialize` impl where it is in the file, but RON deserializes in document
//! order. Every string of the machine format is a [`crate::spec::Text`], which takes a sequence number
//! as it is read; the n-th `Text` read is the n-th string literal found by [`string_literals`].

pub(crate) use ron_locate::{Position, first_token, position_of};

/// One string literal of the source.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Literal {
    /// Byte offset of the literal's first character (the quote, or the `r`/`b` prefix).
    start: usize,
    /// Byte offset of the first character of the content.
    content: usize,
    /// Raw strings (`r"..."`, `r#"..."#`) have no escapes.
    raw: bool,
}

/// Every string literal of `src`, in document order. Comments and char literals are skipped.
pub(crate) fn string_literals(src: &str) -> Vec<Literal> {
    let bytes = src.as_bytes();
    let mut literals = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let b = bytes[i];
        if let Some(after) = ron_locate::skip_comment(bytes, i) {
            i = after;
        } else if b == b'"' {
            literals.push(Literal {
                start: i,
                content: i + 1,
                raw: false,
            });
            i = skip_escaped(bytes, i + 1, b'"');
        } else if b == b'\'' {
            i = skip_escaped(bytes, i + 1, b'\'');
        } else if b.is_ascii_alphabetic() || b == b'_' {
            let ident_start = i;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            let ident = &bytes[ident_start..i];
            let prefix_raw = ident == b"r" || ident == b"br";
            let prefix_byte = ident == b"b";
            if prefix_raw && matches!(bytes.get(i), Some(b'"') | Some(b'#')) {
                let mut hashes = 0;
                while bytes.get(i) == Some(&b'#') {
                    hashes += 1;
                    i += 1;
                }
                if bytes.get(i) == Some(&b'"') {
                    literals.push(Literal {
                        start: ident_start,
                        content: i + 1,
                        raw: true,
                    });
                    i = skip_raw(bytes, i + 1, hashes);
                }
            } else if prefix_byte && bytes.get(i) == Some(&b'"') {
                literals.push(Literal {
                    start: ident_start,
                    content: i + 1,
                    raw: false,
                });
                i = skip_escaped(bytes, i + 1, b'"');
            }
        } else {
            i += 1;
        }
    }
    literals
}

fn skip_escaped(bytes: &[u8], mut i: usize, quote: u8) -> usize {
    while i < bytes.len() {
        match bytes[i] {
            b'\\' => i += 2,
            c if c == quote => return i + 1,
            _ => i += 1,
        }
    }
    i
}

fn skip_raw(bytes: &[u8], mut i: usize, hashes: usize) -> usize {
    while i < bytes.len() {
        if bytes[i] == b'"' && bytes[i + 1..].iter().take(hashes).filter(|&&c| c == b'#').count() == hashes {
            return i + 1 + hashes;
        }
        i += 1;
    }
    i
}

impl Literal {
    /// Where the literal starts.
    pub(crate) fn position(&self, src: &str) -> Position {
        position_of(src, self.start)
    }

    /// Where the `chars`-th character (0-based) of the literal's decoded text is in the source.
    pub(crate) fn position_inside(&self, src: &str, chars: usize) -> Position {
        let rest = src.get(self.content..).unwrap_or("");
        let mut decoded = 0;
        let mut iter = rest.char_indices().peekable();
        while let Some((at, c)) = iter.next() {
            if decoded == chars {
                return position_of(src, self.content + at);
            }
            if c == '"' && !self.raw {
                break;
            }
            if c == '\\' && !self.raw {
                match iter.next() {
                    Some((_, 'x')) => {
                        iter.next();
                        iter.next();
                    }
                    Some((_, 'u')) => {
                        for (_, u) in iter.by_ref() {
                            if u == '}' {
                                break;
                            }
                        }
                    }
                    _ => {}
                }
            }
            decoded += 1;
        }
        position_of(src, self.content + rest.len())
    }
}

/// The text of a machine file read as bytes: plain UTF-8, without a byte-order mark. Anything else is an
/// [`ErrorKind::Encoding`](crate::ErrorKind::Encoding) error at the line and column of the first bad byte
/// (columns count the characters before it).
pub(crate) fn decode<'b>(bytes: &'b [u8], origin: &str) -> Result<&'b str, crate::Error> {
    const BOM: &[u8] = b"\xEF\xBB\xBF";
    if bytes.starts_with(BOM) {
        return Err(crate::Error::new(
            crate::ErrorKind::Encoding,
            origin,
            Some(Position { line: 1, column: 1 }),
            None,
            "the file starts with a byte-order mark (U+FEFF): save it as UTF-8 without one",
        ));
    }
    std::str::from_utf8(bytes).map_err(|e| {
        let valid = &bytes[..e.valid_up_to()];
        // The prefix is valid UTF-8 by construction; an empty one only if it were not.
        let prefix = std::str::from_utf8(valid).unwrap_or_default();
        crate::Error::new(
            crate::ErrorKind::Encoding,
            origin,
            Some(position_of(prefix, prefix.len())),
            None,
            format!(
                "not UTF-8: byte 0x{:02X} cannot start or continue a character here (a Latin-1 or \
                 Windows-1252 file?): save the file as UTF-8",
                bytes[e.valid_up_to()]
            ),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_literals_and_skips_comments() {
        let src = "A( // \"not this\"\n  x: \"one\", /* \"nor /* nested */ this\" */ y: r#\"two\"#, z: 'c', w: \"a\\\"b\")";
        let lits = string_literals(src);
        assert_eq!(lits.len(), 3);
        assert_eq!(lits[0].position(src), Position { line: 2, column: 6 });
        assert!(lits[1].raw);
        assert_eq!(&src[lits[1].content..lits[1].content + 3], "two");
        assert_eq!(&src[lits[2].content..lits[2].content + 4], "a\\\"b");
    }

    #[test]
    fn maps_decoded_offsets_through_escapes() {
        let src = "x: \"a\\tb c\"";
        let lit = string_literals(src)[0];
        // decoded text is "a<TAB>b c": char 2 ('b') is at source column 8 (after the two-character escape).
        assert_eq!(lit.position_inside(src, 0), Position { line: 1, column: 5 });
        assert_eq!(lit.position_inside(src, 2), Position { line: 1, column: 8 });
    }
}
