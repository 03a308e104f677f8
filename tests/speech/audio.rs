//! The audio through real ALSA (cargo feature `audio`): this machine has no sound card, so
//! the test gives ALSA (through `ALSA_CONFIG_PATH`) a configuration whose default PCM is
//! alsa-lib's `file` plugin over a `null` slave: cpal opens it and plays through real ALSA,
//! and the plugin writes every frame played to a raw file. The frames that reached the
//! device are checked against the WAV `say` wrote (at the device's rate and format), and
//! the start's placement against the stream's clock is read from the report.

use std::path::Path;
use std::process::Command;

use super::cli_support::fapstream_bin;
use super::synthesise;
use fapstream::speech::wav::Audio;

/// An ALSA configuration whose default PCM writes what is played to `raw`.
fn alsa_conf(dir: &Path, raw: &Path) -> std::path::PathBuf {
    let conf = dir.join("asound.conf");
    let text = format!(
        "pcm.!default {{\n  type file\n  slave.pcm {{ type null }}\n  file \"{}\"\n  format \"raw\"\n}}\n",
        raw.display()
    );
    std::fs::write(&conf, text).unwrap();
    conf
}

/// The left channel of a raw interleaved recording of `format` (`f32` or `i16`).
fn left_channel(bytes: &[u8], format: &str, channels: usize) -> Vec<f64> {
    let (size, read): (usize, fn(&[u8]) -> f64) = match format {
        "f32" => (4, |b| {
            f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])) * 32768.0
        }),
        "i16" => (2, |b| f64::from(i16::from_le_bytes([b[0], b[1]]))),
        other => panic!("device format {other}"),
    };
    bytes
        .chunks_exact(size * channels)
        .map(|f| read(&f[..size]))
        .collect()
}

/// The device frame at which `wav`'s sample 0 plays in `left` (each device frame `n` plays
/// sample `floor((n - start) * wav_rate / rate)`), if every frame of the WAV matches there.
fn placed_at(left: &[f64], wav: &Audio, rate: f64) -> Option<usize> {
    let r = f64::from(wav.rate) / rate;
    let frames = (wav.samples.len() as f64 / r).floor() as usize;
    let first = wav.samples.iter().position(|&s| s != 0)?;
    let n0 = left.iter().position(|&v| v != 0.0)?;
    let k0 = (first as f64 / r).ceil() as usize;
    (n0.saturating_sub(k0 + 2)..=n0.saturating_sub(k0.saturating_sub(2))).find(|&start| {
        start + frames <= left.len()
            && (0..frames).all(|k| {
                let i = ((k as f64) * r).floor() as usize;
                (left[start + k] - f64::from(wav.samples[i])).abs() < 0.5
            })
    })
}

/// `fapstream` (its arguments to follow) with ALSA configured by `conf`, bounded by the
/// shell's file size limit: alsa-lib's null slave never blocks, so the device may run faster
/// than real time (its frames are still its clock).
fn alsa_fapstream(conf: &Path) -> Command {
    let mut c = Command::new("sh");
    c.arg("-c")
        .arg("ulimit -f 400000; exec \"$0\" \"$@\"")
        .arg(fapstream_bin())
        .env("ALSA_CONFIG_PATH", conf);
    c
}

#[test]
fn say_plays_the_wav_through_real_alsa_in_step() {
    if synthesise("hi").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("played.raw");
    let conf = alsa_conf(dir.path(), &raw);
    let out = alsa_fapstream(&conf)
        .args([
            "say",
            "Bob made a map",
            "--to",
            "loopback",
            "--one-way",
            "--people",
            "2",
            "--json",
        ])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "say failed:\n{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let audio = &v["speech"]["audio"];
    assert_eq!(audio["played"], true, "{audio}\n{err}");
    assert_eq!(audio["utterances_played"], 1, "{audio}");
    let rate = audio["device_rate_hz"].as_f64().unwrap();
    let channels = audio["device_channels"].as_u64().unwrap() as usize;
    let format = audio["device_format"].as_str().unwrap();
    // Sample 0 was placed within a device frame of its due instant on the stream's clock.
    let start_error = audio["start_error_ms"].as_f64().unwrap();
    assert!(
        start_error >= -1e-6 && start_error <= 1000.0 / rate + 1e-6,
        "start error {start_error} ms: {audio}"
    );
    let wav = Audio::read_wav(&dir.path().join("say.wav")).unwrap();
    let left = left_channel(&std::fs::read(&raw).unwrap(), format, channels);
    let at = placed_at(&left, &wav, rate);
    assert!(
        at.is_some(),
        "the WAV is not in what reached the device ({} frames at {rate} Hz, {format} x {channels}): {audio}",
        left.len()
    );
    eprintln!(
        "ALSA file device: {} frames, the WAV from frame {} ({:.1} ms), start error {start_error:.4} ms; {audio}",
        left.len(),
        at.unwrap(),
        at.unwrap() as f64 * 1000.0 / rate
    );
}

#[test]
fn a_say_on_the_control_port_is_heard_through_real_alsa() {
    let Some(said) = synthesise("Bob made a map") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("played.raw");
    let conf = alsa_conf(dir.path(), &raw);
    let control = format!("127.0.0.1:{}", super::cli_support::free_udp_port());
    let mut cmd = alsa_fapstream(&conf);
    cmd.args(super::control::say_hi_with_control(&control))
        .current_dir(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let child = cmd.spawn().unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let mut w = loop {
        if let Ok(s) = std::net::TcpStream::connect(&control) {
            break s;
        }
        assert!(std::time::Instant::now() < deadline, "no control port");
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    w.set_read_timeout(Some(std::time::Duration::from_secs(20)))
        .unwrap();
    let mut r = std::io::BufReader::new(w.try_clone().unwrap());
    let a = super::control::ask(&mut w, &mut r, r#"{"cmd":"say","text":"Bob made a map"}"#);
    assert_eq!(a["ok"], true, "{a}");
    std::thread::sleep(std::time::Duration::from_millis(2500));
    let s = super::control::ask(&mut w, &mut r, r#"{"cmd":"stop"}"#);
    assert_eq!(s["ok"], true, "{s}");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "say --control failed:\n{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let audio = &v["speech"]["audio"];
    // "Hi", then the control port's sentence: both heard, each when its mouth started.
    assert_eq!(audio["utterances_played"], 2, "{audio}");
    assert_eq!(v["speech"]["utterances_started"], 2, "{}", v["speech"]);
    let rate = audio["device_rate_hz"].as_f64().unwrap();
    let left = left_channel(
        &std::fs::read(&raw).unwrap(),
        audio["device_format"].as_str().unwrap(),
        audio["device_channels"].as_u64().unwrap() as usize,
    );
    let wav = said.audio.unwrap();
    // The sentence's samples follow "Hi"'s in what reached the device.
    let hi = Audio::read_wav(&dir.path().join("say.wav")).unwrap();
    let hi_at = placed_at(&left, &hi, rate).expect("\"Hi\" reached the device");
    let after = hi_at + (hi.samples.len() as f64 * rate / f64::from(hi.rate)) as usize;
    let at = placed_at(&left[after..], &wav, rate);
    assert!(
        at.is_some(),
        "the control port's sentence did not reach the device: {audio}"
    );
}
