//! The one table from phonemes to MPEG-4 visemes (`mpeg4-fap.md` §4, the numbering of
//! VIS-CODEC's `FAP1.h` and Xface's `visemeFAPToAlias`), for the three phoneme sets the
//! speech layer reads:
//!
//! - **espeak** — espeak-ng's English phoneme mnemonics, as its phoneme events and
//!   `espeak-ng -x` print them (stress marks `'` `,` and length marks are dropped first);
//! - **SAMPA** — the names in MBROLA `.pho` files (the English voices' SAMPA);
//! - **Rhubarb** — Rhubarb Lip Sync's mouth shapes A–H and X.
//!
//! | id | viseme | espeak | SAMPA | Rhubarb | as in |
//! |---|---|---|---|---|---|
//! | 0 | none | `_` `_:` `_!` `||` `1` (pauses) | `_` `#` | X | silence |
//! | 1 | PP | p b m m- | p b m | A | put, bed, mill |
//! | 2 | FF | f v v# B | f v | G | far, voice |
//! | 3 | TH | T D | T D | | think, that |
//! | 4 | DD | t d t# d# t2 d2 t[ d[ * | t d | | tip, doll |
//! | 5 | kk | k g N N- h x X #X1 ? c J C Q Q^ Q" q | k g N h x | | call, gas |
//! | 6 | CH | tS dZ S Z tS; dZ; S; Z; J^ | tS dZ S Z | | chair, join, she |
//! | 7 | SS | s z j ; z# z/2 s. z. s; z; | s z j | B | sir, zeal |
//! | 8 | nn | n l l/ n- L L/ l- l^ l. l# n. n^ | n l | H | not, lot |
//! | 9 | RR | r r- R r/ r. r" ** | r R | | red |
//! | 10 | AA | a aa A: A@ A# A~ V A | A { V a | D | car, cat, cup |
//! | 11 | E | E E# e e: e# a# @ @- @# 3: @L @2 @5 3 | e E @ 3 @` | C | bed, about |
//! | 12 | ih | I i i: I2 I# I2# | I i | | tip, see |
//! | 13 | oh | 0 0# 02 O O: O@ o@ o o: O~ | Q O | E | top, law, shore |
//! | 14 | ou | U u: u w w# | U u w | F | book, two, we |
//!
//! The espeak column covers every phoneme of espeak-ng's `en` table and the `base1` and
//! `base` tables it includes (as its compiled `phontab` lists them; `tests/speech` reads
//! that file and checks it), except stress marks and virtual phonemes, which never sound.
//! `o@` is espeak-ng's ɔː (its own `ipa` line), a long vowel, so it is `oh` like `O@`.
//! Trailing length marks or digits of a name not listed are dropped before a second look
//! (`l/2`, `R3`); a name still unknown is an error, never a silent drop.
//!
//! Diphthongs become two visemes, each half of the phoneme's time: espeak `aI` `aU` `eI`
//! `OI` `oU` `oU#` `e@` `i@` `i@3` `U@` `aI@` `aI3` `aU@` and the r-coloured `IR` `VR`,
//! and SAMPA `aI` `aU` `eI` `OI` `@U` `oU` `I@` `e@` `U@` (the first vowel's viseme, then
//! the second's; see [`split_diphthong`]).

/// A viseme id, 0..=14 (FAP 1's `viseme_select1`/`viseme_select2`).
pub type VisemeId = u8;

/// The viseme used for silence and rest (id 0).
pub const SILENCE: VisemeId = 0;
/// The bilabial viseme (p, b, m): the lips close fully.
pub const PP: VisemeId = 1;
/// The open vowel viseme (ɑː, æ, ʌ): the jaw opens widest.
pub const AA: VisemeId = 10;

/// One row of the table: a viseme and the phonemes of each set that show it.
#[derive(Clone, Copy, Debug)]
pub struct VisemeRow {
    /// The id, 0..=14.
    pub id: VisemeId,
    /// The viseme's name in `mpeg4-fap.md` §4.
    pub name: &'static str,
    /// espeak-ng mnemonics (without stress marks).
    pub espeak: &'static [&'static str],
    /// SAMPA names as in MBROLA `.pho` files.
    pub sampa: &'static [&'static str],
    /// Rhubarb Lip Sync mouth shapes.
    pub rhubarb: &'static [char],
}

