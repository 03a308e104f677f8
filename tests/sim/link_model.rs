//! The simulated link on its own: bandwidth with real framing, bounded sender queue, faults,
//! determinism.

use fapstream::sim::link::SimLink;
use fapstream::sim::link::{Decoder, Delivery, LinkSpec};
use fapstream_protocol::budget;
use fapstream_protocol::message::Message;
use fapstream_protocol::samples;
use fapstream_protocol::serial::{MAX_FRAME_LEN, encode_frame};

/// Streams full frames (PROTOCOL.md §8's worst case) at `fps` for `secs` through `spec`;
/// returns the messages decoded, the deliveries and the link.
fn stream(
    spec: &str,
    fps: u64,
    secs: u64,
    seed: u64,
) -> (Vec<(u64, Message)>, Vec<Delivery>, SimLink) {
    let spec = LinkSpec::parse(spec).unwrap();
    let mut link = SimLink::new(spec.clone(), seed, 1);
    let mut rx = Decoder::new(spec.transport);
    let mut got = Vec::new();
    let mut all = Vec::new();
    let mut deliveries = Vec::new();
    let mut decoded = Vec::new();
    let n = fps * secs;
    let mut i = 0u64;
    let mut now = 0u64;
    while now <= secs * 1_000_000 {
        while i < n && i * 1_000_000 / fps <= now {
            let m = samples::fap_message(samples::full_frame(), true, i as u16);
            link.send(&m, i * 1_000_000 / fps).unwrap();
            i += 1;
        }
        assert!(
            link.queued() <= spec.queue,
            "the sender queue grew to {}",
            link.queued()
        );
        deliveries.clear();
        link.poll(now, &mut deliveries);
        for d in &deliveries {
            decoded.clear();
            rx.push(&d.payload, d.arrival_us, &mut decoded);
            for m in decoded.drain(..).flatten() {
                got.push((d.arrival_us, m));
            }
        }
        all.append(&mut deliveries);
        now += 500;
    }
    (got, all, link)
}

#[test]
fn serial_115200_delivers_what_protocol_section_8_says_fits() {
    let m = samples::fap_message(samples::full_frame(), true, 0);
    let mut framed = [0u8; MAX_FRAME_LEN];
    let framed_len = encode_frame(&m, &mut framed).unwrap();
    assert_eq!(
        framed_len, 137,
        "PROTOCOL.md §8: a full frame is 137 bytes on serial"
    );
    let fits = budget::serial(framed_len, 115_200).max_rate_hz; // 84.1 per second
    let (got, _, link) = stream("baud=115200", 100, 10, 1);
    let rate = got.len() as f64 / 10.0;
    // The leading 0x00 and the transmitter's phase cost at most one frame in ten seconds.
    assert!(
        (rate - fits).abs() <= 0.25,
        "delivered {rate}/s, §8 says {fits:.2}/s fit"
    );
    let stats = link.stats().fap_frames;
    assert_eq!(stats.offered, 1000);
    assert!(stats.dropped_at_sender >= 150, "{stats:?}");
    assert_eq!(
        stats.offered,
        stats.transmitted + stats.dropped_at_sender + link.queued() as u64
    );
    // Latest wins: what arrives is fresh, never a second old.
    for (at, m) in &got {
        let sent = u64::from(m.header.seq) * 10_000;
        assert!(
            at - sent < 40_000,
            "frame {} arrived {} us after it was offered",
            m.header.seq,
            at - sent
        );
    }
}

