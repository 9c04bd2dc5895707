//! File content quoted in load errors and warnings: control characters escaped, long text cut.

/// Characters of quoted content kept before it is cut.
pub const QUOTE_CHARS: usize = 80;

/// `text` as an error quotes it: control characters (NUL, escape sequences that would
/// restyle a terminal, line breaks) written as Rust escapes (`\0`, `\u{1b}`, `\n`), and
/// text past [`QUOTE_CHARS`] characters cut, ending in `…` and its length in bytes (a
/// corrupt file's one "line" can be megabytes).
pub fn quote(text: &str) -> String {
    let mut out = String::new();
    for (n, c) in text.chars().enumerate() {
        if n == QUOTE_CHARS {
            out.push_str(&format!("… ({} bytes)", text.len()));
            break;
        }
        if c.is_control() {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped_and_long_text_is_cut() {
        assert_eq!(quote("v 0 1 2"), "v 0 1 2");
        assert_eq!(quote("v 0 \u{1b}[31m1\0 é"), "v 0 \\u{1b}[31m1\\0 é");
        assert_eq!(quote("a\tb\nc"), "a\\tb\\nc");
        let long = "x".repeat(1_000_000);
        let q = quote(&long);
        assert_eq!(q, format!("{}… (1000000 bytes)", "x".repeat(QUOTE_CHARS)));
        assert_eq!(quote(&"é".repeat(QUOTE_CHARS)), "é".repeat(QUOTE_CHARS));
    }
}