const fn row(
    id: VisemeId,
    name: &'static str,
    espeak: &'static [&'static str],
    sampa: &'static [&'static str],
    rhubarb: &'static [char],
) -> VisemeRow {
    VisemeRow {
        id,
        name,
        espeak,
        sampa,
        rhubarb,
    }
}

/// The table (the module documentation shows it as a table).
pub static VISEMES: [VisemeRow; 15] = [
    row(
        0,
        "none",
        &["_", "_:", "_!", "_^_", "||", "1", ""],
        &["_", "#"],
        &['X'],
    ),
    row(1, "PP", &["p", "b", "m", "m-"], &["p", "b", "m"], &['A']),
    row(2, "FF", &["f", "v", "v#", "B"], &["f", "v"], &['G']),
    row(3, "TH", &["T", "D"], &["T", "D"], &[]),
    row(
        4,
        "DD",
        &["t", "d", "t#", "d#", "t2", "d2", "t[", "d[", "*"],
        &["t", "d"],
        &[],
    ),
    row(
        5,
        "kk",
        &[
            "k", "g", "N", "N-", "h", "x", "X", "#X1", "?", "c", "J", "C", "Q", "Q^", "Q\"", "q",
        ],
        &["k", "g", "N", "h", "x"],
        &[],
    ),
    row(
        6,
        "CH",
        &["tS", "dZ", "S", "Z", "tS;", "dZ;", "S;", "Z;", "J^"],
        &["tS", "dZ", "S", "Z"],
        &[],
    ),
    row(
        7,
        "SS",
        &["s", "z", "j", ";", "z#", "z/2", "s.", "z.", "s;", "z;"],
        &["s", "z", "j"],
        &['B'],
    ),
    row(
        8,
        "nn",
        &[
            "n", "l", "l/", "n-", "L", "L/", "l-", "l^", "l.", "l#", "n.", "n^",
        ],
        &["n", "l"],
        &['H'],
    ),
    row(
        9,
        "RR",
        &["r", "r-", "R", "r/", "r.", "r\"", "**"],
        &["r", "R"],
        &[],
    ),
    row(
        10,
        "AA",
        &["a", "aa", "A:", "A@", "A#", "A~", "V", "A"],
        &["A", "{", "V", "a"],
        &['D'],
    ),
    row(
        11,
        "E",
        &[
            "E", "E#", "e", "e:", "e#", "a#", "@", "@-", "@#", "3:", "@L", "@2", "@5", "3",
        ],
        &["e", "E", "@", "3", "@`"],
        &['C'],
    ),
    row(
        12,
        "ih",
        &["I", "i", "i:", "I2", "I#", "I2#"],
        &["I", "i"],
        &[],
    ),
    row(
        13,
        "oh",
        &["0", "0#", "02", "O", "O:", "O@", "o@", "o", "o:", "O~"],
        &["Q", "O"],
        &['E'],
    ),
    row(
        14,
        "ou",
        &["U", "u:", "w", "w#", "u"],
        &["U", "u", "w"],
        &['F'],
    ),
];

/// Which phoneme set a name comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhonemeSet {
    /// espeak-ng mnemonics.
    Espeak,
    /// SAMPA (MBROLA `.pho`).
    Sampa,
}

/// espeak diphthongs (first vowel, second vowel).
const ESPEAK_DIPHTHONGS: &[(&str, VisemeId, VisemeId)] = &[
    ("aI", 10, 12),
    ("aU", 10, 14),
    ("eI", 11, 12),
    ("OI", 13, 12),
    ("oU", 13, 14),
    ("e@", 11, 11),
    ("i@", 12, 11),
    ("U@", 14, 11),
    ("aI@", 10, 11),
    ("aI3", 10, 11),
    ("aU@", 10, 11),
    ("i@3", 12, 11),
    ("oU#", 13, 14),
    ("IR", 11, 9),
    ("VR", 10, 9),
];

