//! `fapstream demo` as a newcomer runs it: the real binary into a temporary `--out`, every
//! file it leaves decoded (PNGs, `index.html`'s links, the `.fap` through the FAP layer),
//! the summary's counts checked against what was recorded and received (the servo boards'
//! lines against the records the emulated boards left and the profiles the demo wrote),
//! `--to` to a real UDP socket receiving the same frames, and a `--to` device that never
//! answers failing the run (as `stream` fails).

#[path = "../cli_support/mod.rs"]
mod cli_support;

use std::net::UdpSocket;
use std::path::Path;
use std::process::Output;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use fapstream::head::Profile;
use fapstream::servo::dynamixel::DynamixelSettings;
use fapstream::servo::maestro::MaestroSettings;
use fapstream_protocol::message::{Body, Message};

use cli_support::{fapstream, stderr};

/// The pictures the demo writes, each linked from `index.html`.
const PICTURES: [&str; 5] = [
    "fig1-caricature.png",
    "fig2-intensity.png",
    "fig3b-resynthesis.png",
    "fap-curves.png",
    "head-channels.png",
];

/// A short demo (4 people, `frames` frames per expression) into `out`, with `extra`
/// arguments.
fn demo(out: &Path, frames: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "demo",
        "--people",
        "4",
        "--frames",
        frames,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    fapstream(&args)
}

/// The number just before `after` in the line of `text` starting with `prefix`
/// (`programme: 164 frames`: prefix `programme:`, after ` frames`).
fn number_in(text: &str, prefix: &str, after: &str) -> usize {
    let line = line_of(text, prefix);
    let head = &line[..line
        .find(after)
        .unwrap_or_else(|| panic!("{after:?} in {line:?}"))];
    let digits: String = head
        .chars()
        .rev()
        .take_while(char::is_ascii_digit)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    digits
        .parse()
        .unwrap_or_else(|_| panic!("no number before {after:?} in {line:?}"))
}

/// The line of `text` starting with `prefix` (after its indent).
fn line_of<'a>(text: &'a str, prefix: &str) -> &'a str {
    text.lines()
        .find(|l| l.trim_start().starts_with(prefix))
        .unwrap_or_else(|| panic!("no line starting {prefix:?} in:\n{text}"))
}

/// A PNG's size, decoding it whole.
fn png_size(path: &Path) -> (u32, u32) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        buf.iter().any(|&b| b != buf[0]),
        "{} is blank",
        path.display()
    );
    (info.width, info.height)
}

/// The rows of a CSV file the demo wrote, its header checked and left out.
fn csv_rows(path: &Path, header: &str) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(header), "{}", path.display());
    lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

/// A profile the demo wrote to `out` (the copy its sink loaded).
fn written_profile(out: &Path, name: &str) -> Profile {
    Profile::load(&out.join(name), &fapstream::fap::number_by_name).unwrap()
}

/// The Maestro's summary line against the board's record: as many host targets as it
/// says, every one within its channel's limits, each channel's last at neutral then 0.
fn check_maestro(out: &Path, text: &str) {
    let rows = csv_rows(&out.join("maestro-board.csv"), "ms,channel,target_us,by");
    let host: Vec<(usize, f32)> = (rows.iter())
        .filter(|r| r[3] == "host")
        .map(|r| (r[1].parse().unwrap(), r[2].parse().unwrap()))
        .collect();
    assert_eq!(number_in(text, "Maestro", " targets"), host.len(), "{text}");
    let line = line_of(text, "Maestro");
    assert!(line.contains("12 of 12 channels moved"), "{line}");
    let profile = written_profile(out, "head12-maestro.toml");
    let settings = MaestroSettings::from_profile(&profile).unwrap();
    for (c, on_board) in profile.channels.iter().zip(&settings.channels) {
        let r = c.config.range;
        let us: Vec<f32> = (host.iter())
            .filter(|(ch, _)| *ch == usize::from(on_board.channel))
            .map(|&(_, u)| u)
            .collect();
        let live: Vec<f32> = us.iter().copied().filter(|&u| u != 0.0).collect();
        assert!(
            live.iter().all(|&u| u >= r.min - 0.5 && u <= r.max + 0.5),
            "{}: {live:?} outside {}..{}",
            c.name,
            r.min,
            r.max
        );
        assert_eq!(us.last(), Some(&0.0), "{}: not released", c.name);
        let last = *live.last().unwrap();
        assert!((last - r.neutral).abs() <= 1.0, "{}: {last} µs", c.name);
    }
}

