//! What the view draws and plots beyond the built-in face on a simulated head: a model's
//! mean face (`stream --model FILE --view`), and a real device's channels from its own
//! Telemetry (a `sim --listen` process on a UDP link, its positions read back by the host).

use std::time::{Duration, Instant};

use fapstream::model::{FaceModel, Style};
use serde_json::Value;

use crate::cli_support::{Running, free_udp_port, perform_smile};
use crate::endpoints::{assert_face_moves, next_frame, wait_for_motion, ws_connect};
use crate::support::{START, Viewed, get, start_viewed};

/// The built-in face fitted for 3 people and saved where `stream --model` reads it.
fn saved_model(dir: &std::path::Path) -> (std::path::PathBuf, FaceModel) {
    let model = fapstream::demo::fit_builtin(3, &mut |_| {}).expect("fit the built-in face");
    let path = dir.join("three.model");
    model.save(&path).expect("save the model");
    (path, model)
}

#[test]
fn stream_with_a_model_draws_the_models_mean_face() {
    let dir = tempfile::tempdir().unwrap();
    let (path, model) = saved_model(dir.path());
    let Viewed { run, addr } = start_viewed(&[
        "stream",
        "--model",
        path.to_str().unwrap(),
        "--to",
        "loopback?profile=examples/heads/head3.toml",
        "--duration",
        "60s",
        "--play",
        "smile:ms=60000",
    ]);
    let mesh = get(addr, "/mesh.json").json();
    let source = mesh["source"].as_str().unwrap();
    assert!(
        source.starts_with("the mean face of") && source.ends_with("three.model"),
        "{source}"
    );
    let n = model.n_vertices();
    assert_eq!(mesh["vertices"].as_u64().unwrap() as usize, n);
    let neutral: Vec<f64> = mesh["neutral"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let style = Style::mean(model.people().len());
    let mean = model.geometry(&style.alpha, style.gamma);
    assert_eq!(neutral.len(), mean.len());
    let worst = largest_difference(&neutral, &mean);
    assert!(
        worst < 1e-3,
        "the page's neutral is the mean face (off by {worst} mm)"
    );
    let person0 = model.geometry(&Style::person(model.people().len(), 0).alpha, 1.0);
    let apart = largest_difference(&neutral, &person0);
    assert!(
        apart > 0.1,
        "the mean face is not one person's face (apart by {apart} mm)"
    );

    let mut ws = ws_connect(addr);
    let mut statuses = Vec::new();
    assert_eq!(next_frame(&mut ws, &mut statuses).vertices, n);
    let moved = wait_for_motion(&mut ws, &mut statuses, Duration::from_secs(30));
    assert!(
        moved > 50,
        "the smile moves the model's face (largest {moved})"
    );
    drop(ws);
    let _ = run.interrupt();
}

/// The stream's page status once its first head has channels with actual positions.
fn status_with_telemetry(addr: std::net::SocketAddr, timeout: Duration) -> Value {
    let until = Instant::now() + timeout;
    loop {
        let status = get(addr, "/status").json();
        let actual = &status["status"]["heads"][0]["channels"][0]["actual"];
        if actual.is_number() || Instant::now() > until {
            return status;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn stream_view_plots_a_real_devices_telemetry() {
    let port = free_udp_port();
    let listen = format!("udp://127.0.0.1:{port}");
    let device = Running::start(&["sim", "--listen", &listen, "--duration", "60s"]);
    let to = format!("udp://127.0.0.1:{port}?tm=100");
    let Viewed { run, addr } = start_viewed(&[
        "stream",
        "--to",
        &to,
        "--people",
        "3",
        "--duration",
        "50s",
        "--play",
        "smile:ms=50000",
    ]);
    let first = status_with_telemetry(addr, START);
    let s = &first["status"];
    let link = &s["links"][0];
    assert!(
        link["address"].as_str().unwrap().starts_with("udp://"),
        "{first}"
    );
    assert_eq!(link["corrupted"], 0, "the device's CRC errors: {first}");
    assert_eq!(link["watchdog_trips"], 0, "the device's watchdog: {first}");
    let channels = s["heads"][0]["channels"].as_array().unwrap();
    assert_eq!(channels.len(), 3, "the device's channels: {first}");
    assert_eq!(channels[0]["name"], "ch 0");
    assert!(
        channels.iter().all(|c| c["actual"].is_number()),
        "every channel's actual position from Telemetry: {first}"
    );
    // Telemetry keeps coming: some channel's reported position moves with the smile.
    let positions = |v: &Value| -> Vec<f64> {
        v["status"]["heads"][0]["channels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["actual"].as_f64().unwrap_or(f64::NAN))
            .collect()
    };
    let before = positions(&first);
    let until = Instant::now() + Duration::from_secs(30);
    let mut moved = 0.0_f64;
    while Instant::now() < until && moved <= 0.0 {
        std::thread::sleep(Duration::from_millis(200));
        let now = positions(&get(addr, "/status").json());
        moved = before
            .iter()
            .zip(&now)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
    }
    assert!(moved > 0.0, "the device's reported positions change");
    let _ = run.interrupt();
    let _ = device.interrupt();
}

#[test]
fn play_view_shows_a_players_file_and_a_given_mesh() {
    let Some(fap) = crate::cli_support::fap_sample("xface-new_joy.fap") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // Person 1's face (not the built-in person 0 the view draws by default), as OBJ.
    let mesh_path = dir.path().join("person1.obj");
    let person1 = fapstream::face::builtin::neutral(1);
    fapstream::face::obj::write_obj(&mesh_path, &person1).unwrap();
    let Viewed { run, addr } = start_viewed(&[
        "play",
        fap.to_str().unwrap(),
        "--to",
        "loopback?profile=examples/heads/head3.toml",
        "--mesh",
        mesh_path.to_str().unwrap(),
    ]);
    let mesh = get(addr, "/mesh.json").json();
    assert!(
        mesh["source"].as_str().unwrap().ends_with("person1.obj"),
        "{mesh:?}"
    );
    let first = mesh["neutral"].as_array().unwrap()[..3]
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect::<Vec<_>>();
    let v0 = person1.to_flat();
    assert!(
        first.iter().zip(&v0).all(|(a, b)| (a - b).abs() < 1e-3),
        "the page's neutral is the given mesh: {first:?} against {:?}",
        &v0[..3]
    );
    let ws = assert_face_moves(
        addr,
        Duration::from_secs(30),
        "the file's joy moves the face",
    );
    drop(ws);
    let _ = run.interrupt();
}

#[test]
fn a_mesh_in_another_layout_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tiny.obj");
    std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let err = refused_stream(
        &["--view", "127.0.0.1:0", "--mesh", path.to_str().unwrap()],
        "a 3-vertex mesh is refused",
    );
    assert!(
        err.contains("tiny.obj") && err.contains("3 vertices"),
        "the error names the file and what is wrong: {err}"
    );
}

#[test]
fn relay_view_shows_the_relayed_stream_and_its_head() {
    let port = free_udp_port();
    let from = format!("udp://127.0.0.1:{port}");
    let Viewed { run: relay, addr } = start_viewed(&[
        "relay",
        "--from",
        &from,
        "--to",
        "loopback?profile=examples/heads/head3.toml",
        "--duration",
        "60s",
    ]);
    let host = perform_smile(&from, &["--one-way"]);
    let ws = assert_face_moves(addr, START, "the relayed smile moves the face");
    let status = get(addr, "/status").json();
    let channels = status["status"]["heads"][0]["channels"].as_array().unwrap();
    assert_eq!(channels.len(), 3, "the relay's simulated head: {status}");
    drop(ws);
    let _ = host.interrupt();
    let _ = relay.interrupt();
}

#[test]
fn a_taken_view_port_is_refused_with_the_way_out() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let err = refused_stream(
        &["--people", "3", "--view", &addr],
        "a taken port is refused",
    );
    assert!(
        err.contains(&addr) && err.contains("port is taken") && err.contains("port 0"),
        "the error names the port and the way out: {err}"
    );
}

/// Runs `fapstream stream --to loopback?profile=examples/heads/head3.toml --duration 1s`
/// and `extra`, which must fail (else the test fails saying `refused`); its stderr.
fn refused_stream(extra: &[&str], refused: &str) -> String {
    let mut args = vec![
        "stream",
        "--to",
        "loopback?profile=examples/heads/head3.toml",
        "--duration",
        "1s",
    ];
    args.extend_from_slice(extra);
    let out = crate::cli_support::fapstream(&args);
    assert!(!out.status.success(), "{refused}");
    crate::cli_support::stderr(&out)
}

/// The largest difference between two faces' coordinates, mm.
fn largest_difference(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}
