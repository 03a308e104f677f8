//! The page in real headless Chromium while `fapstream stream` runs: the face is drawn with
//! WebGL, its mouth region changes between a capture of the neutral face and one taken
//! while the page's own play button has the face smiling, the three-quarter view draws
//! too, the links and channels appear, and the console shows no error. SKIPPED when
//! Chromium is absent.

use std::path::Path;
use std::time::Duration;

use serde_json::Value;

use crate::cdp::{Browser, CHROMIUM, Rgb, decode_png};
use crate::support::{START, Viewed, start_stream};

/// The page's background (`gl.clearColor` in app.js), sRGB.
const BACKGROUND: [u8; 3] = [16, 18, 20];

/// Fraction of the pixels of `img` that are not the background.
fn drawn(img: &Rgb) -> f64 {
    let px = img.data.chunks(3);
    let n = px.len().max(1);
    let face = px
        .filter(|p| p.iter().zip(BACKGROUND).any(|(&a, b)| a.abs_diff(b) > 12))
        .count();
    face as f64 / n as f64
}

/// Fraction of the pixels that differ noticeably between two captures of one region.
fn changed(a: &Rgb, b: &Rgb) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height), "one region");
    let n = (a.width * a.height).max(1);
    let d = a
        .data
        .chunks(3)
        .zip(b.data.chunks(3))
        .filter(|(p, q)| {
            p.iter()
                .zip(q.iter())
                .map(|(&x, &y)| x.abs_diff(y) as u32)
                .sum::<u32>()
                > 24
        })
        .count();
    d as f64 / n as f64
}

fn shots_dir() -> std::path::PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("view-screenshots");
    std::fs::create_dir_all(&dir).expect("a screenshot directory");
    dir
}

#[test]
fn page_in_headless_chromium_draws_a_face_whose_mouth_moves() {
    if !Path::new(CHROMIUM).exists() {
        eprintln!("SKIPPED: {CHROMIUM} is absent (Debian's `chromium` package)");
        return;
    }
    let Viewed { run, addr } = start_stream(&["--duration", "120s"]);
    let mut b = Browser::start();
    b.navigate(&format!("http://{addr}/"));
    assert!(
        b.wait_until(
            "!!(window.fapstreamView && fapstreamView.state.gl && fapstreamView.state.positions)",
            START
        ),
        "the page drew the streamed face; console: {:?}",
        b.console
    );
    assert!(
        b.wait_until(
            "document.querySelector('#links tbody').textContent.includes('loopback')",
            Duration::from_secs(20)
        ),
        "the links table shows the loopback head"
    );
    let dir = shots_dir();
    let mouth = b.eval("fapstreamView.regionBox('mouth')");
    assert!(
        mouth["width"].as_f64().unwrap_or(0.0) > 20.0,
        "mouth region {mouth}"
    );
    let face_box = b.eval("(() => { const r = document.getElementById('face').getBoundingClientRect(); return {x: r.left, y: r.top, width: r.width, height: r.height}; })()");
    let face = decode_png(&b.screenshot(&face_box, Some(&dir.join("front-neutral.png"))));
    assert!(
        drawn(&face) > 0.1,
        "a face is drawn ({:.3} of the canvas)",
        drawn(&face)
    );
    let neutral = decode_png(&b.screenshot(&mouth, Some(&dir.join("mouth-neutral.png"))));

    // The page's own controls: a long smile, exaggerated.
    b.eval(
        "(() => { const set = (id, v) => { const e = document.getElementById(id); e.value = v; e.dispatchEvent(new Event('input')); };
           document.getElementById('expression').value = 'smile';
           set('gamma', '1.5'); set('tau', '1.5'); set('ms', '8000');
           document.getElementById('play').click(); return true; })()",
    );
    assert!(
        b.wait_until(
            "document.getElementById('reply').textContent.includes('\"ok\":true')",
            Duration::from_secs(20)
        ),
        "the play command was taken: {}",
        b.eval("document.getElementById('reply').textContent")
    );
    b.idle(Duration::from_millis(3000));
    let smiling = decode_png(&b.screenshot(&mouth, Some(&dir.join("mouth-smiling.png"))));
    let moved = changed(&neutral, &smiling);
    assert!(
        moved > 0.03,
        "the mouth region changed ({moved:.3} of its pixels)"
    );

    // The three-quarter view draws a face too; the channel plot has data.
    b.eval("document.getElementById('three').click(); true");
    b.idle(Duration::from_millis(500));
    let three = decode_png(&b.screenshot(&face_box, Some(&dir.join("three-quarter.png"))));
    assert!(drawn(&three) > 0.1, "the three-quarter view draws");
    assert!(
        changed(&face, &three) > 0.05,
        "the three-quarter view differs from the front"
    );
    let channels = b.eval("fapstreamView.state.chanHistory.length");
    assert!(
        channels.as_u64().unwrap_or(0) > 0,
        "the channels' history: {channels}"
    );

    b.eval("document.getElementById('estop').click(); true");
    assert!(
        b.wait_until(
            "document.getElementById('clock').textContent.includes('emergency_stop')",
            Duration::from_secs(20)
        ),
        "the page's e-stop latched the performer"
    );
    b.idle(Duration::from_millis(300));
    let page_error = b.eval("document.getElementById('error').textContent");
    assert_eq!(
        page_error,
        Value::String(String::new()),
        "the page shows no error"
    );
    assert!(b.errors.is_empty(), "console errors: {:?}", b.errors);
    eprintln!("screenshots in {}", dir.display());
    drop(b);
    let _ = run.interrupt();
}
