//! Learns the model on the built-in face, synthesises a caricatured, intensified smile in a
//! mix of two people's styles, and prints the serial bytes (COBS-framed FapFrame messages) a
//! head would receive at 25 frames per second.
//!
//! Run: `cargo run --release --example stream_smile`

use fapstream::engine::ModelFapSource;
use fapstream::fap::ExtractOptions;
use fapstream::fap::FapValues;
use fapstream::model::Style;
use fapstream_protocol::message::{Body, FapFrame, Header, Message};
use fapstream_protocol::serial::{MAX_FRAME_LEN, encode_frame};

fn main() -> anyhow::Result<()> {
    // The built-in face with 4 people, and the model fitted on it (as `fapstream demo` does).
    let model = fapstream::demo::fit_builtin(4, &mut |_| {})?;
    let smile = model.require_expression("smile")?;
    let style = Style::from_weights(
        &model,
        Some(&[("p0".into(), 0.5), ("p1".into(), 0.5)]),
        Some(&[("p2".into(), 1.0)]),
        1.3,  // gamma: caricature the geometry
        1.25, // tau: a stronger smile
    )?;
    let mut source = ModelFapSource::new(&model, smile, &style, ExtractOptions::default())?;
    let frames = 25u16; // one second at 25 fps
    for i in 0..frames {
        let theta = std::f64::consts::TAU * f64::from(i) / f64::from(frames);
        let mut values = FapValues::default();
        source.frame(theta, &mut values)?;
        let msg = Message::new(
            Header {
                head_id: 1,
                seq: i,
                timestamp_us: u32::from(i) * 40_000,
                from_device: false,
            },
            Body::FapFrame(FapFrame {
                key_frame: i == 0,
                values,
            }),
        );
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&msg, &mut buf).map_err(|e| anyhow::anyhow!("{e}"))?;
        println!(
            "frame {i:2}: open_jaw {:5}  stretch_l_cornerlip {:5}  {n:3} bytes on the wire",
            values.get(3).unwrap_or(0),
            values.get(6).unwrap_or(0),
        );
    }
    Ok(())
}