/// SAMPA diphthongs (first vowel, second vowel).
const SAMPA_DIPHTHONGS: &[(&str, VisemeId, VisemeId)] = &[
    ("aI", 10, 12),
    ("aU", 10, 14),
    ("eI", 11, 12),
    ("OI", 13, 12),
    ("@U", 11, 14),
    ("oU", 13, 14),
    ("I@", 12, 11),
    ("e@", 11, 11),
    ("U@", 14, 11),
];

/// A phoneme name without espeak's stress and length marks (`'`, `,`, `:` kept only where
/// it is part of the name, e.g. `i:`).
pub fn strip_marks(name: &str) -> &str {
    name.trim_matches(|c| c == '\'' || c == ',' || c == '%' || c == '=')
}

/// The two visemes of a diphthong, if `name` is one in `set`.
pub fn split_diphthong(set: PhonemeSet, name: &str) -> Option<(VisemeId, VisemeId)> {
    let name = strip_marks(name);
    let list = match set {
        PhonemeSet::Espeak => ESPEAK_DIPHTHONGS,
        PhonemeSet::Sampa => SAMPA_DIPHTHONGS,
    };
    list.iter()
        .find(|(n, _, _)| *n == name)
        .map(|&(_, a, b)| (a, b))
}

/// The viseme of phoneme `name` in `set`; `None` when the table does not know it. A name
/// the table lacks whole is tried without a trailing length mark (`:`) or digit.
pub fn viseme_of(set: PhonemeSet, name: &str) -> Option<VisemeId> {
    let name = strip_marks(name);
    let find = |n: &str| {
        VISEMES.iter().find_map(|r| {
            let names = match set {
                PhonemeSet::Espeak => r.espeak,
                PhonemeSet::Sampa => r.sampa,
            };
            names.contains(&n).then_some(r.id)
        })
    };
    if let Some(id) = find(name) {
        return Some(id);
    }
    if let Some((a, _)) = split_diphthong(set, name) {
        return Some(a);
    }
    let trimmed = name.trim_end_matches(|c: char| c == ':' || c.is_ascii_digit());
    (trimmed != name && !trimmed.is_empty())
        .then(|| find(trimmed))
        .flatten()
}

/// The viseme of a Rhubarb mouth shape (`A`..=`H`, `X`).
pub fn viseme_of_rhubarb(shape: char) -> Option<VisemeId> {
    VISEMES
        .iter()
        .find_map(|r| r.rhubarb.contains(&shape).then_some(r.id))
}

/// The viseme's name (`"PP"`, `"AA"`, ...), or `"?"` for an id above 14.
pub fn viseme_name(id: VisemeId) -> &'static str {
    VISEMES.get(usize::from(id)).map_or("?", |r| r.name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_the_row_indices() {
        for (i, r) in VISEMES.iter().enumerate() {
            assert_eq!(usize::from(r.id), i);
        }
    }

    #[test]
    fn maps_each_set() {
        assert_eq!(viseme_of(PhonemeSet::Espeak, "'m"), Some(PP));
        assert_eq!(viseme_of(PhonemeSet::Espeak, "A:"), Some(AA));
        assert_eq!(viseme_of(PhonemeSet::Espeak, "aI"), Some(AA));
        assert_eq!(viseme_of(PhonemeSet::Sampa, "{"), Some(AA));
        assert_eq!(viseme_of(PhonemeSet::Sampa, "Q"), Some(13));
        assert_eq!(viseme_of(PhonemeSet::Sampa, "zz"), None);
        assert_eq!(viseme_of_rhubarb('A'), Some(PP));
        assert_eq!(viseme_of_rhubarb('X'), Some(SILENCE));
        assert_eq!(viseme_of_rhubarb('Q'), None);
        assert_eq!(split_diphthong(PhonemeSet::Espeak, "'oU"), Some((13, 14)));
    }
}
