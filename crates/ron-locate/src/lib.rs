//! Where a value of a RON file is, for errors that name `file:line:column`.
//!
//! serde does not tell a `Deserialize` impl where in the file it is, and ron's spans cover only its own
//! syntax errors. A loader that finds a bad value after deserializing knows the value's field path
//! (`camera.width`, `epsilon.decay.steps`, `conv_layers[1].stride`, `episodes."collect"`); this crate
//! finds that path's key and value in the source text. It is the one locator of the task, agent and
//! preset loaders (robobo-sim, agent and the runner), which otherwise share nothing; reward-fsm, which maps
//! string literals by their order, skips comments with its [`skip_comment`]. Dependency-free, so the
//! three libraries still do not depend on each other.
//!
//! ```
//! use ron_locate::{Position, key, value};
//!
//! let src = "(\n  camera: (\n    // width: 1\n    width:  0,\n  ),\n)";
//! assert_eq!(key(src, "camera.width"), Position { line: 4, column: 5 });
//! assert_eq!(value(src, "camera.width"), Position { line: 4, column: 13 });
//! ```
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

use std::fmt;
use std::path::Path;

/// The README's example, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

/// A 1-based line and column (columns count characters, as ron's own errors do).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Position {
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// Line and column of byte offset `offset` of `src` (clamped to the end, and back to a character
/// boundary).
pub fn position_of(src: &str, offset: usize) -> Position {
    let mut offset = offset.min(src.len());
    while !src.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &src[..offset];
    let line = 1 + before.bytes().filter(|&b| b == b'\n').count();
    let line_start = before.rfind('\n').map_or(0, |n| n + 1);
    let column = 1 + before[line_start..].chars().count();
    Position { line, column }
}

/// Where the key of `path`'s last segment is: `name` in `name: value`, after the keys of the earlier
/// segments. Segments are separated by `.`; a segment `name[i]` means the `i`-th (0-based) element of a
/// list of structs, found as the `i + 1`-th occurrence of the next segment's key after `name` (so it
/// needs a next segment); a quoted segment `"key"` is a string key of a map. When a segment cannot be
/// found (the field was left at its default) the deepest segment found stands for it, and the file's
/// first token when none is.
pub fn key(src: &str, path: &str) -> Position {
    match find_path(src, path) {
        Found::Key { at, .. } => position_of(src, at),
        Found::Nothing => first_token(src),
    }
}

/// Where the value of `path` is: the first character after its key's `:` that is neither whitespace nor
/// a comment. Falls back like [`key`].
pub fn value(src: &str, path: &str) -> Position {
    match find_path(src, path) {
        Found::Key { value, .. } => position_of(src, value),
        Found::Nothing => first_token(src),
    }
}

/// Where the first thing that is not whitespace or a comment is (the start of the top-level value).
pub fn first_token(src: &str) -> Position {
    position_of(src, skip_trivia(src.as_bytes(), 0))
}

/// A file that could not be read as text; see [`read_to_string`].
#[derive(Debug)]
pub enum ReadError {
    /// The operating system's error.
    Io(std::io::Error),
    /// The file is not UTF-8: where its first invalid byte is.
    NotUtf8(Position),
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReadError::Io(e) => write!(f, "cannot read: {e}"),
            ReadError::NotUtf8(_) => write!(f, "not UTF-8 text (save the file as UTF-8)"),
        }
    }
}

impl std::error::Error for ReadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ReadError::Io(e) => Some(e),
            ReadError::NotUtf8(_) => None,
        }
    }
}

/// Reads `path` as UTF-8 text. Unlike [`std::fs::read_to_string`], a file that is not UTF-8 is a
/// [`ReadError::NotUtf8`] with the line and column of its first invalid byte (counted in the valid
/// text before it).
pub fn read_to_string(path: impl AsRef<Path>) -> Result<String, ReadError> {
    let bytes = std::fs::read(path).map_err(ReadError::Io)?;
    from_utf8(bytes).map_err(ReadError::NotUtf8)
}

/// `bytes` as a `String`, or the position of the first invalid byte.
pub fn from_utf8(bytes: Vec<u8>) -> Result<String, Position> {
    String::from_utf8(bytes).map_err(|e| {
        let valid = e.utf8_error().valid_up_to();
        let bytes = e.into_bytes();
        // The prefix before the first invalid byte is valid by definition.
        let text = String::from_utf8_lossy(&bytes[..valid]);
        position_of(&text, valid)
    })
}

enum Found {
    /// The byte offsets of the deepest key found and of its value.
    Key {
        at: usize,
        value: usize,
    },
    Nothing,
}

fn find_path(src: &str, path: &str) -> Found {
    let mut found = Found::Nothing;
    let mut from = 0;
    // How many occurrences of the next key to skip (the index of the previous `name[i]` segment).
    let mut skip = 0;
    for segment in path.split('.') {
        let (name, index) = match segment.split_once('[') {
            Some((name, rest)) => (name, rest.trim_end_matches(']').parse::<usize>().unwrap_or(0)),
            None => (segment, 0),
        };
        let mut at = None;
        let mut search = from;
        for _ in 0..=skip {
            match find_key(src, search, name) {
                Some(k) => {
                    at = Some(k);
                    search = k + name.len();
                }
                None => {
                    at = None;
                    break;
                }
            }
        }
        let Some(at) = at else { break };
        let colon = at + name.len() + src[at + name.len()..].find(':').unwrap_or(0);
        let value = skip_trivia(src.as_bytes(), colon + 1);
        found = Found::Key { at, value };
        from = at + name.len();
        skip = index;
    }
    found
}

