//! TLS between two `fapstream` processes on 127.0.0.1 (`tls/127.0.0.1:PORT` endpoints), with
//! the documented configurations `examples/zenoh/head-tls.json5` and `host-tls.json5` and
//! certificates made at test time with the `openssl` command (a CA, the head's, the host's,
//! and a second CA no one trusts): mutual TLS carries every frame; a host that trusts the
//! wrong CA, or shows no certificate to a head that asks for one, is refused and says so.

use std::path::Path;
use std::process::Command;

use crate::common::{assert_refused, drive_head, free_tcp_port};
use crate::processes::check_head;

/// Runs `openssl ARGS` in `dir`, failing the test with its stderr.
fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new("openssl")
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run openssl");
    assert!(
        out.status.success(),
        "openssl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A P-256 key `NAME.key` and a certificate `NAME.pem` signed by CA `ca` (self-signed: a CA).
fn certificate(dir: &Path, name: &str, ca: Option<&str>) {
    let key = format!("{name}.key");
    let pem = format!("{name}.pem");
    let subject = format!("/CN=fapstream-test-{name}");
    let ec = [
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:prime256v1",
        "-nodes",
    ];
    let Some(ca) = ca else {
        let mut args = vec!["req", "-x509", "-days", "2", "-subj", &subject];
        args.extend(ec);
        args.extend(["-keyout", &key, "-out", &pem]);
        return openssl(dir, &args);
    };
    let csr = format!("{name}.csr");
    let mut args = vec!["req", "-subj", &subject];
    args.extend(ec);
    args.extend(["-keyout", &key, "-out", &csr]);
    openssl(dir, &args);
    let ext = format!("{name}.ext");
    std::fs::write(
        dir.join(&ext),
        "basicConstraints=CA:FALSE\nsubjectAltName=DNS:localhost,IP:127.0.0.1\n",
    )
    .unwrap();
    let (ca_pem, ca_key) = (format!("{ca}.pem"), format!("{ca}.key"));
    openssl(
        dir,
        &[
            "x509",
            "-req",
            "-in",
            &csr,
            "-CA",
            &ca_pem,
            "-CAkey",
            &ca_key,
            "-CAcreateserial",
            "-days",
            "2",
            "-extfile",
            &ext,
            "-out",
            &pem,
        ],
    );
}

/// The certificates, or `None` (SKIPPED said) without an `openssl` command.
fn certificates() -> Option<tempfile::TempDir> {
    if Command::new("openssl").arg("version").output().is_err() {
        println!("SKIPPED: no openssl command to make the test certificates");
        return None;
    }
    let dir = tempfile::tempdir().unwrap();
    certificate(dir.path(), "ca", None);
    certificate(dir.path(), "other-ca", None);
    certificate(dir.path(), "head", Some("ca"));
    certificate(dir.path(), "host", Some("ca"));
    Some(dir)
}

/// The example configuration `examples/zenoh/NAME`, its certificate paths moved to `dir`
/// and `edit` applied, written to `dir/NAME`; returns its path.
fn example(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> String {
    let text = std::fs::read_to_string(format!("examples/zenoh/{name}")).unwrap();
    let moved = text.replace("examples/zenoh/certs/", &format!("{}/", dir.display()));
    let path = dir.join(name);
    std::fs::write(&path, edit(moved)).unwrap();
    path.display().to_string()
}

#[test]
fn mutual_tls_carries_the_stream_and_refuses_the_wrong_ca_saying_so() {
    let Some(certs) = certificates() else {
        return;
    };
    let dir = certs.path();
    let head_config = example(dir, "head-tls.json5", |t| t);
    let host_config = example(dir, "host-tls.json5", |t| t);
    let e = format!("tls/127.0.0.1:{}", free_tcp_port());
    let listen = format!("zenoh://fapstream/head1/frames?config={head_config}&listen={e}");
    let to = |config: &str| format!("zenoh://fapstream/head1/frames?config={config}&connect={e}");

    let (good, s) = drive_head(&listen, &to(&host_config));
    let h = good.json("stream on mutual TLS");
    let sent = check_head(&h, 0, &s, "mutual TLS");

    // A host that trusts another CA: the head's certificate is refused, nothing is sent,
    // and the host says why and fails.
    let wrong_ca = example(dir, "host-tls.json5", |t| {
        t.replace("/ca.pem", "/other-ca.pem")
    });
    let (bad, s) = drive_head(&listen, &to(&wrong_ca));
    assert_refused(&bad, &s, "the wrong CA");
    assert!(
        bad.stderr.contains("zenoh: ") && bad.stderr.contains("UnknownIssuer"),
        "the host did not say its head's certificate was refused: {}",
        bad.stderr
    );

    // A host without a certificate of its own, to a head that asks for one.
    let anonymous = example(dir, "host-tls.json5", |t| {
        t.lines()
            .filter(|l| {
                !["enable_mtls", "connect_certificate", "connect_private_key"]
                    .iter()
                    .any(|k| l.contains(k))
            })
            .collect::<Vec<_>>()
            .join("\n")
    });
    let (bad, s) = drive_head(&listen, &to(&anonymous));
    assert_refused(&bad, &s, "no client certificate");
    assert!(bad.stderr.contains("zenoh: "), "{}", bad.stderr);
    println!(
        "zenoh mutual TLS: the head applied all {sent} frames; the wrong CA and no certificate refused"
    );
}