/// The Dynamixel chain's summary line against the bus's record: as many Goal Positions as
/// it says, none refused, each within its servo's limits, the last at neutral, then torque
/// off.
fn check_dynamixel(out: &Path, text: &str) {
    let rows = csv_rows(&out.join("dynamixel-bus.csv"), "ms,id,event,value");
    let goals = rows.iter().filter(|r| r[2] == "goal").count();
    assert_eq!(
        number_in(text, "Dynamixel chain", " Goal Positions"),
        goals,
        "{text}"
    );
    let line = line_of(text, "Dynamixel chain");
    assert!(line.contains("12 of 12 servos moved"), "{line}");
    assert!(
        !rows.iter().any(|r| r[2] == "refused" || r[2] == "watchdog"),
        "{rows:?}"
    );
    let profile = written_profile(out, "head12-dynamixel.toml");
    let settings = DynamixelSettings::from_profile(&profile).unwrap();
    for (c, servo) in profile.channels.iter().zip(&settings.servos) {
        let r = c.config.range;
        let mine: Vec<(&str, f32)> = (rows.iter())
            .filter(|row| row[1] == servo.id.to_string())
            .map(|row| (row[2].as_str(), row[3].parse().unwrap()))
            .collect();
        let ticks: Vec<f32> = (mine.iter())
            .filter(|(e, _)| *e == "goal")
            .map(|&(_, g)| g)
            .collect();
        assert!(
            ticks
                .iter()
                .all(|&g| g >= r.min.floor() && g <= r.max.ceil()),
            "{}: {ticks:?} outside {}..{}",
            c.name,
            r.min,
            r.max
        );
        let last = mine.iter().rposition(|(e, _)| *e == "goal").unwrap();
        assert!(
            (mine[last].1 - r.neutral).abs() <= 1.0,
            "{}: {mine:?}",
            c.name
        );
        assert_eq!(
            mine[last + 1..].last().map(|(e, _)| *e),
            Some("torque_off"),
            "{}",
            c.name
        );
    }
}

/// Receives datagrams on `socket` until 2 s pass without one; the FapFrames decoded.
fn receive_frames(socket: UdpSocket) -> JoinHandle<usize> {
    std::thread::spawn(move || {
        socket
            .set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        let mut buf = [0u8; 2048];
        let (mut frames, mut last, mut any) = (0, Instant::now(), false);
        // Until the demo has streamed (its model is fitted first) and gone quiet.
        while !(any && last.elapsed() > Duration::from_secs(2))
            && last.elapsed() < Duration::from_secs(300)
        {
            if let Ok(n) = socket.recv(&mut buf) {
                (any, last) = (true, Instant::now());
                let m = Message::decode(&buf[..n]).expect("a protocol message");
                frames += usize::from(matches!(m.body, Body::FapFrame(_)));
            }
        }
        frames
    })
}

