//! The software rasteriser: a face-sized shaded blob, distinct views, common grid framing,
//! point clouds and PNG round trips.

use fapstream::face::Mesh;
use fapstream::face::builtin::{self, BuiltinOptions};
use fapstream::render::{self, BACKGROUND, Image, View, render_grid, render_mesh};

fn foreground(img: &Image) -> (usize, [u32; 4]) {
    let (mut n, mut bb) = (0, [u32::MAX, u32::MAX, 0, 0]);
    for y in 0..img.height {
        for x in 0..img.width {
            if img.get(x, y) != Some(BACKGROUND) {
                n += 1;
                bb = [bb[0].min(x), bb[1].min(y), bb[2].max(x), bb[3].max(y)];
            }
        }
    }
    (n, bb)
}

fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

#[test]
fn front_render_is_a_shaded_face_blob() {
    let img = render_mesh(&builtin::neutral(0), View::Front, 200, 240);
    assert_eq!(
        (img.width, img.height, img.data.len()),
        (200, 240, 200 * 240 * 3)
    );
    let (n, bb) = foreground(&img);
    let frac = n as f64 / (200.0 * 240.0);
    assert!(frac > 0.3 && frac < 0.95, "foreground fraction {frac}");
    assert!(bb[3] - bb[1] > 180, "blob height {}", bb[3] - bb[1]);
    assert!(bb[2] - bb[0] > 100, "blob width {}", bb[2] - bb[0]);
    // Shading: the face is not one flat colour.
    let centre = img.get(100, 120).unwrap();
    assert_ne!(centre, BACKGROUND);
    let distinct: std::collections::HashSet<[u8; 3]> =
        (0..240).filter_map(|y| img.get(100, y)).collect();
    assert!(
        distinct.len() > 20,
        "only {} shades down the midline",
        distinct.len()
    );
}

#[test]
fn views_differ_and_png_round_trips() {
    let m = builtin::neutral(3);
    let front = render_mesh(&m, View::Front, 160, 160);
    let three = render_mesh(&m, View::ThreeQuarter, 160, 160);
    let differ = front
        .data
        .chunks(3)
        .zip(three.data.chunks(3))
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        differ > 160 * 160 / 10,
        "front and three-quarter differ in only {differ} pixels"
    );
    let bytes = three.encode_png().unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let (w, h, data) = decode(&bytes);
    assert_eq!((w, h), (160, 160));
    assert_eq!(data, three.data);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("face.png");
    three.save_png(&path).unwrap();
    let (_, _, data) = decode(&std::fs::read(&path).unwrap());
    assert_eq!(data, three.data);
    assert!(
        three
            .save_png(&dir.path().join("missing/face.png"))
            .is_err()
    );
}

#[test]
fn grid_shares_framing_so_motion_shows() {
    let d = builtin::dataset(&BuiltinOptions {
        people: 1,
        expressions: vec!["surprise".into()],
        noise_mm: 0.0,
        ..Default::default()
    });
    let s = &d.sequences[0].frames;
    let meshes = vec![
        s.mesh(0, d.topology.clone()),
        s.mesh(0, d.topology.clone()),
        s.mesh(18, d.topology.clone()),
    ];
    let g = render_grid(&meshes, 2, View::Front, 120, 140);
    assert_eq!((g.width, g.height), (240, 280));
    let cell = |k: u32| -> Vec<[u8; 3]> {
        let (cx, cy) = ((k % 2) * 120, (k / 2) * 140);
        (0..140)
            .flat_map(|y| (0..120).map(move |x| (x, y)))
            .map(|(x, y)| g.get(cx + x, cy + y).unwrap())
            .collect()
    };
    assert_eq!(
        cell(0),
        cell(1),
        "the same mesh draws the same in every cell"
    );
    let moved = cell(0)
        .iter()
        .zip(cell(2))
        .filter(|(a, b)| **a != *b)
        .count();
    assert!(
        moved > 300,
        "open-mouth frame differs in only {moved} pixels"
    );
    // With a common framing the neutral cell matches a grid of the neutral alone only if
    // the bounds agree; the open jaw extends the bounds, so the framing is shared.
    let alone = render_grid(&meshes[..1], 1, View::Front, 120, 140);
    let alone_px: Vec<[u8; 3]> = (0..140)
        .flat_map(|y| (0..120).map(move |x| (x, y)))
        .map(|(x, y)| alone.get(x, y).unwrap())
        .collect();
    assert_ne!(alone_px, cell(0));
}

#[test]
fn point_clouds_and_bad_vertices_draw_without_panic() {
    let mut m = builtin::neutral(0);
    m.polygons.clear();
    let img = render_mesh(&m, View::ThreeQuarter, 100, 100);
    assert!(foreground(&img).0 > 500);
    let empty = render_mesh(&Mesh::new(vec![], vec![]), View::Front, 10, 10);
    assert_eq!(foreground(&empty).0, 0);
    let mut bad = builtin::neutral(0);
    bad.vertices[0] = [f64::NAN, 0.0, 0.0];
    bad.polygons.push(vec![0, 1, 99_999_999]);
    let img = render_mesh(&bad, View::Front, 80, 80);
    assert!(foreground(&img).0 > 1000);
    // Per-vertex colours (the built-in's lips and eyes) change the image.
    let n = builtin::neutral(0);
    let f = render::Framing::fit(&[&n], View::Front, 120, 120);
    let plain = render::draw(&n, &f, None);
    let colours = builtin::vertex_colours();
    let coloured = render::draw(&n, &f, Some(&colours));
    assert_ne!(plain, coloured);
}

#[test]
fn marked_points_show_where_the_face_does_not_hide_them() {
    use fapstream::face::FeaturePoint;
    const MARK: [u8; 3] = [250, 215, 40];
    let m = builtin::neutral(0);
    let features = builtin::features();
    let vertex = |p: &str| {
        let point: FeaturePoint = p.parse().unwrap();
        features
            .vertex(point)
            .unwrap_or_else(|| panic!("feature point {p}"))
    };
    let framing = render::Framing::fit(&[&m], View::Front, 240, 240);
    let marked = |points: &[usize]| {
        let img = render::draw_marked(&m, &framing, None, points, MARK);
        (0..240u32)
            .flat_map(|y| (0..240u32).map(move |x| (x, y)))
            .filter(|&(x, y)| img.get(x, y) == Some(MARK))
            .count()
    };
    // The nose tip (9.3) faces the camera; the back of the head is behind the face.
    let back = (0..m.vertices.len())
        .min_by(|&a, &b| m.vertices[a][2].total_cmp(&m.vertices[b][2]))
        .unwrap();
    assert!(marked(&[vertex("9.3")]) >= 9, "the nose tip is marked");
    assert_eq!(marked(&[back]), 0, "the back of the head is not");
    assert_eq!(
        marked(&[usize::MAX]),
        0,
        "a vertex not in the mesh is ignored"
    );
}
