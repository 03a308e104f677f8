//! `fapstream keygen`: a key file a link and the simulated head can load, private to its
//! owner, never overwritten.

use std::os::unix::fs::PermissionsExt;

use fapstream::link::keyfile;

use crate::cli_support::{fapstream, fapstream_ok, stderr};

#[test]
fn keygen_writes_a_private_key_file_that_loads_and_never_overwrites() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("head.key");
    let p = path.to_str().unwrap();
    fapstream_ok(&["keygen", p, "--key-id", "7", "--device", "00fa570000000001"]);
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    let key = keyfile::load(&path, None).unwrap();
    assert_eq!(key.key_id, 7);
    assert_eq!(key.device, Some(0x00fa_5700_0000_0001));
    assert_ne!(key.secret, [0; 32]);

    let again = fapstream(&["keygen", p]);
    assert!(!again.status.success());
    assert!(stderr(&again).contains(p), "{}", stderr(&again));
    assert_eq!(
        keyfile::load(&path, None).unwrap(),
        key,
        "the file was overwritten"
    );

    let other = dir.path().join("other.key");
    fapstream_ok(&["keygen", other.to_str().unwrap()]);
    assert_ne!(keyfile::load(&other, None).unwrap().secret, key.secret);

    let bad = fapstream(&["keygen", "x.key", "--device", "not-hex"]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("not-hex"), "{}", stderr(&bad));
}