#[test]
fn the_demo_leaves_its_pictures_page_and_recording_and_its_summary_agrees() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let to = format!("udp://127.0.0.1:{}", socket.local_addr().unwrap().port());
    let received = receive_frames(socket);
    let started = Instant::now();
    let run = demo(&out, "30", &["--to", &to, "--one-way"]);
    let elapsed = started.elapsed();
    let text = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(run.status.success(), "{}\n{text}", stderr(&run));

    // The programme streamed in real time: at 50 frames/s it cannot end sooner.
    let frames = number_in(&text, "programme:", " frames");
    assert!(
        frames >= 60 + 50,
        "{frames} frames: two expressions and a sentence"
    );
    assert!(
        elapsed >= Duration::from_secs_f64(frames as f64 / 50.0),
        "{frames} frames in {elapsed:?}"
    );

    // The recording parses through the FAP layer with the programme's frames (and the
    // neutral ones the summary counts after them).
    let fap = fapstream::fap::text::read_fap_file(&out.join("demo.fap")).unwrap();
    let recorded = number_in(&text, "recording", " frames read back equal");
    assert_eq!(fap.file.frames.len(), recorded, "{text}");
    assert!(recorded >= frames, "{text}");
    assert_eq!(
        number_in(
            &text,
            "UDP device end",
            " frames decoded equal by the receiver"
        ),
        frames
    );
    assert!(
        number_in(&text, "player relay", " frames decoded") >= frames,
        "{text}"
    );
    // The head got most of them over the lossy 115,200 baud link, and every channel moved.
    let applied = number_in(&text, "simulated head", " applied");
    assert!(applied > frames * 8 / 10 && applied <= frames + 5, "{text}");
    assert!(text.contains("12 of 12 channels moved"), "{text}");
    // The servo boards: what each summary line says is what the board recorded.
    check_maestro(&out, &text);
    check_dynamixel(&out, &text);

    // --to: the real socket got the same stream (every programme frame, and the neutral
    // ones at shutdown); the summary names it.
    let got = received.join().unwrap();
    assert!(
        got >= frames,
        "the --to socket decoded {got} FapFrames of {frames}"
    );
    assert!(text.contains(&to), "{text}");

    // Every picture decodes, and the page links every one of them and the recording, all
    // by relative paths that resolve.
    for name in PICTURES {
        let (w, h) = png_size(&out.join(name));
        assert!(w >= 400 && h >= 200, "{name}: {w} x {h}");
    }
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    let links: Vec<&str> = html
        .split("src=\"")
        .skip(1)
        .chain(html.split("href=\"").skip(1))
        .filter_map(|s| s.split('"').next())
        .collect();
    for name in PICTURES.iter().chain(&[
        "demo.fap",
        "head12-maestro.toml",
        "maestro-board.csv",
        "head12-dynamixel.toml",
        "dynamixel-bus.csv",
    ]) {
        assert!(links.contains(name), "index.html does not link {name}");
    }
    for link in &links {
        assert!(
            out.join(link).is_file(),
            "index.html links {link}, not a file"
        );
    }
    assert!(
        html.contains("gamma = 0") && html.contains("tau = 0.5"),
        "{html}"
    );
}

#[test]
fn a_to_device_that_never_answers_fails_the_run_after_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let to = format!("udp://127.0.0.1:{}", socket.local_addr().unwrap().port());
    let run = demo(dir.path(), "8", &["--to", &to]);
    assert!(!run.status.success(), "a silent --to must fail the run");
    let err = stderr(&run);
    assert!(err.contains("without a verified answer"), "{err}");
    assert!(err.contains(&to), "{err}");
    // What was done is still said and kept.
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(text.contains("pictures:"), "{text}");
    assert!(dir.path().join("index.html").is_file());
}

#[test]
fn without_espeak_ng_the_sentence_is_spoken_from_the_builtin_timeline_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(["demo", "--people", "4", "--frames", "8", "--out"])
        .arg(dir.path())
        .env("FAPSTREAM_ESPEAK", "/nonexistent/fapstream-espeak")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{}\n{text}", stderr(&run));
    let speech = text
        .lines()
        .find(|l| l.trim_start().starts_with("speech:"))
        .unwrap_or_else(|| panic!("no speech line in:\n{text}"));
    assert!(
        speech.contains("built-in phoneme timeline") && speech.contains("/nonexistent"),
        "{speech}"
    );
    // The sentence is still performed: 1.81 s of phones and 0.2 s of silence at 50/s.
    let frames = number_in(&text, "programme:", " frames");
    assert_eq!(frames, 2 * 8 + 101, "{text}");
}
