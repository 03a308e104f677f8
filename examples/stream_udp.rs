//! Performs a smile live at 50 frames per second to a UDP address, paced by the engine's
//! fixed-rate clock, and decodes what arrives at a socket in this program: the protocol's
//! datagrams (Hello, FAP frames, heartbeats) as a head would receive them.
//!
//! Needs nothing but the checkout (127.0.0.1 only). Run:
//! `cargo run --release --example stream_udp`. To drive a real head, give its address in place
//! of the receiver's (see docs/link.md); `fapstream sim --listen udp://127.0.0.1:9000` is a
//! simulated one that answers.

use std::net::UdpSocket;
use std::sync::Arc;
use std::time::Duration;

use fapstream::engine::{ClipSpec, EngineConfig, Pipeline, Repertoire};
use fapstream::fap::ExtractOptions;
use fapstream::model::Style;
use fapstream::protocol::message::Body;
use fapstream::protocol::udp::decode_datagram;

fn main() -> anyhow::Result<()> {
    // The built-in face with 3 people, and the model fitted on it (as `fapstream demo` does).
    let model = fapstream::demo::fit_builtin(3, &mut |_| {})?;
    let style = Style::mean(model.people().len());

    // The receiver: counts the FAP frames and remembers the widest jaw opening.
    let socket = UdpSocket::bind("127.0.0.1:0")?;
    socket.set_read_timeout(Some(Duration::from_millis(500)))?;
    let to = format!("udp://{}", socket.local_addr()?);
    let receiver = std::thread::spawn(move || {
        let (mut frames, mut widest) = (0u32, 0i32);
        let mut buf = [0u8; 2048];
        while let Ok(n) = socket.recv(&mut buf) {
            if let Ok(msg) = decode_datagram(&buf[..n])
                && let Body::FapFrame(f) = msg.body
            {
                frames += 1;
                widest = widest.max(f.values.get(3).unwrap_or(0));
            }
        }
        (frames, widest)
    });

    let repertoire = Repertoire::new(Arc::new(model), style, ExtractOptions::default())?;
    let mut cfg = EngineConfig {
        duration: Some(Duration::from_secs(2)),
        name: "stream_udp example".into(),
        ..EngineConfig::default()
    };
    cfg.clock.rate_hz = 50.0;
    cfg.clock.realtime = false;
    let registry = fapstream::registry::sinks();
    let (pipeline, controller) =
        Pipeline::perform(repertoire, &registry, std::slice::from_ref(&to), &cfg)?;
    controller.play(&[ClipSpec::new("smile")])?;
    let status = pipeline.wait();
    let sink = &status.sinks[0];
    let (frames, widest) = receiver.join().expect("the receiver thread");
    println!(
        "{}: {} frames sent over {:.2} s; the receiver decoded {frames} FAP frames, open_jaw up to {widest}",
        sink.address, sink.sent, status.clock.elapsed_s
    );
    anyhow::ensure!(frames > 0, "no frame arrived");
    Ok(())
}
