//! Every phoneme espeak-ng's English voice can report is in the viseme table: the names are
//! read from espeak-ng's own compiled phoneme tables (`phontab`: for each table its phoneme
//! count, the table it includes, its name in 32 bytes, then 16 bytes a phoneme whose first
//! four are the mnemonic, whose eleventh is its code and twelfth its type), following `en`'s
//! includes; a code an including table defines again is that table's phoneme.

use std::path::{Path, PathBuf};

use fapstream::speech::viseme::{PhonemeSet, split_diphthong, viseme_of};

/// Phoneme types of espeak-ng's `phoneme.h`: pause, stress mark, virtual.
const PAUSE: u8 = 0;
const STRESS: u8 = 1;
const VIRTUAL: u8 = 9;

fn phontab() -> Option<PathBuf> {
    let dirs = [
        "/usr/lib/x86_64-linux-gnu/espeak-ng-data",
        "/usr/lib/aarch64-linux-gnu/espeak-ng-data",
        "/usr/share/espeak-ng-data",
        "/usr/local/share/espeak-ng-data",
    ];
    dirs.iter()
        .map(|d| Path::new(d).join("phontab"))
        .find(|p| p.exists())
}

/// (table name, 1-based index of the table it includes or 0, phonemes (mnemonic, code, type)).
type Table = (String, usize, Vec<(String, u8, u8)>);

fn tables(d: &[u8]) -> Vec<Table> {
    let mut out = Vec::new();
    let mut p = 4;
    for _ in 0..d[0] {
        let (n, includes) = (usize::from(d[p]), usize::from(d[p + 1]));
        let name = &d[p + 4..p + 36];
        let name = String::from_utf8_lossy(&name[..name.iter().position(|&b| b == 0).unwrap()]);
        p += 36;
        let mut phonemes = Vec::new();
        for _ in 0..n {
            let mnemonic = &d[p..p + 4];
            let len = mnemonic.iter().position(|&b| b == 0).unwrap_or(4);
            phonemes.push((
                String::from_utf8_lossy(&mnemonic[..len]).into_owned(),
                d[p + 10],
                d[p + 11],
            ));
            p += 16;
        }
        out.push((name.into_owned(), includes, phonemes));
    }
    out
}

#[test]
fn every_phoneme_of_espeak_ngs_english_is_in_the_viseme_table() {
    let Some(path) = phontab() else {
        eprintln!("SKIPPED: espeak-ng-data/phontab not found");
        return;
    };
    let tabs = tables(&std::fs::read(&path).unwrap());
    let mut i = tabs.iter().position(|t| t.0 == "en").expect("an en table");
    let (mut seen, mut missing) = (Vec::new(), Vec::new());
    let mut codes = [false; 256];
    loop {
        let (name, includes, phonemes) = &tabs[i];
        for (m, code, kind) in phonemes {
            if std::mem::replace(&mut codes[usize::from(*code)], true) {
                continue; // defined again by the table that includes this one
            }
            if m.is_empty() || *kind == STRESS || *kind == VIRTUAL {
                continue;
            }
            seen.push(format!("{name}:{m}"));
            let silent = *kind == PAUSE && viseme_of(PhonemeSet::Espeak, m) == Some(0);
            let known = m.starts_with('_')
                || silent
                || (*kind != PAUSE
                    && (viseme_of(PhonemeSet::Espeak, m).is_some()
                        || split_diphthong(PhonemeSet::Espeak, m).is_some()));
            if !known {
                missing.push(format!("{name}:{m} (type {kind})"));
            }
        }
        if *includes == 0 {
            break;
        }
        i = includes - 1;
    }
    assert!(
        seen.len() > 120,
        "{} phonemes read from {path:?}",
        seen.len()
    );
    assert!(missing.is_empty(), "not in the viseme table: {missing:?}");
}