#[test]
fn can_classic_at_1m_carries_100_full_frames_and_caps_at_its_budget() {
    let (got, _, link) = stream("can=classic,bitrate=1M", 100, 2, 1);
    assert_eq!(got.len(), 200);
    assert_eq!(link.stats().messages.dropped_at_sender, 0);
    let fits = budget::can_classic(135, 1_000_000).max_rate_hz; // 317 per second
    let (got, _, _) = stream("can=classic,bitrate=1M", 500, 2, 1);
    let rate = got.len() as f64 / 2.0;
    assert!(
        (rate - fits).abs() <= 1.0,
        "delivered {rate}/s, §8 says {fits:.1}/s"
    );
    let fd = budget::can_fd(135, 1_000_000, 5_000_000).max_rate_hz; // 2115 per second
    let (got, _, _) = stream("can=fd,bitrate=1M,data_bitrate=5M", 3000, 1, 1);
    assert!(
        (got.len() as f64 - fd).abs() <= 2.0,
        "delivered {}/s, §8 says {fd:.0}/s",
        got.len()
    );
}

#[test]
fn bit_errors_are_caught_by_the_receivers_checks() {
    for spec in [
        "baud=115200,ber=1e-3",
        "can=classic,ber=1e-3",
        "ber=1e-3",
        "can=fd,ber=1e-3",
    ] {
        let (got, _, link) = stream(spec, 50, 4, 7);
        let stats = link.stats();
        assert!(stats.bits_flipped > 50, "{spec}: {stats:?}");
        assert!(stats.messages.damaged > 20, "{spec}: {stats:?}");
        // Every message that came out is one that went in, byte for byte.
        for (_, m) in &got {
            let sent = samples::fap_message(samples::full_frame(), true, m.header.seq);
            assert_eq!(*m, sent, "{spec}: a damaged message passed the checks");
        }
        assert!((got.len() as u64) < stats.messages.transmitted, "{spec}");
    }
}

#[test]
fn latency_jitter_loss_dup_reorder_and_outages() {
    let (got, _, _) = stream("latency=5ms,jitter=2ms", 100, 1, 3);
    assert_eq!(got.len(), 100);
    let mut last = 0;
    for (at, m) in &got {
        let d = at - u64::from(m.header.seq) * 10_000;
        assert!((5_000..=7_500).contains(&d), "delay {d} us");
        assert!(m.header.seq >= last, "jitter alone reordered frames");
        last = m.header.seq;
    }
    let (got, _, link) = stream("loss=0.3", 100, 10, 3);
    let lost = link.stats().messages.lost;
    assert!((200..400).contains(&lost), "lost {lost} of 1000 at 30 %");
    assert_eq!(got.len() as u64, 1000 - lost);
    let (got, _, link) = stream("dup=0.1", 100, 10, 3);
    let dups = link.stats().messages.duplicated;
    assert!((50..150).contains(&dups));
    assert_eq!(got.len() as u64, 1000 + dups);
    let (got, _, link) = stream("reorder=0.2,reorder_delay=40ms", 100, 10, 3);
    let overtaken = got
        .windows(2)
        .filter(|w| w[1].1.header.seq < w[0].1.header.seq)
        .count();
    assert!(overtaken > 50, "only {overtaken} overtakes");
    assert!(link.stats().messages.reordered > 100);
    let (got, _, link) = stream("drop_at=2s,restore_at=3s", 100, 5, 3);
    assert!(
        got.iter()
            .all(|(at, _)| !(2_000_000..3_000_000).contains(at))
    );
    assert!(got.iter().any(|(at, _)| *at >= 3_000_000));
    assert_eq!(link.stats().messages.lost_disconnected, 100);
}

#[test]
fn the_same_seed_gives_the_same_deliveries() {
    let spec =
        "baud=115200,loss=0.2,ber=1e-4,reorder=0.05,dup=0.02,jitter=1ms,drop_at=1s,restore_at=1.5s";
    let (_, a, la) = stream(spec, 100, 3, 42);
    let (_, b, lb) = stream(spec, 100, 3, 42);
    assert_eq!(a, b);
    assert_eq!(la.stats(), lb.stats());
    let (_, c, _) = stream(spec, 100, 3, 43);
    assert_ne!(a, c, "another seed should differ");
    assert!(
        a.iter()
            .all(|d| matches!(d.payload, fapstream::sim::link::Payload::Bytes(_)))
    );
}
