//! The model file: round trip and every kind of damage is a clear error.

use std::path::Path;

use crate::model_support::{Synth, dataset};
use fapstream::fap::FapuDistances;
use fapstream::model::{FILE_HEADER_LEN as HEADER_LEN, FILE_VERSION as VERSION};
use fapstream::model::{FaceModel, FitConfig, ModelError, Style};

fn small_model() -> FaceModel {
    let s = Synth {
        people: 3,
        expressions: 2,
        frames: 12,
        vertices: 30,
        noise: 0.01,
    };
    let mut m = FaceModel::fit(
        &dataset(&s),
        &FitConfig {
            centres: 6,
            ..FitConfig::default()
        },
    )
    .expect("fit");
    m.set_fapu_distances(Some(FapuDistances {
        irisd0: 10.5,
        es0: 64.0,
        ens0: 41.0,
        mns0: 31.5,
        mw0: 52.25,
    }));
    m
}

#[test]
fn round_trip_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("face.model");
    let m = small_model();
    m.save(&path).expect("save");
    let back = FaceModel::load(&path).expect("load");
    assert_eq!(back.config(), m.config());
    assert_eq!(back.people(), m.people());
    assert_eq!(back.expressions(), m.expressions());
    assert_eq!(back.features(), m.features());
    assert_eq!(back.topology(), m.topology());
    assert_eq!(back.fapu_distances(), m.fapu_distances());
    assert_eq!(back.fps(), m.fps());
    assert_eq!(back.thetas(1, 1), m.thetas(1, 1));
    for e in 0..2 {
        assert_eq!(back.motion_basis(e).e, m.motion_basis(e).e);
        let st = Style::person(3, 2);
        assert_eq!(back.synthesize(e, &st, 1.2), m.synthesize(e, &st, 1.2));
    }
    // Saved again, byte-identical; no temporary file left behind.
    let again = dir.path().join("again.model");
    back.save(&again).unwrap();
    assert_eq!(
        std::fs::read(&path).unwrap(),
        std::fs::read(&again).unwrap()
    );
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
}

fn load_bytes(bytes: &[u8]) -> Result<FaceModel, ModelError> {
    FaceModel::from_bytes(bytes, Path::new("test.model"))
}

#[test]
fn every_flipped_byte_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m");
    small_model().save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let step = (bytes.len() / 300).max(1);
    let mut positions: Vec<usize> = (0..HEADER_LEN).collect();
    positions.extend((HEADER_LEN..bytes.len()).step_by(step));
    positions.push(bytes.len() - 1);
    for pos in positions {
        let mut b = bytes.clone();
        b[pos] ^= 0x5a;
        let err = load_bytes(&b)
            .err()
            .unwrap_or_else(|| panic!("flip at {pos} accepted"));
        let msg = err.to_string();
        assert!(msg.contains("test.model"), "{msg}");
        if pos < 8 {
            assert!(matches!(err, ModelError::BadMagic { .. }), "{pos}: {msg}");
        } else if pos >= HEADER_LEN {
            assert!(matches!(err, ModelError::Checksum { .. }), "{pos}: {msg}");
        }
    }
}

#[test]
fn truncation_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m");
    small_model().save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    for cut in [
        0,
        3,
        8,
        12,
        20,
        HEADER_LEN,
        HEADER_LEN + 1,
        bytes.len() / 2,
        bytes.len() - 1,
    ] {
        let err = load_bytes(&bytes[..cut])
            .err()
            .unwrap_or_else(|| panic!("cut at {cut} accepted"));
        assert!(
            matches!(err, ModelError::Truncated { .. }),
            "cut at {cut}: {err}"
        );
    }
    let mut longer = bytes.clone();
    longer.extend_from_slice(b"junk");
    assert!(matches!(
        load_bytes(&longer),
        Err(ModelError::Corrupt { .. })
    ));
    assert!(matches!(
        FaceModel::load(&dir.path().join("absent")),
        Err(ModelError::Io { .. })
    ));
}

#[test]
fn newer_version_and_bad_payload_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m");
    small_model().save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let mut newer = bytes.clone();
    newer[8..12].copy_from_slice(&(VERSION + 1).to_le_bytes());
    let err = load_bytes(&newer).unwrap_err();
    assert!(
        matches!(err, ModelError::NewerVersion { found, .. } if found == VERSION + 1),
        "{err}"
    );
    assert!(err.to_string().contains("newer"));
    // A payload that passes the checksum but is inconsistent: a huge vertex count.
    let mut bad = bytes.clone();
    let payload = &mut bad[HEADER_LEN..];
    // centres u64, kernel u8, lambda f64, side u8, embedding u8, 2 x option tag (None) = 20.
    payload[20..28].copy_from_slice(&u64::MAX.to_le_bytes());
    let crc = crc32fast_hash(&bad[HEADER_LEN..]);
    bad[24..28].copy_from_slice(&crc.to_le_bytes());
    let err = load_bytes(&bad).unwrap_err();
    assert!(matches!(err, ModelError::Corrupt { .. }), "{err}");
}

/// CRC32 (IEEE), bitwise, independent of the implementation under test.
fn crc32fast_hash(data: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}
