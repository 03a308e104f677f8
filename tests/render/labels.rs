//! Labelled grids (`render::label_grid`) and the refusal of image paths that are not PNG.

use fapstream::face::builtin;
use fapstream::render::{
    BACKGROUND, Font, GridLabels, ImageError, View, caption_band, label_grid, render_grid,
    title_band,
};

use crate::cli_support::{fapstream, fapstream_ok, stderr};

/// The font the trial plot uses; CI installs fonts-dejavu-core, so its absence fails.
fn font() -> Font {
    let path = fapstream::sim::plot::find_font()
        .expect("no font: install fonts-dejavu-core or set FAPSTREAM_PLOT_FONT");
    Font::load(&path).unwrap()
}

/// Pixels of the `w` x `h` box at (x0, y0) that differ from the background.
fn ink(img: &fapstream::render::Image, x0: u32, y0: u32, w: u32, h: u32) -> usize {
    (y0..y0 + h)
        .flat_map(|y| (x0..x0 + w).map(move |x| (x, y)))
        .filter(|&(x, y)| img.get(x, y).is_some_and(|c| c != BACKGROUND))
        .count()
}

#[test]
fn captions_put_ink_in_their_band_and_nowhere_else() {
    let meshes = vec![
        builtin::neutral(0),
        builtin::neutral(1),
        builtin::neutral(2),
    ];
    let (cw, ch) = (120, 140);
    let grid = render_grid(&meshes, 3, View::Front, cw, ch);
    let labels = GridLabels::captions(["gamma = 0.7", "", "person 2"]).with_title("Fig. 1");
    let out = label_grid(&grid, cw, ch, &labels, &font());
    let (cap, top) = (caption_band(ch), title_band(ch));
    assert_eq!((out.width, out.height), (3 * cw, top + ch + cap));
    // The cells are the grid's, moved down by the title band.
    for (x, y) in [(60, 70), (180, 70), (300, 100)] {
        assert_eq!(out.get(x, y + top), grid.get(x, y), "pixel ({x}, {y})");
    }
    let band_y = top + ch;
    let first = ink(&out, 0, band_y, cw, cap);
    let blank = ink(&out, cw, band_y, cw, cap);
    let third = ink(&out, 2 * cw, band_y, cw, cap);
    assert!(
        first > 40 && third > 40,
        "captions drew {first} and {third} pixels"
    );
    assert_eq!(blank, 0, "an empty caption left ink");
    assert!(ink(&out, 0, 0, 3 * cw, top) > 20, "no title");
    // A longer caption is shrunk to its cell: nothing spills into the neighbours' bands.
    let long = GridLabels::captions(["a very long caption that cannot fit in one cell"]);
    let out = label_grid(&grid, cw, ch, &long, &font());
    assert!(ink(&out, 0, ch, cw, caption_band(ch)) > 20);
    assert_eq!(ink(&out, cw, ch, 2 * cw, caption_band(ch)), 0);
}

#[test]
fn image_writers_follow_the_extension_or_refuse_it() {
    let img = render_grid(&[builtin::neutral(0)], 1, View::Front, 32, 32);
    let dir = tempfile::tempdir().unwrap();
    for name in ["face.jpg", "face.JPEG", "face.webp", "face"] {
        let path = dir.path().join(name);
        let err = img.save_png(&path).unwrap_err();
        assert!(matches!(err, ImageError::Format { .. }), "{name}: {err}");
        let text = err.to_string();
        let ext = name
            .split_once('.')
            .map_or("extension-less".into(), |(_, e)| format!(".{e}"));
        assert!(text.contains(&ext) && text.contains(".png"), "{text}");
        assert!(!path.exists(), "{name} was written");
    }
    img.save_png(&dir.path().join("face.PNG")).unwrap();
    // The command says so before drawing anything.
    let jpg = dir.path().join("grid.jpg");
    let out = fapstream(&[
        "render",
        "--builtin",
        "--person",
        "p0",
        "--out",
        jpg.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("cannot write .jpg images"),
        "{}",
        stderr(&out)
    );
    assert!(!jpg.exists());
}

#[test]
fn render_labels_its_cells_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("grid.png");
    let p = png.to_str().unwrap();
    let args = [
        "render",
        "--builtin",
        "--person",
        "p1",
        "--expression",
        "smile",
        "--size",
        "96",
    ];
    fapstream_ok(&[&args[..], &["--frames", "0,16", "--out", p]].concat());
    let plain = std::fs::read(&png).unwrap();
    fapstream_ok(
        &[
            &args[..],
            &[
                "--frames", "0,16", "--labels", "--title", "smile", "--out", p,
            ],
        ]
        .concat(),
    );
    let labelled = std::fs::read(&png).unwrap();
    let size = |bytes: &[u8]| {
        let info = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        (info.info().width, info.info().height)
    };
    assert_eq!(size(&plain), (2 * 96, 96));
    assert_eq!(
        size(&labelled),
        (2 * 96, 96 + caption_band(96) + title_band(96))
    );
}
