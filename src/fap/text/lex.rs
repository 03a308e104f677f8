//! Lines, tokens and numbers of a `.fap` file, at byte level (fast, no allocation per line).

/// One whitespace-separated token of a line: byte range within the line.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Tok {
    pub start: u32,
    pub end: u32,
}

impl Tok {
    /// The token's bytes in `line`.
    pub(crate) fn text<'a>(&self, line: &'a [u8]) -> &'a [u8] {
        &line[self.start as usize..self.end as usize]
    }

    /// 1-based byte column.
    pub(crate) fn column(&self) -> usize {
        self.start as usize + 1
    }
}

/// Whether `b` separates tokens (space, tab, CR, vertical tab, form feed).
#[inline]
fn is_sep(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | 0x0b | 0x0c)
}

/// Splits `line` into tokens (cleared first); returns the column of the first tab, if any.
pub(crate) fn tokenize(line: &[u8], out: &mut Vec<Tok>) -> Option<usize> {
    out.clear();
    let mut tab = None;
    let mut i = 0;
    let n = line.len();
    while i < n {
        let b = line[i];
        if is_sep(b) {
            if b == b'\t' && tab.is_none() {
                tab = Some(i + 1);
            }
            i += 1;
            continue;
        }
        let start = i;
        while i < n && !is_sep(line[i]) {
            i += 1;
        }
        out.push(Tok {
            start: start as u32,
            end: i as u32,
        });
    }
    tab
}

/// A parsed number token.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Num {
    /// An integer literal (optional sign, digits); saturated to the i64 range.
    Int(i64),
    /// A decimal or exponent literal, rounded half away from zero (saturated).
    Decimal(i64),
}

impl Num {
    /// The integer value.
    pub(crate) fn value(self) -> i64 {
        match self {
            Num::Int(v) | Num::Decimal(v) => v,
        }
    }
}

/// Parses a number token; `None` when it is not a number.
#[inline]
pub(crate) fn parse_num(t: &[u8]) -> Option<Num> {
    let (neg, digits) = match t.first() {
        Some(b'-') => (true, &t[1..]),
        Some(b'+') => (false, &t[1..]),
        _ => (false, t),
    };
    if !digits.is_empty() && digits.len() <= 18 && digits.iter().all(u8::is_ascii_digit) {
        let mut v: i64 = 0;
        for &d in digits {
            v = v * 10 + i64::from(d - b'0');
        }
        return Some(Num::Int(if neg { -v } else { v }));
    }
    if !digits.is_empty() && digits.iter().all(u8::is_ascii_digit) {
        // More than 18 digits: saturate.
        return Some(Num::Int(if neg { i64::MIN } else { i64::MAX }));
    }
    parse_decimal(t).map(Num::Decimal)
}

/// A decimal literal (`12.5`, `-3.`, `.5`, `1e3`), rounded; no `inf`/`nan`.
fn parse_decimal(t: &[u8]) -> Option<i64> {
    if !t
        .iter()
        .all(|b| b.is_ascii_digit() || matches!(b, b'.' | b'-' | b'+' | b'e' | b'E'))
        || !t.iter().any(u8::is_ascii_digit)
    {
        return None;
    }
    let s = std::str::from_utf8(t).ok()?;
    let v: f64 = s.parse().ok()?;
    if !v.is_finite() {
        return None;
    }
    // `as` saturates at the i64 bounds.
    Some(v.round() as i64)
}

/// Whether a token is a mask bit: `Some(bit)` for exactly `0` or `1`.
#[inline]
pub(crate) fn mask_bit(t: &[u8]) -> Option<bool> {
    match t {
        b"0" => Some(false),
        b"1" => Some(true),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_and_numbers() {
        let mut v = Vec::new();
        let line = b"  12\t-3  4.5 x";
        assert_eq!(tokenize(line, &mut v), Some(5));
        let texts: Vec<&[u8]> = v.iter().map(|t| t.text(line)).collect();
        assert_eq!(texts, vec![&b"12"[..], b"-3", b"4.5", b"x"]);
        assert_eq!(v[0].column(), 3);
        assert_eq!(parse_num(b"-3"), Some(Num::Int(-3)));
        assert_eq!(parse_num(b"4.5"), Some(Num::Decimal(5)));
        assert_eq!(parse_num(b"-4.5"), Some(Num::Decimal(-5)));
        assert_eq!(parse_num(b"1e3"), Some(Num::Decimal(1000)));
        assert_eq!(parse_num(b"x"), None);
        assert_eq!(parse_num(b"-"), None);
        assert_eq!(parse_num(b"."), None);
        assert_eq!(parse_num(b"nan"), None);
        assert_eq!(
            parse_num(b"99999999999999999999999"),
            Some(Num::Int(i64::MAX))
        );
    }
}