/// Byte offset of the first `name` at or after `from` that is used as a key (followed by optional
/// spaces and `:`, not inside a comment, not the tail of a longer identifier).
fn find_key(src: &str, from: usize, name: &str) -> Option<usize> {
    if name.is_empty() {
        return None;
    }
    let bytes = src.as_bytes();
    let mut i = from;
    while i < bytes.len() {
        if !src.is_char_boundary(i) {
            i += 1;
            continue;
        }
        if bytes[i] == b'/' && matches!(bytes.get(i + 1), Some(b'/') | Some(b'*')) {
            i = skip_trivia(bytes, i);
            continue;
        }
        if bytes[i] == b'"' && !name.starts_with('"') {
            // A string that is not the key looked for: skip it whole (it may hold `name:`).
            i = skip_string(bytes, i + 1);
            continue;
        }
        if src[i..].starts_with(name) {
            let boundary_before = src[..i]
                .chars()
                .next_back()
                .is_none_or(|c| !(c.is_alphanumeric() || c == '_'));
            let rest = src[i + name.len()..].trim_start_matches([' ', '\t']);
            if boundary_before && rest.starts_with(':') {
                return Some(i);
            }
            i += name.len();
            continue;
        }
        i += 1;
    }
    None
}

/// The offset after the string whose content starts at `i` (past its closing quote).
fn skip_string(bytes: &[u8], mut i: usize) -> usize {
    while i < bytes.len() {
        match bytes[i] {
            b'\\' => i += 2,
            b'"' => return i + 1,
            _ => i += 1,
        }
    }
    i
}

/// The offset just after the comment that starts at offset `i` of `bytes`: a `//` comment runs to its
/// line's end (the newline is not part of it), a `/* */` comment to its matching close (RON's block
/// comments nest; an unclosed one to the end). `None` when no comment starts at `i`. The one comment
/// skipper of the workspace's RON readers.
#[inline]
pub fn skip_comment(bytes: &[u8], mut i: usize) -> Option<usize> {
    match (bytes.get(i), bytes.get(i + 1)) {
        (Some(b'/'), Some(b'/')) => {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
            Some(i)
        }
        (Some(b'/'), Some(b'*')) => {
            let mut depth = 0usize;
            while i < bytes.len() {
                if bytes[i] == b'/' && bytes.get(i + 1) == Some(&b'*') {
                    depth += 1;
                    i += 2;
                } else if bytes[i] == b'*' && bytes.get(i + 1) == Some(&b'/') {
                    depth = depth.saturating_sub(1);
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            Some(i)
        }
        _ => None,
    }
}

/// The first offset at or after `i` that is neither whitespace nor inside a comment ([`skip_comment`]).
pub fn skip_trivia(bytes: &[u8], mut i: usize) -> usize {
    while i < bytes.len() {
        if bytes[i].is_ascii_whitespace() {
            i += 1;
        } else if let Some(after) = skip_comment(bytes, i) {
            i = after;
        } else {
            break;
        }
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(line: usize, column: usize) -> Position {
        Position { line, column }
    }

    #[test]
    fn locates_nested_keys_after_their_parents() {
        let src = "(\n  name: \"x\",\n  camera: (\n    // width: 1\n    width: 0,\n  ),\n)";
        assert_eq!(key(src, "camera.width"), at(5, 5));
        assert_eq!(value(src, "camera.width"), at(5, 12));
        assert_eq!(key(src, "name"), at(2, 3));
        // Absent: the deepest parent found, or the file's first token.
        assert_eq!(key(src, "camera.height"), at(3, 3));
        assert_eq!(key(src, "missing"), at(1, 1));
    }

    #[test]
    fn skips_comments_and_strings_and_longer_names() {
        let src = "// gamma: 1\n( /* gamma: 2 /* nested */ gamma: 3 */\n  note: \"gamma: 4\",\n  adam_gamma: 5,\n  gamma:\n    // the value\n    7.5,\n)";
        assert_eq!(key(src, "gamma"), at(5, 3));
        assert_eq!(value(src, "gamma"), at(7, 5));
    }

    #[test]
    fn indexes_lists_of_structs_and_quoted_map_keys() {
        let src =
            "(\n  layers: [(k: 8, s: 4), (k: 3, s: 0)],\n  episodes: {\"avoid\": 10, \"collect\": 0},\n)";
        assert_eq!(value(src, "layers[0].s"), at(2, 22));
        assert_eq!(value(src, "layers[1].s"), at(2, 36));
        assert_eq!(value(src, "episodes.\"collect\""), at(3, 38));
        assert_eq!(value(src, "episodes"), at(3, 13));
    }

    #[test]
    fn counts_columns_in_characters() {
        let src = "(name: \"é\", size: 0.0)";
        assert_eq!(value(src, "size"), at(1, 19));
    }

    #[test]
    fn the_first_invalid_byte_has_a_position() {
        let bytes = b"(\n  // caf\xe9\n)".to_vec();
        assert_eq!(from_utf8(bytes), Err(at(2, 9)));
        assert_eq!(from_utf8(b"ok".to_vec()), Ok("ok".to_string()));
    }
}
